"""Keys and seeds of executor tasks: a canonical text of task parameters, the per-task seed
(:func:`task_seed`) and the results-file key of a task (:func:`key_head`, :func:`task_key`)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["canonical", "canonical_text", "task_seed", "key_head", "task_key",
           "workbench_version"]


def canonical(obj: Any) -> Any:
    """A JSON-ready canonical form of a task parameter (dataclasses by fields, arrays by hash)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"__type__": type(obj).__qualname__,
                **{f.name: canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if isinstance(obj, Mapping):
        return {str(k): canonical(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [canonical(v) for v in obj]
    if isinstance(obj, np.ndarray):
        data = np.ascontiguousarray(obj)
        return {"__array__": data.dtype.str, "shape": list(data.shape),
                "sha256": hashlib.sha256(data.tobytes()).hexdigest()}
    if isinstance(obj, np.generic):
        return canonical(obj.item())
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"a task parameter of type {type(obj).__name__} has no canonical form")


def canonical_text(obj: Any) -> str:
    """Sorted, compact JSON of :func:`canonical` (the text keys and seeds hash)."""
    return json.dumps(canonical(obj), sort_keys=True, separators=(",", ":"))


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
    digest = hashlib.sha256(canonical_text([seed, *params]).encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def _fn_id(fn: Callable) -> str:
    """Name of a task function and a hash of its module's source (a code change is a new key)."""
    mod = sys.modules.get(fn.__module__)
    src = getattr(mod, "__file__", None)
    code = hashlib.sha256(Path(src).read_bytes()).hexdigest()[:16] if src else ""
    return f"{fn.__module__}.{fn.__qualname__}@{code}"


def key_head(fn: Callable, shared: Mapping[str, Any]) -> str:
    """The part of every task's key that a map shares (computed once per map): the
    workbench's version, the function and its module's code, the shared settings."""
    return f"{workbench_version()}\n{_fn_id(fn)}\n{canonical_text(shared)}\n"


def task_key(head: str, task: Mapping[str, Any]) -> str:
    """The results-file key of one task: SHA-256 of the map's :func:`key_head` and the task.

    >>> def f(x, y):
    ...     return x + y
    >>> head = key_head(f, {})
    >>> task_key(head, {"x": 1.0, "y": 2}) == task_key(head, {"y": 2, "x": 1.0})  # order
    True
    >>> task_key(key_head(f, {"y": 1}), {"x": 2.0}) == task_key(key_head(f, {"y": 2}), {"x": 2.0})
    False
    """
    return hashlib.sha256((head + canonical_text(task)).encode()).hexdigest()


def workbench_version() -> str:
    """The installed workbench version (workers must run the same)."""
    from sysid import __version__

    return __version__
