"""Set geometry: boundaries of point clouds and set metrics (SPEC §2).

Sets live in the (theta, q) plane in SI units (rad, rad/s); areas are rad*rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPoint, Polygon
from shapely.geometry.base import BaseGeometry

BOUNDARIES = ("hull", "alpha")
#: rad -> deg for areas in the (theta, q) plane
DEG2 = (180.0 / np.pi) ** 2


def boundary(points: np.ndarray, method: str = "hull", alpha: float = 0.001) -> BaseGeometry:
    """Boundary region of end states.

    Parameters
    ----------
    points : array, shape (n, 2)
        End states (theta [rad], q [rad/s]), n >= 3.
    method : {"hull", "alpha"}
        Convex hull (shapely), or an alpha shape (``alphashape`` package).
    alpha : float
        Alpha parameter (>= 0, in the units of ``points``; the thesis used 0.001 in rad units,
        which is nearly the convex hull). Only for ``method="alpha"``.

    Returns
    -------
    shapely Polygon (or MultiPolygon for a strongly concave alpha shape)
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3:
        raise ValueError(f"need at least 3 points of shape (n, 2), got {pts.shape}")
    if method == "hull":
        return MultiPoint(pts).convex_hull
    if method == "alpha":
        if not alpha >= 0:
            raise ValueError(f"alpha = {alpha!r} is invalid: must be >= 0")
        import alphashape

        return alphashape.alphashape(pts, float(alpha))
    raise ValueError(f"boundary = {method!r} is invalid: choose one of {', '.join(BOUNDARIES)}")


def polygon(vertices: np.ndarray) -> Polygon:
    """Polygon from vertices (n, 2)."""
    return Polygon(np.asarray(vertices, dtype=float))


@dataclass(frozen=True)
class SetMetrics:
    """Area [rad*rad/s and deg*deg/s], centroid and extremes [rad, rad/s] of a set."""

    area_rad2_s: float
    centroid: tuple[float, float]
    theta_min: float
    theta_max: float
    q_min: float
    q_max: float

    @property
    def area_deg2_s(self) -> float:
        return self.area_rad2_s * DEG2

    def to_dict(self) -> dict:
        """Keys of the `sfe frs` contract (degrees at the edge)."""
        return {
            "area_rad2_s": self.area_rad2_s, "area_deg2_s": self.area_deg2_s,
            "theta_min_deg": float(np.degrees(self.theta_min)),
            "theta_max_deg": float(np.degrees(self.theta_max)),
            "q_min_deg_s": float(np.degrees(self.q_min)),
            "q_max_deg_s": float(np.degrees(self.q_max)),
            "centroid_deg": [float(np.degrees(c)) for c in self.centroid],
        }


def metrics(region: BaseGeometry, points: np.ndarray | None = None) -> SetMetrics:
    """Metrics of a region; extremes from ``points`` when given (else from the region)."""
    if points is not None:
        pts = np.asarray(points, dtype=float)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    else:
        x0, y0, x1, y1 = region.bounds
        lo, hi = np.array([x0, y0]), np.array([x1, y1])
    c = region.centroid
    return SetMetrics(float(region.area), (float(c.x), float(c.y)),
                      float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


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
    x0, y0, x1, y1 = a.union(b).bounds
    step = resolution * float(np.hypot(x1 - x0, y1 - y0))
    ba, bb = shapely.segmentize(a.boundary, step), shapely.segmentize(b.boundary, step)
    return float(shapely.hausdorff_distance(ba, bb))


def hausdorff_normalized(estimate: BaseGeometry, reference: BaseGeometry) -> float:
    """Hausdorff distance divided by the reference area (the thesis' normalization)."""
    return hausdorff(estimate, reference) / float(reference.area)
