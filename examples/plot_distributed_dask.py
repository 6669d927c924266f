"""
Distributed batches with Dask
=============================

:class:`~sklearn_gsgw.spectrum.LBOSpectrum` and the descriptor transformers loop over
meshes through joblib and never force a joblib backend. Inside
``joblib.parallel_config(backend="dask")`` their ``n_jobs`` workers therefore become the
tasks of a `dask.distributed <https://distributed.dask.org>`_ cluster -- one laptop, or a
few hundred machines -- without a change to the code that builds the pipeline.

This example starts a ``LocalCluster`` of two worker *processes* on the loopback
interface, computes the spectra and the GSGW of a small synthetic cohort on it, and checks
that the result equals the serial one. Install what it needs with
``pip install 'sklearn-gsgw[dask]'``.
"""

# %%
# The work: spectra, then descriptors
# -----------------------------------
#
# Each mesh is solved in one task (with one BLAS thread, see
# :func:`~sklearn_gsgw.spectrum.LBOSpectrum`), and the results come back in input
# order, so the distributed run is a drop-in replacement for the serial one.

import joblib
import numpy as np
from dask.distributed import Client, LocalCluster, get_task_stream

from sklearn_gsgw.datasets import make_carpal_cohort
from sklearn_gsgw.descriptors import GSGWTransformer
from sklearn_gsgw.spectrum import LBOSpectrum

N_EIGS = 31


def spectra_and_gsgw(meshes):
    """Spectra of every mesh (all joblib workers), then their normalized GSGW.

    ``cache=False``: the serial run would otherwise leave every spectrum in the
    in-memory spectrum cache, and the distributed run would solve nothing.
    """
    spectra = LBOSpectrum(n_eigs=N_EIGS, n_jobs=-1, cache=False).fit_transform(meshes)
    gsgw = GSGWTransformer(resolution=30, weighting="normalized").fit_transform(spectra)
    return spectra, gsgw


# %%
# Serial and distributed runs
# ---------------------------
#
# ``LocalCluster(processes=True)`` starts its workers with the ``spawn`` method of
# :mod:`multiprocessing`: each worker re-imports the script that started it. Code that
# starts a cluster must therefore sit under ``if __name__ == "__main__":`` when the file
# is run as a script, or every worker would start a cluster of its own. (The
# documentation build runs this file with ``__name__ == "__main__"`` too, so the guard
# changes nothing there.)
#
# ``dashboard_address=None`` starts no web dashboard; ``threads_per_worker=1`` makes each
# worker run one task at a time, which is what an eigen-solve with one BLAS thread wants.
# ``get_task_stream`` records where the tasks ran (joblib groups meshes into batches, so
# there can be fewer tasks than meshes).


def main(n_female=2, n_male=2, bones=("cap", "lun")):
    table = make_carpal_cohort(n_female, n_male, bones=list(bones))
    meshes = table["mesh"].tolist()

    serial_spectra, serial_gsgw = spectra_and_gsgw(meshes)

    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      host="127.0.0.1", dashboard_address=None) as cluster, \
            Client(cluster) as client:
        print(f"cluster: {len(client.scheduler_info()['workers'])} worker processes "
              f"at {cluster.scheduler_address}")
        with joblib.parallel_config(backend="dask"), get_task_stream(client) as tasks:
            dask_spectra, dask_gsgw = spectra_and_gsgw(meshes)
        workers = {task["worker"] for task in tasks.data}
        print(f"{len(tasks.data)} tasks ran on {len(workers)} workers")

    eigenvalue_gap = max(np.max(np.abs(a.eigenvalues - b.eigenvalues))
                         for a, b in zip(serial_spectra, dask_spectra, strict=True))
    eigenvector_gap = max(np.max(np.abs(a.eigenvectors - b.eigenvectors))
                          for a, b in zip(serial_spectra, dask_spectra, strict=True))
    relative_gap = np.max(np.abs(dask_gsgw - serial_gsgw) / np.abs(serial_gsgw))
    print(f"{len(meshes)} meshes, GSGW of shape {dask_gsgw.shape}")
    print(f"largest difference, Dask vs serial: eigenvalues {eigenvalue_gap:.1e}, "
          f"eigenvectors {eigenvector_gap:.1e}, GSGW (relative) {relative_gap:.1e}")
    assert [s.name for s in dask_spectra] == [s.name for s in serial_spectra]
    assert eigenvalue_gap <= 1e-12 and eigenvector_gap <= 1e-12 and relative_gap <= 1e-12
    return relative_gap


if __name__ == "__main__":
    main()

# %%
# On a real cluster
# -----------------
#
# Start a scheduler and workers on the cluster's machines (``dask scheduler`` on one,
# ``dask worker tcp://scheduler:8786 --nthreads 1`` on each of the others, or a
# deployment package such as ``dask-jobqueue`` for SLURM/PBS or ``dask-kubernetes``),
# then connect to the scheduler by its address instead of starting a ``LocalCluster``::
#
#     from dask.distributed import Client
#
#     with Client("tcp://scheduler:8786"), joblib.parallel_config(backend="dask"):
#         spectra = LBOSpectrum(n_eigs=31, n_jobs=-1).fit_transform(table["mesh"].tolist())
#
# Every worker needs sklearn-gsgw installed (the same version), and mesh *paths* in the
# table must be readable on the workers (a shared file system), since meshes given as paths
# are read where they are solved. Meshes held in memory are shipped with the tasks. The
# in-memory spectrum cache (``cache=True``, the default) lives in the calling process: it
# reads a path's bytes there to key it, and a path it cannot read is simply not cached.
#
# Ray's joblib backend works the same way::
#
#     import ray
#     from ray.util.joblib import register_ray
#
#     ray.init(address="auto")          # or ray.init() for a local Ray
#     register_ray()
#     with joblib.parallel_config(backend="ray"):
#         spectra = LBOSpectrum(n_eigs=31, n_jobs=-1).fit_transform(meshes)
