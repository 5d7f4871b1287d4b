"""Minimum-time solver on a grid-scale target: exact constant-input arrival times."""

import numpy as np
from shapely.geometry import box

from reach.levelset import Ball, DoubleIntegratorDynamics, Grid, sublevel_polygon
from reach.levelset.mintime import MinTimeSettings, _first_hit, _hit_within, min_time
from verification.commands.levelset import compare
from verification.references import disk_reachable_set


def _area_error(g, res, T, r):
    est = sublevel_polygon(g, res.value(T))
    ref = disk_reachable_set("brs", T, r).intersection(box(-3, -3, 3, 3))
    return compare(est, ref)["area_error_pct"]


def test_small_disk_brs_beats_time_dependent_solver():
    """Issue 6: r = 0.01 on [-3, 3]^2, N = 201. WENO5+RK3 (local LF) is at 45.2 % (T = 1)
    and 30.6 % (T = 2.5); the min-time solver without exact arrival times at 70.6 / 46.4 %.
    Measured with exact arrival times: 4.1 / 1.7 %."""
    g = Grid.from_bounds(-3.0, 3.0, 201, ndim=2)
    res = min_time(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.01), 2.5)
    assert res.converged
    assert _area_error(g, res, 1.0, 0.01) < 6.0
    assert _area_error(g, res, 2.5, 0.01) < 3.0


def test_first_hit_matches_dense_sampling():
    g = Grid.from_bounds(-1.0, 1.0, 81, ndim=2)
    dyn = DoubleIntegratorDynamics()
    tgt = Ball((0.0, 0.0), 0.05)
    x = tuple(np.broadcast_to(c, g.shape).ravel() for c in g.coords)
    l0 = tgt.on_grid(g).ravel()
    for u in dyn.control_vertices():
        fast = _first_hit(g, dyn, tgt, x, u, 1.0, 2.0, l0)
        dense = _hit_within(g, dyn, tgt, x, u, 1.0, l0, np.full(g.size, 2.0), 20_000)
        both = np.isfinite(fast) & np.isfinite(dense)
        assert both.sum() > 50
        assert np.max(np.abs(fast[both] - dense[both])) < 1e-3
        # the sphere tracer drops trajectories that leave the domain: only fewer hits
        assert not np.any(np.isfinite(fast) & ~np.isfinite(dense))
        assert (np.isfinite(dense) & ~np.isfinite(fast)).sum() <= 0.2 * np.isfinite(dense).sum()


def test_exact_hits_only_lower_the_times():
    g = Grid.from_bounds(-3.0, 3.0, 101, ndim=2)
    dyn, tgt = DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.05)
    new = min_time(g, dyn, tgt, 2.0)
    old = min_time(g, dyn, tgt, 2.0, settings=MinTimeSettings(exact_hits=False))
    assert new.converged and old.converged
    a, b = (np.nan_to_num(r.times, posinf=99.0) for r in (new, old))
    assert np.all(a <= b + 1e-3)
    assert np.mean(a < b - 1e-3) > 0.1
