"""Convex sets as support functions in scaled coordinates ``(theta / THETA_REF, q / Q_REF)``:
the support of a point set at ``K`` unit directions, the polygon of a support function, and
membership, blending and support of such polygons (science §9)."""

from __future__ import annotations

import numpy as np

__all__ = ["THETA_REF", "Q_REF", "directions", "support_function", "vertices", "inside_convex",
           "support_of", "frame", "polygon_of", "support_excess", "SUPPORT_EXCESS_TOL"]

#: scale of the coordinates the support function and distances are measured in [rad, rad/s]
THETA_REF, Q_REF = 1.0, 10.0


def directions(K: int) -> np.ndarray:
    """``K`` unit directions (K, 2), angles ``2 pi k / K``, in scaled coordinates."""
    phi = 2 * np.pi * np.arange(K) / K
    return np.column_stack([np.cos(phi), np.sin(phi)])


def support_function(theta: np.ndarray, q: np.ndarray, K: int) -> np.ndarray:
    """Support function (K,) of the points' convex hull in scaled coordinates."""
    x = np.column_stack([np.asarray(theta) / THETA_REF, np.asarray(q) / Q_REF])
    return (x @ directions(K).T).max(axis=0)


def vertices(h: np.ndarray) -> np.ndarray:
    """Vertices (K, 2) of ``{x : d_k . x <= h_k}`` in scaled coordinates, counter-clockwise:
    the intersections of neighbouring supporting lines (lines that support no edge give
    repeated vertices, which the tests below tolerate)."""
    d = directions(h.size)
    d2, h2 = np.roll(d, -1, axis=0), np.roll(h, -1)
    det = d[:, 0] * d2[:, 1] - d[:, 1] * d2[:, 0]
    return np.column_stack([(h * d2[:, 1] - h2 * d[:, 1]) / det,
                            (d[:, 0] * h2 - d2[:, 0] * h) / det])


def inside_convex(v: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Whether points lie in the convex polygon of counter-clockwise vertices ``v`` (boundary
    included): the wedge of each point about the centroid by binary search, then one edge
    test, ``O(n log K)``."""
    c = v.mean(axis=0)
    ang = np.arctan2(v[:, 1] - c[1], v[:, 0] - c[0])
    start = int(np.argmin(ang))
    v, ang = np.roll(v, -start, axis=0), np.roll(ang, -start)
    ang = np.maximum.accumulate(ang)                     # repeated vertices: non-decreasing
    x, y = np.broadcast_arrays(x, y)
    px, py = x.ravel() - c[0], y.ravel() - c[1]
    i = np.searchsorted(ang, np.arctan2(py, px), side="right") - 1
    i = np.where(i < 0, v.shape[0] - 1, i)              # before the first vertex: last wedge
    a, b = v[i] - c, v[(i + 1) % v.shape[0]] - c
    cross = (b[:, 0] - a[:, 0]) * (py - a[:, 1]) - (b[:, 1] - a[:, 1]) * (px - a[:, 0])
    scale = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]) * np.hypot(*(v.max(0) - v.min(0)))
    return (cross >= -1e-12 * scale).reshape(x.shape)


def support_of(v: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Support function at directions ``d`` (K, 2) of the hull of points ``v`` (n, 2)."""
    return (v @ d.T).max(axis=0)


def frame(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and extent (2,) of a set from its support function at the axis directions
    (``K`` divisible by 4: directions 0, pi/2, pi, 3 pi/2 are among them)."""
    K = h.size
    hi = np.array([h[0], h[K // 4]])
    lo = -np.array([h[K // 2], h[3 * K // 4]])
    return 0.5 * (hi + lo), np.maximum(hi - lo, 1e-12)


def polygon_of(h: np.ndarray):
    """The convex polygon ``{x : d_k . x <= h_k}`` in (theta [rad], q [rad/s]): an outer
    approximation of the set, exact at the ``K`` directions."""
    from shapely.geometry import Polygon

    v = vertices(h)
    return Polygon(np.column_stack([v[:, 0] * THETA_REF, v[:, 1] * Q_REF])).convex_hull


#: largest accepted excess of the K-direction support polygon over the FRS hull (relative area,
#: at any node and window): at the default K = 180 the thinnest default set (T_F = 0.02 s)
#: is at most +10 %, T_F >= 0.05 s at most +1.5 % (docs/envelope.md)
SUPPORT_EXCESS_TOL = 0.15


def support_excess(support: np.ndarray, area: np.ndarray) -> np.ndarray:
    """Relative area by which the support polygons exceed the hulls they were taken from.

    Parameters
    ----------
    support : (..., K) support functions in scaled coordinates
    area : (...) the hulls' areas [rad^2/s]

    Returns ``polygon_of(h).area / area - 1``, shape ``area.shape`` (NaN where not computed).
    """
    h = np.asarray(support, float).reshape(-1, np.shape(support)[-1])
    a = np.asarray(area, float).ravel()
    out = np.full(a.shape, np.nan)
    for i in np.flatnonzero(np.isfinite(a) & (a > 0) & np.isfinite(h).all(axis=1)):
        out[i] = polygon_of(h[i]).area / a[i] - 1.0
    return out.reshape(np.shape(area))
