"""Closed-form references of the double integrator with bounds [u_lo, u_hi] (SPEC 1.1).

Sets at a horizon ``T`` as shapely polygons (from the exact boundary ``{t = T}``) and as grid
masks (from the exact time functions). The time functions are those of
:mod:`ocp.double_integrator`.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import Polygon

from ocp.double_integrator import brs_boundary, frs_boundary, time_from_origin, time_to_origin


def brs_polygon(T: float, u_lo: float = -1.0, u_hi: float = 1.0, n: int = 4000) -> Polygon:
    """``BRS(T) = {t_B <= T}`` of the origin as a polygon with ``2 n`` vertices."""
    return Polygon(brs_boundary(T, u_lo, u_hi, n))


def frs_polygon(T: float, u_lo: float = -1.0, u_hi: float = 1.0, n: int = 4000) -> Polygon:
    """``FRS(T) = {t_F <= T}`` from the origin as a polygon with ``2 n`` vertices."""
    return Polygon(frs_boundary(T, u_lo, u_hi, n))


def brs_mask(x1: np.ndarray, x2: np.ndarray, T: float, u_lo: float = -1.0,
             u_hi: float = 1.0) -> np.ndarray:
    """Boolean mask of ``t_B(x) <= T`` on points ``x1, x2`` (any matching shapes)."""
    return time_to_origin(x1, x2, u_lo, u_hi)[0] <= T


def frs_mask(x1: np.ndarray, x2: np.ndarray, T: float, u_lo: float = -1.0,
             u_hi: float = 1.0) -> np.ndarray:
    """Boolean mask of ``t_F(x) <= T``."""
    return time_from_origin(x1, x2, u_lo, u_hi) <= T


def misclassified(estimate: np.ndarray, reference: np.ndarray) -> tuple[int, int, float]:
    """Grid misclassification: (number wrong, number of points, percent wrong)."""
    wrong = int(np.sum(np.asarray(estimate) != np.asarray(reference)))
    total = int(np.asarray(reference).size)
    return wrong, total, 100.0 * wrong / total


def disk_reachable_set(set_: str, T: float, r: float, u_lo: float = -1.0, u_hi: float = 1.0,
                  n: int = 1000, n_s: int = 64):
    """Exact BRS/FRS tube of the disk ``|x| <= r`` at horizon ``T`` (shapely geometry).

    Parameters
    ----------
    set_ : {"brs", "frs"}
    T : float
        Horizon [s].
    r : float
        Disk radius (state units), >= 0 (0: the origin's closed-form set).
    u_lo, u_hi : float
        Input bounds.
    n : int
        Points per closed-form boundary arc.
    n_s : int
        Samples of ``s in (0, T]`` in the tube union.
    """
    import shapely
    from shapely import affinity
    from shapely.geometry import Point

    if r <= 0:
        geom = brs_polygon(T, u_lo, u_hi, n)
    else:
        parts = [Point(0.0, 0.0).buffer(r, quad_segs=64)]
        for s in np.linspace(0.0, T, n_s + 1)[1:]:
            neg_frs = Polygon(-frs_boundary(float(s), u_lo, u_hi, n))
            parts.append(affinity.affine_transform(neg_frs.buffer(r, quad_segs=64),
                                                   [1.0, -float(s), 0.0, 1.0, 0.0, 0.0]))
        geom = shapely.union_all(parts)
    if set_ == "frs":
        geom = affinity.scale(geom, 1.0, -1.0, origin=(0.0, 0.0))
    return geom
