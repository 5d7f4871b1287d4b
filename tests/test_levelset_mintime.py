"""Minimum-time solver on a grid-scale target: exact constant-input arrival times."""

import numpy as np
from shapely.geometry import box

from reach.geometry import compare_sets
from reach.levelset import Ball, DoubleIntegratorDynamics, Grid, solve, sublevel_polygon
from reach.levelset.arrivals import first_hit, hit_within
from reach.levelset.mintime import MinTimeSettings, solve_min_time
from verification.references import disk_reachable_set


def _area_error(g, values, T, r):
    est = sublevel_polygon(g, values)
    ref = disk_reachable_set("brs", T, r).intersection(box(-3, -3, 3, 3))
    return compare_sets(est, ref)["area_error_pct"], ref


def test_small_disk_brs_beats_time_dependent_solver():
    """Issue 6: r = 0.01 on [-3, 3]^2, N = 201 (a grid-scale target). With exact arrival
    times the min-time sets are within a one-cell band of the exact set (the zero level of
    the interpolated arrival time is located to within h) and closer to it than the
    time-dependent solver's at the same grid."""
    g = Grid.from_bounds(-3.0, 3.0, 201, ndim=2)
    dyn, tgt = DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.01)
    res = solve_min_time(g, dyn, tgt, 2.5)
    td = solve(g, dyn, tgt, 2.5, save_times=[1.0])
    assert res.converged
    for T in (1.0, 2.5):
        err, ref = _area_error(g, res.value(T), T, 0.01)
        assert err <= ref.length * g.spacing[0] / ref.area * 100, T
        assert err < _area_error(g, td.snapshots[T], T, 0.01)[0], T


def test_first_hit_matches_dense_sampling():
    g = Grid.from_bounds(-1.0, 1.0, 81, ndim=2)
    dyn = DoubleIntegratorDynamics()
    tgt = Ball((0.0, 0.0), 0.05)
    x = tuple(np.broadcast_to(c, g.shape).ravel() for c in g.coords)
    l0 = tgt.on_grid(g).ravel()
    for u in dyn.control_vertices():
        fast = first_hit(g, dyn, tgt, x, u, 1.0, 2.0, l0)
        dense = hit_within(g, dyn, tgt, x, u, 1.0, l0, np.full(g.size, 2.0), 20_000)
        both = np.isfinite(fast) & np.isfinite(dense)
        assert both.sum() > 50
        # the dense sampler resolves 2 s / 20000 = 1e-4 s; the tracer's linear crossing over
        # a quarter-cell step (<= 0.005 / speed) errs at second order in that step
        assert np.max(np.abs(fast[both] - dense[both])) < 1e-3
        # the sphere tracer drops trajectories that leave the domain: only fewer hits, and
        # few, as leaving [-1, 1]^2 and coming back to the central target takes long arcs
        assert not np.any(np.isfinite(fast) & ~np.isfinite(dense))
        assert (np.isfinite(dense) & ~np.isfinite(fast)).sum() <= 0.2 * np.isfinite(dense).sum()


def test_exact_hits_only_lower_the_times():
    g = Grid.from_bounds(-3.0, 3.0, 101, ndim=2)
    dyn, tgt = DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.05)
    new = solve_min_time(g, dyn, tgt, 2.0)
    old = solve_min_time(g, dyn, tgt, 2.0, settings=MinTimeSettings(exact_hits=False))
    assert new.converged and old.converged
    a, b = (np.nan_to_num(r.times, posinf=99.0) for r in (new, old))
    assert np.all(a <= b + 1e-3)              # 1e-3 s: the crossing's interpolation error
    assert np.any(a < b - 1e-3)


def test_compiled_sweep_is_the_array_formula_bit_for_bit():
    """One value-iteration step of the compiled sweep against the same step written with numpy
    arrays (gathers, multiply-adds, minimum with the clip): equal to the last bit, and the
    decrease is the array maximum of ``t - new``."""
    from reach.levelset.mintime_kernel import sweep

    rng = np.random.default_rng(7)
    n, V, K, cap = 5000, 3, 8, 2.5
    t = np.minimum(rng.uniform(0.0, 3.0, n), cap)
    corners = rng.integers(0, n, (n, V, K)).astype(np.uint32)
    weights = rng.dirichlet(np.ones(K), (n, V))
    dt = rng.uniform(0.0, 0.05, (n, V))
    valid = rng.random((n, V)) < 0.8
    new, change = sweep(t, corners, weights, dt, valid, cap)
    want = t.copy()
    for v in range(V):
        acc = weights[:, v, 0] * t[corners[:, v, 0]]
        for j in range(1, K):
            acc += weights[:, v, j] * t[corners[:, v, j]]
        acc += dt[:, v]
        np.minimum(want, np.where(valid[:, v], acc, cap), out=want)
    np.minimum(want, cap, out=want)
    assert np.array_equal(new, want) and np.any(new < t)
    assert change == float(np.max(t - want))
