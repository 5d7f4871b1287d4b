"""Compiled (numba) kernel of the exact lumped minimum-time solver, one state at a time.

It solves the problem of :mod:`ocp.lumped_numpy` (the ``backend="numpy"`` path, the
reference) with the same lower bound, window and wrap search, but with far fewer evaluations
of ``F``. A state has one feasible root over both patterns (see :func:`_window_root`), so
the kernel solves first the pattern that starts as the double integrator of ``(y, p)`` does
(95 % of random states), brackets its root by the window's two ends and refines it by a
safeguarded Newton step with the analytic ``dF/dT``; it stops at the first feasible root.
Where an end of the window is undefined or vanishes, or the root is infeasible, it falls
back to the reference's upward grid scan with Illinois refinement (:func:`_pattern`). A wrap
is solved only below the best time so far, and only where a lower bound
(:func:`lower_bound`) does not already exclude it.

The two backends agree to about 1e-13 s, not to the bit: Newton and Illinois stop at
different points within the tolerance, and numpy's ``exp``, ``expm1`` and ``log`` use SIMD
code where the CPU has it (AVX-512) where numba calls the C library. Units as in
:func:`ocp.min_time`: rad, rad/s, rad/s^2, s.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["lower_bound", "min_time_one", "solve_lag_states", "time_to_origin_one", "wrap_of"]

_OPTS = {"cache": True, "error_model": "numpy", "nogil": True}
#: an arc shorter than this [s] makes the two patterns nearly the same control: both are solved
_DEGENERATE = 1e-6
#: the factor by which Newton's last step is taken to overestimate the quadratic error model
_SAFETY = 1e3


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
def lower_bound(theta, q, a, u_lo, u_hi, tau):
    """A lower bound [s] of the lagged minimum time: the double-integrator time of
    ``(y, p)``, which ``u`` drives, and, where ``a`` is within the command range (so stays
    there), that of ``(theta, q)``, which ``a`` drives."""
    bound = time_to_origin_one(theta + tau * q, q + tau * a, u_lo, u_hi)[0]
    if u_lo <= a <= u_hi:
        bound = max(bound, time_to_origin_one(theta, q, u_lo, u_hi)[0])
    return bound


@njit(**_OPTS)
def _vanishes(f, T, y0, p0, half_u):
    """``F(T)`` is zero to rounding: within 1e-12 of the size of its terms."""
    return abs(f) <= 1e-12 * (abs(y0) + abs(p0) * T + half_u * T**2)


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
def _value_slope(T, y0, p0, a0, uA, uB, tau):
    """F(T), dF/dT, the arcs t1, t2, t3 of pattern (uA, uB, uA) (as :func:`_terms`) and
    dt3/dT."""
    delta = uA - uB
    t2 = (p0 + uA * T) / delta
    e_T = math.exp(-T / tau)
    num = uA + (a0 - uA) * e_T
    em = math.expm1(-t2 / tau)
    den = delta * -em
    x = num / den
    if not x > 0:
        return math.nan, math.nan, math.nan, t2, math.nan, math.nan
    r3 = -tau * math.log(x)
    r2 = r3 + t2
    f = y0 + p0 * T + 0.5 * uA * T**2 - 0.5 * delta * (r2**2 - r3**2)
    dr3 = (a0 - uA) * e_T / num + uA * (1.0 + em) / den
    return f, -uB * t2 - uA * r3 - delta * t2 * dr3, T - r2, t2, r3, dr3


@njit(**_OPTS)
def _newton(lo, hi, flo, fhi, y0, p0, a0, uA, uB, tau, t_lo, tols, out):
    """The root of ``F`` in the bracket ``[lo, hi]`` (``F(lo) F(hi) < 0``) by Newton steps
    kept inside the bracket, which shrinks around each iterate (a step that leaves it is a
    bisection). It stops when a step is below the relative tolerance, or when the quadratic
    convergence of the last two steps puts the next iterate's error below it, with a margin
    of :data:`_SAFETY`: that step is then taken to first order in the arcs. Writes
    ``(T, t1, t2, t3)`` into ``out``; True if its arcs are >= 0 (as :func:`_feasible`)."""
    arc_tol, iters, xtol = tols[0], int(tols[1]), tols[2]
    x = hi - fhi * (hi - lo) / (fhi - flo)
    if not math.isfinite(x) or x <= min(lo, hi) or x >= max(lo, hi):
        x = 0.5 * (lo + hi)
    prev = 0.0                                # no Newton step yet
    for _ in range(iters):
        f, d, t1, t2, t3, dt3 = _value_slope(x, y0, p0, a0, uA, uB, tau)
        xe = x                                # the arcs are those of xe
        if f == 0.0 or not math.isfinite(f):
            break
        if _sign(f) == _sign(flo):
            lo, flo = x, f
        else:
            hi, fhi = x, f
        step = f / d
        tol = xtol * max(1.0, abs(x))
        if abs(step) <= tol:
            break
        if (_SAFETY * abs(step) ** 3 <= tol * prev**2
                and min(lo, hi) < x - step < max(lo, hi)):
            x -= step
            t2 -= step * uA / (uA - uB)
            t3 -= step * dt3
            t1 = x - t2 - t3
            xe = x
            break
        prev = abs(step)
        x -= step
        if not math.isfinite(x) or x <= min(lo, hi) or x >= max(lo, hi):
            x, prev = 0.5 * (lo + hi), 0.0
    if x != xe or x < t_lo or not math.isfinite(f):   # out of iterations, or special
        return _feasible(x, t_lo, y0, p0, a0, uA, uB, tau, arc_tol, out)
    if t1 >= -arc_tol and t2 >= -arc_tol and t3 >= -arc_tol:
        out[0], out[1], out[2], out[3] = x, max(t1, 0.0), max(t2, 0.0), max(t3, 0.0)
        return True
    return False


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
    if _vanishes(f_prev, t_prev, y0, p0, half_u) and _feasible(t_prev, t_lo, y0, p0, a0, uA,
                                                               uB, tau, arc_tol, out):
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
        if _vanishes(f, t, y0, p0, half_u) and _feasible(t, t_lo, y0, p0, a0, uA, uB, tau,
                                                         arc_tol, out):
            return out[0] < cap
        t_prev, f_prev = t, f
    return False


@njit(**_OPTS)
def _window_root(y0, p0, a0, uA, uB, tau, t_lo, span, g, cap, tols, out):
    """The root of one pattern in a whole window ``[t_lo + span g[0], t_lo + span g[-1]]``
    cut at ``cap``: 1 if found (below ``cap``, into ``out``), 0 if ``F`` has the same sign at
    both ends, -1 where this cannot decide (an undefined or vanishing ``F`` at an end, or an
    infeasible root); :func:`_pattern` then scans the window.

    An extremal (bang-bang, at most two switches) control that reaches the origin at ``T``
    puts the state on the boundary of the set controllable in time ``T``, and that set
    grows strictly with ``T``: a state has one feasible root over both patterns, and a
    feasible root of the window is it.
    """
    arc_tol = tols[0]
    half_u = 0.5 * abs(uA)
    t_a, t_b = t_lo + span * g[0], min(t_lo + span * g[-1], cap)
    if t_b <= t_lo:
        return 0
    f_a = _terms(t_a, y0, p0, a0, uA, uB, tau)[0]
    if _vanishes(f_a, t_a, y0, p0, half_u):
        # a root at the lower bound (a tangency where one arc spans the whole time)
        if _feasible(t_a, t_lo, y0, p0, a0, uA, uB, tau, arc_tol, out):
            return 1 if out[0] < cap else 0
        return -1
    f_b = _terms(t_b, y0, p0, a0, uA, uB, tau)[0]
    if (not (math.isfinite(f_a) and math.isfinite(f_b))
            or _vanishes(f_b, t_b, y0, p0, half_u)):
        return -1
    if _sign(f_a) == _sign(f_b):
        return 0
    if not _newton(t_a, t_b, f_a, f_b, y0, p0, a0, uA, uB, tau, t_lo, tols, out):
        return -1
    return 1 if out[0] < cap else 0


@njit(**_OPTS)
def _solve_one(theta, q, a, u_lo, u_hi, tau, g, tols, cap, best, work):
    """Exact time of one state to ``theta = 0`` (``ocp.lumped_numpy._solve_lag``) into ``best``
    ``(T, t1, t2, t3, uA)`` if it is below ``cap`` [s]; T is NaN if no root was found.

    Each pattern is solved on the whole window (:func:`_window_root`), the one that starts as
    the double integrator of ``(y, p)`` first; the state's one feasible root ends the search
    (both patterns are solved where it has an arc near zero: the two are then nearly the same
    control). Where neither pattern changes sign, the search ends if the window covers
    ``cap``; otherwise both are scanned upwards (:func:`_pattern`) before it widens.
    """
    y0, p0 = theta + tau * q, q + tau * a
    t_lo, _, u1 = time_to_origin_one(y0, p0, u_lo, u_hi)
    span = 4.0 * tau + 0.5 * t_lo
    best[0] = math.nan
    order = ((u_hi, u_lo), (u_lo, u_hi)) if u1 == u_hi else ((u_lo, u_hi), (u_hi, u_lo))
    for _ in range(6):                        # widen the window where nothing was found
        for uA, uB in order:
            code = _window_root(y0, p0, a, uA, uB, tau, t_lo, span, g, cap, tols, work)
            if code == -1:
                code = 1 if _pattern(y0, p0, a, uA, uB, tau, t_lo, span, g, cap, tols,
                                     work) else 0
            if code == 1 and not math.isfinite(best[0]):
                best[:4] = work
                best[4] = uA
                if min(work[1], work[2], work[3]) >= _DEGENERATE:
                    return
                cap = work[0]                 # a near-zero arc: the other pattern may be
            elif code == 1:                   # the same control, more accurately
                best[:4] = work
                best[4] = uA
        if math.isfinite(best[0]):
            return
        if t_lo + span * g[-1] >= cap:
            return
        for uA, uB in ((u_hi, u_lo), (u_lo, u_hi)):
            c = best[0] if math.isfinite(best[0]) else cap
            if _pattern(y0, p0, a, uA, uB, tau, t_lo, span, g, c, tols, work):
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
def wrap_of(j):
    """The wrap ``k`` of search index ``j``: 0, 1, -1, 2, -2, ..."""
    return (j + 1) // 2 if j % 2 else -(j // 2)


@njit(**_OPTS)
def min_time_one(base, q, a, k0, wraps, u_lo, u_hi, tau, g, tols, best, work, bounds, res):
    """Exact minimum time of one lumped state with the wrap search of :func:`ocp.min_time`.

    ``base`` is the angle minus its base wrap ``2 pi k0`` [rad], ``q`` [rad/s], ``a``
    [rad/s^2]; ``best`` (5,), ``work`` (4,) and ``bounds`` (2 wraps + 1,) are scratch.
    Writes ``res`` (8,) = ``(time [s], t1, t2, t3 [s], u1, u2, u3 [rad/s^2], wrap k)``; the
    time is NaN if no root was found, and 0 with zero arcs at hover. Returns the time.

    The wraps are solved in the order of their lower bounds (:func:`lower_bound`), each
    below the best time so far, and the search stops at the first bound that cannot win.
    """
    res[:] = 0.0
    res[0] = math.nan
    res[7] = k0
    if base == 0.0 and q == 0.0 and a == 0.0:
        res[0] = 0.0
        return 0.0
    n = 2 * wraps + 1
    for j in range(n):
        bounds[j] = lower_bound(base - 2 * np.pi * wrap_of(j), q, a, u_lo, u_hi, tau)
    for _ in range(n):
        j = -1
        for i in range(n):                    # the smallest bound not yet solved
            if not math.isnan(bounds[i]) and (j < 0 or bounds[i] < bounds[j]):
                j = i
        if j < 0 or bounds[j] >= res[0]:
            break
        bounds[j] = math.nan
        k = wrap_of(j)
        cap = res[0] if math.isfinite(res[0]) else math.inf
        _solve_one(base - 2 * np.pi * k, q, a, u_lo, u_hi, tau, g, tols, cap, best, work)
        if math.isfinite(best[0]) and not best[0] >= res[0]:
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
    best, work, bounds, res = np.empty(5), np.empty(4), np.empty(2 * wraps + 1), np.empty(8)
    for i in range(n):
        time[i] = min_time_one(base[i], q[i], a[i], k0[i], wraps, u_lo, u_hi, tau, g, tols,
                               best, work, bounds, res)
        arc_t[i] = res[1:4]
        arc_u[i] = res[4:7]
        kk[i] = res[7]
    return time, arc_u, arc_t, kk
