"""3-D level-set baseline of the lumped lag model (theta, q, a) against exact references.

`sfe verify levelset --system lumped --model M` runs both level-set solvers of
:mod:`reach.levelset` (time-dependent, ``SolverSettings()``; minimum-time,
``MinTimeSettings(margin=1.0)``) on (theta, q, a) grids of N^3 nodes and compares their sets with
references that do not come from a level-set solver:

* **BRS** ``{t* <= T}``, ``t*`` the exact two-switch minimum time to hover
  (:func:`ocp.lumped.min_time`). The solvers start from the seed set ``{t* <= eps}``, given
  as the convex hull of the states that reach hover in exactly ``eps`` by bang-bang arcs
  (:func:`ocp.lumped.extremal_states`; the set is convex, the model being linear), and run to
  the horizon ``T - eps``. A state reaches the seed set within ``T - eps`` exactly when it
  reaches hover within ``T`` (dynamic programming), so the exact answer is ``{t* <= T}``,
  evaluated on every node. The seed set has to be a few cells wide; a point target cannot
  be represented on the grid.
* **FRS from hover** ``R(T)``. The solvers start from ``R(eps)`` (the hull of the states
  reached from hover in exactly ``eps`` by such arcs) and run to ``T - eps``: hover is an
  equilibrium, so ``R`` grows with ``T`` and the tube from ``R(eps)`` is ``R(T)``. The
  reference is the convex hull of the Monte Carlo switch sampler's end states at ``T``
  (:func:`reach.frs.switch_signs`, two switches, exact integration of the lumped model).

The grid is scaled (``z = x / half-width`` per axis, :class:`~reach.levelset.ScaledDynamics`)
so that the seed sets' distances weigh the three axes alike; the domain is the bounding box
of the largest set (``|a|`` at most the input bounds) plus a margin. Measures per set,
solver, N and T: on the N^3 nodes, the nodes the solver puts inside against those the
reference puts inside (missed and extra nodes as % of the reference's, and their sum, the
misclassified %), and the volumes (nodes x cell volume, rad^3/s^3); on the slices
``a = const``, the area error of the zero level (the solver's values interpolated linearly in
``a``) against the reference's section.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sysid.errors import InputError
from sysid.models import LumpedModel

#: grid sizes N (N^3 nodes); --quick
GRIDS = (41, 61, 81)
QUICK_GRIDS = (31, 41)
#: set times T [s]
TIMES = (0.08, 0.1)
#: time of the seed sets [s]
EPS = 0.065
#: slices a = fraction x the input bound on its side
SLICE_FRACTIONS = (-0.5, 0.0, 0.5)
#: lattice points per edge of the seed sets' arc durations (extremal_states)
N_EXTREMAL = 60
#: Monte Carlo trajectories and step [s] of the FRS reference
N_MC = 20000
MC_DT = 1e-4
#: nodes per axis of the exact BRS slices' lattice
SLICE_NODES = 301
#: the domain's half-widths over the largest set's extent
MARGIN = 1.15
#: the minimum-time solver's clip margin (its default 0.1 biases these thin sets at the
#: horizon: 17 % extra nodes instead of 3 % at N = 41, T = 0.1 s)
MIN_TIME_MARGIN = 1.0
SETS = ("brs", "frs")
METHODS = ("time-dependent", "min-time")


@dataclass(frozen=True)
class Problem:
    """One set's problem: model, half-widths of the scaled grid's domain, times."""

    model: LumpedModel
    mode: str
    half: tuple[float, float, float]
    times: tuple[float, ...]
    eps: float = EPS

    def dynamics(self):
        from reach.levelset import LumpedLagDynamics, ScaledDynamics

        return ScaledDynamics(LumpedLagDynamics(self.model), self.half)

    def grid(self, n: int):
        from reach.levelset import Grid

        return Grid.from_bounds(-1.0, 1.0, n, ndim=3)

    def seed(self):
        """The solvers' initial / target set in scaled coordinates."""
        from ocp.lumped import extremal_states
        from reach.levelset import ConvexHullSet

        direction = "backward" if self.mode == "brs" else "forward"
        pts = extremal_states(self.model, self.eps, N_EXTREMAL, direction)
        return ConvexHullSet(pts / np.asarray(self.half))

    def a_slices(self) -> dict[str, float]:
        """The slices' a [rad/s^2] by label (``lo50``: half the lower input bound)."""
        return {slice_label(f): f * (self.model.u_hi if f > 0 else -self.model.u_lo)
                for f in SLICE_FRACTIONS}


def slice_label(fraction: float) -> str:
    """``lo50``, ``0``, ``hi50`` for the fractions -0.5, 0, 0.5 of the input bounds."""
    if fraction == 0:
        return "0"
    return f"{'hi' if fraction > 0 else 'lo'}{round(abs(fraction) * 100)}"


def lumped_model(model) -> LumpedModel:
    """The lumped model of a pitch model; InputError without a lag."""
    from sysid.models import as_lumped

    lumped = as_lumped(model)
    if not isinstance(lumped, LumpedModel):
        raise InputError("the lumped level-set baseline needs actuator lags: this model has "
                         "none (--actuator none gives the double integrator, which `sfe "
                         "verify levelset` checks by default)")
    return lumped


def mc_frs(model: LumpedModel, T: float, n: int = N_MC, dt: float = MC_DT, seed: int = 0
           ) -> np.ndarray:
    """End states (n, 3) [rad, rad/s, rad/s^2] of the switch sampler with two switches from
    hover, integrated exactly (the lumped flow over each step of constant input)."""
    from ocp.lumped import flow
    from reach.frs import switch_signs
    from reach.simulate import n_steps

    k = n_steps(T, dt)
    signs = switch_signs(n, k, np.random.default_rng(seed), switches=2)
    x = (np.zeros(n),) * 3
    for row in signs:
        x = flow(*x, np.where(row > 0, model.u_hi, model.u_lo), dt, model.tau)
    return np.column_stack(x)


def problems(model: LumpedModel, times: tuple[float, ...]) -> dict[str, Problem]:
    """The BRS and FRS problems of ``model`` with domains from the largest set."""
    from scipy.optimize import linprog

    from ocp.lumped import extremal_states
    from reach.levelset import ConvexHullSet

    t_max = max(times)
    if not EPS < min(times):
        raise InputError(f"set times {times} must exceed the seed sets' {EPS:g} s")
    a_half = MARGIN * max(-model.u_lo, model.u_hi)
    out = {}
    for mode, direction in (("brs", "backward"), ("frs", "forward")):
        hull = ConvexHullSet(extremal_states(model, t_max, N_EXTREMAL, direction))
        eq = hull.equations
        # extents of the (convex) set where |a| <= a_half: linear programs
        bounds = [(None, None), (None, None), (-a_half, a_half)]
        ext = []
        for k in range(3):
            c = np.zeros(3)
            c[k] = 1.0
            hi = -linprog(-c, A_ub=eq[:, :3], b_ub=-eq[:, 3], bounds=bounds).fun
            lo = linprog(c, A_ub=eq[:, :3], b_ub=-eq[:, 3], bounds=bounds).fun
            ext.append(MARGIN * max(abs(hi), abs(lo)))
        ext[2] = min(ext[2], a_half)
        prob = Problem(model, mode, tuple(ext), tuple(times))
        widest = max(abs(a) for a in prob.a_slices().values())
        if widest > ext[2]:
            raise InputError(f"tau = {model.tau:g} s: within {t_max:g} s the {mode.upper()} "
                             f"reaches |a| <= {ext[2]:.3g} rad/s^2 only, short of the slice "
                             f"at a = {widest:.3g} (half the input bound); this check needs "
                             "a faster lag")
        out[mode] = prob
    return out


def _interp_a(values: np.ndarray, grid, z: float) -> np.ndarray:
    """The (theta, q) slice at scaled ``a = z``, linear in ``a`` between node planes."""
    f = float(grid.fractional_index((0.0, 0.0, z))[2])
    i = min(int(np.floor(f)), grid.shape[2] - 2)
    w = f - i
    return (1.0 - w) * values[:, :, i] + w * values[:, :, i + 1]


def _slice_grid(p: Problem, n: int):
    from reach.levelset import Grid

    return Grid.from_bounds([-p.half[0], -p.half[1]], [p.half[0], p.half[1]], [n, n])


def references(p: Problem, seed: int = 0) -> dict:
    """The reference sections ``{(T, a): polygon}`` and, for the FRS, the MC hulls by T."""
    from shapely.geometry import MultiPoint, Polygon

    from ocp.lumped import min_time
    from reach.levelset import ConvexHullSet, sublevel_polygon

    out: dict = {"sections": {}, "hulls": {}}
    if p.mode == "brs":
        g2 = _slice_grid(p, SLICE_NODES)
        th, q = (np.asarray(c) for c in g2.coords)
        for a in p.a_slices().values():
            t = min_time(p.model, *np.broadcast_arrays(th, q, a), wraps=0).time
            for T in p.times:
                out["sections"][(T, a)] = sublevel_polygon(g2, t - T)
        return out
    for T in p.times:
        hull = ConvexHullSet(mc_frs(p.model, T, seed=seed) / np.asarray(p.half))
        out["hulls"][T] = hull
        for a in p.a_slices().values():
            sec = hull.section(2, a / p.half[2]) * np.asarray(p.half[:2])
            out["sections"][(T, a)] = (MultiPoint(sec).convex_hull if len(sec) >= 3
                                       else Polygon())
    return out


def grid_case(p: Problem, n: int, refs: dict, threads: int = 0) -> tuple[list[dict], dict]:
    """Rows of one set and grid size (both solvers at every T) and the a = 0 sections of the
    solvers' sets by ``(method, T)``; ``threads`` of the time-dependent solver (0: its
    default; the values do not depend on it)."""
    from ocp.lumped import min_time
    from reach.geometry import compare_sets
    from reach.levelset import (
        MinTimeSettings,
        SolverSettings,
        solve,
        solve_min_time,
        sublevel_polygon,
    )

    grid, dyn, seed = p.grid(n), p.dynamics(), p.seed()
    horizon = max(p.times) - p.eps
    x = dyn.to_state(np.meshgrid(*grid.axes, indexing="ij"))
    if p.mode == "brs":
        t_star = min_time(p.model, *x, wraps=0).time
        inside = {T: t_star <= T for T in p.times}
        seed_wrong = int(np.sum((seed.on_grid(grid) <= 0) != (t_star <= p.eps)))
    else:
        z = np.meshgrid(*grid.axes, indexing="ij")
        inside = {T: refs["hulls"][T].contains(z) for T in p.times}
        seed_wrong = None
    td = solve(grid, dyn, seed, horizon, mode=p.mode, tube=True,
               settings=SolverSettings(threads=threads),
               save_times=[T - p.eps for T in p.times])
    mt = solve_min_time(grid, dyn, seed, horizon, mode=p.mode,
                        settings=MinTimeSettings(margin=MIN_TIME_MARGIN))
    g2 = _slice_grid(p, n)
    cell = float(np.prod(np.asarray(grid.spacing) * np.asarray(p.half)))
    rows, shapes = [], {}
    for T in p.times:
        ref = inside[T]
        n_ref = int(ref.sum())
        for method, values, wall, steps in (
                ("time-dependent", td.snapshots[T - p.eps], td.wall_s, td.n_steps),
                ("min-time", mt.value(T - p.eps), mt.wall_s, mt.n_iter)):
            est = values <= 0
            missed, extra = int(np.sum(ref & ~est)), int(np.sum(est & ~ref))
            row = {"set": p.mode, "method": method, "N": n, "T_s": T,
                   "nodes_reference": n_ref, "nodes_estimate": int(est.sum()),
                   "missed_pct": 100.0 * missed / n_ref, "extra_pct": 100.0 * extra / n_ref,
                   "misclassified_pct": 100.0 * (missed + extra) / n_ref,
                   "volume": float(est.sum()) * cell, "volume_reference": n_ref * cell,
                   "wall_s": wall, "n_steps": steps, "seed_nodes_wrong": seed_wrong}
            for label, a in p.a_slices().items():
                sec = sublevel_polygon(g2, _interp_a(values, grid, a / p.half[2]))
                m = compare_sets(sec, refs["sections"][(T, a)])
                row[f"slice_{label}_area_error_pct"] = m["area_error_pct"]
                row[f"slice_{label}_underestimate_pct"] = m["underestimate_pct"]
                if a == 0.0:
                    shapes[(method, T)] = sec
            rows.append(row)
    return rows, shapes


def plan(opts) -> dict:
    """Grid sizes and set times [s] of the run."""
    grids = opts.grids or (QUICK_GRIDS if opts.quick else GRIDS)
    return {"grids": tuple(sorted(set(grids))), "T": TIMES}


def check_size(opts, cfg: dict, probs: dict[str, Problem]) -> None:
    """Refuse grids whose solves exceed the work limits, before any runs."""
    from reach.levelset import (
        MinTimeSettings,
        SolverSettings,
        estimate_min_time_work,
        estimate_work,
    )
    from verification.cli_common import check_work

    memory, steps = 0.0, 0.0
    for n in cfg["grids"]:
        if n < 5:
            raise InputError(f"--grids {n} is invalid: need N >= 5")
        # a floor (the solvers hold several N^3 arrays) before the estimate, which itself
        # allocates N^2 per axis
        check_work(opts, f"sfe verify levelset --system lumped on a grid of {n}^3 nodes",
                   memory_bytes=4 * 8.0 * float(n) ** 3)
        for p in probs.values():
            grid, dyn = p.grid(n), p.dynamics()
            horizon = max(p.times) - p.eps
            m_td, s_td = estimate_work(grid, dyn, horizon, SolverSettings(),
                                       save_times=[T - p.eps for T in p.times])
            m_mt, s_mt = estimate_min_time_work(grid, dyn, horizon,
                                                MinTimeSettings(margin=MIN_TIME_MARGIN))
            memory, steps = max(memory, m_td, m_mt), steps + s_td + s_mt
    check_work(opts, "sfe verify levelset --system lumped on grids "
               f"{' '.join(map(str, cfg['grids']))}", memory_bytes=memory, steps=steps)
