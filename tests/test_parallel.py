"""parallel_map: order, BLAS thread limits in workers, joblib configuration and progress bar."""

from __future__ import annotations

import joblib
import pytest
from threadpoolctl import threadpool_info

from sklearn_gsgw._parallel import parallel_map


def square(x):
    return x * x


def blas_threads(_):
    """Largest thread count of any BLAS/OpenMP pool seen by the calling process."""
    return max((pool["num_threads"] for pool in threadpool_info()), default=1)


def test_sequential_and_parallel_keep_input_order():
    items = list(range(20))[::-1]
    expected = [x * x for x in items]
    assert parallel_map(square, items) == expected
    assert parallel_map(square, items, n_jobs=2) == expected
    assert parallel_map(square, iter(items), n_jobs=1) == expected
    assert parallel_map(square, [], n_jobs=2) == []


def test_blas_limited_to_one_thread_in_workers():
    if not threadpool_info():
        pytest.skip("no BLAS/OpenMP thread pool visible to threadpoolctl")
    assert set(parallel_map(blas_threads, range(4), n_jobs=2)) == {1}


def test_sequential_run_limits_each_task_and_restores_the_pools():
    if not threadpool_info():
        pytest.skip("no BLAS/OpenMP thread pool visible to threadpoolctl")
    before = blas_threads(0)
    assert parallel_map(blas_threads, [0, 1], n_jobs=1) == [1, 1]
    assert blas_threads(0) == before


def test_parallel_config_is_respected():
    with joblib.parallel_config(backend="threading", n_jobs=2):
        assert parallel_map(square, range(6)) == [x * x for x in range(6)]
    with joblib.parallel_config(n_jobs=2):
        assert parallel_map(square, range(6)) == [x * x for x in range(6)]


def test_errors_propagate():
    def fails(x):
        raise ValueError(f"X[{x}]: broken")

    with pytest.raises(ValueError, match=r"X\[0\]: broken"):
        parallel_map(fails, [0], n_jobs=1)
    with pytest.raises(ValueError, match=r"X\[\d\]: broken"):
        parallel_map(fails, [0, 1], n_jobs=2, verbose=0)


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_progress_bar(capsys, n_jobs):
    parallel_map(square, range(3), n_jobs=n_jobs, verbose=1, desc="squares")
    err = capsys.readouterr().err
    assert "squares" in err and "3/3" in err
    parallel_map(square, range(3), n_jobs=n_jobs, verbose=0)
    assert capsys.readouterr().err == ""


@pytest.mark.slow
def test_dask_local_cluster_matches_serial():
    """LBOSpectrum and the descriptors run unchanged on a dask.distributed cluster.

    Two worker processes on loopback stand in for a cluster of machines; the
    joblib dask backend ships each mesh to a worker and its result back.
    """
    distributed = pytest.importorskip("distributed", reason="needs the 'dask' extra")
    import numpy as np

    from sklearn_gsgw import GPSEmbedding, GSGWTransformer, LBOSpectrum
    from sklearn_gsgw.datasets import make_icosphere

    meshes = [make_icosphere(3).with_vertices(make_icosphere(3).vertices * [1.0, s, 1.0 / s])
              for s in (1.0, 0.9, 0.8, 0.7, 1.2)]
    spectrum = LBOSpectrum(n_eigs=20, n_jobs=2)
    serial_spectra = LBOSpectrum(n_eigs=20).transform(meshes)
    serial_gsgw = GSGWTransformer(resolution=8, spectrum=LBOSpectrum(n_eigs=20)).fit_transform(
        meshes)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client, distributed.get_task_stream(client) as tasks:
        with joblib.parallel_config(backend="dask"):
            spectra = spectrum.transform(meshes)
            gsgw = GSGWTransformer(resolution=8, spectrum=spectrum).fit_transform(meshes)
            gps = GPSEmbedding(spectrum=spectrum).fit_transform(meshes)
        cluster_workers = set(client.scheduler_info()["workers"])
    assert tasks.data, "nothing ran on the cluster"
    assert {task["worker"] for task in tasks.data} <= cluster_workers
    for got, expected in zip(spectra, serial_spectra, strict=True):
        np.testing.assert_allclose(got.eigenvalues, expected.eigenvalues, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got.eigenvectors, expected.eigenvectors, rtol=0, atol=1e-12)
    np.testing.assert_allclose(gsgw, serial_gsgw, rtol=1e-12)
    np.testing.assert_allclose(gps, GPSEmbedding().fit_transform(serial_spectra), rtol=1e-12)
