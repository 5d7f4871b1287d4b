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

import time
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
        inside = {T: refs["hulls"][T].signed_distance(z) <= 0 for T in p.times}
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


def plan(args) -> dict:
    """Grid sizes and set times [s] of the run."""
    grids = args.grids or (QUICK_GRIDS if args.quick else GRIDS)
    return {"grids": tuple(sorted(set(grids))), "T": TIMES}


def _check_size(args, cfg: dict, probs: dict[str, Problem]) -> None:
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
        check_work(args, f"sfe verify levelset --system lumped on a grid of {n}^3 nodes",
                   memory_bytes=4 * 8.0 * float(n) ** 3)
        for p in probs.values():
            grid, dyn = p.grid(n), p.dynamics()
            horizon = max(p.times) - p.eps
            m_td, s_td = estimate_work(grid, dyn, horizon, SolverSettings(),
                                       save_times=[T - p.eps for T in p.times])
            m_mt, s_mt = estimate_min_time_work(grid, dyn, horizon,
                                                MinTimeSettings(margin=MIN_TIME_MARGIN))
            memory, steps = max(memory, m_td, m_mt), steps + s_td + s_mt
    check_work(args, "sfe verify levelset --system lumped on grids "
               f"{' '.join(map(str, cfg['grids']))}", memory_bytes=memory, steps=steps)


def _case(mode: str, n: int, *, problems: dict, refs: dict, threads: int):
    """One task: one set on one grid size."""
    return grid_case(problems[mode], n, refs[mode], threads)


def run(args) -> dict:
    """The 3-D baseline of ``args.model`` / ``args.actuator``; each (set, N) is one task on
    the executor of ``--workers``/``--scheduler``. Writes the report into ``args.out``."""
    from ocp.lumped import extremal_states
    from reach.levelset import ConvexHullSet, SolverSettings
    from sysid.models import load_model
    from verification import io
    from verification.cli_common import executor_from_args

    if args.model is None:
        raise InputError("--system lumped needs --model (aft, half-aft, neutral, "
                         "half-forward, forward or a model .toml)")
    pitch = load_model(args.model, args.actuator)
    model = lumped_model(pitch)
    cfg = plan(args)
    probs = problems(model, cfg["T"])
    _check_size(args, cfg, probs)
    t_all = time.perf_counter()
    refs = {mode: references(p, seed=args.seed) for mode, p in probs.items()}
    cases = [{"mode": mode, "n": n} for n in sorted(cfg["grids"], reverse=True)
             for mode in SETS]                             # largest grid first: balance
    with executor_from_args(args) as ex:
        threads = 0 if ex.backend == "serial" else 1
        out = ex.map(_case, cases, shared={"problems": probs, "refs": refs,
                                           "threads": threads},
                     desc="verify levelset (lumped)")
    by = {(c["mode"], c["n"]): o for c, o in zip(cases, out)}
    rows, shapes = [], {}
    for mode in SETS:
        for n in cfg["grids"]:
            rows += by[(mode, n)][0]
            shapes.update({(mode, n) + k: v for k, v in by[(mode, n)][1].items()})
    # the MC reference against the deterministic extremal states' hull (same family)
    mc_volume = []
    for T in cfg["T"]:
        p = probs["frs"]
        det = ConvexHullSet(extremal_states(model, T, N_EXTREMAL, "forward")
                            / np.asarray(p.half)).volume
        mc_volume.append({"T_s": T, "ratio": refs["frs"]["hulls"][T].volume / det})
    s = SolverSettings()
    result = {"system": "lumped", "rows": rows, "wall_s": time.perf_counter() - t_all,
              "settings": {"model": pitch.name, "actuator": pitch.actuator,
                           "u_lo": model.u_lo, "u_hi": model.u_hi, "tau_s": model.tau,
                           "grids": list(cfg["grids"]), "T_s": list(cfg["T"]),
                           "seed_time_s": EPS,
                           "half_widths": {m: list(p.half) for m, p in probs.items()},
                           "slices_a": {k: v for k, v in probs["brs"].a_slices().items()},
                           "time_dependent": f"{s.scheme.upper()}, TVD-RK{s.time_order}, "
                           f"{s.dissipation} Lax-Friedrichs, CFL {s.cfl:g}, {s.dtype}",
                           "extremal_lattice": N_EXTREMAL, "mc_trajectories": N_MC,
                           "mc_dt_s": MC_DT, "seed": args.seed, "slice_nodes": SLICE_NODES},
              "mc_volume_ratio": mc_volume,
              "checks": checks(rows, cfg, mc_volume)}
    if args.out:
        with io.staged(args.out) as d:
            write_report(d, result, shapes, refs, probs, cfg, args)
    return result


def _row(rows, mode, method, n, T) -> dict:
    (r,) = [r for r in rows if r["set"] == mode and r["method"] == method and r["N"] == n
            and r["T_s"] == T]
    return r


def checks(rows: list[dict], cfg: dict, mc_volume: list[dict]) -> list[dict]:
    """The report's conclusions, each checked on the run's rows (``held`` None: not testable
    with one grid size)."""
    grids, ts = sorted(cfg["grids"]), cfg["T"]
    out = []
    for mode in SETS:
        for method in METHODS:
            claim = f"{mode.upper()}, {method}: the misclassified fraction falls as N grows"
            if len(grids) < 2:
                out.append({"claim": claim, "held": None, "detail": "one grid size only"})
                continue
            seqs = [(T, [_row(rows, mode, method, n, T)["misclassified_pct"] for n in grids])
                    for T in ts]
            fails = [(T, e) for T, e in seqs if any(b >= a for a, b in zip(e, e[1:]))]
            out.append({"claim": claim, "held": not fails, "detail": "; ".join(
                f"T = {T:g} s: {' -> '.join(f'{v:.2f}' for v in e)} %"
                for T, e in (fails or seqs))})
        pairs = [(n, T, _row(rows, mode, "min-time", n, T)["misclassified_pct"],
                  _row(rows, mode, "time-dependent", n, T)["misclassified_pct"])
                 for n in grids for T in ts]
        worse = [q for q in pairs if q[2] >= q[3]]
        out.append({"claim": f"{mode.upper()}: min-time misclassifies fewer nodes than "
                    "time-dependent at every N and T", "held": not worse,
                    "detail": f"{len(pairs) - len(worse)} of {len(pairs)} cases" + (
                        "; not at " + ", ".join(f"N = {n}, T = {T:g} s ({a:.2f} vs "
                                                f"{b:.2f} %)" for n, T, a, b in worse)
                        if worse else "")})
    td = [r for r in rows if r["method"] == "time-dependent"]
    under = [r for r in td if r["missed_pct"] > r["extra_pct"]]
    out.append({"claim": "time-dependent: the error is mostly underestimation (missed nodes "
                "exceed extra nodes)", "held": len(under) == len(td),
                "detail": f"{len(under)} of {len(td)} cases; largest extra "
                f"{max(r['extra_pct'] for r in td):.2f} %"})
    seeds = [r for r in rows if r["seed_nodes_wrong"] is not None and r["method"] == "min-time"
             and r["T_s"] == ts[0]]
    out.append({"claim": "the BRS seed hull holds the nodes of the exact {t* <= eps} but for "
                "at most one in a hundred", "held": all(
                    r["seed_nodes_wrong"] <= 0.01 * r["nodes_reference"] for r in seeds),
                "detail": ", ".join(f"N = {r['N']}: {r['seed_nodes_wrong']} nodes differ"
                                    for r in seeds)})
    out.append({"claim": "the MC reference's hull and the extremal states' hull (the same "
                "two-switch family on a lattice) agree in volume within 0.5 %",
                "held": all(abs(v["ratio"] - 1.0) <= 0.005 for v in mc_volume),
                "detail": ", ".join(f"T = {v['T_s']:g} s: MC / lattice {v['ratio']:.4f}"
                                    for v in mc_volume)})
    return out


def figure(shapes, refs, cfg):
    """The a = 0 sections at the largest N: reference, both solvers; BRS and FRS by T."""
    from verification.plots import plot_outline, plt  # the CLI has selected Agg

    n = max(cfg["grids"])
    ts = cfg["T"]
    fig, axes = plt.subplots(2, len(ts), figsize=(4.4 * len(ts), 7.6), squeeze=False)
    for i, mode in enumerate(SETS):
        for ax, T in zip(axes[i], ts):
            label = "exact t* <= T" if mode == "brs" else "MC switch sampler (hull)"
            plot_outline(ax, refs[mode]["sections"][(T, 0.0)], "k-", label=label, lw=1.6)
            for j, method in enumerate(METHODS):
                plot_outline(ax, shapes[(mode, n, method, T)], "--", label=method,
                             color=f"C{j}", lw=1.0)
            ax.legend(fontsize=7)
            ax.set_title(f"{mode.upper()} T = {T:g} s, a = 0, N = {n}", fontsize=9)
            ax.set_xlabel("theta [rad]")
            ax.set_ylabel("q [rad/s]")
    fig.tight_layout()
    return fig


TABLE = [("set", "set"), ("method", "method"), ("N", "N"), ("T_s", "T [s]"),
         ("nodes_reference", "reference nodes"), ("nodes_estimate", "solver nodes"),
         ("missed_pct", "missed [%]"), ("extra_pct", "extra [%]"),
         ("misclassified_pct", "misclassified [%]")] + [
    (f"slice_{slice_label(f)}_area_error_pct", f"slice {slice_label(f)} area error [%]")
    for f in SLICE_FRACTIONS] + [("wall_s", "wall [s]")]


def write_report(out, result, shapes, refs, probs, cfg, args) -> None:
    """CSV, JSON, figure and Markdown report into ``out`` (a staging directory)."""
    from verification import io
    from verification.report import check_lines

    rows, st = result["rows"], result["settings"]
    io.write_csv(out / "levelset_lumped.csv", rows)
    io.write_json(out / "levelset_lumped.json", result)
    io.write_figure(out / "levelset_lumped.png", figure(shapes, refs, cfg))
    act = f" --actuator {args.actuator}" if args.actuator else ""
    halves = "; ".join(f"{m.upper()} theta +-{h[0]:.3g} rad, q +-{h[1]:.3g} rad/s, a +-"
                       f"{h[2]:.4g} rad/s^2" for m, h in st["half_widths"].items())
    lines = ["# Level-set baseline of the lumped lag model (3-D)", "",
             f"Rerun: `sfe verify levelset --system lumped --model {args.model}{act}"
             + (" --quick" if args.quick else "")
             + f" --grids {' '.join(map(str, cfg['grids']))} --seed {args.seed} --out DIR`.",
             "", __doc__.split("\n\n", 1)[1].strip(), "",
             f"This run: {st['model']} (actuators {st['actuator']}), u in "
             f"[{st['u_lo']:.4g}, {st['u_hi']:.4g}] rad/s^2, tau = {st['tau_s']:.4g} s; seed "
             f"sets at eps = {st['seed_time_s']:g} s ({st['extremal_lattice']} lattice points "
             f"per edge); T = {', '.join(f'{t:g}' for t in st['T_s'])} s; N = "
             f"{', '.join(map(str, st['grids']))}; domains {halves}; time-dependent numerics "
             f"{st['time_dependent']}; slices a = "
             + ", ".join(f"{v:.4g} ({k})" for k, v in st["slices_a"].items())
             + f" rad/s^2, exact BRS sections on {st['slice_nodes']}^2 nodes; MC "
             f"{st['mc_trajectories']} trajectories, dt = {st['mc_dt_s']:g} s, seed "
             f"{st['seed']}.", "", "## Checks", ""]
    lines += check_lines(result["checks"])
    lines += ["", "![a = 0 sections](levelset_lumped.png)", "",
              "| " + " | ".join(h for _, h in TABLE) + " |",
              "|" + "---|" * len(TABLE)]
    for r in rows:
        cells = []
        for k, _ in TABLE:
            v = r[k]
            cells.append(f"{v:.2f}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    io.write_text(out / "levelset_lumped.md", "\n".join(lines) + "\n")
