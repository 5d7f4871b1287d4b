"""Time-dependent and minimum-time solvers on the double integrator vs the closed form."""

import numpy as np
import pytest
from shapely.geometry import Polygon

from ocp.double_integrator import brs_boundary, time_to_origin
from reach.geometry import compare_sets
from reach.levelset import (
    Ball,
    DoubleIntegratorDynamics,
    Grid,
    IsotropicSpeed,
    SolverSettings,
    one_sided,
    pad,
    solve,
    sublevel_polygon,
)
from reach.levelset.mintime import MinTimeSettings, solve_min_time
from sysid.errors import InputError
from sysid.models import DoubleIntegrator
from verification.references import disk_reachable_set


@pytest.mark.parametrize("u_lo,u_hi", [(-1.0, 1.0), (-0.6, 1.7)])
def test_reference_construction_matches_closed_form(u_lo, u_hi):
    """The Minkowski/shear construction with a vanishing disk is the origin's closed form."""
    exact = Polygon(brs_boundary(1.5, u_lo, u_hi, 1000))
    ref = disk_reachable_set("brs", 1.5, 1e-9, u_lo, u_hi)
    assert ref.symmetric_difference(exact).area < 1e-3 * exact.area
    # a disk target enlarges the set; the FRS is the mirror image
    big = disk_reachable_set("brs", 1.5, 0.05, u_lo, u_hi)
    assert big.area > exact.area * 1.02 and big.contains(exact.buffer(-1e-6))
    frs = disk_reachable_set("frs", 1.5, 0.05, u_lo, u_hi)
    assert frs.area == pytest.approx(big.area, rel=1e-9)


def test_reference_tube_union_is_stable():
    a = disk_reachable_set("brs", 2.0, 0.01, n_s=16).area
    b = disk_reachable_set("brs", 2.0, 0.01, n_s=128).area
    assert abs(a - b) < 1e-4 * b


def _run(n, scheme, T=1.0, r=0.01, mode="brs", **kw):
    g = Grid.from_bounds(-3.0, 3.0, n, ndim=2)
    s = SolverSettings(scheme=scheme, time_order=3 if scheme != "first" else 1, **kw)
    res = solve(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), r), T, mode=mode, settings=s)
    return compare_sets(sublevel_polygon(g, res.values), disk_reachable_set(mode, T, r)), res


def _one_cell_pct(n, T, r, mode="brs"):
    """Area of a one-cell band along the exact boundary, in % of the exact area: the
    discretization floor of a zero level located to within one node spacing."""
    exact = disk_reachable_set(mode, T, r)
    return exact.length * 6.0 / (n - 1) / exact.area * 100


def test_brs_small_target_error_is_bounded_and_converges():
    """A grid-scale target (r = 0.01, h = 0.06 / 0.03): whatever the sign of the error, the
    estimate adds no more than a one-cell band outside the exact set, and the error falls with
    N unless it is already at the one-cell floor."""
    e = {(n, s): _run(n, s)[0] for n in (101, 201) for s in ("first", "weno5")}
    for (n, _), m in e.items():
        assert m["overestimate_pct"] <= _one_cell_pct(n, 1.0, 0.01)
    for s in ("first", "weno5"):
        assert (e[(201, s)]["area_error_pct"] < e[(101, s)]["area_error_pct"]
                or e[(201, s)]["area_error_pct"] <= _one_cell_pct(201, 1.0, 0.01))
    for n in (101, 201):                       # the higher-order scheme is not worse
        assert e[(n, "weno5")]["area_error_pct"] <= e[(n, "first")]["area_error_pct"]


def test_brs_resolved_target_is_accurate():
    """With a target the grid resolves (r = 0.5) the value function is Lipschitz with kinks
    along the switching curve, where any consistent scheme is at least first order: the error
    is within a one-cell band and at least halves when h halves."""
    m101 = _run(101, "weno5", r=0.5)[0]
    m201 = _run(201, "weno5", r=0.5)[0]
    assert m201["area_error_pct"] <= _one_cell_pct(201, 1.0, 0.5)
    assert m201["area_error_pct"] <= m101["area_error_pct"] / 2


def test_frs_is_mirror_of_brs():
    _, b = _run(101, "weno5", T=0.8, r=0.1)
    _, f = _run(101, "weno5", T=0.8, r=0.1, mode="frs")
    assert np.allclose(b.values[:, ::-1], f.values, atol=1e-10)


def test_active_box_close_to_full_grid():
    """The box changes W only away from the front, so the zero level moves by less than the
    full grid's own error plus a one-cell band."""
    full, rf = _run(101, "weno5", r=0.3)
    boxed, rb = _run(101, "weno5", r=0.3, active_box=True)
    assert (abs(boxed["area"] - full["area"]) / full["area_true"] * 100
            <= full["area_error_pct"] + _one_cell_pct(101, 1.0, 0.3))


def test_exact_time_set_grows_without_the_freeze():
    """Monotonicity where the solver does not enforce it: without the min(V, 0) freeze
    (tube=False) the front of x' = c u, |u| <= 1 expands on its own, |x| <= r0 + c t. Every
    snapshot's set contains the previous one, and its area is that of the exact disk to
    within a one-cell band (the zero level of a smooth solution is located to within h)."""
    g = Grid.from_bounds(-1.0, 1.0, 81, ndim=2)
    c, r0, times = 0.8, 0.2, [0.1, 0.2, 0.3, 0.4, 0.5]
    r = solve(g, IsotropicSpeed(c), Ball((0.0, 0.0), r0), times[-1], mode="frs", tube=False,
              save_times=times)
    h = g.spacing[0]
    prev = Ball((0.0, 0.0), r0).on_grid(g) <= 0
    for t in times:
        inside = r.snapshots[t] <= 0
        assert np.all(inside[prev]), t          # nothing inside before is outside now
        assert inside.sum() > prev.sum(), t     # and the set grew
        radius = r0 + c * t
        area = sublevel_polygon(g, r.snapshots[t]).area
        assert abs(area - np.pi * radius**2) <= 2 * np.pi * radius * h, t
        prev = inside


def test_global_dissipation_more_diffusive_than_local():
    g = Grid.from_bounds(-3.0, 3.0, 101, ndim=2)
    areas = {}
    for d in ("global", "local"):
        r = solve(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.3), 1.0,
                  settings=SolverSettings(dissipation=d))
        areas[d] = sublevel_polygon(g, r.values).area
    exact = disk_reachable_set("brs", 1.0, 0.3).area   # local LF: at most a one-cell band over
    assert areas["global"] < areas["local"] <= exact * (1 + _one_cell_pct(101, 1.0, 0.3) / 100)


def test_tube_never_shrinks_and_set_mode_runs():
    g = Grid.from_bounds(-2.0, 2.0, 81, ndim=2)
    r = solve(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.2), 1.0, tube=True,
              save_times=[0.25, 0.5, 0.75], settings=SolverSettings.preset("high"))
    ts = sorted(r.snapshots)
    assert ts == [0.25, 0.5, 0.75, 1.0]
    for a, b in zip(ts, ts[1:]):
        assert np.all(r.snapshots[b] <= r.snapshots[a] + 1e-12)
    s = solve(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.2), 1.0, tube=False,
              settings=SolverSettings.preset("high"))
    # the exact-time set is part of the tube (reached at T, hence within T)
    n_set, n_tube = (s.values <= 0).sum(), (r.values <= 0).sum()
    assert 0 < n_set <= n_tube


def test_solver_rejects_bad_input():
    g = Grid.from_bounds(-1.0, 1.0, 21, ndim=2)
    dyn = DoubleIntegratorDynamics()
    with pytest.raises(InputError, match="horizon"):
        solve(g, dyn, Ball((0.0, 0.0), 0.2), 0.0)
    with pytest.raises(InputError, match="unknown"):
        SolverSettings(scheme="weno7")
    with pytest.raises(InputError, match="cfl"):
        SolverSettings(cfl=1.5)
    with pytest.raises(InputError, match="empty"):
        solve(g, dyn, np.ones(g.shape), 1.0)
    with pytest.raises(InputError, match="preset"):
        SolverSettings.preset("ultra")
    with pytest.raises(InputError, match="save_times"):
        solve(g, dyn, Ball((0.0, 0.0), 0.2), 1.0, save_times=[2.0])
    with pytest.raises(InputError, match="CFL steps"):      # T / dt overflows
        solve(g, dyn, Ball((0.0, 0.0), 0.2), 1e308)
    assert SolverSettings.preset("very_high").scheme == "weno5"


def test_library_defaults_are_the_cli_defaults():
    """One set of defaults: solve() without settings uses what `sfe levelset` uses."""
    from verification.cli_common import Parser
    from verification.commands import levelset as cmd

    sub = Parser(prog="sfe").add_subparsers()
    cmd.register(sub)
    args = sub.choices["levelset"].parse_args(["--set", "brs", "--grid", "21", "--T", "1"])
    d = SolverSettings()
    assert (args.scheme, args.time_order, args.cfl, args.dissipation, args.precision,
            args.active_box) == (d.scheme, d.time_order, d.cfl, d.dissipation, d.dtype,
                                 d.active_box)
    assert d.dissipation == "local" and SolverSettings.preset("very_high") == d
    assert args.cells_per_step == MinTimeSettings().cells_per_step


def test_float32_matches_float64():
    a, _ = _run(101, "weno5", r=0.1)
    b, _ = _run(101, "weno5", r=0.1, dtype="float32")
    # float32 round-off (6e-8 relative) over ~100 steps moves the zero level far less than 1e-4
    assert abs(a["area"] - b["area"]) < 1e-4 * a["area"]


@pytest.mark.parametrize("active_box", [False, True])
def test_workers_and_slabs_do_not_change_the_result(active_box):
    """Serial, process and thread workers over slabs of any size give identical values (the
    WENO epsilon is the whole grid's, not a slab's)."""
    g = Grid.from_bounds(-1.0, 1.0, 61, ndim=2)
    runs = [solve(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.1), 0.3,
                  save_times=[0.15],
                  settings=SolverSettings(dissipation="local", chunk_size=c, threads=t,
                                          workers=wk, active_box=active_box))
            for t, wk, c in ((1, "process", 10**6), (2, "process", 500), (3, "process", 300),
                             (2, "thread", 1000), (1, "process", 200))]
    for r in runs[1:]:
        for t in (0.15, 0.3):
            assert np.array_equal(r.snapshots[t], runs[0].snapshots[t])
    with pytest.raises(ValueError):
        SolverSettings(workers="mpi")


def test_periodic_axis_across_slabs():
    """A front crossing the periodic seam: slabs and workers agree with one whole-grid slab."""
    g = Grid.from_bounds([-1.0, -1.0], [1.0, 1.0], [48, 41], periodic=[True, False])
    runs = [solve(g, IsotropicSpeed(0.5), Ball((0.9, 0.0), 0.25), 0.4, mode="frs",
                  settings=SolverSettings(chunk_size=c, threads=t))
            for t, c in ((1, 10**6), (2, 300), (3, 150))]
    for r in runs[1:]:
        assert np.array_equal(r.values, runs[0].values)
    assert (runs[0].values[0] <= 0).any() and (runs[0].values[-1] <= 0).any()   # wraps


def test_one_step_is_the_whole_grid_formula():
    """One forward-Euler step over many slabs and two workers equals the textbook update on
    the whole grid: W - dt max(Hhat, 0) with the local Lax-Friedrichs Hamiltonian of the
    double integrator, Hhat = -(p1 x2 - |p2|) - sum_k alpha_k (p+_k - p-_k) / 2."""
    g = Grid.from_bounds([-2.0, -1.5], [2.0, 1.5], [53, 47])
    w0 = Ball((0.3, -0.2), 0.4).on_grid(g) + 0.05 * np.sin(3 * g.coords[0]) * g.coords[1]
    s = SolverSettings(time_order=1, dissipation="local", chunk_size=200, threads=2)
    res = solve(g, DoubleIntegratorDynamics(), w0, 0.004, settings=s)
    assert res.n_steps == 1
    dms, dps = zip(*(one_sided(pad(w0, ax, 3, 3, False), ax, g.spacing[ax], "weno5")
                     for ax in range(2)))
    x2 = g.coords[1]
    p1, p2 = [(a + b) / 2 for a, b in zip(dms, dps)]
    hhat = -(p1 * x2 - np.abs(p2)) - (np.abs(x2) * (dps[0] - dms[0])
                                      + 1.0 * (dps[1] - dms[1])) / 2
    expected = w0 - 0.004 * np.maximum(hhat, 0.0)
    assert np.abs(res.values - expected).max() < 1e-12


# --- minimum-time solver ------------------------------------------------------------------
def _mt(n, r, T=1.5, mode="brs", u=(-1.0, 1.0)):
    g = Grid.from_bounds(-3.0, 3.0, n, ndim=2)
    res = solve_min_time(g, DoubleIntegratorDynamics(DoubleIntegrator(*u)), Ball((0.0, 0.0), r), T,
                   mode=mode)
    return g, res


def test_min_time_against_time_to_origin():
    """The disk contains the origin, so t_disk <= t_origin; the solver respects that (up to
    its error) and is close to it away from the target."""
    g, res = _mt(201, 0.1, T=2.0)
    assert res.converged
    x1, x2 = np.meshgrid(*g.axes, indexing="ij")
    t0 = time_to_origin(x1, x2)[0]
    m = (t0 > 0.8) & (t0 < 1.8)
    d = res.times[m] - t0[m]
    # above: solver error of a few one-cell steps (h / max|f| = 0.01 s each)
    assert np.all(np.isfinite(d)) and np.percentile(d, 95) < 0.1
    # below: from the disk's edge the origin is at most ~2 sqrt(r) = 0.63 s away
    assert np.median(d) < 0.0 and np.median(d) > -2 * np.sqrt(0.1)
    assert np.all(res.times[(t0 < 1.5)] < np.inf)


def test_min_time_sets_converge_to_exact():
    errs = []
    for n in (101, 201):
        g, res = _mt(n, 0.3)
        m = compare_sets(sublevel_polygon(g, res.value(1.5)),
                         disk_reachable_set("brs", 1.5, 0.3))
        errs.append(m["area_error_pct"])
    assert errs[1] < errs[0] and errs[1] <= _one_cell_pct(201, 1.5, 0.3)


def test_min_time_frs_mirrors_brs_and_asymmetric_bounds():
    _, b = _mt(101, 0.2, T=1.0, u=(-0.7, 1.3))
    g, f = _mt(101, 0.2, T=1.0, mode="frs", u=(-0.7, 1.3))
    assert np.allclose(np.nan_to_num(b.times[:, ::-1], posinf=9), np.nan_to_num(f.times,
                       posinf=9), atol=1e-9)
    m = compare_sets(sublevel_polygon(g, f.value(1.0)),
                     disk_reachable_set("frs", 1.0, 0.2, -0.7, 1.3))
    exact = disk_reachable_set("frs", 1.0, 0.2, -0.7, 1.3)        # within a one-cell band
    assert m["area_error_pct"] <= exact.length * g.spacing[0] / exact.area * 100


def test_min_time_rejects_bad_input():
    g = Grid.from_bounds(-1.0, 1.0, 21, ndim=2)
    with pytest.raises(InputError, match="horizon"):
        solve_min_time(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.2), -1.0)
    with pytest.raises(InputError, match="cells_per_step"):
        MinTimeSettings(cells_per_step=0)
    _, res = _mt(41, 0.3, T=1.0)
    with pytest.raises(InputError, match="horizon"):
        res.value(2.0)


@pytest.mark.parametrize("solver", ["time-dependent", "min-time"])
@pytest.mark.parametrize("dims", [2, 3])
def test_work_estimates_bound_the_allocations(solver, dims):
    """The memory `sfe levelset` checks up front is at least what the solver allocates (the
    traced peak of its numpy arrays, single process) and within 4x of it, so the limit
    refuses no run that would fit in a quarter of it."""
    import tracemalloc

    from reach.levelset import LumpedLagDynamics, estimate_min_time_work, estimate_work
    from sysid.models import LumpedModel

    if dims == 2:
        g, dyn = Grid.from_bounds(-3.0, 3.0, 201, ndim=2), DoubleIntegratorDynamics()
    else:
        g = Grid.from_bounds([-1.0, -1.5, -1.2], [1.0, 1.5, 1.2], [31, 31, 31])
        dyn = LumpedLagDynamics(LumpedModel(-1.0, 1.0, 0.1))
    target, T = Ball((0.0,) * dims, 0.2), 0.3
    s = SolverSettings(threads=1, chunk_size=2000)   # small slabs: the grid's arrays dominate
    # numba's first call of a compiled kernel allocates (loading it), not the solver's arrays
    small = Grid.from_bounds([-3.0] * dims, [3.0] * dims, [7] * dims)
    solve_min_time(small, dyn, Ball((0.0,) * dims, 2.0), 0.1)
    tracemalloc.start()
    if solver == "time-dependent":            # a few steps: the arrays do not depend on T
        estimate = estimate_work(g, dyn, 0.02, s, save_times=[0.01])[0]
        solve(g, dyn, target, 0.02, settings=s, save_times=[0.01])
    else:
        estimate = estimate_min_time_work(g, dyn, T)[0]
        solve_min_time(g, dyn, target, T)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak <= estimate <= 4 * peak


def test_a_failing_process_worker_keeps_its_exception_type_and_traceback(monkeypatch):
    """A bug in a forked worker reaches the caller as the same exception type, with the
    worker's traceback as its cause (not a repr inside a RuntimeError)."""
    from reach.levelset.stages import Stages

    real = Stages.run_band

    def broken(self, j, job):
        if j > 0:
            raise ZeroDivisionError("band arithmetic")
        return real(self, j, job)

    monkeypatch.setattr(Stages, "run_band", broken)
    g = Grid.from_bounds(-1.0, 1.0, 61, ndim=2)
    with pytest.raises(ZeroDivisionError, match="band arithmetic") as exc:
        solve(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.1), 0.05,
              settings=SolverSettings(chunk_size=500, threads=2, workers="process"))
    cause = str(exc.value.__cause__)
    assert "in a level-set worker" in cause and ", in broken" in cause
    assert "ZeroDivisionError: band arithmetic" in cause
