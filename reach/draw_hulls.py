"""Convex hulls of the draws' end states (:class:`Hulls`): membership counts of points and
grids, and the regions held by a fraction of the draws, exact along ``q``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from reach.uncertain_frs import UncertainFrs
from sysid.errors import InputError

if TYPE_CHECKING:  # shapely is imported where it is used
    from shapely.geometry.base import BaseGeometry

__all__ = ["Hulls", "frs_hulls", "LEVELS", "LEVEL_COLUMNS"]

#: probability levels of the contours (fractions of the draws)
LEVELS: tuple[float, ...] = (0.05, 0.5, 0.95)
#: angles (columns) across the draws' sets at which :meth:`Hulls.level_region` is exact
LEVEL_COLUMNS = 2001

@dataclass(frozen=True)
class Hulls:
    """Convex hulls of the draws' end states.

    Attributes
    ----------
    rings : list of arrays (m_i, 2)
        Vertices of hull ``i``, counter-clockwise, in (theta [rad], q [rad/s]).

    A hull holds a point when the point lies between the hull's lower and upper boundary at
    the point's angle (a convex polygon meets a vertical line in one interval); points on the
    boundary count as inside.
    """

    rings: list

    def __len__(self) -> int:
        return len(self.rings)

    def polygons(self) -> np.ndarray:
        """The hulls as an array (n_draws,) of shapely Polygons."""
        import shapely

        sizes = [len(r) for r in self.rings]
        return shapely.polygons(shapely.linearrings(
            np.concatenate(self.rings), indices=np.repeat(np.arange(len(sizes)), sizes)))

    def areas(self) -> np.ndarray:
        """Areas (n_draws,) [rad^2/s]."""
        import shapely

        return shapely.area(self.polygons())

    @cached_property
    def chains(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Lower and upper chain of each hull, both by increasing angle (see :func:`_chains`)."""
        return [_chains(r) for r in self.rings]

    def _bounds(self, i: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lower, upper = self.chains[i]
        lo, hi = np.full(x.shape, np.nan), np.full(x.shape, np.nan)
        cover = (x >= lower[0, 0]) & (x <= lower[-1, 0])
        lo[cover] = np.interp(x[cover], lower[:, 0], lower[:, 1])
        hi[cover] = np.interp(x[cover], upper[:, 0], upper[:, 1])
        return lo, hi

    def bounds(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper boundary (n_draws, m) [rad/s] of every hull at the angles ``x``
        (m,) [rad]; NaN where ``x`` is outside a hull's angle range."""
        x = np.asarray(x, float).ravel()
        pairs = [self._bounds(i, x) for i in range(len(self))]
        return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])

    def count(self, theta: np.ndarray, q: np.ndarray) -> np.ndarray:
        """How many hulls hold each point (theta [rad], q [rad/s]), in the points' shape
        (memory of the points only)."""
        theta, q = np.broadcast_arrays(np.asarray(theta, float), np.asarray(q, float))
        x, y = theta.ravel(), q.ravel()
        n = np.zeros(x.size, dtype=np.int64)
        for i in range(len(self)):
            lo, hi = self._bounds(i, x)
            n += (lo <= y) & (y <= hi)                # NaN compares False: outside
        return n.reshape(theta.shape)

    def level_region(self, level: float, columns: int = LEVEL_COLUMNS
                     ) -> tuple[BaseGeometry, int]:
        """Region of the states held by at least a fraction ``level`` of the hulls.

        Exact along q: at each of ``columns`` angles across the hulls, the states held by at
        least ``k = ceil(level n)`` hulls run from the k-th lowest lower boundary to the k-th
        highest upper boundary, whenever the intervals of the hulls there share a point (true
        while the draws' sets overlap, as they do around hover); the region joins these
        intervals from column to column.

        Returns
        -------
        region : shapely Polygon or MultiPolygon (empty when no state is held that often)
        n_superset : int
            Columns whose intervals share no point: there the interval is the smallest one
            holding the region's states, a superset of them.
        """
        import shapely
        from shapely.geometry import Polygon

        if not 0 < level <= 1:
            raise InputError(f"level = {level!r} is invalid: must be in (0, 1]")
        k = max(1, math.ceil(level * len(self) - 1e-9))
        x_lo = min(float(r[:, 0].min()) for r in self.rings)
        x_hi = max(float(r[:, 0].max()) for r in self.rings)
        x = np.linspace(x_lo, x_hi, columns)
        lo, hi = self.bounds(x)
        low = np.sort(np.where(np.isnan(lo), np.inf, lo), axis=0)[k - 1]
        high = -np.sort(np.where(np.isnan(hi), np.inf, -hi), axis=0)[k - 1]
        ok = low <= high
        n_superset = int(np.sum(ok & (np.nanmax(lo, axis=0) > np.nanmin(hi, axis=0))))
        polys = []
        for run in np.split(np.flatnonzero(ok), np.flatnonzero(np.diff(np.flatnonzero(ok)) > 1)
                            + 1):
            if run.size >= 2:
                ring = np.concatenate([np.column_stack([x[run], low[run]]),
                                       np.column_stack([x[run], high[run]])[::-1]])
                polys.append(Polygon(ring).buffer(0))       # a pinched run: valid parts
        return (shapely.union_all(polys) if polys else Polygon()), n_superset

    def contains_grid(self, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        """Whether each hull holds each grid node: bools (n_draws, n1, n2), axis 1 = theta."""
        lo, hi = self.bounds(x1)
        x2 = np.asarray(x2, float)[None, None, :]
        return (lo[:, :, None] <= x2) & (x2 <= hi[:, :, None])


def _chains(ring: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper chains of a counter-clockwise convex ring, both by increasing angle.

    The lower chain runs from the leftmost-lowest to the rightmost-lowest vertex, the upper
    from the leftmost-highest to the rightmost-highest one (a vertical edge at either end is
    then the interval between the chains there).
    """
    x, y = ring[:, 0], ring[:, 1]
    start = np.lexsort((y, x))[0]                     # leftmost, then lowest
    end = np.lexsort((y, -x))[0]                      # rightmost, then lowest
    top_left = np.lexsort((-y, x))[0]                 # leftmost, then highest
    top_right = np.lexsort((-y, -x))[0]               # rightmost, then highest
    m = len(ring)
    lower = ring[[(start + k) % m for k in range((end - start) % m + 1)]]
    upper = ring[[(top_right + k) % m for k in range((top_left - top_right) % m + 1)]][::-1]
    return lower, upper


def frs_hulls(u: UncertainFrs) -> Hulls:
    """Convex hull of each draw's end states.

    Each hull is first taken over the end states that span the nominal hull (the draws differ
    little); the draw's other end states outside it, if any, are added and the hull retaken,
    so the result is the hull of all of them.

    Raises
    ------
    InputError
        If a draw's end states span no area (on a line), as :func:`reach.geometry.boundary`.
    """
    pts = np.stack([u.theta, u.q], axis=-1)                    # (n_draws, n_traj, 2)
    cand = _hull_vertices(u.nominal.points, "the nominal sample")
    rings = [p[cand][_hull_vertices(p[cand], f"draw {i}")] for i, p in enumerate(pts)]
    rest = np.setdiff1d(np.arange(pts.shape[1]), cand)
    for i in range(len(rings)):
        if rest.size:
            out = rest[Hulls([rings[i]]).count(pts[i, rest, 0], pts[i, rest, 1]) == 0]
            if out.size:
                p = pts[i, np.concatenate([cand, out])]
                rings[i] = p[_hull_vertices(p, f"draw {i}")]
    return Hulls(rings)


def _hull_vertices(points: np.ndarray, what) -> np.ndarray:
    """Indices of the hull's vertices, counter-clockwise (InputError for points on a line)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(points).vertices
    except QhullError:
        raise InputError(f"{what}: the {points.shape[0]} end states span no area (they lie on "
                         "a line): sample more trajectories or steps") from None
