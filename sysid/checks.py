"""Argument checks shared by every public entry point.

One rule everywhere: a number is a real number (not a string, not a boolean), finite, and in
its stated range; a count is an integer. A failure raises the caller's error class
(:class:`~sysid.errors.InputError` unless given) with one line that names the parameter, its
value and the rule, e.g. ``n_traj = '100' is invalid: must be an integer, not a string``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from sysid.errors import InputError

__all__ = ["require", "real", "integer", "reals"]


def require(cond: bool, name: str, value: object, rule: str, error: type = InputError) -> None:
    """Raise ``error("{name} = {value!r} is invalid: {rule}")`` unless ``cond``."""
    if not cond:
        raise error(f"{name} = {value!r} is invalid: {rule}")


def _kind(value: object) -> str | None:
    """Why ``value`` is not a real number, or None if it is one."""
    if isinstance(value, (bool, np.bool_)):
        return "must be a number, not a boolean"
    if isinstance(value, (str, bytes)):
        return "must be a number, not a string"
    if not isinstance(value, numbers.Real):
        return f"must be a number, not {type(value).__name__}"
    return None


def real(name: str, value: object, *, lo: float | None = None, hi: float | None = None,
         lo_open: bool = False, hi_open: bool = False, unit: str = "",
         error: type = InputError) -> float:
    """``value`` as a finite float within ``[lo, hi]`` (open ends with ``lo_open`` /
    ``hi_open``; ``unit`` is named in the rule)."""
    why = _kind(value)
    require(why is None, name, value, why or "", error)
    v = float(value)
    require(math.isfinite(v), name, value, "must be finite", error)
    u = f" {unit}" if unit else ""
    if lo is not None:
        require(v > lo if lo_open else v >= lo, name, value,
                f"must be {'>' if lo_open else '>='} {lo:g}{u}", error)
    if hi is not None:
        require(v < hi if hi_open else v <= hi, name, value,
                f"must be {'<' if hi_open else '<='} {hi:g}{u}", error)
    return v


def integer(name: str, value: object, *, lo: int | None = None, hi: int | None = None,
            error: type = InputError) -> int:
    """``value`` as an int within ``[lo, hi]`` (a float with an integral value is refused too:
    a count given as 1e3 is usually a unit slip)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        why = _kind(value) or "must be an integer"
        require(False, name, value, why.replace("a number", "an integer"), error)
    v = int(value)
    if lo is not None:
        require(v >= lo, name, value, f"must be an integer >= {lo}", error)
    if hi is not None:
        require(v <= hi, name, value, f"must be an integer <= {hi}", error)
    return v


def reals(name: str, value: object, error: type = InputError) -> np.ndarray:
    """``value`` (a number or an array of numbers) as a finite float array; strings, booleans
    and objects are refused."""
    arr = np.asarray(value)
    require(arr.dtype.kind in "iuf", name, value if arr.size <= 4 else f"array of {arr.dtype}",
            "must be numbers (not strings or booleans)", error)
    arr = arr.astype(float)
    require(bool(np.all(np.isfinite(arr))), name, value if arr.size <= 4 else "array",
            "must be finite", error)
    return arr
