"""A map on a Dask cluster: tasks sent in chunks sized from the measured task time, chunks lost
with their worker sent again, and the tasks in flight cancelled when no worker is left."""

from __future__ import annotations

import math
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from reach.dask_cluster import CONNECT_TIMEOUT_S, WATCH_INTERVAL_S, has_worker
from reach.task_failures import WorkerLost, run_chunk

__all__ = ["DaskMap", "chunk_size", "LOST_RETRIES", "TASK_OVERHEAD_S", "OVERHEAD_FRACTION",
           "IN_FLIGHT_PER_THREAD"]

#: times a chunk lost with its worker is sent again before its tasks count as failed
LOST_RETRIES = 3
#: per-task cost of a Dask round trip on a local 2-worker cluster [s]: CPU time of the
#: scheduler and client (about 4.5 ms) and of the worker (about 3 ms) per no-op task sent
#: alone (bench/executor.py measures it); on 2 cores it is taken from the tasks
TASK_OVERHEAD_S = 0.008
#: chunks are sized so the overhead stays below this fraction of their work
OVERHEAD_FRACTION = 0.1
#: chunks kept in flight per worker thread (the next one is queued while one runs)
IN_FLIGHT_PER_THREAD = 2

#: ``done(i, ok, value, extra)``: task ``i`` finished with its result and seconds, or failed
#: with its exception and traceback text
Done = Callable[[int, bool, Any, Any], None]


def chunk_size(chunk: int | None, times: deque, remaining: int, threads: int) -> int:
    """Tasks in the next chunk: ``chunk`` if given, else enough that the overhead is below
    OVERHEAD_FRACTION of the (median measured) task time [s], few enough that every thread
    gets work."""
    if chunk:
        return chunk
    if not times:
        return 1                           # the first wave measures the task time
    t = float(np.median(times))
    want = math.ceil(TASK_OVERHEAD_S / (OVERHEAD_FRACTION * t)) if t > 0 else remaining
    balance = math.ceil(remaining / (threads * IN_FLIGHT_PER_THREAD))
    return max(1, min(want, balance))


class DaskMap:
    """One map of ``fn(**shared, **task)`` over ``todo`` (pairs of index and task) on a client.

    Every task ends in exactly one ``done`` call, from the thread that calls :meth:`run`.
    """

    def __init__(self, client, fn: Callable, shared: Mapping[str, Any], todo: list,
                 done: Done, chunk: int | None = None, timeout_s: float | None = None):
        self.client, self.fn, self.shared, self.done = client, fn, shared, done
        self.chunk, self.timeout_s = chunk, timeout_s or CONNECT_TIMEOUT_S
        self.threads = max(1, sum(w.get("nthreads", 1)
                                  for w in client.scheduler_info()["workers"].values()))
        self.scattered = self._scatter()
        self.queue, self.times = deque(todo), deque(maxlen=64)
        self.parts: dict = {}
        self.lost: dict[int, int] = {}                    # first task of a part -> times lost
        self.gone = False                                 # no worker came back
        from distributed import as_completed

        self.pending = as_completed(loop=client.loop)     # not the default client: ours

    def _scatter(self):
        return self.client.scatter([self.shared], broadcast=True, hash=False)[0]

    def _send(self, part: list) -> None:
        fut = self.client.submit(run_chunk, self.fn, self.scattered, [t for _, t in part],
                                 pure=False)
        self.parts[fut] = part
        self.pending.add(fut)

    def _fill(self) -> None:
        while self.queue and len(self.parts) < self.threads * IN_FLIGHT_PER_THREAD:
            n = min(chunk_size(self.chunk, self.times, len(self.queue), self.threads),
                    len(self.queue))
            self._send([self.queue.popleft() for _ in range(n)])

    def _retry(self, part: list) -> bool:
        """Send a part lost with its worker again (the settings too, if they went)."""
        first = part[0][0]
        self.lost[first] = self.lost.get(first, 0) + 1
        if self.lost[first] > LOST_RETRIES:
            return False
        if not has_worker(self.client, self.timeout_s):
            self.gone = True                   # no worker came back: a lost machine
            return False
        if self.scattered.status != "finished":
            self.scattered = self._scatter()
        self._send(part)
        return True

    def _fail(self, part: list, exc: BaseException, error: BaseException | None = None) -> None:
        if error is None:
            times_lost = self.lost.get(part[0][0], 1)
            error = WorkerLost(f"the worker running these tasks was lost {times_lost} times"
                               + (" and none came back" if self.gone else "")
                               + f" ({type(exc).__name__})")
        tb = "".join(traceback.format_exception(exc))
        for i, _ in part:
            self.done(i, False, error, tb)

    def _lost(self, part: list, exc: BaseException) -> bool:
        """Handle a chunk that raised itself; True when the rest of the map cannot run."""
        if type(exc).__name__ == "KilledWorker":       # the scheduler retried it already
            self._fail(part, exc, exc)
        elif not self._retry(part):
            self._fail(part, exc)
        if not self.gone:
            return False
        for rest in [*self.parts.values(), list(self.queue)]:
            if rest:
                self._fail(rest, exc)
        self.queue.clear()
        return True

    def run(self) -> None:
        """Run every task; returns when each has had its ``done`` call."""
        stop = threading.Event()
        watch = threading.Thread(target=self._watch, args=(stop,), daemon=True)
        watch.start()
        try:
            self._fill()
            for fut in self.pending:
                part = self.parts.pop(fut)
                try:
                    out = fut.result()
                except Exception as exc:       # the chunk itself was lost (KilledWorker, ...)
                    if self._lost(part, exc):
                        break
                    continue
                for (i, _), (ok, value, extra) in zip(part, out):
                    if ok:
                        self.times.append(extra)
                    self.done(i, ok, value, extra)
                self._fill()
        finally:
            stop.set()
            if self.parts:
                self.client.cancel(list(self.parts))

    def _watch(self, stop: threading.Event) -> None:
        """Cancel the tasks in flight when the cluster has had no worker for the connect
        timeout (a lost machine): the scheduler would hold them for a worker forever."""
        since = None
        while not stop.wait(WATCH_INTERVAL_S):
            alive = has_worker(self.client, 0.0)
            since = None if alive else since or time.monotonic()
            if since is not None and time.monotonic() - since > self.timeout_s and self.parts:
                self.client.cancel(list(self.parts))
                since = None
