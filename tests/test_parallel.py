"""parallel_map: order, thread policy, crashed workers, joblib configuration and progress bar."""

from __future__ import annotations

import os
import signal
import time

import joblib
import numpy as np
import pytest
from joblib.externals.loky.process_executor import TerminatedWorkerError
from threadpoolctl import threadpool_info, threadpool_limits

from sklearn_gsgw import _parallel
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


def test_the_pool_inspection_is_reused_until_a_module_is_imported(monkeypatch):
    """The loaded libraries are inspected once, not at every call; an import (how a new BLAS
    library arrives) makes the next call inspect them again."""
    with _parallel._POLICY_LOCK:
        first = _parallel._thread_pools()
        assert _parallel._thread_pools() is first
    monkeypatch.setitem(__import__("sys").modules, "a_module_just_imported", object())
    with _parallel._POLICY_LOCK:
        assert _parallel._thread_pools() is not first
    if threadpool_info():
        before = blas_threads(0)
        assert parallel_map(blas_threads, [0], n_jobs=1) == [1]
        assert blas_threads(0) == before


def caller_state():
    """What a run must leave as it found it: the BLAS/OpenMP pools and numpy's settings."""
    pools = sorted((pool["filepath"], pool["num_threads"]) for pool in threadpool_info())
    return pools, np.geterr(), np._core.multiarray._get_madvise_hugepage()


def blas_only_threads(_):
    """Largest thread count of the BLAS pools (OpenMP's limit is per thread, so another
    thread's setting does not show in a worker thread)."""
    return max((pool["num_threads"] for pool in threadpool_info()
                if pool["user_api"] == "blas"), default=1)


def overlapping_blas_task(x):
    """Some BLAS work, then a pause, so that tasks on threads overlap in time."""
    a = np.ones((64, 64))
    time.sleep(0.05)
    return float((a @ a)[0, 0]) + blas_only_threads(x)


def worker_policy(_):
    return os.getpid(), _parallel._worker_policy_pid, blas_threads(0)


def dies_on_two(indexed):
    """Items 0 and 1 return at once; item 2 segfaults its worker after 0.5 s."""
    index, _ = indexed
    if index == 2:
        time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGSEGV)
    if index > 2:
        time.sleep(1.0)
    return index


def test_threading_backend_leaves_the_callers_pools_and_numpy_settings():
    """Per-task limits on threads restored stale values (issue #13, item 6): not any more."""
    if not threadpool_info():
        pytest.skip("no BLAS/OpenMP thread pool visible to threadpoolctl")
    with threadpool_limits(limits=2):  # the caller's own setting, different from the policy's
        before = caller_state()
        for _ in range(3):
            with joblib.parallel_config(backend="threading", n_jobs=4):
                results = parallel_map(overlapping_blas_task, range(12))
            assert results == [64.0 + 1] * 12  # one BLAS thread while it runs
            assert caller_state() == before


def test_lbospectrum_on_threads_leaves_numpys_huge_page_advice_and_the_pools():
    """The issue's case: after LBOSpectrum(n_jobs=4) on the threading backend numpy's
    huge-page advice stayed off (the solver toggled it per mesh) and the pools changed."""
    from sklearn_gsgw import LBOSpectrum
    from sklearn_gsgw.datasets import make_icosphere

    sphere = make_icosphere(3)
    meshes = [sphere.with_vertices(sphere.vertices * [1.0, s, 1.0])
              for s in np.linspace(0.6, 1.4, 8)]
    with threadpool_limits(limits=2):
        before = caller_state()
        for _ in range(3):
            with joblib.parallel_config(backend="threading", n_jobs=4):
                LBOSpectrum(n_eigs=10, cache=False).transform(meshes)
            assert caller_state() == before


def test_worker_policy_is_applied_once_per_worker_process():
    outcomes = parallel_map(worker_policy, range(8), n_jobs=2)
    for pid, policy_pid, threads in outcomes:
        assert pid != os.getpid() and policy_pid == pid and threads == 1


def test_a_crashed_worker_is_named():
    """A segfault in a worker names the mesh being solved, with its path (issue #15, item 1)."""
    items = [(i, f"/data/bone_{i}.vtk") for i in range(4)]
    with pytest.raises(TerminatedWorkerError,
                       match=r"X\[2\] \(/data/bone_2\.vtk\).*n_jobs=1") as info:
        parallel_map(dies_on_two, items, n_jobs=2)
    assert "X[0]" not in str(info.value)  # finished before the crash: not blamed
    assert parallel_map(dies_on_two, items[:2], n_jobs=2) == [0, 1]  # a fresh pool afterwards


def test_describe_names_items():
    assert _parallel._describe(5, (3, "a/b.obj")) == "X[3] (a/b.obj)"
    assert _parallel._describe(5, (3, (np.zeros((3, 3)), None))) == "X[3]"
    assert _parallel._describe(5, "a.off") == "item 5 (a.off)"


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
    spectrum = LBOSpectrum(n_eigs=20, n_jobs=2, cache=False)
    serial_spectra = LBOSpectrum(n_eigs=20).transform(meshes)
    serial_gsgw = GSGWTransformer(resolution=8, spectrum=LBOSpectrum(n_eigs=20)).fit_transform(
        meshes)
    before = caller_state()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client, distributed.get_task_stream(client) as tasks:
        with joblib.parallel_config(backend="dask"):
            spectra = spectrum.transform(meshes)
            gsgw = GSGWTransformer(resolution=8, spectrum=spectrum).fit_transform(meshes)
            gps = GPSEmbedding(spectrum=spectrum).fit_transform(meshes)
        cluster_workers = set(client.scheduler_info()["workers"])
    after = caller_state()
    assert tasks.data, "nothing ran on the cluster"
    assert after == before  # the caller's pools and numpy settings
    assert {task["worker"] for task in tasks.data} <= cluster_workers
    for got, expected in zip(spectra, serial_spectra, strict=True):
        np.testing.assert_allclose(got.eigenvalues, expected.eigenvalues, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got.eigenvectors, expected.eigenvectors, rtol=0, atol=1e-12)
    np.testing.assert_allclose(gsgw, serial_gsgw, rtol=1e-12)
    np.testing.assert_allclose(gps, GPSEmbedding().fit_transform(serial_spectra), rtol=1e-12)


@pytest.mark.slow
def test_two_thread_dask_worker_leaves_the_caller_as_it_was():
    """A two-thread dask worker process (issue #13, item 6): the caller's pools and numpy's
    settings are unchanged, and the worker runs one BLAS thread from its first task on."""
    distributed = pytest.importorskip("distributed", reason="needs the 'dask' extra")
    from sklearn_gsgw import LBOSpectrum
    from sklearn_gsgw.datasets import make_icosphere

    meshes = [make_icosphere(3).with_vertices(make_icosphere(3).vertices * [1.0, s, 1.0])
              for s in (1.0, 0.9, 0.8, 0.7)]
    before = caller_state()
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        with joblib.parallel_config(backend="dask"):
            spectra = LBOSpectrum(n_eigs=10).transform(meshes)
            policies = parallel_map(worker_policy, range(4), n_jobs=2)
        worker_threads = client.run(blas_threads, 0)
    assert caller_state() == before
    assert [s.n_eigs for s in spectra] == [10] * 4
    assert all(pid == policy_pid and threads == 1 for pid, policy_pid, threads in policies)
    assert set(worker_threads.values()) == {1}
