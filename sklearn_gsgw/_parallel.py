"""Batch execution over meshes: joblib for the workers, threadpoolctl for BLAS, tqdm for progress.

Every transformer that loops over meshes calls :func:`parallel_map`, so that
``n_jobs``, ``verbose``, the joblib backend, the thread policy and the reporting of
crashed workers behave the same everywhere.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from pathlib import Path

from joblib import Parallel, delayed, effective_n_jobs
from threadpoolctl import ThreadpoolController, threadpool_limits

__all__ = ["one_blas_thread_in_caller", "parallel_map"]

_POLICY_LOCK = threading.Lock()
#: Process id in which the worker policy was applied (a forked child inherits the value).
_worker_policy_pid: int | None = None
#: Calls of :func:`parallel_map` in progress in this process, and their shared limit.
_caller_depth = 0
_caller_limits = None
#: ``(len(sys.modules), ThreadpoolController)`` of the last inspection of the loaded libraries.
_controller = None


def _apply_worker_policy() -> None:
    """Once per worker process, for its lifetime: one BLAS/OpenMP thread per worker.

    Parallelism is across meshes, so the BLAS pools of a worker are limited to one thread
    and left so (the process exists to run these tasks); it is never toggled per task.
    """
    global _worker_policy_pid
    pid = os.getpid()
    if _worker_policy_pid == pid:
        return
    with _POLICY_LOCK:
        if _worker_policy_pid != pid:
            threadpool_limits(limits=1)
            _worker_policy_pid = pid


@contextmanager
def one_blas_thread_in_caller():
    """One BLAS/OpenMP thread in the calling process while any :func:`parallel_map` runs.

    Reference-counted under a lock: the first call to enter records the caller's limits and
    the last to leave restores them, so concurrent or nested calls (threads of the caller,
    the threading backend, dask workers with several threads) cannot restore a stale value.
    """
    global _caller_depth, _caller_limits
    with _POLICY_LOCK:
        if _caller_depth == 0:
            _caller_limits = _thread_pools().limit(limits=1)
        _caller_depth += 1
    try:
        yield
    finally:
        with _POLICY_LOCK:
            _caller_depth -= 1
            if _caller_depth == 0:
                _caller_limits.restore_original_limits()
                _caller_limits = None


def _thread_pools() -> ThreadpoolController:
    """The BLAS/OpenMP pools loaded in this process (call with ``_POLICY_LOCK`` held).

    Inspecting the loaded libraries reads ``/proc/self/maps`` (a few milliseconds, once per
    ``transform`` call otherwise), so the controller is kept and made anew only when modules
    were imported since, which is how a new BLAS library gets loaded.
    """
    global _controller
    if _controller is None or _controller[0] != len(sys.modules):
        _controller = (len(sys.modules), ThreadpoolController())
    return _controller[1]


class _Task:
    """``func(item)``, with the worker policy applied in worker processes and a marker file
    ``<markers>/<position>`` present while the item is being processed."""

    def __init__(self, func: Callable, caller_pid: int, markers: str | None):
        self.func = func
        self.caller_pid = caller_pid
        self.markers = markers

    def __call__(self, position: int, item):
        if os.getpid() != self.caller_pid:
            _apply_worker_policy()
        marker = self._mark(position)
        try:
            return self.func(item)
        finally:
            if marker is not None:
                marker.unlink(missing_ok=True)

    def _mark(self, position: int) -> Path | None:
        if self.markers is None:
            return None
        marker = Path(self.markers) / str(position)
        try:
            marker.touch()
        except OSError:  # a worker on another machine: no marker, nothing else changes
            return None
        return marker


def _describe(position: int, item) -> str:
    """How an item is named in an error: ``X[i]`` (with its path) for ``(i, mesh)`` pairs."""
    if isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], int):
        label, item = f"X[{item[0]}]", item[1]
    else:
        label = f"item {position}"
    if isinstance(item, (str, os.PathLike)):
        return f"{label} ({os.fspath(item)})"
    name = getattr(item, "name", None)
    if isinstance(name, str) and name not in ("", "mesh"):
        return f"{label} ({name})"
    return label


def _crash_message(exc: BaseException, items: list, markers: str, received: int) -> str:
    """Name the items in flight when a worker died: those whose marker is still there, else
    those whose results had not come back."""
    try:
        in_flight = sorted(int(p.name) for p in Path(markers).iterdir() if p.name.isdigit())
    except OSError:
        in_flight = []
    guess = not in_flight
    if guess:
        in_flight = list(range(received, len(items)))
    shown = ", ".join(_describe(p, items[p]) for p in in_flight[:10])
    more = f" and {len(in_flight) - 10} more" if len(in_flight) > 10 else ""
    which = "not yet finished" if guess else "being processed"
    return (f"a worker process died while these inputs were {which}: {shown}{more}; one of "
            "them crashed it (e.g. a segfault in a compiled library reading or solving it). "
            "Run them one at a time (n_jobs=1, in a separate process) to see which. "
            f"({type(exc).__name__}: {exc})")


@contextmanager
def _progress(iterable, *, total: int, verbose: int, desc: str, unit: str):
    """``iterable``, wrapped in a tqdm bar when ``verbose > 0``; the bar is closed when the
    block exits, also by an exception (Ctrl-C, a mesh's error), so that what is printed
    next starts on a line of its own instead of after the bar's last state."""
    if verbose <= 0:
        yield iterable
        return
    from tqdm.auto import tqdm

    bar = tqdm(iterable, total=total, desc=desc or None, unit=unit)
    try:
        yield bar
    finally:
        bar.close()


def parallel_map(
    func: Callable, items: Iterable, *, n_jobs: int | None = None, verbose: int = 0, desc: str = "",
    unit: str = "mesh",
) -> list:
    """Apply ``func`` to every item, in parallel with joblib, and return the results in order.

    Parameters
    ----------
    func : callable
        Function of one item. It must be picklable for process-based backends.
    items : iterable
        The inputs; consumed into a list first.
    n_jobs : int or None, default=None
        Number of joblib workers. ``None`` means 1 unless a
        :func:`joblib.parallel_config` context says otherwise; ``-1`` uses all
        cores. The backend is never forced, so ``parallel_config(backend="dask")``
        and the like are respected.
    verbose : int, default=0
        ``> 0`` shows a tqdm progress bar over the items, ticking as results
        arrive.
    desc : str, default=""
        Label of the progress bar.
    unit : str, default="mesh"
        What one item is, for the bar's rate (``mesh/s``, ``test/s``).

    Returns
    -------
    results : list
        ``[func(item) for item in items]``, in input order.

    Raises
    ------
    joblib.externals.loky.process_executor.TerminatedWorkerError
        When a worker process dies (a segfault in a compiled library), re-raised with a
        message naming the items it was processing: ``X[i]`` and the path for the
        ``(i, mesh)`` pairs that :class:`~sklearn_gsgw.LBOSpectrum` passes.

    Notes
    -----
    Parallelism is across items, never inside one, so BLAS/OpenMP pools run one
    thread: multi-threaded BLAS on the tall, thin blocks of a per-mesh eigen-solve
    loses to one thread, and on a loaded machine by an order of magnitude. The
    policy is set once per worker process, on its first task, and kept for the
    worker's life; it is never toggled per task. In the calling process (sequential
    runs, the threading backend) the pools are limited once for the whole call and
    restored when the last concurrent call returns, so the caller's settings are
    as they were afterwards.
    """
    items = list(items)
    if not items:
        return []
    caller = os.getpid()
    with one_blas_thread_in_caller():
        if effective_n_jobs(n_jobs) == 1:
            task = _Task(func, caller, None)
            with _progress(enumerate(items), total=len(items), verbose=verbose,
                           desc=desc, unit=unit) as progress:
                return [task(position, item) for position, item in progress]
        markers = tempfile.mkdtemp(prefix="sklearn-gsgw-tasks-")
        try:
            return _parallel_run(_Task(func, caller, markers), items, n_jobs, markers,
                                 progress=dict(verbose=verbose, desc=desc, unit=unit))
        finally:
            shutil.rmtree(markers, ignore_errors=True)


def _parallel_run(task, items, n_jobs, markers, *, progress: dict):
    from joblib.externals.loky.process_executor import TerminatedWorkerError

    results = []
    generator = Parallel(n_jobs=n_jobs, return_as="generator")(
        delayed(task)(position, item) for position, item in enumerate(items))
    try:
        with _progress(generator, total=len(items), **progress) as bar:
            for result in bar:
                results.append(result)
    except TerminatedWorkerError as exc:
        raise TerminatedWorkerError(_crash_message(exc, items, markers, len(results))) from exc
    return results
