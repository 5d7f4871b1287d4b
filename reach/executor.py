"""Map a pure task function over a list of parameter sets, in this process or on Dask.

One job: run ``fn(**shared, **task)`` for every ``task`` of a list and return the results in the
list's order. Backends:

* serial, in this process (``Executor()``, the default of every sweep);
* a local :class:`distributed.LocalCluster` of worker processes (``Executor(workers=N)``);
* a running Dask scheduler by address (``Executor(scheduler="tcp://HOST:PORT")``, or the
  :data:`SCHEDULER_ENV` environment variable through :meth:`Executor.from_env`).

What is sent to the workers: the task function (by reference: its module is imported there),
the ``shared`` settings (models, grids of parameters, seeds; scattered once to every worker)
and each task's parameters; what comes back is what each task returns. Small tasks are sent in
chunks so the per-task overhead (:data:`reach.dask_map.TASK_OVERHEAD_S`) stays below
:data:`reach.dask_map.OVERHEAD_FRACTION` of the work. Results do not depend on the backend or
on chunking: a task must be pure, and draws its random numbers from a seed derived from its
own parameters (:func:`reach.task_keys.task_seed`), never from a stream shared across tasks.

A failing task does not stop the others: every task runs, then :class:`TaskError` names each
failed task's parameters and error. With a results file (:class:`ResultStore`) finished results
are written as they complete (atomically: an interrupted run leaves the previous complete
file), and a rerun computes only the missing tasks.

>>> def square(x, offset):
...     return x * x + offset
>>> Executor().map(square, [{"x": 1}, {"x": 2}, {"x": 3}], shared={"offset": 10})
[11, 14, 19]
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from reach.dask_cluster import local_cluster, scheduler_client
from reach.dask_map import DaskMap
from reach.result_store import ResultStore
from reach.scheduler_address import parse_address
from reach.task_failures import TaskError, TaskFailure, TaskFault, WorkerLost, run_chunk, task_error
from reach.task_keys import key_head, task_key, task_seed
from sysid import checks
from sysid.errors import InputError

__all__ = ["SCHEDULER_ENV", "MAX_LOCAL_WORKERS", "Executor", "ResultStore", "TaskError",
           "TaskFailure", "TaskFault", "WorkerLost", "task_seed"]

#: environment variable naming a running Dask scheduler (``tcp://HOST:PORT``)
SCHEDULER_ENV = "SFE_SCHEDULER"
#: most local worker processes: a few per core (each is a Python process of about 30 MB that
#: runs one task at a time; more than the cores only queue)
MAX_LOCAL_WORKERS = 4 * (os.cpu_count() or 1)


class Executor:
    """Where a sweep's tasks run: serially, on local worker processes or on a Dask scheduler.

    Parameters
    ----------
    workers : int, optional
        Start a :class:`distributed.LocalCluster` of this many single-threaded worker
        processes (>= 1). Default: serial, unless ``scheduler`` is given.
    scheduler : str, optional
        Address of a running Dask scheduler, ``tcp://HOST:PORT`` (not with ``workers``).
    progress : bool
        Show a tqdm bar over completed tasks on stderr.
    chunk : int, optional
        Tasks per chunk; default: sized from the measured task time so the overhead stays
        below :data:`reach.dask_map.OVERHEAD_FRACTION` of the work, with enough chunks to
        balance the load.
    connect_timeout_s : float, optional
        Wait at most this long [s] for the scheduler to answer and to have a worker
        (default :data:`reach.dask_cluster.CONNECT_TIMEOUT_S`).

    The cluster starts on first use (or on ``with``) and is shut down by :meth:`close`
    (``with`` does it); one executor can run several maps.

    Raises
    ------
    InputError
        For a worker count below 1, both ``workers`` and ``scheduler``, an address that does
        not answer within the timeout, a scheduler without workers, or workers that run
        another version of the workbench.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None, *,
                 progress: bool = False, chunk: int | None = None,
                 connect_timeout_s: float | None = None):
        if workers is not None:
            checks.integer("workers", workers, lo=1, hi=MAX_LOCAL_WORKERS)
        if workers is not None and scheduler:
            raise InputError("give either a worker count or a scheduler address, not both")
        if chunk is not None:
            checks.integer("chunk", chunk, lo=1)
        self.workers = None if workers is None else int(workers)
        self.scheduler = parse_address(scheduler) if scheduler else None
        self.progress, self.chunk = progress, chunk
        self.connect_timeout_s = connect_timeout_s
        self._client = self._cluster = None

    @classmethod
    def from_env(cls, workers: int | None = None, scheduler: str | None = None,
                 **kw) -> Executor:
        """As the constructor; without ``workers`` or ``scheduler`` the scheduler address
        comes from the :data:`SCHEDULER_ENV` environment variable, if set."""
        if workers is None and not scheduler and os.environ.get(SCHEDULER_ENV):
            try:
                return cls(None, os.environ[SCHEDULER_ENV], **kw)
            except InputError as exc:
                raise InputError(f"${SCHEDULER_ENV}: {exc}") from None
        return cls(workers, scheduler, **kw)

    @property
    def backend(self) -> str:
        """``"serial"``, ``"local"`` (LocalCluster) or ``"scheduler"`` (by address)."""
        return "local" if self.workers else "scheduler" if self.scheduler else "serial"

    @property
    def address(self) -> str | None:
        """The scheduler's address (starting the local cluster); None when serial."""
        if self.backend == "serial":
            return None
        return self._connect().scheduler.address

    def __enter__(self) -> Executor:
        if self.backend != "serial":
            self._connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Executor(backend={self.backend!r}, workers={self.workers}, " \
               f"scheduler={self.scheduler!r})"

    def close(self) -> None:
        """Disconnect, and shut the local cluster down (if this executor started one)."""
        client, cluster, self._client, self._cluster = self._client, self._cluster, None, None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()

    def _connect(self):
        if self._client is None:
            if self.workers:
                self._client, self._cluster = local_cluster(self.workers)
            else:
                self._client = scheduler_client(self.scheduler, self.connect_timeout_s)
        return self._client

    # ----------------------------------------------------------------------------------------
    def map(self, fn: Callable[..., Any], tasks: Sequence[Mapping[str, Any]], *,
            shared: Mapping[str, Any] | None = None, store: ResultStore | str | Path | None = None,
            desc: str = "tasks") -> list:
        """``[fn(**shared, **task) for task in tasks]``, computed on this executor's backend.

        Parameters
        ----------
        fn : callable
            A pure module-level function (workers import it by name). Its random numbers
            must come from a seed derived from its parameters (:func:`task_seed`).
        tasks : sequence of mapping
            Keyword arguments of each call.
        shared : mapping, optional
            Keyword arguments common to every call (models, settings); sent once per worker.
        store : ResultStore, str or Path, optional
            Results file: tasks found there are not run again, finished ones are written to
            it as they complete. Results are then returned in their JSON form.
        desc : str
            Label of the progress bar.

        Returns
        -------
        list
            The results, in the order of ``tasks``.

        Raises
        ------
        TaskError
            After every task has run, if any failed: the failures with their parameters
            (:class:`TaskFault`, a :class:`~sysid.errors.WorkbenchError`, when all failed
            on bad input or a fault of the machine). The finished results are in ``store``.
        """
        from tqdm import tqdm

        tasks = [dict(t) for t in tasks]
        shared = dict(shared or {})
        if isinstance(store, (str, Path)):
            store = ResultStore(store)
        results: list = [None] * len(tasks)
        keys: list[str | None] = [None] * len(tasks)
        todo = []
        head = key_head(fn, shared) if store is not None else ""
        for i, task in enumerate(tasks):
            if store is not None:
                keys[i] = task_key(head, task)
                if keys[i] in store:
                    results[i] = store.get(keys[i])
                    continue
            todo.append((i, task))
        failures: list[tuple[int, TaskFailure]] = []
        bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), desc=desc,
                   disable=not self.progress, file=sys.stderr, leave=False)

        def done(i: int, ok: bool, value: Any, extra: Any) -> None:
            if ok:
                results[i] = value if store is None else store.put(keys[i], tasks[i], value)
                if store is not None:
                    store.flush()
            else:
                failures.append((i, TaskFailure(tasks[i], value, extra)))
            bar.update(1)

        try:
            if self.backend == "serial" or not todo:
                for i, task in todo:
                    (ok, value, extra), = run_chunk(fn, shared, [task])
                    done(i, ok, value, extra)
            else:
                DaskMap(self._connect(), fn, shared, todo, done, self.chunk,
                        self.connect_timeout_s).run()
        finally:
            bar.close()
            if store is not None:
                store.flush(force=True)        # Ctrl-C too: what finished is kept
        if failures:
            failed = [f for _, f in sorted(failures, key=lambda p: p[0])]
            err = task_error(failed, len(tasks), str(store.path) if store else None)
            raise err from failed[0].error
        return results
