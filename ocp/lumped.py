"""Exact time-optimal recovery of the lumped lag model (SPEC 1.3, 3.3).

Model ``theta' = q, q' = a, a' = (u - a) / tau``, ``u in [u_lo, u_hi]``, target the origin.

Structure used here. With ``p = q + tau a`` and ``y = theta + tau q``::

    y' = p,  p' = u,  a' = (u - a) / tau

so ``(y, p)`` is a double integrator driven by ``u`` itself, and ``a`` is a first-order filter of
``u``. The eigenvalues {0, 0, -1/tau} are real, so the optimal control is bang-bang with at most
two switches: arcs ``uA, uB, uA`` with durations ``t1, t2, t3 >= 0``. For a given final time
``T`` the conditions ``p(T) = 0`` and ``a(T) = 0`` fix ``t2`` and ``t3`` in closed form, and
``y(T) = 0`` leaves one scalar equation ``F(T) = 0``. The minimum time is the smallest root with
non-negative arcs over both patterns ``uA in {u_lo, u_hi}``; ``T`` is bounded below by the
double-integrator time of ``(y, p)``. Roots are bracketed on a grid of ``T`` and refined by
bisection, vectorized over states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.double_integrator import time_to_origin
from sysid.models import DoubleIntegrator, LumpedModel

#: tolerance on arc durations [s] when deciding feasibility of a root
ARC_TOL = 1e-9


def flow(theta: np.ndarray, q: np.ndarray, a: np.ndarray, u: np.ndarray, t: np.ndarray,
         tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact state after holding the command ``u`` for ``t`` seconds (SPEC 3.2 phase 1).

    All arguments broadcast; angles in rad, rates in rad/s, ``a`` and ``u`` in rad/s^2,
    ``t`` and ``tau`` in s.
    """
    e = np.exp(-np.asarray(t, float) / tau)
    d = np.asarray(a, float) - u
    a1 = u + d * e
    q1 = q + u * t + d * tau * (1 - e)
    th1 = theta + q * t + 0.5 * u * t**2 + d * tau * (t - tau * (1 - e))
    return th1, q1, a1


def model_flow(model: LumpedModel | DoubleIntegrator, theta, q, a, u, t):
    """Exact flow of either model under a held command ``u`` for ``t`` [s].

    The lumped model uses :func:`flow`; the double integrator (no lag) has ``a = u``.
    """
    if isinstance(model, LumpedModel):
        return flow(theta, q, a, u, t, model.tau)
    t = np.asarray(t, float)
    q1 = q + u * t
    return theta + q * t + 0.5 * u * t**2, q1, np.broadcast_to(u, np.shape(q1)).astype(float)


def follow_arcs(theta, q, a, arcs_u: np.ndarray, arcs_t: np.ndarray, tau: float):
    """Apply arcs ``(u_k, t_k)``, shape (n, k) each, with the exact flow; returns the end state."""
    for k in range(arcs_u.shape[-1]):
        theta, q, a = flow(theta, q, a, arcs_u[..., k], arcs_t[..., k], tau)
    return theta, q, a


@dataclass(frozen=True)
class MinTimeSolution:
    """Minimum-time solutions for ``n`` states.

    Attributes
    ----------
    time : (n,) minimum time [s]; NaN where no solution was found.
    arc_u : (n, 3) arc commands [rad/s^2] (``uA, uB, uA``; no-lag: ``u1, u2, u2``).
    arc_t : (n, 3) arc durations [s] (zeros allowed).
    wrap : (n,) integer-valued k (float) of the angle target ``2 pi k`` that gave the minimum.
    """

    time: np.ndarray
    arc_u: np.ndarray
    arc_t: np.ndarray
    wrap: np.ndarray

    @property
    def switch_times(self) -> np.ndarray:
        """Switch times from the start (n, 2) [s]: ``t1`` and ``t1 + t2``."""
        return np.cumsum(self.arc_t, axis=1)[:, :2]

    def switches(self, i: int = 0, min_arc: float = ARC_TOL) -> list[float]:
        """Times [s] at which state ``i``'s command really changes.

        Arcs no longer than ``min_arc`` [s] are dropped and neighbours with the same command
        merged, so a zero-length first arc (a state on the switching surface) is no switch.
        """
        merged: list[list[float]] = []
        for u, t in zip(self.arc_u[i], self.arc_t[i]):
            if t <= min_arc:
                continue
            if merged and merged[-1][0] == u:
                merged[-1][1] += t
            else:
                merged.append([float(u), float(t)])
        return [float(e) for e in np.cumsum([t for _, t in merged])[:-1]]

    @property
    def first_u(self) -> np.ndarray:
        """Command of the first arc of positive length (n,) [rad/s^2]."""
        pos = self.arc_t > ARC_TOL
        idx = np.where(pos.any(axis=1), np.argmax(pos, axis=1), 0)
        return np.take_along_axis(self.arc_u, idx[:, None], axis=1)[:, 0]


def _pattern_terms(T, y0, p0, a0, uA, uB, tau):
    """F(T) and arcs t1, t2, t3 for final time T under pattern (uA, uB, uA); NaN if undefined."""
    delta = uA - uB
    t2 = (p0 + uA * T) / delta
    num = uA + (a0 - uA) * np.exp(-T / tau)
    den = delta * -np.expm1(-t2 / tau)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = num / den
        r3 = np.where(x > 0, -tau * np.log(np.where(x > 0, x, 1.0)), np.nan)
    r2 = r3 + t2
    f = y0 + p0 * T + 0.5 * uA * T**2 - 0.5 * delta * (r2**2 - r3**2)
    return f, T - r2, t2, r3


def _illinois(fun, lo, hi, flo, fhi, iters: int = 40, xtol: float = 1e-13):
    """Vectorized Illinois (modified regula falsi) on brackets with ``flo * fhi <= 0``."""
    side = np.zeros(lo.shape, np.int8)
    for _ in range(iters):
        with np.errstate(divide="ignore", invalid="ignore"):
            x = hi - fhi * (hi - lo) / (fhi - flo)
        bad = ~np.isfinite(x) | (x <= np.minimum(lo, hi)) | (x >= np.maximum(lo, hi))
        x = np.where(bad, 0.5 * (lo + hi), x)
        fx = fun(x)
        fx = np.where(np.isfinite(fx), fx, flo)          # undefined: treat as the low side
        same_lo = np.sign(fx) == np.sign(flo)
        # replace the end with the same sign; halve the kept end's value if it is kept twice
        lo, flo = np.where(same_lo, x, lo), np.where(same_lo, fx, flo)
        hi, fhi = np.where(same_lo, hi, x), np.where(same_lo, fx, fhi)
        fhi = np.where(same_lo & (side == 1), 0.5 * fhi, fhi)
        flo = np.where(~same_lo & (side == -1), 0.5 * flo, flo)
        side = np.where(same_lo, 1, -1).astype(np.int8)
        if np.all(np.abs(hi - lo) <= xtol * np.maximum(1.0, np.abs(hi))):
            break
    return np.where(np.abs(fhi) < np.abs(flo), hi, lo)


def _solve_pattern(y0, p0, a0, uA, uB, tau, t_lo, span, n_grid):
    """Smallest feasible root T of one pattern per state (NaN if none within the span)."""
    n = y0.shape[0]
    g = np.concatenate([[0.0], np.geomspace(1e-6, 1.0, n_grid - 1)])
    T = t_lo[:, None] + span[:, None] * g[None, :]                      # (n, m)
    args = (y0[:, None], p0[:, None], a0[:, None], uA, uB, tau)
    f = _pattern_terms(T, *args)[0]
    ok = np.isfinite(f[:, :-1]) & np.isfinite(f[:, 1:])
    brk = ok & (np.sign(f[:, :-1]) != np.sign(f[:, 1:]))
    rows, cols = np.nonzero(brk)
    best = np.full(n, np.nan)
    arcs = np.zeros((n, 3))
    if rows.size == 0:
        return best, arcs
    lo, hi = T[rows, cols], T[rows, cols + 1]
    flo, fhi = f[rows, cols], f[rows, cols + 1]
    sub = (y0[rows], p0[rows], a0[rows], uA, uB, tau)
    root = _illinois(lambda t: _pattern_terms(t, *sub)[0], lo, hi, flo, fhi)
    _, t1, t2, t3 = _pattern_terms(root, *sub)
    feas = (t1 >= -ARC_TOL) & (t2 >= -ARC_TOL) & (t3 >= -ARC_TOL)
    cand = np.where(feas, root, np.inf)
    order = np.lexsort((cand, rows))                                     # per row, smallest
    rows_o, cand_o = rows[order], cand[order]
    first = np.ones(rows_o.size, bool)
    first[1:] = rows_o[1:] != rows_o[:-1]
    sel = order[first & np.isfinite(cand_o)]
    best[rows[sel]] = root[sel]
    arcs[rows[sel]] = np.maximum(np.column_stack([t1[sel], t2[sel], t3[sel]]), 0.0)
    return best, arcs


def _solve_lag(theta, q, a, model: LumpedModel, n_grid: int):
    tau = model.tau
    y0, p0 = theta + tau * q, q + tau * a
    t_lo = time_to_origin(y0, p0, model.u_lo, model.u_hi)[0]
    time = np.full(theta.shape, np.nan)
    arc_u = np.zeros(theta.shape + (3,))
    arc_t = np.zeros(theta.shape + (3,))
    todo = np.arange(theta.size)
    span = np.full(theta.size, 4.0 * tau) + 0.5 * t_lo
    for _ in range(6):                                 # widen the window where nothing was found
        if todo.size == 0:
            break
        for uA, uB in ((model.u_hi, model.u_lo), (model.u_lo, model.u_hi)):
            t, arcs = _solve_pattern(y0[todo], p0[todo], a[todo], uA, uB, tau,
                                     t_lo[todo], span[todo], n_grid)
            better = np.isfinite(t) & ~(t >= time[todo])
            idx = todo[better]
            time[idx] = t[better]
            arc_t[idx] = arcs[better]
            arc_u[idx] = (uA, uB, uA)
        todo = todo[~np.isfinite(time[todo])]
        span[todo] *= 4.0
    return time, arc_u, arc_t


def _solve_nolag(theta, q, model: DoubleIntegrator):
    t, t1, u1 = time_to_origin(theta, q, model.u_lo, model.u_hi)
    u2 = np.where(u1 == model.u_lo, model.u_hi, model.u_lo)
    arc_u = np.stack([u1, u2, u2], axis=-1)
    arc_t = np.stack([t1, t - t1, np.zeros_like(t)], axis=-1)
    return t, arc_u, arc_t


def min_time(model: LumpedModel | DoubleIntegrator, theta: np.ndarray, q: np.ndarray,
             a: np.ndarray | float = 0.0, wraps: int = 0, n_grid: int = 16) -> MinTimeSolution:
    """Exact minimum time to the origin (hover) for many states.

    Parameters
    ----------
    model : LumpedModel or DoubleIntegrator
        Lagged model, or the no-lag double integrator (``a`` is then ignored).
    theta, q, a : arrays (n,) or scalars
        Pitch angle [rad], rate [rad/s], angular acceleration [rad/s^2].
    wraps : int
        0: the target is ``theta = 0``. Otherwise minimize over the targets ``2 pi (k0 + k)``,
        ``|k| <= wraps``, with ``2 pi k0`` the multiple nearest to ``theta``.
    n_grid : int
        Points of the root-bracketing grid in ``T`` per widening step.

    Returns
    -------
    MinTimeSolution

    Examples
    --------
    >>> from sysid import load_model
    >>> sol = min_time(load_model("neutral").lumped(), np.radians([30.0]), np.radians([-200.0]))
    >>> bool(0.1 < sol.time[0] < 0.5)
    True
    """
    theta, q, a = (np.atleast_1d(np.asarray(v, float)) for v in np.broadcast_arrays(theta, q, a))
    shape = theta.shape
    theta, q, a = theta.ravel(), q.ravel(), a.ravel()
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(q)) and np.all(np.isfinite(a))):
        raise ValueError("states must be finite (theta, q, a)")
    lag = isinstance(model, LumpedModel)
    tau = model.tau if lag else 0.0
    # with wraps, search the targets nearest the attitude: 2 pi (k0 + k), |k| <= wraps
    k0 = np.round(theta / (2 * np.pi)) if wraps > 0 else np.zeros(theta.shape)
    base = theta - 2 * np.pi * k0
    with np.errstate(over="ignore", invalid="ignore"):
        t, au, at = (_solve_lag(base, q, a, model, n_grid) if lag
                     else _solve_nolag(base, q, model))
        kk = k0.copy()
        for k in [j for i in range(1, wraps + 1) for j in (i, -i)]:
            th = base - 2 * np.pi * k
            if not lag:              # the closed form is cheap and exact
                tk, auk, atk = _solve_nolag(th, q, model)
                idx = np.arange(th.size)
            else:
                # the (y, p) double-integrator time is a lower bound: solve where it can win
                bound = time_to_origin(th + tau * q, q + tau * a, model.u_lo, model.u_hi)[0]
                idx = np.nonzero(~(bound >= t))[0]
                if idx.size == 0:
                    continue
                tk, auk, atk = _solve_lag(th[idx], q[idx], a[idx], model, n_grid)
            better = tk < t[idx]
            sel = idx[better]
            t[sel], au[sel], at[sel], kk[sel] = tk[better], auk[better], atk[better], k0[sel] + k
    return MinTimeSolution(t.reshape(shape), au.reshape(shape + (3,)),
                           at.reshape(shape + (3,)), kk.reshape(shape))
