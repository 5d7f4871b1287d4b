"""Set geometry: boundaries of point clouds and set metrics (science §2).

Sets live in the (theta, q) plane in SI units (rad, rad/s); areas are rad*rad/s.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sysid.errors import InputError

if TYPE_CHECKING:  # shapely is imported where it is used: `sfe` builds its parser without it
    from shapely.geometry.base import BaseGeometry

__all__ = ["BOUNDARIES", "DEG2", "SetMetrics", "THESIS_ALPHA", "area_error_pct", "boundary",
           "compare_sets", "hausdorff", "hausdorff_normalized", "metrics", "underestimate_pct"]

BOUNDARIES: tuple[str, ...] = ("hull", "alpha")
#: the thesis' alpha-shape parameter (rad units; nearly the convex hull)
THESIS_ALPHA = 0.001
#: rad -> deg for areas in the (theta, q) plane
DEG2 = (180.0 / np.pi) ** 2
#: an end state counts as inside a region within this fraction of the points' bounding-box
#: diagonal (alpha-shape vertices are end states: round-off must not count them as outside)
INSIDE_TOL = 1e-9


def boundary(points: np.ndarray, method: str = "hull", alpha: float = THESIS_ALPHA
             ) -> BaseGeometry:
    """Boundary region of end states.

    Parameters
    ----------
    points : array, shape (n, 2)
        End states (theta [rad], q [rad/s]), n >= 3.
    method : {"hull", "alpha"}
        Convex hull (shapely), or an alpha shape (``alphashape`` package).
    alpha : float
        Alpha parameter (>= 0, in the units of ``points``; the thesis used 0.001 in rad units,
        which is nearly the convex hull). Only for ``method="alpha"``. A large alpha may split
        the set into several polygons or leave end states outside; :func:`metrics` counts both.

    Returns
    -------
    shapely Polygon (or MultiPolygon for a strongly concave alpha shape)

    Raises
    ------
    InputError
        For bad arguments, and for a region without area: an alpha shape with ``alpha`` too
        large for the point spacing, or end states on a line.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3:
        raise InputError(f"need at least 3 points of shape (n, 2), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InputError("points must be finite")
    if method == "hull":
        from shapely.geometry import MultiPoint

        region = MultiPoint(pts).convex_hull
    elif method == "alpha":
        if not (np.isfinite(alpha) and alpha >= 0):
            raise InputError(f"alpha = {alpha!r} is invalid: must be a finite number >= 0")
        import alphashape  # slow to import (~0.3 s): only when an alpha shape is asked for

        with warnings.catch_warnings():   # alphashape's own use of numpy.matrix
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            region = _polygons(alphashape.alphashape(pts, float(alpha)))
    else:
        raise InputError(f"boundary = {method!r} is invalid: choose one of "
                         f"{', '.join(BOUNDARIES)}")
    if region.is_empty or region.area <= 0:
        raise InputError(
            f"alpha = {alpha:g} gives an alpha shape without area (every triangle of the end "
            "states is rejected): choose a smaller alpha" if method == "alpha" else
            f"the {pts.shape[0]} end states ({np.unique(pts, axis=0).shape[0]} distinct) span no "
            "area (they lie on a line): sample more trajectories, more steps or more switch "
            "occasions")
    return region


def _polygons(geom: BaseGeometry) -> BaseGeometry:
    """The polygonal part of a geometry (an alpha shape may add lines and points of no area)."""
    import shapely
    from shapely.geometry import MultiPolygon, Polygon

    if isinstance(geom, (Polygon, MultiPolygon)):
        return geom
    parts = [g for g in shapely.get_parts(geom) if isinstance(g, Polygon) and g.area > 0]
    return parts[0] if len(parts) == 1 else MultiPolygon(parts)


@dataclass(frozen=True)
class SetMetrics:
    """Metrics of a set in the (theta, q) plane.

    Attributes
    ----------
    area_rad2_s : float
        Area [rad*rad/s].
    centroid : (float, float)
        Centroid (theta [rad], q [rad/s]).
    theta_min, theta_max : float
        Angle extremes [rad].
    q_min, q_max : float
        Rate extremes [rad/s].
    n_parts : int
        Polygons the region consists of (1 for a hull).
    n_outside : int
        End states outside the region (0 for a hull; an alpha shape may leave some out).
    """

    area_rad2_s: float
    centroid: tuple[float, float]
    theta_min: float
    theta_max: float
    q_min: float
    q_max: float
    n_parts: int = 1
    n_outside: int = 0

    @property
    def area_deg2_s(self) -> float:
        """Area [deg*deg/s]."""
        return self.area_rad2_s * DEG2

    @property
    def warnings(self) -> list[str]:
        """Why the area may not be the set's: a split region or end states left outside."""
        out = []
        if self.n_parts > 1:
            out.append(f"the boundary splits the set into {self.n_parts} polygons: the area "
                       "counts only their union, not the gaps between them")
        if self.n_outside > 0:
            out.append(f"{self.n_outside} sampled end states lie outside the boundary: the "
                       "area underestimates the set (a smaller alpha keeps them in)")
        return out

    def to_dict(self) -> dict:
        """Keys of the `sfe frs` contract (degrees at the edge), with the region checks."""
        return {
            "area_rad2_s": self.area_rad2_s, "area_deg2_s": self.area_deg2_s,
            "theta_min_deg": float(np.degrees(self.theta_min)),
            "theta_max_deg": float(np.degrees(self.theta_max)),
            "q_min_deg_s": float(np.degrees(self.q_min)),
            "q_max_deg_s": float(np.degrees(self.q_max)),
            "centroid_deg": [float(np.degrees(c)) for c in self.centroid],
            "n_parts": self.n_parts, "n_outside": self.n_outside, "warnings": self.warnings,
        }


def metrics(region: BaseGeometry, points: np.ndarray | None = None) -> SetMetrics:
    """Metrics of a region.

    Parameters
    ----------
    region : shapely geometry
        A (Multi)Polygon in (theta [rad], q [rad/s]); with ``points`` it is prepared in place
        (``shapely.prepare``: the same geometry, faster point tests).
    points : array (n, 2), optional
        The end states the region was built from: the extremes come from them (else from the
        region's bounds), and those outside the region are counted.

    Returns
    -------
    SetMetrics
    """
    import shapely

    n_parts = len(getattr(region, "geoms", [region]))
    n_outside = 0
    if points is not None:
        pts = np.asarray(points, dtype=float)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        tol = INSIDE_TOL * float(np.hypot(*(hi - lo)))
        shapely.prepare(region)
        # a point on the region is within tol; only the others need the distance
        off = pts[~shapely.intersects_xy(region, pts[:, 0], pts[:, 1])]
        n_outside = int(np.sum(~shapely.dwithin(region, shapely.points(off), tol)))
    else:
        x0, y0, x1, y1 = region.bounds
        lo, hi = np.array([x0, y0]), np.array([x1, y1])
    c = region.centroid
    return SetMetrics(float(region.area), (float(c.x), float(c.y)),
                      float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]), n_parts, n_outside)


def area_error_pct(estimate: BaseGeometry, reference: BaseGeometry) -> float:
    """``area(A symmetric-difference B) / area(B) * 100`` with B the reference."""
    return float(estimate.symmetric_difference(reference).area / reference.area * 100.0)


def underestimate_pct(estimate: BaseGeometry, reference: BaseGeometry) -> float:
    """Share of the reference missed by the estimate: ``area(B - A) / area(B) * 100``."""
    return float(reference.difference(estimate).area / reference.area * 100.0)


def hausdorff(a: BaseGeometry, b: BaseGeometry, resolution: float = 1e-3) -> float:
    """Hausdorff distance between the boundaries of two regions.

    Both boundaries are segmentized to ``resolution`` times the diagonal of their joint bounding
    box before shapely's discrete (vertex-based) Hausdorff distance, so long hull edges are
    measured along their length.
    """
    import shapely

    x0, y0, x1, y1 = shapely.total_bounds([a, b])      # the union's bounds, without the union
    step = resolution * float(np.hypot(x1 - x0, y1 - y0))
    ba, bb = shapely.segmentize(a.boundary, step), shapely.segmentize(b.boundary, step)
    # the same value as shapely.hausdorff_distance(ba, bb) (vertices of one boundary to the
    # segments of the other, both ways), found with a k-d tree instead of all pairs
    return max(_directed_hausdorff(shapely.get_coordinates(ba), *_segments(bb)),
               _directed_hausdorff(shapely.get_coordinates(bb), *_segments(ba)))


def _segments(line: BaseGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Start and end points (m, 2) of the segments of a (Multi)LineString."""
    parts = [np.asarray(g.coords)[:, :2] for g in getattr(line, "geoms", [line])]
    return (np.concatenate([c[:-1] for c in parts]), np.concatenate([c[1:] for c in parts]))


def _directed_hausdorff(pts: np.ndarray, s0: np.ndarray, s1: np.ndarray, k: int = 8) -> float:
    """``max over pts of min over segments [s0, s1] of the distance`` (exact).

    Each point's distance to its ``k`` segments of nearest midpoint is exact when every other
    midpoint is farther than that distance plus half the longest segment (any nearer segment
    would have its midpoint that close), else an upper bound; only points whose bound exceeds
    the largest exact distance found so far are refined, largest bound first.
    """
    from scipy.spatial import cKDTree

    d = s1 - s0
    half = 0.5 * float(np.max(np.hypot(d[:, 0], d[:, 1])))
    tree = cKDTree(0.5 * (s0 + s1))
    k = min(k, len(s0))

    def dist_to(p: np.ndarray, idx: np.ndarray) -> np.ndarray:
        rel, dd = p[..., None, :] - s0[idx], d[idx]
        n2 = np.einsum("...j,...j->...", dd, dd)
        t = np.clip(np.einsum("...j,...j->...", rel, dd) / np.where(n2 > 0, n2, 1.0), 0, 1)
        return np.linalg.norm(rel - t[..., None] * dd, axis=-1).min(axis=-1)

    dm, idx = tree.query(pts, k=k)
    dm, idx = dm.reshape(len(pts), k), idx.reshape(len(pts), k)
    dist = dist_to(pts, idx)
    sure = (dm[:, -1] > dist + half) | (k == len(s0))
    best = -np.inf
    for i in np.argsort(-dist, kind="stable"):
        if dist[i] <= best:
            break
        if not sure[i]:
            near = np.asarray(tree.query_ball_point(pts[i], dist[i] + half), dtype=int)
            dist[i] = min(dist[i], float(dist_to(pts[i], near)))
        best = max(best, float(dist[i]))
    return best


def hausdorff_normalized(estimate: BaseGeometry, reference: BaseGeometry) -> float:
    """Hausdorff distance divided by the reference area (the thesis' normalization)."""
    return hausdorff(estimate, reference) / float(reference.area)


def compare_sets(estimate: BaseGeometry, reference: BaseGeometry) -> dict:
    """Metrics of an estimated set against a reference set (both shapely regions, same units).

    Parameters
    ----------
    estimate, reference : shapely (Multi)Polygon
        For the pitch axis in (theta [rad], q [rad/s]); the reference must have an area.

    Returns
    -------
    dict
        ``area``, ``area_true`` (state units squared, rad*rad/s on the pitch axis);
        ``area_error_pct`` (:func:`area_error_pct`), ``underestimate_pct``
        (:func:`underestimate_pct`), ``overestimate_pct`` (the estimate outside the reference,
        ``area(A - B) / area(B) * 100``, so under + over = area error); ``hausdorff``
        (:func:`hausdorff`) and ``hausdorff_normalized`` (:func:`hausdorff_normalized`), both
        ``None`` for an empty estimate.

    Raises
    ------
    InputError
        If the reference has no area.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> m = compare_sets(box(0.0, 0.0, 1.0, 1.0), box(0.0, 0.0, 2.0, 1.0))
    >>> m["area_error_pct"], m["underestimate_pct"], m["overestimate_pct"], m["hausdorff"]
    (50.0, 50.0, 0.0, 1.0)
    """
    if reference.is_empty or not reference.area > 0:
        raise InputError("the reference set has no area: nothing to compare against")
    empty = estimate.is_empty or not estimate.area > 0
    return {"area": float(estimate.area), "area_true": float(reference.area),
            "area_error_pct": area_error_pct(estimate, reference),
            "underestimate_pct": underestimate_pct(estimate, reference),
            "overestimate_pct": float(estimate.difference(reference).area / reference.area
                                      * 100.0),
            "hausdorff": None if empty else hausdorff(estimate, reference),
            "hausdorff_normalized": None if empty else hausdorff_normalized(estimate, reference)}
