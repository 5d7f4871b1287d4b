"""The numpy backend of the exact lumped minimum-time solver (:func:`ocp.lumped.min_time`,
``backend="numpy"``; the algorithm is described in :mod:`ocp.lumped`), vectorized over
states: a grid of the final time ``T`` brackets the roots of ``F(T)`` of both bang patterns,
Illinois refines them, and windows widen where nothing was found. :mod:`ocp.lumped_kernel`
runs the same algorithm compiled, state by state. Units: rad, rad/s, rad/s^2, s.
"""

from __future__ import annotations

import numpy as np

from ocp.double_integrator import time_to_origin
from sysid.models import DoubleIntegrator, LumpedModel

__all__ = ["ARC_TOL", "ILLINOIS_ITERS", "ILLINOIS_XTOL", "kernel_settings", "solve_wraps"]

#: tolerance on arc durations [s] when deciding feasibility of a root
ARC_TOL = 1e-9
#: iteration cap and relative tolerance [-] of the Illinois root refinement
ILLINOIS_ITERS, ILLINOIS_XTOL = 40, 1e-13

def _grid(n_grid: int) -> np.ndarray:
    """Relative points (n_grid,) of the ``T`` bracketing grid of one window. The first lies
    just below the lower bound: where the bound is the root (a first or last arc of length
    zero, e.g. states on a switching surface) it is then bracketed."""
    return np.concatenate([[-1e-8], np.geomspace(1e-6, 1.0, n_grid - 1)])


def kernel_settings(n_grid: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """The compiled kernel's ``T`` grid (n_grid,) and tolerances (arc [s], Illinois
    iterations, Illinois relative tolerance), as :func:`min_time` passes them."""
    return _grid(n_grid), np.array([ARC_TOL, ILLINOIS_ITERS, ILLINOIS_XTOL])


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


def _illinois(fun, lo, hi, flo, fhi, iters: int = ILLINOIS_ITERS, xtol: float = ILLINOIS_XTOL):
    """Vectorized Illinois (modified regula falsi) on brackets with ``flo * fhi <= 0``.

    Each bracket stops on its own once ``|hi - lo| <= xtol max(1, |hi|)``, so a bracket's
    result does not depend on the others (the compiled kernel iterates one bracket at a time).
    """
    side = np.zeros(lo.shape, np.int8)
    done = np.zeros(lo.shape, bool)
    for _ in range(iters):
        with np.errstate(divide="ignore", invalid="ignore"):
            x = hi - fhi * (hi - lo) / (fhi - flo)
        bad = ~np.isfinite(x) | (x <= np.minimum(lo, hi)) | (x >= np.maximum(lo, hi))
        x = np.where(bad, 0.5 * (lo + hi), x)
        fx = fun(x)
        fx = np.where(np.isfinite(fx), fx, flo)          # undefined: treat as the low side
        same_lo = (np.sign(fx) == np.sign(flo)) & ~done
        new_hi = ~same_lo & ~done
        # replace the end with the same sign; halve the kept end's value if it is kept twice
        lo, flo = np.where(same_lo, x, lo), np.where(same_lo, fx, flo)
        hi, fhi = np.where(new_hi, x, hi), np.where(new_hi, fx, fhi)
        fhi = np.where(same_lo & (side == 1), 0.5 * fhi, fhi)
        flo = np.where(new_hi & (side == -1), 0.5 * flo, flo)
        side = np.where(same_lo, 1, np.where(new_hi, -1, side)).astype(np.int8)
        done |= np.abs(hi - lo) <= xtol * np.maximum(1.0, np.abs(hi))
        if done.all():
            break
    return np.where(np.abs(fhi) < np.abs(flo), hi, lo)


def _solve_pattern(y0, p0, a0, uA, uB, tau, t_lo, span, n_grid):
    """Smallest feasible root T of one pattern per state (NaN if none within the span)."""
    n = y0.shape[0]
    g = _grid(n_grid)
    T = t_lo[:, None] + span[:, None] * g[None, :]                      # (n, m)
    args = (y0[:, None], p0[:, None], a0[:, None], uA, uB, tau)
    f = _pattern_terms(T, *args)[0]
    ok = np.isfinite(f[:, :-1]) & np.isfinite(f[:, 1:])
    brk = ok & (np.sign(f[:, :-1]) != np.sign(f[:, 1:]))
    rows, cols = np.nonzero(brk)
    # grid points where F vanishes to rounding are roots too: where the root is a tangency
    # (one arc spans the whole time) F stays at rounding level around it and need not
    # change sign
    scale = np.abs(y0)[:, None] + np.abs(p0)[:, None] * T + 0.5 * abs(uA) * T**2
    zr, zc = np.nonzero(np.abs(f) <= 1e-12 * scale)
    best = np.full(n, np.nan)
    arcs = np.zeros((n, 3))
    if rows.size + zr.size == 0:
        return best, arcs
    lo, hi = T[rows, cols], T[rows, cols + 1]
    flo, fhi = f[rows, cols], f[rows, cols + 1]
    sub = (y0[rows], p0[rows], a0[rows], uA, uB, tau)
    root = _illinois(lambda t: _pattern_terms(t, *sub)[0], lo, hi, flo, fhi)
    rows, root = np.concatenate([rows, zr]), np.concatenate([root, T[zr, zc]])
    root = np.maximum(root, t_lo[rows])                    # never below the lower bound
    sub = (y0[rows], p0[rows], a0[rows], uA, uB, tau)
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


def lower_bound(theta, q, a, model: LumpedModel) -> np.ndarray:
    """A lower bound (n,) [s] of the lagged minimum time: the double-integrator time of
    ``(y, p)``, which ``u`` drives, and, where ``a`` is within the command range (so stays
    there), that of ``(theta, q)``, which ``a`` drives."""
    bound = time_to_origin(theta + model.tau * q, q + model.tau * a, model.u_lo, model.u_hi)[0]
    inside = (a >= model.u_lo) & (a <= model.u_hi)
    return np.where(inside, np.maximum(bound, time_to_origin(theta, q, model.u_lo,
                                                             model.u_hi)[0]), bound)


def _solve_nolag(theta, q, model: DoubleIntegrator):
    t, t1, u1 = time_to_origin(theta, q, model.u_lo, model.u_hi)
    u2 = np.where(u1 == model.u_lo, model.u_hi, model.u_lo)
    arc_u = np.stack([u1, u2, u2], axis=-1)
    arc_t = np.stack([t1, t - t1, np.zeros_like(t)], axis=-1)
    return t, arc_u, arc_t


def solve_wraps(base, q, a, k0, wraps, model, n_grid):
    """Times (n,) [s], arc commands (n, 3) and durations (n, 3), and wraps (n,) of states
    ``base = theta - 2 pi k0`` (n,), ``q``, ``a``: every wrap ``k0 + k``, ``|k| <= wraps``,
    kept where it is strictly faster (:func:`ocp.lumped.min_time`)."""
    lag = isinstance(model, LumpedModel)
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
                # solve only where the lower bound of the time can win
                bound = lower_bound(th, q, a, model)
                idx = np.nonzero(~(bound >= t))[0]
                if idx.size == 0:
                    continue
                tk, auk, atk = _solve_lag(th[idx], q[idx], a[idx], model, n_grid)
            better = tk < t[idx]
            sel = idx[better]
            t[sel], au[sel], at[sel], kk[sel] = tk[better], auk[better], atk[better], k0[sel] + k
    return t, au, at, kk
