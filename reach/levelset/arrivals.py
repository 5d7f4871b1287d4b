"""Arrival times of constant-input flows at a target, for the minimum-time solver
(:mod:`reach.levelset.mintime`): the first entry along the exact flow by sphere tracing, or
the entry within one step at a few points of it."""

from __future__ import annotations

import numpy as np

from reach.levelset.dynamics import Dynamics
from reach.levelset.grid import Grid
from reach.levelset.sets import Target

__all__ = ["first_hit", "hit_within"]


def first_hit(grid: Grid, dynamics: Dynamics, target: Target, x, u, direction: float,
               t_max: float, l0: np.ndarray) -> np.ndarray:
    """First time at which the constant-input flow from each node enters the target.

    Sphere tracing: a step of ``l / v_max`` (``l`` a lower bound of the distance,
    :meth:`~reach.levelset.sets.Target.distance_bound`; ``v_max`` a bound of ``|f|`` on the
    grid) cannot enter the target; where that is less than a quarter cell of motion at the
    local speed the step is a quarter cell, and a crossing is located by linear interpolation
    of the signed distance between the step's ends (so a chord shallower than about a quarter
    cell may be missed).
    Trajectories that leave a non-periodic side of the domain or exceed ``t_max`` are dropped
    (``inf``); a point at rest is dropped at once.
    """
    speed = np.sqrt(sum(np.broadcast_to(np.asarray(fk, float), l0.shape) ** 2
                        for fk in dynamics.f(x, u)))
    v_max = 1.25 * float(np.max(speed)) + 1e-300
    quarter = 0.25 * min(grid.spacing)
    hit = np.full(l0.shape, np.inf)
    idx = np.flatnonzero(l0 > 0)
    x0 = tuple(np.broadcast_to(xk, l0.shape)[idx] for xk in x)
    xc = x0
    s = np.zeros(idx.size)
    lc = l0[idx]
    while idx.size:
        v = np.sqrt(sum(np.broadcast_to(np.asarray(fk, float), lc.shape) ** 2
                        for fk in dynamics.f(xc, u)))
        with np.errstate(divide="ignore"):
            ds = np.maximum(lc / v_max, quarter / (1.25 * v))
        s_new = s + ds
        keep = s_new <= t_max
        idx, s, s_new, lc, ds = idx[keep], s[keep], s_new[keep], lc[keep], ds[keep]
        x0, xc = tuple(xk[keep] for xk in x0), tuple(xk[keep] for xk in xc)
        xn = dynamics.flow(x0, u, direction * s_new)
        ln = np.broadcast_to(target.distance_bound(grid.wrap(xn), grid), lc.shape)
        cross = ln <= 0
        if np.any(cross):
            # the crossing from the signed distance on both ends (not a bound)
            before = target.signed_distance(grid.wrap(tuple(xk[cross] for xk in xc)), grid)
            after = target.signed_distance(grid.wrap(tuple(xk[cross] for xk in xn)), grid)
            hit[idx[cross]] = s[cross] + ds[cross] * before / (before - after)
        keep = ~cross
        for k in range(grid.ndim):
            if not grid.periodic[k]:
                keep &= (xn[k] >= grid.lo[k]) & (xn[k] <= grid.hi[k])
        idx, s, lc = idx[keep], s_new[keep], ln[keep]
        x0 = tuple(xk[keep] for xk in x0)
        xc = tuple(xk[keep] for xk in xn)
    return hit


def hit_within(grid: Grid, dynamics: Dynamics, target: Target, x, u, direction: float,
                l0: np.ndarray, dt: np.ndarray, substeps: int) -> np.ndarray:
    """Crossing time of the target within ``[0, dt]`` from ``substeps`` samples of the signed
    distance along the step (``inf`` if no sample lies in the target)."""
    hit = np.full(l0.shape, np.inf)
    l_prev = l0
    for j in range(1, substeps + 1):
        xj = dynamics.flow(x, u, direction * dt * (j / substeps))
        lj = target.signed_distance(grid.wrap(xj), grid)
        cross = np.isinf(hit) & (l_prev > 0) & (lj <= 0)
        frac = (j - 1 + l_prev / np.where(cross, l_prev - lj, 1.0)) / substeps
        hit = np.where(cross, dt * frac, hit)
        l_prev = lj
    return hit
