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
chunks so the per-task overhead (:data:`TASK_OVERHEAD_S`) stays below
:data:`OVERHEAD_FRACTION` of the work. Results do not depend on the backend or on chunking:
a task must be pure, and draws its random numbers from a seed derived from its own parameters
(:func:`task_seed`), never from a stream shared across tasks.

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

import dataclasses
import hashlib
import json
import logging
import math
import os
import pickle
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from reach.scheduler_address import parse_address, probe
from sysid import checks
from sysid.errors import InputError, WorkbenchError
from sysid.files import check_output_target, regular_input, write_atomic

__all__ = ["SCHEDULER_ENV", "Executor", "ResultStore", "TaskError", "TaskFailure", "TaskFault",
           "task_key", "task_seed"]

#: environment variable naming a running Dask scheduler (``tcp://HOST:PORT``)
SCHEDULER_ENV = "SFE_SCHEDULER"
#: how long to wait for a scheduler to answer and to have a worker [s]
CONNECT_TIMEOUT_S = 5.0
#: most local worker processes: a few per core (each is a Python process of about 30 MB that
#: runs one task at a time; more than the cores only queue)
MAX_LOCAL_WORKERS = 4 * (os.cpu_count() or 1)
#: times a chunk lost with its worker is sent again before its tasks count as failed
LOST_RETRIES = 3
#: how often a sweep on a cluster checks that it still has a worker [s]
WATCH_INTERVAL_S = 0.5
#: per-task cost of a Dask round trip on a local 2-worker cluster [s]: CPU time of the
#: scheduler and client (about 4.5 ms) and of the worker (about 3 ms) per no-op task sent
#: alone (bench/executor.py measures it); on 2 cores it is taken from the tasks
TASK_OVERHEAD_S = 0.008
#: chunks are sized so the overhead stays below this fraction of their work
OVERHEAD_FRACTION = 0.1
#: chunks kept in flight per worker thread (the next one is queued while one runs)
IN_FLIGHT_PER_THREAD = 2
#: Dask settings of the local workers: Dask starts them with ``MALLOC_TRIM_THRESHOLD_`` set,
#: which switches off glibc's adaptive mmap threshold, so every large temporary array of a
#: task is a fresh mmap and its pages fault in again (the tuning tasks ran 2.5x slower);
#: unset it (docs/executor.md gives the same setting for the workers of a remote cluster).
#: Their statistical profiler (stack samples every 10 ms, for a dashboard we do not start)
#: is off too: it took CPU time from the tasks.
WORKER_CONFIG = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                 "distributed.worker.profile.enabled": False}


# --------------------------------------------------------------------------------------------
# keys and seeds
# --------------------------------------------------------------------------------------------
def _canon(obj: Any) -> Any:
    """A JSON-ready canonical form of a task parameter (dataclasses by fields, arrays by hash)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"__type__": type(obj).__qualname__,
                **{f.name: _canon(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if isinstance(obj, Mapping):
        return {str(k): _canon(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_canon(v) for v in obj]
    if isinstance(obj, np.ndarray):
        data = np.ascontiguousarray(obj)
        return {"__array__": data.dtype.str, "shape": list(data.shape),
                "sha256": hashlib.sha256(data.tobytes()).hexdigest()}
    if isinstance(obj, np.generic):
        return _canon(obj.item())
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"a task parameter of type {type(obj).__name__} has no canonical form")


def _text(obj: Any) -> str:
    return json.dumps(_canon(obj), sort_keys=True, separators=(",", ":"))


def task_seed(seed: int, *params: Any) -> int:
    """A seed in ``[0, 2**63)`` derived from a base seed and a task's parameters.

    The same parameters give the same seed whatever the order, chunking or backend of the
    run, so a task's random numbers are its own.

    Parameters
    ----------
    seed : int
        The run's base seed (``--seed``).
    *params
        The parameters the task's random draws stand for (numbers, strings, tuples,
        dataclasses); floats count by their exact value.

    >>> task_seed(0, 0.1, 10) == task_seed(0, 0.1, 10) != task_seed(0, 0.1, 20)
    True
    """
    digest = hashlib.sha256(_text([seed, *params]).encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def _fn_id(fn: Callable) -> str:
    """Name of a task function and a hash of its module's source (a code change is a new key)."""
    mod = sys.modules.get(fn.__module__)
    src = getattr(mod, "__file__", None)
    code = hashlib.sha256(Path(src).read_bytes()).hexdigest()[:16] if src else ""
    return f"{fn.__module__}.{fn.__qualname__}@{code}"


def task_key(fn: Callable, shared: Mapping[str, Any], task: Mapping[str, Any]) -> str:
    """The results-file key of one task: workbench version, function (with its module's
    code), settings, task.

    >>> def f(x, y):
    ...     return x + y
    >>> task_key(f, {}, {"x": 1.0, "y": 2}) == task_key(f, {}, {"y": 2, "x": 1.0})  # order
    True
    >>> task_key(f, {"y": 1}, {"x": 2.0}) == task_key(f, {"y": 2}, {"x": 2.0})       # setting
    False
    """
    return _key(_key_head(fn, shared), task)


def _key_head(fn: Callable, shared: Mapping[str, Any]) -> str:
    """The part of every task's key that a map shares (computed once per map): the
    workbench's version, the function and its module's code, the shared settings."""
    return f"{_workbench_version()}\n{_fn_id(fn)}\n{_text(shared)}\n"


def _key(head: str, task: Mapping[str, Any]) -> str:
    return hashlib.sha256((head + _text(task)).encode()).hexdigest()


# --------------------------------------------------------------------------------------------
# failures
# --------------------------------------------------------------------------------------------
def _short(value: Any) -> str:
    name = getattr(value, "name", None)
    if dataclasses.is_dataclass(value) and isinstance(name, str):
        return name                                  # a model: its name
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


@dataclasses.dataclass(frozen=True)
class TaskFailure:
    """One task that raised: its parameters, the exception and the worker's traceback text."""

    task: dict
    error: BaseException
    traceback: str

    def describe(self) -> str:
        """``"task p_c=0.1, n_switch=10: ValueError: message"`` (one line)."""
        params = ", ".join(f"{k}={_short(v)}" for k, v in self.task.items())
        msg = str(self.error).splitlines()[0] if str(self.error) else ""
        return f"task {params}: {type(self.error).__name__}" + (f": {msg}" if msg else "")


class TaskError(RuntimeError):
    """Tasks of a map failed; the others finished (and are in the results file, if any).

    Attributes
    ----------
    failures : list of TaskFailure
    n_tasks : int
        Tasks of the map.
    """

    def __init__(self, failures: list[TaskFailure], n_tasks: int, kept: str | None = None):
        self.failures, self.n_tasks = failures, n_tasks
        done = n_tasks - len(failures)
        more = f" (and {len(failures) - 1} more)" if len(failures) > 1 else ""
        where = f", kept in {kept}" if kept else ""
        super().__init__(f"{len(failures)} of {n_tasks} tasks failed ({done} finished{where}); "
                         f"{failures[0].describe()}{more}")


class TaskFault(TaskError, WorkbenchError):
    """A :class:`TaskError` whose tasks all failed on bad input or a fault of the machine (out
    of memory, a file, a worker lost again and again), not on a bug: `sfe` reports it as
    status 2 and one line. A :class:`TaskError` of any other exception keeps its traceback."""


def _has_worker(client, wait_s: float) -> bool:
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


class WorkerLost(WorkbenchError):
    """Tasks whose worker process or machine was lost more than :data:`LOST_RETRIES` times
    (killed, out of memory, a network cut): a fault of the machines, not of the tasks."""


def _is_fault(exc: BaseException) -> bool:
    return (isinstance(exc, (WorkbenchError, MemoryError, OSError))
            or type(exc).__name__ == "KilledWorker")


def _task_error(failures: list[TaskFailure], n: int, kept: str | None) -> TaskError:
    cls = TaskFault if all(_is_fault(f.error) for f in failures) else TaskError
    return cls(failures, n, kept)


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling (to come back from a worker), else a RuntimeError."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def _run_chunk(fn: Callable, shared: Mapping[str, Any], tasks: Sequence[Mapping[str, Any]]
               ) -> list[tuple[bool, Any, Any]]:
    """Run tasks one by one: ``(True, result, seconds)`` or ``(False, error, traceback)``."""
    out = []
    for task in tasks:
        t0 = time.perf_counter()
        try:
            out.append((True, fn(**shared, **task), time.perf_counter() - t0))
        except Exception as exc:    # reported with the task's parameters; the others go on
            out.append((False, _portable(exc), traceback.format_exc()))
    return out


def _workbench_version() -> str:
    from sysid import __version__

    return __version__


# --------------------------------------------------------------------------------------------
# results file
# --------------------------------------------------------------------------------------------
def _digest(result: Any) -> str:
    """SHA-256 of a stored result's canonical JSON."""
    return hashlib.sha256(json.dumps(result, sort_keys=True).encode()).hexdigest()


class ResultStore:
    """Finished task results in a JSON file, rewritten atomically as tasks complete.

    Entries are keyed by :func:`task_key`, so one file can hold tasks of several runs; a run
    with other settings or changed code simply finds no entry. Each entry carries the SHA-256
    of its result: an entry edited or damaged since it was written is dropped (``dropped``
    counts them) and its task runs again. Results are kept as JSON
    (tuples become lists, dictionary keys strings); :meth:`put` returns that form so a
    resumed run returns exactly what a fresh one does.

    Parameters
    ----------
    path : str or Path
        The file; created on the first write. An existing file must be one this class wrote.
    min_interval_s : float
        Rewrites are at most this often [s], except the last (:meth:`flush` with ``force``).

    Raises
    ------
    InputError
        If ``path`` exists and is not a regular file or not a results file.
    """

    FORMAT = "sfe-executor-results"

    def __init__(self, path: str | Path, min_interval_s: float = 1.0):
        self.path = check_output_target(path)
        self.min_interval_s = min_interval_s
        self._entries: dict[str, dict] = {}
        if self.path.exists():
            regular_input(self.path, "results file")
            try:
                data = json.loads(self.path.read_text())
            except (ValueError, UnicodeDecodeError):
                raise InputError(f"results file {self.path} is not JSON") from None
            if not isinstance(data, dict) or data.get("format") != self.FORMAT \
                    or not isinstance(data.get("entries"), dict):
                raise InputError(f"{self.path} is not a results file of sfe (format "
                                 f"{self.FORMAT!r})")
            # an entry whose result does not match its checksum (edited, cut) is dropped:
            # its task runs again
            self._entries = {k: e for k, e in data["entries"].items()
                             if isinstance(e, dict) and e.get("sha256") == _digest(e.get("result"))}
            self.dropped = len(data["entries"]) - len(self._entries)
        else:
            self.dropped = 0
        self._dirty, self._written = False, 0.0

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, key: str) -> bool:
        return key in self._entries

    def get(self, key: str) -> Any:
        """The stored result of task ``key`` (KeyError if absent)."""
        return self._entries[key]["result"]

    def put(self, key: str, task: Mapping[str, Any], result: Any) -> Any:
        """Store a result; returns its JSON form (what :meth:`get` gives on a rerun)."""
        stored = json.loads(json.dumps(result))
        self._entries[key] = {"task": _canon(task), "result": stored, "sha256": _digest(stored)}
        self._dirty = True
        return stored

    def flush(self, force: bool = False) -> None:
        """Write the file if it changed (throttled unless ``force``)."""
        now = time.monotonic()
        if self._dirty and (force or now - self._written >= self.min_interval_s):
            data = {"format": self.FORMAT, "entries": self._entries}
            write_atomic(self.path, (json.dumps(data) + "\n").encode())
            self._dirty, self._written = False, now


# --------------------------------------------------------------------------------------------
# the executor
# --------------------------------------------------------------------------------------------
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
        below :data:`OVERHEAD_FRACTION` of the work, with enough chunks to balance the load.
    connect_timeout_s : float, optional
        Wait at most this long [s] for the scheduler to answer and to have a worker
        (default :data:`CONNECT_TIMEOUT_S`).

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
        if self._client is not None:
            return self._client
        import dask
        from distributed import Client, LocalCluster

        if self.workers:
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
                    self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                                 processes=True, dashboard_address=":0",
                                                 silence_logs=logging.CRITICAL)
            finally:
                os.environ.clear()
                os.environ.update(environ)
                if old is not None:
                    signal.signal(signal.SIGINT, old)
            # not the default client: the executor leaves dask's global scheduler alone
            self._client = Client(self._cluster, set_as_default=False)
            return self._client
        t = self.connect_timeout_s or CONNECT_TIMEOUT_S
        probe(self.scheduler, t)               # bounded: a client alone can wait forever
        try:
            client = Client(self.scheduler, timeout=t, set_as_default=False)
        except OSError:
            raise InputError(f"no Dask scheduler answered at {self.scheduler} within {t:g} s "
                             "(start one with `dask scheduler`)") from None
        except (ValueError, TypeError) as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise InputError(f"scheduler address {self.scheduler!r} is invalid: {first}"
                             ) from None
        try:
            try:
                client.wait_for_workers(1, timeout=t)
            except (TimeoutError, OSError):
                raise InputError(f"the Dask scheduler at {self.scheduler} has no workers "
                                 f"(start one with `dask worker {self.scheduler}`)") from None
            mine = _workbench_version()
            try:
                theirs = client.run(_workbench_version)
            except Exception as exc:
                raise InputError(f"a worker of {self.scheduler} cannot import the workbench "
                                 f"({type(exc).__name__}: {exc}); install it there") from None
            other = {w: v for w, v in theirs.items() if v != mine}
            if other:
                w, v = next(iter(other.items()))
                raise InputError(f"worker {w} of {self.scheduler} runs sfe-workbench {v}, this "
                                 f"machine {mine}")
        except BaseException:
            client.close()
            raise
        self._client = client
        return client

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
        head = _key_head(fn, shared) if store is not None else ""
        for i, task in enumerate(tasks):
            if store is not None:
                keys[i] = _key(head, task)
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
                    (ok, value, extra), = _run_chunk(fn, shared, [task])
                    done(i, ok, value, extra)
            else:
                self._map_dask(fn, shared, todo, done)
        finally:
            bar.close()
            if store is not None:
                store.flush(force=True)        # Ctrl-C too: what finished is kept
        if failures:
            failed = [f for _, f in sorted(failures, key=lambda p: p[0])]
            err = _task_error(failed, len(tasks), str(store.path) if store else None)
            raise err from failed[0].error
        return results

    def _chunk_size(self, times: deque, remaining: int, threads: int) -> int:
        """Tasks in the next chunk: enough that the overhead is below OVERHEAD_FRACTION of
        the (median measured) task time, few enough that every thread gets work."""
        if self.chunk:
            return self.chunk
        if not times:
            return 1                           # the first wave measures the task time
        t = float(np.median(times))
        want = math.ceil(TASK_OVERHEAD_S / (OVERHEAD_FRACTION * t)) if t > 0 else remaining
        balance = math.ceil(remaining / (threads * IN_FLIGHT_PER_THREAD))
        return max(1, min(want, balance))

    def _map_dask(self, fn, shared, todo, done) -> None:
        from distributed import as_completed

        client = self._connect()
        threads = max(1, sum(w.get("nthreads", 1)
                             for w in client.scheduler_info()["workers"].values()))
        state = {"shared": client.scatter([shared], broadcast=True, hash=False)[0]}
        queue, times = deque(todo), deque(maxlen=64)
        parts: dict = {}
        lost: dict[int, int] = {}                         # first task of a part -> times lost
        pending = as_completed(loop=client.loop)          # not the default client: ours

        def send(part: list) -> None:
            fut = client.submit(_run_chunk, fn, state["shared"], [t for _, t in part],
                                pure=False)
            parts[fut] = part
            pending.add(fut)

        def submit() -> None:
            n = min(self._chunk_size(times, len(queue), threads), len(queue))
            send([queue.popleft() for _ in range(n)])

        def retry(part: list) -> bool:
            """Send a part lost with its worker again (the settings too, if they went)."""
            first = part[0][0]
            lost[first] = lost.get(first, 0) + 1
            if lost[first] > LOST_RETRIES:
                return False
            if not _has_worker(client, self.connect_timeout_s or CONNECT_TIMEOUT_S):
                state["gone"] = True           # no worker came back: a lost machine
                return False
            if state["shared"].status != "finished":
                state["shared"] = client.scatter([shared], broadcast=True, hash=False)[0]
            send(part)
            return True

        def fail(part: list, exc: BaseException) -> None:
            times_lost = lost.get(part[0][0], 1)
            gone = WorkerLost(f"the worker running these tasks was lost {times_lost} times"
                              + (" and none came back" if state.get("gone") else "")
                              + f" ({type(exc).__name__})")
            tb = "".join(traceback.format_exception(exc))
            for i, _ in part:
                done(i, False, gone, tb)

        stop = threading.Event()
        watch = threading.Thread(target=self._watch_workers, args=(client, parts, stop),
                                 daemon=True)
        watch.start()
        try:
            while queue and len(parts) < threads * IN_FLIGHT_PER_THREAD:
                submit()
            for fut in pending:
                part = parts.pop(fut)
                try:
                    out = fut.result()
                except Exception as exc:       # the chunk itself was lost (KilledWorker, ...)
                    if type(exc).__name__ == "KilledWorker":   # the scheduler retried it
                        tb = "".join(traceback.format_exception(exc))
                        for i, _ in part:
                            done(i, False, exc, tb)
                    elif not retry(part):
                        fail(part, exc)
                    if state.get("gone"):      # the rest cannot run either
                        for rest in [*parts.values(), list(queue)]:
                            if rest:
                                fail(rest, exc)
                        queue.clear()
                        break
                    continue
                for (i, _), (ok, value, extra) in zip(part, out):
                    if ok:
                        times.append(extra)
                    done(i, ok, value, extra)
                while queue and len(parts) < threads * IN_FLIGHT_PER_THREAD:
                    submit()
        finally:
            stop.set()
            if parts:
                client.cancel(list(parts))

    def _watch_workers(self, client, parts: dict, stop: threading.Event) -> None:
        """Cancel the tasks in flight when the cluster has had no worker for the connect
        timeout (a lost machine): the scheduler would hold them for a worker forever."""
        limit = self.connect_timeout_s or CONNECT_TIMEOUT_S
        since = None
        while not stop.wait(WATCH_INTERVAL_S):
            alive = _has_worker(client, 0.0)
            since = None if alive else since or time.monotonic()
            if since is not None and time.monotonic() - since > limit and parts:
                client.cancel(list(parts))
                since = None
