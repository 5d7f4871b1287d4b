"""Compiled (numba) decision of the safety filter :class:`reach.protection.ProtectionFilter`.

The same rule as the filter's numpy path, one state at a time, on the exact flow and the
exact minimum time (:func:`ocp.lumped_kernel.min_time_one`; the double integrator by its
closed form). Every parameter is packed in one float array ``p`` (:func:`pack`) so that a
1 kHz loop calls one function with scalars. Units: rad, rad/s, rad/s^2, s.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ocp.lumped_kernel import min_time_one, time_to_origin_one, wrap_of

__all__ = ["decide_many", "decide_one", "pack", "run_filter", "scratch_for"]

_OPTS = {"cache": True, "error_model": "numpy", "nogil": True}
# p = (u_lo, u_hi, tau (0: no lag), dt, T_back, hand_back_s, wraps, arc_tol, iters, xtol, g...)
_G = 10


def pack(u_lo: float, u_hi: float, tau: float, dt: float, T_back: float, hand_back_s: float,
         wraps: int, tols: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The filter's parameters as one float array for the kernels."""
    head = [u_lo, u_hi, tau, dt, T_back, hand_back_s, float(wraps)]
    return np.concatenate([head, tols, grid]).astype(float)


@njit(**_OPTS)
def scratch_for(p):
    """The scratch array of :func:`decide_one` for packed parameters ``p``: the solver's
    best (5,), work (4,) and wrap bounds (2 wraps + 1,)."""
    return np.empty(10 + 2 * int(p[6]))


@njit(**_OPTS)
def _flow(th, q, a, u, t, tau):
    """``ocp.lumped_flow.model_flow`` of one state: the lag flow, or the double integrator."""
    if tau == 0.0:
        return th + q * t + 0.5 * u * t**2, q + u * t, u
    e = math.exp(-t / tau)
    d = a - u
    return (th + q * t + 0.5 * u * t**2 + d * tau * (t - tau * (1 - e)),
            q + u * t + d * tau * (1 - e), u + d * e)


@njit(**_OPTS)
def _solve(th, q, a, p, scratch, res):
    """Minimum time of one state with wraps into ``res`` (8,) (``min_time_one``'s layout:
    time, three arcs, three commands, wrap); returns the time [s]."""
    wraps = int(p[6])
    k0 = np.rint(th / (2 * np.pi)) if wraps > 0 else 0.0
    base = th - 2 * np.pi * k0
    u_lo, u_hi, tau = p[0], p[1], p[2]
    if tau > 0.0:
        return min_time_one(base, q, a, k0, wraps, u_lo, u_hi, tau, p[_G:], p[7:_G],
                            scratch[:5], scratch[5:9], scratch[9:], res)
    for j in range(2 * wraps + 1):            # the closed form, every wrap (first: k = 0)
        k = wrap_of(j)
        t, t1, u1 = time_to_origin_one(base - 2 * np.pi * k, q, u_lo, u_hi)
        if j == 0 or t < res[0]:
            u2 = u_hi if u1 == u_lo else u_lo
            res[0], res[1], res[2], res[3] = t, t1, t - t1, 0.0
            res[4], res[5], res[6], res[7] = u1, u2, u2, k0 + k
    return res[0]


@njit(**_OPTS)
def _law(th, q, a, p, scratch, res):
    """The exact law's command (``ocp.feedback.ExactLaw``): the arc active at the end of the
    coming step ``dt``, 0 past the plan's end."""
    _solve(th, q, a, p, scratch, res)
    end = 0.0
    for k in range(3):
        end += res[1 + k]
        if not end < p[3]:
            return res[4 + k]
    return 0.0


@njit(**_OPTS)
def decide_one(th, q, a, u_pilot, recovering, p, scratch, res):
    """One decision: ``(u [rad/s^2], intervened, recovering after this step)``.

    ``p`` is :func:`pack`'s array, ``scratch`` (:func:`scratch_for`) and ``res`` (8,) are work
    arrays.
    """
    dt, tau, t_back = p[3], p[2], p[4]
    keep = recovering and _solve(th, q, a, p, scratch, res) > t_back - p[5]
    if not keep:
        x1 = _flow(th, q, a, u_pilot, dt, tau)
        if _solve(x1[0], x1[1], x1[2], p, scratch, res) <= t_back:
            return u_pilot, False, False
    best_u, best_t = 0.0, math.nan
    for c in range(3):                        # u_lo, u_hi, the exact law: np.argmin's pick
        u = p[c] if c < 2 else _law(th, q, a, p, scratch, res)
        x1 = _flow(th, q, a, u, dt, tau)
        t = _solve(x1[0], x1[1], x1[2], p, scratch, res)
        if c == 0 or (not math.isnan(best_t) and (t < best_t or math.isnan(t))):
            best_u, best_t = u, t
    return best_u, True, True


@njit(**_OPTS)
def decide_many(th, q, a, u_pilot, recovering, p):
    """:func:`decide_one` for states (n,) each: ``(u, intervened, recovering)`` (n,)."""
    n = th.size
    u, hit = np.empty(n), np.empty(n, np.bool_)
    scratch, res = scratch_for(p), np.empty(8)
    for i in range(n):
        u[i], hit[i], _ = decide_one(th[i], q[i], a[i], u_pilot[i], recovering[i], p,
                                     scratch, res)
    return u, hit, hit.copy()


@njit(**_OPTS)
def run_filter(th, q, a, u_pilot, p):
    """Fly the commands ``u_pilot`` (k, n) through the filter from the states (n,) on the
    exact flow: states and ``t*`` (k + 1, n), applied commands and interventions (k, n)."""
    k, n = u_pilot.shape
    xs = np.empty((4, k + 1, n))
    u, hit = np.empty((k, n)), np.empty((k, n), np.bool_)
    scratch, res = scratch_for(p), np.empty(8)
    tau, dt = p[2], p[3]
    for j in range(n):
        x0, x1, x2, rec = th[j], q[j], a[j], False
        for i in range(k + 1):
            xs[0, i, j], xs[1, i, j], xs[2, i, j] = x0, x1, x2
            xs[3, i, j] = _solve(x0, x1, x2, p, scratch, res)
            if i == k:
                break
            u[i, j], hit[i, j], rec = decide_one(x0, x1, x2, u_pilot[i, j], rec, p,
                                                 scratch, res)
            x0, x1, x2 = _flow(x0, x1, x2, u[i, j], dt, tau)
    return xs[0], xs[1], xs[2], xs[3], u, hit
