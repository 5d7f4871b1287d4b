"""Run the parts of `sfe study` several at a time, each in a forked worker process.

A part is a pure function of the study's settings (its random numbers come from the
settings' seed), so where it runs changes none of its numbers. The parent receives each
part's result as it finishes, in whatever order they finish; the study caches it at once and
assembles the report in the parts' own order. On an interrupt, or a failed part, the parent
stops the workers, and the parts finished until then stay cached for the rerun.

Workers are forked (POSIX): they inherit the loaded modules instead of importing them again.
Where ``fork`` is not available, :func:`default_jobs` is 1 and the study runs serially. Beside a
running Dask client (a cluster's sweeps) workers come from a fork server instead
(``start="forkserver"``), which forks them from a fresh process.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from reach.task_failures import WorkerLost

__all__ = ["WorkerLost", "can_fork", "default_jobs", "run_parallel", "usable_cores"]

#: the most parts that run at once by default (the quick study has one long part and many short
#: ones: a third worker gains little)
MAX_DEFAULT_JOBS = 2


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS reports it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                                   # not on Linux
        return os.cpu_count() or 1


def can_fork() -> bool:
    """Whether this platform starts processes by ``fork`` (POSIX), as the workers need."""
    return "fork" in multiprocessing.get_all_start_methods()


def default_jobs() -> int:
    """Parts run at once when the command does not say: the usable cores up to
    :data:`MAX_DEFAULT_JOBS`, or 1 where processes cannot fork."""
    if not can_fork():
        return 1
    return max(1, min(MAX_DEFAULT_JOBS, usable_cores()))


def _worker_init() -> None:
    """A worker leaves Ctrl-C to the parent (which stops it) and dies with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(pr_set_pdeathsig, signal.SIGTERM)


def run_parallel(fn: Callable, tasks: Sequence[tuple], jobs: int,
                 done: Callable[[int, object], None],
                 progress: Callable[[Iterable], Iterable] = lambda it: it,
                 label: Callable[[int], str] = lambda i: f"task {i}", *,
                 start: str = "fork", preload: Sequence[str] = ()) -> None:
    """``fn(*task)`` for every task, ``jobs`` at a time in forked workers; ``done(i, value)``
    runs in this process as task ``i`` finishes. ``fn`` must be a module-level function, and
    the tasks and values picklable. The first failure stops the rest and is raised here; a
    worker that dies is :class:`WorkerLost`, naming (``label``) a task that was running.

    ``start="fork"`` forks the workers from this process, with its modules loaded;
    ``"forkserver"`` forks them from a fresh server process that imports ``preload`` first,
    for a process whose threads (a Dask client's) must not be forked."""
    ctx = multiprocessing.get_context(start)
    if start == "forkserver":
        ctx.set_forkserver_preload(list(preload))
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_worker_init)
    i = -1
    try:
        futures = {pool.submit(fn, *task): i for i, task in enumerate(tasks)}
        for fut in progress(as_completed(futures)):
            i = futures[fut]
            done(i, fut.result())
    except BrokenProcessPool:
        _stop(pool)
        raise WorkerLost(f"a worker process died (killed, or out of memory) while {label(i)} "
                         "ran; the finished ones are kept: run again to resume") from None
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown(wait=True)


def _stop(pool: ProcessPoolExecutor) -> None:
    """End the pool at once: its workers are terminated, queued tasks dropped."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
