"""Failures of executor tasks: what a failed task reports, the errors a map raises, and the
chunk runner that catches a task's exception so the other tasks go on."""

from __future__ import annotations

import dataclasses
import pickle
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from sysid.errors import WorkbenchError

__all__ = ["TaskFailure", "TaskError", "TaskFault", "WorkerLost", "task_error", "run_chunk"]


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


class WorkerLost(WorkbenchError):
    """Tasks whose worker process or machine was lost (killed, out of memory, a network cut):
    a fault of the machines, not of the tasks. On Dask after
    :data:`reach.dask_map.LOST_RETRIES` losses; in the study's parts pool
    (:func:`verification.study_jobs.run_parallel`) at the first."""


def _is_fault(exc: BaseException) -> bool:
    return (isinstance(exc, (WorkbenchError, MemoryError, OSError))
            or type(exc).__name__ == "KilledWorker")


def task_error(failures: list[TaskFailure], n: int, kept: str | None) -> TaskError:
    cls = TaskFault if all(_is_fault(f.error) for f in failures) else TaskError
    return cls(failures, n, kept)


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling (to come back from a worker), else a RuntimeError."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def run_chunk(fn: Callable, shared: Mapping[str, Any], tasks: Sequence[Mapping[str, Any]]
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
