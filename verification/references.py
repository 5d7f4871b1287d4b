"""Closed-form references of the double integrator ``x1' = x2, x2' = u``, ``u in [u_lo, u_hi]``.

Units are SI throughout: for the pitch axis ``x1`` is an angle [rad], ``x2`` a rate [rad/s],
``u`` an acceleration [rad/s^2], times in [s] and areas in [rad^2/s]; the unit double integrator
(``u in [-1, 1]``) is the default. Sets at a horizon ``T`` are returned as shapely polygons (from
the exact boundary ``{t = T}`` of :mod:`ocp.double_integrator`) and, for grids, as boolean masks
(from the exact time functions). Every set can be clipped to a rectangular ``domain``
``((x1_lo, x1_hi), (x2_lo, x2_hi))``, e.g. the window of a grid it is compared with.
"""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import Polygon, box
from shapely.geometry.base import BaseGeometry

from ocp.double_integrator import brs_boundary, frs_boundary, time_to_origin
from sysid.errors import InputError

__all__ = ["Domain", "box_entry_time", "disk_min_time", "brs_polygon", "frs_polygon",
           "brs_mask", "misclassified", "disk_reachable_set"]

#: a rectangle ``((x1_lo, x1_hi), (x2_lo, x2_hi))`` in state units (SI)
Domain = tuple[tuple[float, float], tuple[float, float]]


def _clip(geom: BaseGeometry, domain: Domain | None) -> BaseGeometry:
    """``geom`` intersected with the rectangle ``domain`` (unchanged if None)."""
    if domain is None:
        return geom
    try:
        (x1_lo, x1_hi), (x2_lo, x2_hi) = ((float(a), float(b)) for a, b in domain)
    except (TypeError, ValueError):
        raise InputError(f"domain {domain!r} is invalid: give ((x1_lo, x1_hi), "
                         "(x2_lo, x2_hi))") from None
    if not all(math.isfinite(v) for v in (x1_lo, x1_hi, x2_lo, x2_hi)) or not (
            x1_lo < x1_hi and x2_lo < x2_hi):
        raise InputError(f"domain {domain!r} is invalid: bounds must be finite with lo < hi")
    return geom.intersection(box(x1_lo, x2_lo, x1_hi, x2_hi))


def brs_polygon(T: float, u_lo: float = -1.0, u_hi: float = 1.0, n: int = 4000,
                domain: Domain | None = None) -> BaseGeometry:
    """Backward reachable set ``BRS(T) = {x : t_B(x) <= T}`` of the origin as a polygon.

    Parameters
    ----------
    T : float
        Horizon [s], > 0.
    u_lo, u_hi : float
        Input bounds [rad/s^2], ``u_lo < 0 < u_hi``.
    n : int
        Vertices per boundary arc (the polygon has ``2 n``).
    domain : ((float, float), (float, float)), optional
        Clip the set to ``x1 in [x1_lo, x1_hi]`` [rad], ``x2 in [x2_lo, x2_hi]`` [rad/s].

    Returns
    -------
    shapely geometry
        The (clipped) set; its area is in [rad^2/s].

    Examples
    --------
    The unit double integrator's BRS has area ``2 T^3 / 3`` and reaches ``x2 = +-T``:

    >>> round(brs_polygon(1.0).area, 6), brs_polygon(1.0).bounds
    (0.666667, (-0.5, -1.0, 0.5, 1.0))
    >>> round(brs_polygon(1.0, domain=((-1.0, 1.0), (-0.5, 0.5))).area, 6)
    0.458333
    """
    return _clip(Polygon(brs_boundary(T, u_lo, u_hi, n)), domain)


def frs_polygon(T: float, u_lo: float = -1.0, u_hi: float = 1.0, n: int = 4000,
                domain: Domain | None = None) -> BaseGeometry:
    """Forward reachable set ``FRS(T) = {x : t_F(x) <= T}`` from the origin as a polygon.

    Parameters and units as :func:`brs_polygon`. The FRS is the BRS mirrored in ``x2``
    (time reversal), so it has the same area.

    Examples
    --------
    The set is symmetric under ``x -> -x`` for symmetric bounds, so ``x1 >= 0`` holds half:

    >>> round(frs_polygon(2.0).area, 5), round(frs_polygon(2.0, domain=((0, 9), (-9, 9))).area, 5)
    (5.33333, 2.66667)
    """
    return _clip(Polygon(frs_boundary(T, u_lo, u_hi, n)), domain)


def brs_mask(x1: np.ndarray, x2: np.ndarray, T: float, u_lo: float = -1.0,
             u_hi: float = 1.0) -> np.ndarray:
    """Boolean mask of ``t_B(x) <= T`` on points ``x1`` [rad], ``x2`` [rad/s] (matching shapes).

    Examples
    --------
    >>> brs_mask(np.array([0.0, 0.2, 0.3]), np.zeros(3), 1.0).tolist()  # t_B = 2 sqrt(x1)
    [True, True, False]
    """
    return time_to_origin(x1, x2, u_lo, u_hi)[0] <= T


def misclassified(estimate: np.ndarray, reference: np.ndarray) -> tuple[int, int, float]:
    """Grid misclassification of a boolean ``estimate`` against ``reference`` (same shape).

    Returns
    -------
    (int, int, float)
        Number of points that differ, number of points, and that share in percent.

    Examples
    --------
    >>> misclassified(np.array([True, False]), np.array([True, True]))
    (1, 2, 50.0)
    """
    wrong = int(np.sum(np.asarray(estimate) != np.asarray(reference)))
    total = int(np.asarray(reference).size)
    return wrong, total, 100.0 * wrong / total


def disk_reachable_set(set_: str, T: float, r: float, u_lo: float = -1.0, u_hi: float = 1.0,
                       n: int = 1000, n_s: int = 64,
                       domain: Domain | None = None) -> BaseGeometry:
    """Exact BRS or FRS tube of the disk ``|x| <= r`` at horizon ``T`` (shapely geometry).

    The BRS of the disk is the union over ``s in [0, T]`` of the origin's BRS(s) grown by the
    disk and sheared by the drift, ``x1 -> x1 - s x2``; the FRS is its mirror image in ``x2``.

    Parameters
    ----------
    set_ : {"brs", "frs"}
        Backward (states that can reach the disk within ``T``) or forward (reachable from it).
    T : float
        Horizon [s], > 0.
    r : float
        Disk radius (state units, SI), >= 0 (0: the origin's closed-form set).
    u_lo, u_hi : float
        Input bounds [rad/s^2].
    n : int
        Points per closed-form boundary arc.
    n_s : int
        Samples of ``s in (0, T]`` in the tube union (the union is exact at the samples, an
        inner approximation between them).
    domain : ((float, float), (float, float)), optional
        Clip the set to this rectangle (see :func:`brs_polygon`).

    Examples
    --------
    A disk of radius 0 gives the origin's set; a radius adds area:

    >>> round(disk_reachable_set("brs", 1.0, 0.0).area, 4)
    0.6667
    >>> 0.6667 < disk_reachable_set("frs", 1.0, 0.1, n=200, n_s=16).area < 1.2
    True
    """
    import shapely
    from shapely import affinity
    from shapely.geometry import Point

    if set_ not in ("brs", "frs"):
        raise InputError(f"set {set_!r} is invalid: choose brs or frs")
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
    return _clip(geom, domain)


def box_entry_time(x1: np.ndarray, x2: np.ndarray, half: float, u_lo: float = -1.0,
                   u_hi: float = 1.0, n: int = 64) -> np.ndarray:
    """First time the double integrator's time-optimal trajectory to the origin enters the box
    ``|x1| < half, |x2| < half`` [s] (0 for a start inside it).

    The reference of a law whose return counts at that box: the optimal path may pass through
    the box before its end (a start at ``(0, -0.1)`` crosses it after 0.09 s and reaches the
    origin after 0.24 s). On each arc the rate is linear, so the span with ``|x2| < half`` is
    an interval, searched at ``n`` points for ``|x1| < half`` (to ``2 half / (n |u|)``).
    It is :func:`ocp.solution.box_entry_time` (one solution at a time, by sampling and
    bisection) in closed form and vectorized over a grid, for the double integrator only.

    >>> round(float(box_entry_time(np.array(0.0), np.array(-0.1), 0.01)), 3)
    0.09
    """
    from ocp.double_integrator import time_to_origin

    x1, x2 = np.broadcast_arrays(np.asarray(x1, float), np.asarray(x2, float))
    t, t1, u1 = time_to_origin(x1, x2, u_lo, u_hi)
    u2 = np.where(u1 == u_lo, u_hi, u_lo)
    p_sw = x1 + x2 * t1 + 0.5 * u1 * t1**2          # the state at the switch
    v_sw = x2 + u1 * t1
    out = np.where((np.abs(x1) < half) & (np.abs(x2) < half), 0.0, t)
    frac = np.linspace(0.0, 1.0, n)
    for p0, v0, u, t0, length in ((x1, x2, u1, 0.0, t1), (p_sw, v_sw, u2, t1, t - t1)):
        # |v0 + u s| < half for s in [a, b] (u != 0)
        a = np.clip(np.minimum((-half - v0) / u, (half - v0) / u), 0.0, length)
        b = np.clip(np.maximum((-half - v0) / u, (half - v0) / u), 0.0, length)
        s = a[..., None] + (b - a)[..., None] * frac
        inside = (np.abs(p0[..., None] + v0[..., None] * s + 0.5 * u[..., None] * s**2) < half)
        inside &= (b > a)[..., None] & (np.abs(v0[..., None] + u[..., None] * s) < half)
        first = np.where(inside.any(axis=-1), np.take_along_axis(
            s, np.argmax(inside, axis=-1)[..., None], axis=-1)[..., 0] + t0, np.inf)
        out = np.minimum(out, first)
    return out


def disk_min_time(x1: np.ndarray, x2: np.ndarray, r: float, t_max: float, ds: float = 0.01,
                  u_lo: float = -1.0, u_hi: float = 1.0) -> np.ndarray:
    """Minimum time from ``(x1, x2)`` into the disk ``|x| <= r`` [s], to ``ds`` (inf beyond
    ``t_max``): the first ``s`` on a grid of step ``ds`` at which the state lies in the disk's
    BRS(s) of :func:`disk_reachable_set`, i.e. within ``r`` of the origin's mirrored FRS(s)
    after undoing the drift's shear (``x1 + s x2``).

    >>> t = disk_min_time(np.array([1.0]), np.array([0.0]), 0.0, 3.0, ds=0.001)
    >>> abs(float(t[0]) - 2.0) <= 0.001                 # 2 sqrt(x1) for the origin itself
    True
    """
    import shapely

    x1, x2 = np.broadcast_arrays(np.asarray(x1, float), np.asarray(x2, float))
    out = np.where(np.hypot(x1, x2) <= r, 0.0, np.inf)
    for s in np.arange(ds, t_max + 0.5 * ds, ds):
        todo = ~np.isfinite(out)
        if not todo.any():
            break
        poly = Polygon(-frs_boundary(float(s), u_lo, u_hi, 200))
        shapely.prepare(poly)               # one polygon against many points: 15-50x faster
        pts = shapely.points(x1[todo] + s * x2[todo], x2[todo])
        hit = shapely.dwithin(poly, pts, r) if r > 0 else shapely.covers(poly, pts)
        idx = np.flatnonzero(todo)[hit]
        out.flat[idx] = s
    return out
