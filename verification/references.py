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
