"""Target and initial sets as signed distance functions (negative inside, state units).

``Ball`` and ``Box`` give exact Euclidean signed distances; ``Union`` and ``Intersection``
combine them with ``min`` / ``max`` (the boundary is exact, the value a lower / upper bound of
the true distance). A set's implicit function ``l(x)`` is the initial value of the level-set
solver and the terminal condition of the minimum-time solver.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, NamedTuple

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

    def distance_bound(self, x: Sequence[np.ndarray], grid: Grid | None = None) -> np.ndarray:
        """A lower bound of the distance to the set outside it, with the sign of
        :meth:`signed_distance`: what sphere tracing needs (the minimum-time solver's exact
        arrivals). The default is :meth:`signed_distance` itself; a set whose distance is dear
        may return a cheaper bound far from it."""
        return self.signed_distance(x, grid)

    def contains(self, x: Sequence[np.ndarray], grid: Grid | None = None) -> np.ndarray:
        """Whether points ``x`` lie in the set: ``signed_distance(x, grid) <= 0`` (bool)."""
        return self.signed_distance(x, grid) <= 0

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


def _point_rows(x: Sequence[np.ndarray]) -> tuple[tuple[int, ...], np.ndarray]:
    """The broadcast shape of coordinate arrays ``x`` (d of them) and their points as rows
    (m, d)."""
    shape = np.broadcast_shapes(*(np.shape(v) for v in x))
    return shape, np.column_stack([np.broadcast_to(np.asarray(v, float), shape).ravel()
                                   for v in x])


#: the batch size [points] from which the hull's k-d tree queries run on every core
_THREADED_FROM = 20_000


class _Hull(NamedTuple):
    tree: Any                   # scipy cKDTree of the hull vertices
    indptr: np.ndarray          # incident facets of vertex v: facets[indptr[v]:indptr[v + 1]]
    facets: np.ndarray
    equations: np.ndarray       # (F, d + 1) facet planes
    volume: float
    qhull: Any                  # scipy ConvexHull
    box: tuple[np.ndarray, np.ndarray]    # the points' bounding box (lo, hi)


@dataclass(frozen=True, eq=False)
class ConvexHullSet(Target):
    """The convex hull of points, e.g. states sampled on a convex set's boundary.

    The implicit function is ``max (n_f . x + c_f)`` over facet planes ``f`` (outward unit
    normals). Any set of facets gives a lower bound of the distance to the hull outside,
    and all of them give the exact signed distance inside. So a point is first tested on the
    facets incident to the ``neighbours`` hull vertices nearest it (a k-d tree finds them):
    a positive value is a rigorous lower bound of its distance, as the minimum-time solver's
    sphere tracing needs (close to the distance on a finely sampled surface). Points that
    these facets do not place outside are evaluated on all facets: inside, the value is the
    exact signed distance, and the sign is exact everywhere. (With the incident facets
    alone, points just outside a long thin facet were taken as inside.) Periodic grid
    dimensions are not wrapped.

    Parameters
    ----------
    points : array, shape (n, d)
        At least ``d + 1`` points in general position (state units).
    neighbours : int
        Nearest hull vertices whose facets are tested, >= 1.

    Raises
    ------
    InputError
        For fewer than ``d + 1`` points, non-finite points or a degenerate (flat) hull.
    """

    points: np.ndarray
    neighbours: int = 3
    _hull: _Hull = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from scipy.spatial import ConvexHull, QhullError, cKDTree

        pts = np.asarray(self.points, float)
        if pts.ndim != 2 or pts.shape[0] < pts.shape[1] + 1 or not np.all(np.isfinite(pts)):
            raise InputError(f"a convex hull needs at least d + 1 finite points of shape (n, "
                             f"d), got shape {pts.shape}")
        if not (isinstance(self.neighbours, (int, np.integer)) and self.neighbours >= 1):
            raise InputError(f"neighbours = {self.neighbours!r} is invalid: need an integer "
                             ">= 1")
        try:
            hull = ConvexHull(pts)
        except QhullError as exc:
            raise InputError(f"the points span no {pts.shape[1]}-dimensional hull (flat or "
                             f"repeated): {str(exc).splitlines()[0]}") from None
        verts = hull.vertices
        where = np.full(pts.shape[0], -1)
        where[verts] = np.arange(verts.size)
        owner = where[hull.simplices].ravel()
        order = np.argsort(owner, kind="stable")
        facets = np.repeat(np.arange(hull.simplices.shape[0]), hull.simplices.shape[1])[order]
        indptr = np.searchsorted(owner[order], np.arange(verts.size + 1))
        object.__setattr__(self, "points", pts)
        # an unbalanced tree with large leaves finds the same neighbours 1.9x faster here
        # (the vertices lie on a surface; most queries are off it)
        tree = cKDTree(pts[verts], leafsize=64, balanced_tree=False, compact_nodes=False)
        object.__setattr__(self, "_hull", _Hull(tree, indptr, facets,
                                                hull.equations, float(hull.volume), hull,
                                                (pts.min(axis=0), pts.max(axis=0))))

    @property
    def ndim(self) -> int:  # type: ignore[override]
        return self.points.shape[1]

    @property
    def volume(self) -> float:
        """Volume of the hull (state units to the power d)."""
        return self._hull.volume

    def __reduce__(self):                 # the hull is rebuilt: qhull objects do not pickle
        return (type(self), (self.points, self.neighbours))

    @property
    def equations(self) -> np.ndarray:
        """Facet planes, shape (F, d + 1): ``n_f . x + c_f <= 0`` inside, ``|n_f| = 1``."""
        return self._hull.equations

    @cached_property
    def _edges(self) -> np.ndarray:
        """The hull's edges as point index pairs (m, 2), each once."""
        simp, d = self._hull.qhull.simplices, self.points.shape[1]
        return np.unique(np.sort(np.concatenate(
            [simp[:, [i, j]] for i in range(d) for j in range(i + 1, d)]), axis=1), axis=0)

    def section(self, axis: int, value: float) -> np.ndarray:
        """Vertices of the hull's section by the plane ``x[axis] = value``, shape (m, d - 1).

        The points where the hull's edges cross the plane, the other coordinates in order
        (unordered, possibly repeated; their convex hull is the section). Empty (0, d - 1) if
        the plane misses the hull.
        """
        pts, edges = self.points, self._edges
        a, b = pts[edges[:, 0]], pts[edges[:, 1]]
        da, db = a[:, axis] - value, b[:, axis] - value
        cross = (da * db <= 0) & (da != db)
        w = (da[cross] / (da[cross] - db[cross]))[:, None]
        sec = a[cross] + w * (b[cross] - a[cross])
        return np.delete(sec, axis, axis=1)

    def distance_bound(self, x, grid=None):
        """The distance to the hull's bounding box where that exceeds a tenth of the box's
        diagonal (a cheap lower bound: the k-d tree is slow far from the points), else
        :meth:`signed_distance`."""
        shape = np.broadcast_shapes(*(np.shape(v) for v in x))
        lo, hi = self._hull.box
        gap = [np.maximum(np.maximum(lo[k] - np.asarray(v, float), np.asarray(v, float) - hi[k]),
                          0.0) for k, v in enumerate(x)]
        out = np.broadcast_to(np.sqrt(sum(g * g for g in gap)), shape).copy()
        near = np.flatnonzero(out.ravel() <= 0.1 * float(np.linalg.norm(hi - lo)))
        if near.size:
            pts = tuple(np.broadcast_to(np.asarray(v, float), shape).ravel()[near] for v in x)
            out.ravel()[near] = self.signed_distance(pts, grid)
        return out

    def on_grid(self, grid: Grid) -> np.ndarray:
        """As :meth:`Target.on_grid`, computed once for the last grid asked (a level-set
        problem asks for its target on one grid several times: the solvers, the checks)."""
        held = self.__dict__.get("_last_on_grid")
        if held is None or held[0] != grid:
            held = (grid, super().on_grid(grid))
            object.__setattr__(self, "_last_on_grid", held)
        return held[1].copy()

    def contains(self, x, grid=None):
        """Whether points ``x`` lie in the hull: ``signed_distance(x) <= 0`` exactly (the
        largest facet-plane value is <= 0), without the nearest-vertex search."""
        from reach.levelset.hull_kernels import planes_nonpositive

        shape, pts = _point_rows(x)
        return planes_nonpositive(pts, self._hull.equations).reshape(shape)

    def signed_distance(self, x, grid=None):
        from reach.levelset.hull_kernels import incident_planes_max, planes_max

        tree, indptr, facets, eq = self._hull[:4]
        shape, pts = _point_rows(x)
        k = min(self.neighbours, tree.n)
        # threads pay off only on large batches (each query call starts its own)
        _, near = tree.query(pts, k=k, workers=-1 if pts.shape[0] >= _THREADED_FROM else 1)
        out = incident_planes_max(pts, near.reshape(pts.shape[0], k), indptr, facets, eq)
        check = np.flatnonzero(out <= 0)
        out[check] = planes_max(pts[check], eq)
        return out.reshape(shape)
