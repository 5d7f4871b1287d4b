"""Workers of the level-set solver: a stage on every band of slabs, in parallel.

Band 0 runs in the calling process; the others in processes forked after the buffers were
placed in anonymous shared memory (:func:`shared_copy`), each serving a fixed band, or in a
thread pool, or serially. The results do not depend on the choice.
"""

from __future__ import annotations

import mmap
import multiprocessing
import pickle
import signal
import traceback
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from reach.levelset.stages import Extremes, Job, Stages, merge_extremes


def shared_copy(a: np.ndarray) -> np.ndarray:
    """``a`` copied into anonymous shared memory (visible to processes forked afterwards)."""
    buf = mmap.mmap(-1, max(a.nbytes, 1))
    out = np.frombuffer(buf, a.dtype, a.size).reshape(a.shape)
    out[...] = a
    return out


class WorkerFailure:
    """What a forked worker sends back instead of a result: the exception and its traceback.

    The parent re-raises the exception (its type kept, the worker's traceback as its cause),
    so a bug keeps its traceback and a WorkbenchError stays a one-line refusal."""

    def __init__(self, exc: Exception, trace: str) -> None:
        self.exc, self.trace = exc, trace

    def reraise(self) -> None:
        raise self.exc from RuntimeError(f"in a level-set worker:\n{self.trace}")


def _serve(conn, stages: Stages, j: int) -> None:
    """Forked worker: band ``j`` of every stage it is sent, until sent ``None``.

    Ctrl-C is left to the parent, which stops the workers (no traceback from a child)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        msg = conn.recv()
        if msg is None:
            return
        region, job = msg
        try:
            if stages.slabs.region != region:
                stages.set_region(region)
            conn.send(stages.run_band(j, job))
        except Exception as exc:  # report it with its traceback; keep serving until stopped
            trace = traceback.format_exc()
            try:
                conn.send(WorkerFailure(exc, trace))
            except (pickle.PicklingError, TypeError, AttributeError):   # not picklable
                conn.send(WorkerFailure(RuntimeError(repr(exc)), trace))


class Workers:
    """Runs a stage on every band: band 0 in the calling process, the others in forked
    processes (``use_procs``, bands are fixed per process), in a thread pool, or serially."""

    def __init__(self, stages: Stages, n_workers: int, use_procs: bool):
        self.stages = stages
        self.pool = ThreadPoolExecutor(n_workers) if n_workers > 1 and not use_procs else None
        self.procs = []
        if use_procs:
            ctx = multiprocessing.get_context("fork")
            for j in range(1, n_workers):
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_serve, args=(child, stages, j), daemon=True)
                proc.start()
                self.procs.append((proc, parent))

    def run(self, job: Job) -> Extremes:
        """``job`` on all bands; the extremes of the written values' differences."""
        stages = self.stages
        bands = range(len(stages.slabs.bands))
        if self.procs:
            for _, conn in self.procs:
                conn.send((stages.slabs.region, job))
            results = [stages.run_band(0, job)] + [conn.recv() for _, conn in self.procs]
            for r in results:
                if isinstance(r, WorkerFailure):
                    r.reraise()
        elif self.pool is None:
            results = [stages.run_band(j, job) for j in bands]
        else:
            results = list(self.pool.map(lambda j: stages.run_band(j, job), bands))
        return stages.band_edge_extremes(stages.bufs[job.dst], merge_extremes(*results))

    def close(self) -> None:
        """Stop the pool and the worker processes."""
        if self.pool is not None:
            self.pool.shutdown()
        for proc, conn in self.procs:
            conn.send(None)
            proc.join(5.0)
            if proc.is_alive():
                proc.terminate()
