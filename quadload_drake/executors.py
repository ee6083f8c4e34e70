"""Where a sweep's trials run: a pool of spawned processes (the default) or a Dask cluster.

Both are :class:`concurrent.futures.Executor`\\ s, so :func:`quadload_drake.sweep.sweep` submits
the trials and takes the records as they complete, whichever runs them. Dask is the optional
``[cluster]`` extra: ``"local"`` starts a :class:`distributed.LocalCluster` of worker processes
with one thread each; any other address is a running scheduler (``tcp://host:8786``).
"""

import concurrent.futures
import contextlib
import logging
import multiprocessing
import signal
import threading

from quadload_drake.errors import InputError

__all__ = ["trial_executor", "executor_name", "CLUSTER_EXTRA"]

CLUSTER_EXTRA = 'pip install ".[cluster]"'
CONNECT_TIMEOUT_S = 10


def _ignore_interrupts():
    """A pool worker leaves Ctrl-C to the sweep, which stops it (no traceback from each worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def _process_pool(jobs):
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=jobs, mp_context=multiprocessing.get_context("spawn"), initializer=_ignore_interrupts)
    try:
        yield pool
    except BaseException:
        # Interrupted or failed: the trials in flight are dropped, not waited for (up to a
        # trial's time). The pool has no public way to stop its workers before Python 3.14.
        for process in list(getattr(pool, "_processes", {}).values()):
            process.terminate()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _distributed():
    try:
        import distributed
    except ImportError:
        raise InputError(f"--dask needs Dask, the optional cluster extra: {CLUSTER_EXTRA}") from None
    return distributed


@contextlib.contextmanager
def _interrupts_ignored():
    """Ctrl-C ignored while child processes start, which inherit that (a LocalCluster's workers,
    whose start-up this module does not control): the sweep alone stops them."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def _dask(address, jobs):
    distributed = _distributed()
    with contextlib.ExitStack() as stack:
        if address == "local":
            with _interrupts_ignored():  # (its workers' warnings about cancelled trials: silenced)
                cluster = stack.enter_context(distributed.LocalCluster(
                    n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None,
                    silence_logs=logging.ERROR))
            address = cluster.scheduler_address
        try:
            client = stack.enter_context(distributed.Client(address, timeout=CONNECT_TIMEOUT_S))
        except (OSError, ValueError) as e:  # (an unreachable scheduler is a TimeoutError, an OSError)
            raise InputError(f"--dask {address}: cannot reach the Dask scheduler "
                             f"({(str(e).splitlines() or [type(e).__name__])[0]})") from None
        yield client.get_executor()


def trial_executor(jobs, dask=None):
    """A context manager giving the executor of a sweep's trials: ``jobs`` spawned processes, or
    with ``dask`` (``"local"`` or a scheduler's address) a Dask client's executor.

    Without the ``[cluster]`` extra, ``dask`` is an :class:`InputError` naming it."""
    return _process_pool(jobs) if dask is None else _dask(dask, jobs)


def executor_name(jobs, dask=None):
    """What ran the trials, in words (for the report)."""
    if dask is None:
        return f"process pool, {jobs} processes"
    if dask == "local":
        return f"Dask LocalCluster, {jobs} worker processes"
    return f"Dask scheduler {dask}"
