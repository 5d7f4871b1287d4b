"""Dask clusters of the executor: a local cluster of worker processes, or a running scheduler
by address, checked to have workers that run this workbench's version."""

from __future__ import annotations

import logging
import os
import signal
import threading
import time

from reach.scheduler_address import probe
from reach.task_keys import workbench_version
from sysid.errors import InputError

__all__ = ["CONNECT_TIMEOUT_S", "WATCH_INTERVAL_S", "WORKER_CONFIG", "local_cluster",
           "scheduler_client", "has_worker"]

#: how long to wait for a scheduler to answer and to have a worker [s]
CONNECT_TIMEOUT_S = 5.0
#: how often a sweep on a cluster checks that it still has a worker [s]
WATCH_INTERVAL_S = 0.5
#: Dask settings of the local workers: Dask starts them with ``MALLOC_TRIM_THRESHOLD_`` set,
#: which switches off glibc's adaptive mmap threshold, so every large temporary array of a
#: task is a fresh mmap and its pages fault in again (the tuning tasks ran 2.5x slower);
#: unset it (docs/executor.md gives the same setting for the workers of a remote cluster).
#: Their statistical profiler (stack samples every 10 ms, for a dashboard we do not start)
#: is off too: it took CPU time from the tasks.
WORKER_CONFIG = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                 "distributed.worker.profile.enabled": False}



def local_cluster(workers: int):
    """``(client, cluster)``: a :class:`distributed.LocalCluster` of ``workers`` processes."""
    import dask
    from distributed import Client, LocalCluster

    # worker processes, one thread each: the tasks are numpy loops holding the GIL;
    # the scheduler's HTTP server on a free port (8787 may be another cluster's)
    # Ctrl-C is this process's to handle (it cancels, keeps the results file and stops
    # the cluster): the workers start with SIGINT ignored, which they inherit (a
    # Ctrl-C during the second or two of the start is lost)
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    environ = dict(os.environ)         # the nanny writes its variables in here
    try:
        with dask.config.set(WORKER_CONFIG):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.CRITICAL)
    finally:
        os.environ.clear()
        os.environ.update(environ)
        if old is not None:
            signal.signal(signal.SIGINT, old)
    # not the default client: the executor leaves dask's global scheduler alone
    return Client(cluster, set_as_default=False), cluster


def scheduler_client(address: str, timeout_s: float | None = None):
    """A client of the running scheduler at ``address``, which has a worker of this version.

    Raises
    ------
    InputError
        No answer within ``timeout_s`` (default :data:`CONNECT_TIMEOUT_S`), an invalid address,
        no workers, or workers that cannot import the workbench or run another version.
    """
    from distributed import Client

    t = timeout_s or CONNECT_TIMEOUT_S
    probe(address, t)               # bounded: a client alone can wait forever
    try:
        client = Client(address, timeout=t, set_as_default=False)
    except OSError:
        raise InputError(f"no Dask scheduler answered at {address} within {t:g} s "
                         "(start one with `dask scheduler`)") from None
    except (ValueError, TypeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"scheduler address {address!r} is invalid: {first}") from None
    try:
        _check_workers(client, address, t)
    except BaseException:
        client.close()
        raise
    return client


def _check_workers(client, address: str, timeout_s: float) -> None:
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except (TimeoutError, OSError):
        raise InputError(f"the Dask scheduler at {address} has no workers "
                         f"(start one with `dask worker {address}`)") from None
    mine = workbench_version()
    try:
        theirs = client.run(workbench_version)
    except Exception as exc:
        raise InputError(f"a worker of {address} cannot import the workbench "
                         f"({type(exc).__name__}: {exc}); install it there") from None
    other = {w: v for w, v in theirs.items() if v != mine}
    if other:
        w, v = next(iter(other.items()))
        raise InputError(f"worker {w} of {address} runs sfe-workbench {v}, this machine {mine}")


def has_worker(client, wait_s: float) -> bool:
    """Whether the cluster has a worker, waiting up to ``wait_s`` [s] for one (polled: the
    client's own wait does not always keep its timeout once a worker was lost)."""
    deadline = time.monotonic() + wait_s
    while True:
        try:
            if client.nthreads():
                return True
        except (OSError, TimeoutError):        # the scheduler itself is gone
            return False
        if time.monotonic() >= deadline:
            return False
        time.sleep(min(0.2, WATCH_INTERVAL_S))
