"""Target and initial sets as signed distance functions (negative inside, state units).

``Ball`` and ``Box`` give exact Euclidean signed distances; ``Union`` and ``Intersection``
combine them with ``min`` / ``max`` (the boundary is exact, the value a lower / upper bound of
the true distance). A set's implicit function ``l(x)`` is the initial value of the level-set
solver and the terminal condition of the minimum-time solver.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from reach.levelset.grid import Grid
from sysid.errors import InputError


class Target(ABC):
    """A closed set ``{x : l(x) <= 0}`` given by its signed distance ``l``."""

    ndim: int

    @abstractmethod
    def signed_distance(self, x: Sequence[np.ndarray], grid: Grid | None = None) -> np.ndarray:
        """Signed distance at points ``x`` (tuple of d broadcastable arrays).

        With a ``grid`` that has periodic dimensions, differences along them are wrapped to the
        nearest image.
        """

    def on_grid(self, grid: Grid) -> np.ndarray:
        """Signed distance at every node, shape ``grid.shape``; checks the set is resolved.

        Raises
        ------
        InputError
            If no node lies in the set (the grid cannot represent it) or the dimensions
            differ.
        """
        if grid.ndim != self.ndim:
            raise InputError(f"target has {self.ndim} dimensions, grid has {grid.ndim}")
        v = np.broadcast_to(self.signed_distance(grid.coords, grid), grid.shape).astype(float)
        if not np.any(v <= 0):
            raise InputError(f"target set {self} contains no grid node (nearest node is "
                             f"{float(v.min()):.3g} outside): enlarge the set or refine the grid")
        return np.ascontiguousarray(v)

    def __or__(self, other: Target) -> Target:
        return Union((self, other))

    def __and__(self, other: Target) -> Target:
        return Intersection((self, other))


def _diff(x: Sequence[np.ndarray], c: Sequence[float], grid: Grid | None):
    out = []
    for k, (xk, ck) in enumerate(zip(x, c)):
        d = np.asarray(xk, dtype=float) - ck
        if grid is not None and grid.periodic[k]:
            p = grid.hi[k] - grid.lo[k]
            d = (d + 0.5 * p) % p - 0.5 * p
        out.append(d)
    return out


@dataclass(frozen=True)
class Ball(Target):
    """Euclidean ball ``|x - center| <= radius``.

    Parameters
    ----------
    center : tuple of float, shape (d,)
    radius : float
        Radius (state units), > 0.
    """

    center: tuple[float, ...]
    radius: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise InputError(f"ball radius = {self.radius!r} is invalid: must be > 0 "
                             "(an empty target has no reachable set)")
        object.__setattr__(self, "center", tuple(float(c) for c in self.center))

    @property
    def ndim(self) -> int:  # type: ignore[override]
        return len(self.center)

    def signed_distance(self, x, grid=None):
        d = _diff(x, self.center, grid)
        return np.sqrt(sum(dk * dk for dk in d)) - self.radius


@dataclass(frozen=True)
class Box(Target):
    """Axis-aligned box ``lo <= x <= hi`` (exact signed distance)."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.lo) != len(self.hi) or not all(a < b for a, b in zip(self.lo, self.hi)):
            raise InputError(f"box [{self.lo}, {self.hi}] is invalid: need lo < hi in every "
                             "dimension (an empty target has no reachable set)")
        object.__setattr__(self, "lo", tuple(float(v) for v in self.lo))
        object.__setattr__(self, "hi", tuple(float(v) for v in self.hi))

    @property
    def ndim(self) -> int:  # type: ignore[override]
        return len(self.lo)

    def signed_distance(self, x, grid=None):
        c = [(a + b) / 2 for a, b in zip(self.lo, self.hi)]
        half = [(b - a) / 2 for a, b in zip(self.lo, self.hi)]
        q = [np.abs(dk) - hk for dk, hk in zip(_diff(x, c, grid), half)]
        outside = np.sqrt(sum(np.maximum(qk, 0.0) ** 2 for qk in q))
        inside = np.minimum(np.maximum.reduce(np.broadcast_arrays(*q)), 0.0)
        return outside + inside


@dataclass(frozen=True)
class Union(Target):
    """Union of sets: ``min`` of the implicit functions."""

    parts: tuple[Target, ...]

    @property
    def ndim(self) -> int:  # type: ignore[override]
        return self.parts[0].ndim

    def signed_distance(self, x, grid=None):
        return np.minimum.reduce(np.broadcast_arrays(
            *[p.signed_distance(x, grid) for p in self.parts]))


@dataclass(frozen=True)
class Intersection(Target):
    """Intersection of sets: ``max`` of the implicit functions."""

    parts: tuple[Target, ...]

    @property
    def ndim(self) -> int:  # type: ignore[override]
        return self.parts[0].ndim

    def signed_distance(self, x, grid=None):
        return np.maximum.reduce(np.broadcast_arrays(
            *[p.signed_distance(x, grid) for p in self.parts]))
