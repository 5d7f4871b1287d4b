"""Compiled (numba) kernel of the exact lumped minimum-time solver, one state at a time.

It runs the algorithm of :mod:`ocp.lumped_numpy` (the ``backend="numpy"`` path) operation for
operation: the same ``T`` grid, the same Illinois refinement with its per-bracket stop, the
same window widening and wrap search, and the smallest feasible root of both patterns. Two
shortcuts change no result: the grid of a pattern is scanned upwards and stops at the first
feasible root (the roots come in increasing order), and the second pattern stops where its
grid passes the first pattern's time (a tie keeps the first, as in the numpy path).

The two backends can still differ in the last bits: numpy's ``exp``, ``expm1`` and ``log``
use SIMD code where the CPU has it (AVX-512), numba calls the C library. Units as in
:func:`ocp.min_time`: rad, rad/s, rad/s^2, s.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["min_time_one", "solve_lag_states", "time_to_origin_one"]

_OPTS = {"cache": True, "error_model": "numpy", "nogil": True}


@njit(**_OPTS)
def _sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x                                  # 0.0 (or NaN), as np.sign


@njit(**_OPTS)
def time_to_origin_one(x1, x2, u_lo, u_hi):
    """The double integrator's minimum time [s], first arc [s] and first command of one state
    (``ocp.double_integrator.time_to_origin``)."""
    stop = u_hi if x2 < 0 else -u_lo
    s = x1 - (-x2 * abs(x2) / (2.0 * stop))
    k = u_hi * -u_lo / (u_hi - u_lo)
    if s >= 0:
        xm = -math.sqrt(2 * k * max(x1 - x2**2 / (2 * u_lo), 0.0))
        t1 = (xm - x2) / u_lo
        return t1 + xm / -u_hi, max(t1, 0.0), u_lo
    xm = math.sqrt(2 * k * max(-(x1 - x2**2 / (2 * u_hi)), 0.0))
    t1 = (xm - x2) / u_hi
    return t1 + xm / -u_lo, max(t1, 0.0), u_hi


@njit(**_OPTS)
def _terms(T, y0, p0, a0, uA, uB, tau):
    """F(T) and the arcs t1, t2, t3 of pattern (uA, uB, uA)
    (``ocp.lumped_numpy._pattern_terms``)."""
    delta = uA - uB
    t2 = (p0 + uA * T) / delta
    num = uA + (a0 - uA) * math.exp(-T / tau)
    den = delta * -math.expm1(-t2 / tau)
    x = num / den
    r3 = -tau * math.log(x) if x > 0 else math.nan
    r2 = r3 + t2
    f = y0 + p0 * T + 0.5 * uA * T**2 - 0.5 * delta * (r2**2 - r3**2)
    return f, T - r2, t2, r3


@njit(**_OPTS)
def _illinois(lo, hi, flo, fhi, y0, p0, a0, uA, uB, tau, iters, xtol):
    """One bracket of ``ocp.lumped_numpy._illinois``."""
    side = 0
    for _ in range(iters):
        x = hi - fhi * (hi - lo) / (fhi - flo)
        if not math.isfinite(x) or x <= min(lo, hi) or x >= max(lo, hi):
            x = 0.5 * (lo + hi)
        fx = _terms(x, y0, p0, a0, uA, uB, tau)[0]
        if not math.isfinite(fx):
            fx = flo
        if _sign(fx) == _sign(flo):
            lo, flo = x, fx
            if side == 1:
                fhi = 0.5 * fhi
            side = 1
        else:
            hi, fhi = x, fx
            if side == -1:
                flo = 0.5 * flo
            side = -1
        if abs(hi - lo) <= xtol * max(1.0, abs(hi)):
            break
    return hi if abs(fhi) < abs(flo) else lo


@njit(**_OPTS)
def _feasible(root, t_lo, y0, p0, a0, uA, uB, tau, arc_tol, out):
    """Write ``(T, t1, t2, t3)`` of a candidate root into ``out``; True if its arcs are >= 0."""
    root = max(root, t_lo)
    _, t1, t2, t3 = _terms(root, y0, p0, a0, uA, uB, tau)
    if t1 >= -arc_tol and t2 >= -arc_tol and t3 >= -arc_tol:
        out[0], out[1], out[2], out[3] = root, max(t1, 0.0), max(t2, 0.0), max(t3, 0.0)
        return True
    return False


@njit(**_OPTS)
def _pattern(y0, p0, a0, uA, uB, tau, t_lo, span, g, cap, tols, out):
    """Smallest feasible root of one pattern below ``cap`` into ``out``; False if none."""
    arc_tol, iters, xtol = tols[0], int(tols[1]), tols[2]
    half_u = 0.5 * abs(uA)
    t_prev = t_lo + span * g[0]
    f_prev = _terms(t_prev, y0, p0, a0, uA, uB, tau)[0]
    scale = abs(y0) + abs(p0) * t_prev + half_u * t_prev**2
    if abs(f_prev) <= 1e-12 * scale and _feasible(t_prev, t_lo, y0, p0, a0, uA, uB, tau,
                                                  arc_tol, out):
        return out[0] < cap
    for j in range(1, g.size):
        if max(t_prev, t_lo) >= cap:
            return False
        t = t_lo + span * g[j]
        f = _terms(t, y0, p0, a0, uA, uB, tau)[0]
        if math.isfinite(f_prev) and math.isfinite(f) and _sign(f_prev) != _sign(f):
            root = _illinois(t_prev, t, f_prev, f, y0, p0, a0, uA, uB, tau, iters, xtol)
            if _feasible(root, t_lo, y0, p0, a0, uA, uB, tau, arc_tol, out):
                return out[0] < cap
        scale = abs(y0) + abs(p0) * t + half_u * t**2
        if abs(f) <= 1e-12 * scale and _feasible(t, t_lo, y0, p0, a0, uA, uB, tau,
                                                 arc_tol, out):
            return out[0] < cap
        t_prev, f_prev = t, f
    return False


@njit(**_OPTS)
def _solve_one(theta, q, a, u_lo, u_hi, tau, g, tols, best, work):
    """Exact time of one state to ``theta = 0`` (``ocp.lumped_numpy._solve_lag``) into ``best``
    ``(T, t1, t2, t3, uA)``; T is NaN if no root was found."""
    y0, p0 = theta + tau * q, q + tau * a
    t_lo = time_to_origin_one(y0, p0, u_lo, u_hi)[0]
    span = 4.0 * tau + 0.5 * t_lo
    best[0] = math.nan
    for _ in range(6):                        # widen the window where nothing was found
        for uA, uB in ((u_hi, u_lo), (u_lo, u_hi)):
            cap = best[0] if math.isfinite(best[0]) else math.inf
            if _pattern(y0, p0, a, uA, uB, tau, t_lo, span, g, cap, tols, work):
                best[:4] = work
                best[4] = uA
        if math.isfinite(best[0]):
            return
        span *= 4.0


@njit(**_OPTS)
def _keep(best, u_lo, u_hi, res):
    """Copy a pattern solution ``best = (T, t1, t2, t3, uA)`` into ``res[:7]``."""
    res[0], res[1], res[2], res[3] = best[0], best[1], best[2], best[3]
    res[4] = res[6] = best[4]
    res[5] = u_lo if best[4] == u_hi else u_hi


@njit(**_OPTS)
def min_time_one(base, q, a, k0, wraps, u_lo, u_hi, tau, g, tols, best, work, res):
    """Exact minimum time of one lumped state with the wrap search of :func:`ocp.min_time`.

    ``base`` is the angle minus its base wrap ``2 pi k0`` [rad], ``q`` [rad/s], ``a``
    [rad/s^2]; ``best`` (5,) and ``work`` (4,) are scratch. Writes ``res`` (8,) =
    ``(time [s], t1, t2, t3 [s], u1, u2, u3 [rad/s^2], wrap k)``; the time is NaN if no root
    was found, and 0 with zero arcs at hover. Returns the time.
    """
    res[:] = 0.0
    res[0] = math.nan
    res[7] = k0
    if base == 0.0 and q == 0.0 and a == 0.0:
        res[0] = 0.0
        return 0.0
    _solve_one(base, q, a, u_lo, u_hi, tau, g, tols, best, work)
    if math.isfinite(best[0]):
        _keep(best, u_lo, u_hi, res)
    for j in range(1, 2 * wraps + 1):
        k = (j + 1) // 2 if j % 2 else -(j // 2)
        th = base - 2 * np.pi * k
        bound = time_to_origin_one(th + tau * q, q + tau * a, u_lo, u_hi)[0]
        if bound >= res[0]:                   # the (y, p) time bounds the lagged time below
            continue
        _solve_one(th, q, a, u_lo, u_hi, tau, g, tols, best, work)
        if best[0] < res[0]:
            _keep(best, u_lo, u_hi, res)
            res[7] = k0 + k
    return res[0]


@njit(**_OPTS)
def solve_lag_states(base, q, a, k0, wraps, u_lo, u_hi, tau, g, tols):
    """:func:`min_time_one` for many states (n,) each; returns time (n,) [s], arc_u (n, 3)
    [rad/s^2], arc_t (n, 3) [s] and wrap (n,) (float ``k``). ``g`` (m,) is the relative grid
    of ``T`` per window, ``tols`` the arc tolerance [s], Illinois iterations and tolerance."""
    n = base.size
    time = np.empty(n)
    arc_u = np.empty((n, 3))
    arc_t = np.empty((n, 3))
    kk = np.empty(n)
    best, work, res = np.empty(5), np.empty(4), np.empty(8)
    for i in range(n):
        time[i] = min_time_one(base[i], q[i], a[i], k0[i], wraps, u_lo, u_hi, tau, g, tols,
                               best, work, res)
        arc_t[i] = res[1:4]
        arc_u[i] = res[4:7]
        kk[i] = res[7]
    return time, arc_u, arc_t, kk
