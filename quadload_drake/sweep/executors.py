"""Where a sweep's trials run: a pool of spawned processes (the default) or a Dask cluster.

Both are :class:`concurrent.futures.Executor`\\ s, so :func:`quadload_drake.sweep.runner.sweep`
submits
the trials and takes the records as they complete, whichever runs them. Dask is the optional
``[cluster]`` extra: ``"local"`` starts a :class:`distributed.LocalCluster` of worker processes
with one thread each; any other address is a running scheduler (``tcp://host:8786``).

See docs/sweeps.md#on-a-cluster.
"""

import concurrent.futures
import contextlib
import ctypes
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time

from quadload_drake.common.errors import InputError

__all__ = ["trial_executor", "executor_name", "CLUSTER_EXTRA"]

CLUSTER_EXTRA = 'pip install ".[cluster]"'
CONNECT_TIMEOUT_S = 10
DRIVER_POLL_S = 0.5  # how often a pool worker checks that its driver is alive
PR_SET_PDEATHSIG = 1  # prctl(2) option (linux/prctl.h)
ORPHANED = 1  # a worker's exit status when its driver is gone


def _die_with(driver):
    """End this process when the process ``driver`` (its parent) ends, even by SIGKILL: on
    Linux the kernel sends SIGKILL then (``PR_SET_PDEATHSIG``; when the thread that started the
    worker ends, in fact: the sweep's pool is made and fed by one thread); everywhere a daemon
    thread sees the parent change (reparented) within DRIVER_POLL_S and exits."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)

    def watch():
        while os.getppid() == driver:  # (checked after prctl: a driver gone before is seen)
            time.sleep(DRIVER_POLL_S)
        os._exit(ORPHANED)

    threading.Thread(target=watch, name="driver-watch", daemon=True).start()


def _worker_start(driver):
    """A pool worker leaves Ctrl-C to the sweep, which stops it (no traceback from each
    worker), and never outlives the sweep's process ``driver``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with(driver)


@contextlib.contextmanager
def _process_pool(jobs):
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_worker_start,
        initargs=(os.getpid(),),
    )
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
        raise InputError(
            f"--dask needs Dask, the optional cluster extra: {CLUSTER_EXTRA}"
        ) from None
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
                cluster = stack.enter_context(
                    distributed.LocalCluster(
                        n_workers=jobs,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        silence_logs=logging.ERROR,
                    )
                )
            address = cluster.scheduler_address
        try:
            client = stack.enter_context(distributed.Client(address, timeout=CONNECT_TIMEOUT_S))
        except (
            OSError,
            ValueError,
        ) as e:  # (an unreachable scheduler is a TimeoutError, an OSError)
            raise InputError(
                f"--dask {address}: cannot reach the Dask scheduler "
                f"({(str(e).splitlines() or [type(e).__name__])[0]})"
            ) from None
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
