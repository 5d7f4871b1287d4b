"""`sfe frs`: Monte Carlo forward reachable set from hover (science §2)."""

from __future__ import annotations

import argparse
import time

import numpy as np

from reach.frs import DEFAULT_N_TRAJ, SAMPLERS, SWITCHES, estimate, sample, sample_work
from reach.geometry import BOUNDARIES, THESIS_ALPHA
from reach.plant import DEFAULT_SCHEME, THESIS_SCHEME
from reach.simulate import DEFAULT_DT, INTEGRATION_SCHEMES, step_count
from verification import io
from verification.cli_common import (
    add_model_args,
    add_output_args,
    check_work,
    emit,
    int_at_least,
    models_from_args,
    nonneg_float,
    positive_float,
    progress,
)
from verification.commands.frs_coupled import axes_list

#: metrics averaged over realizations (the region checks take the worst realization)
AVERAGED = ("area_rad2_s", "area_deg2_s", "theta_min_deg", "theta_max_deg", "q_min_deg_s",
            "q_max_deg_s", "centroid_deg")


def probability(text: str) -> float:
    """A probability in (0, 1] (argparse type)."""
    v = positive_float(text)
    if v > 1:
        raise argparse.ArgumentTypeError(f"{text} must be in (0, 1]")
    return v


def percent(text: str) -> float:
    """A percentage in (0, 100] (argparse type)."""
    v = positive_float(text)
    if v > 100:
        raise argparse.ArgumentTypeError(f"{text} must be in (0, 100]")
    return v


def add_scheme_arg(p: argparse.ArgumentParser) -> None:
    """``--scheme``: the integration of every simulation (one default, exact)."""
    p.add_argument("--scheme", choices=INTEGRATION_SCHEMES, default=DEFAULT_SCHEME,
                   help=f"integration ({DEFAULT_SCHEME}; {THESIS_SCHEME} reproduces the "
                   "thesis' tables)")


def add_sampler_args(p: argparse.ArgumentParser) -> None:
    """Sampler and boundary options shared by the FRS commands."""
    p.add_argument("--sampler", choices=SAMPLERS, default="switch",
                   help="switch: one-switch boundary sampler (default); thesis: p_c/N_switch")
    p.add_argument("--pc", type=probability, default=0.1,
                   help="thesis sampler: probability in (0, 1] of never switching (0.1)")
    p.add_argument("--n-switch", type=percent, default=100.0,
                   help="thesis sampler: sampling percentage in (0, 100] (100)")
    p.add_argument("--switches", type=int, choices=SWITCHES, default=1,
                   help="switch sampler: switches per trajectory (1)")
    p.add_argument("--boundary", choices=BOUNDARIES, default="hull",
                   help="hull (default) or alpha shape")
    p.add_argument("--alpha", type=nonneg_float, default=THESIS_ALPHA,
                   help=f"alpha-shape parameter in rad units ({THESIS_ALPHA:g}, the thesis'); a "
                   "large alpha "
                   "may split the set or leave end states out (counted and warned in the result)")
    p.add_argument("--dt", type=positive_float, default=DEFAULT_DT,
                   help=f"step [s] ({DEFAULT_DT:g})")
    add_scheme_arg(p)
    p.add_argument("--seed", type=int_at_least(0), default=0, help="random seed (0)")


def add_uncertain_args(p: argparse.ArgumentParser, nodes: int):
    """``--uncertain N`` and its options (parameter draws from the model's covariance); returns
    the argument group."""
    g = p.add_argument_group("parameter uncertainty (docs/uncertainty.md)")
    g.add_argument("--uncertain", type=int_at_least(1), default=None, metavar="N",
                   help="draw N parameter sets (M0, M1, M2) from the model's covariance and "
                   "map the fraction of draws per (theta, q) node and the regions held by at "
                   "least 5, 50 and 95 %% of them")
    g.add_argument("--tau-rel-sd", type=nonneg_float, default=0.0,
                   help="with --uncertain: relative sd of each rotor lag (0: lags not drawn)")
    g.add_argument("--grid", type=int_at_least(3), default=nodes,
                   help=f"with --uncertain: grid nodes per axis over the draws' sets ({nodes})")
    return g


def register(sub) -> None:
    p = sub.add_parser("frs", help="Monte Carlo forward reachable set from hover",
                       description="Monte Carlo FRS of bang-bang inputs from hover (science §2).")
    add_model_args(p, multiple=True)
    p.add_argument("--T-forward", "--T", dest="T", type=positive_float, default=0.1,
                   help="forward window T_F [s] (0.1)")
    p.add_argument("--n-traj", type=int_at_least(3), default=DEFAULT_N_TRAJ,
                   help=f"trajectories ({DEFAULT_N_TRAJ})")
    p.add_argument("--realizations", type=int_at_least(1), default=1,
                   help="independent sets (seeds seed..seed+R-1); metrics are their means")
    p.add_argument("--axes", type=axes_list, default=None, metavar="pitch,roll",
                   help="the coupled FRS of pitch and roll sharing the rotors (one model file "
                   "with a [roll] table): the 4-D set's projections, the pitch set under a roll "
                   "demand of 0, 50 and 100 %%, and the pitch authority left")
    add_sampler_args(p)
    add_uncertain_args(p, 101)
    add_output_args(p)
    p.set_defaults(func=run)


def _summary(per_set: list[dict]) -> dict:
    """One realization's metrics, or the means (with ``_std``) of several."""
    summary = dict(per_set[0])
    if len(per_set) > 1:
        for key in AVERAGED:
            vals = np.array([d[key] for d in per_set], dtype=float)
            summary[key] = vals.mean(axis=0).tolist() if vals.ndim > 1 else float(vals.mean())
            if vals.ndim == 1:
                summary[f"{key}_std"] = float(vals.std(ddof=1))
        summary["n_parts"] = max(d["n_parts"] for d in per_set)
        summary["n_outside"] = max(d["n_outside"] for d in per_set)
        summary["warnings"] = sorted({w for d in per_set for w in d["warnings"]})
    return summary


def _one(model, args, bar):
    t0 = time.perf_counter()
    results = []
    for r in bar:
        s = sample(model, args.T, args.n_traj, sampler=args.sampler, dt=args.dt,
                   scheme=args.scheme, seed=args.seed + r, p_c=args.pc, n_switch=args.n_switch,
                   switches=args.switches)
        region, mt = estimate(s, args.boundary, args.alpha)
        results.append((s, region, mt.to_dict()))
    wall = (time.perf_counter() - t0) / len(results)
    s, region, _ = results[0]
    summary = _summary([res[2] for res in results])
    summary.update(n_traj=args.n_traj, wall_s=wall, realizations=len(results),
                   params=s.params | {"boundary": args.boundary, "alpha": args.alpha})
    return s, region, summary


def _rings(region) -> list[dict]:
    """Boundary vertices in degrees, one row per vertex, with its polygon and ring index
    (ring 0 is a polygon's exterior, 1.. its holes)."""
    rows = []
    for part, poly in enumerate(getattr(region, "geoms", [region])):
        for ring_i, ring in enumerate([poly.exterior, *poly.interiors]):
            rows += [{"theta_deg": np.degrees(x), "q_deg_s": np.degrees(y), "part": part,
                      "ring": ring_i} for x, y in ring.coords]
    return rows


def write_outputs(out, sets, summaries, args) -> None:
    """NPZ, boundary CSV and JSON per set and one figure, staged into ``out`` together."""
    from verification.plots import frs_figure

    with io.staged(out) as d:
        used: set[str] = set()
        for (_, s, region), summary in zip(sets, summaries):
            stem = io.safe_name(f"frs_{s.params['model']}_{s.params['actuator']}")
            while stem in used:                      # two models of the same name
                stem += "_"
            used.add(stem)
            io.write_npz(d / f"{stem}.npz", theta=s.theta, q=s.q, a=s.a,
                         params=io.dumps(s.params))
            io.write_csv(d / f"{stem}_boundary.csv", _rings(region),
                         ["theta_deg", "q_deg_s", "part", "ring"])
            io.write_json(d / f"{stem}.json", summary)
        io.write_figure(d / "frs.png", frs_figure(
            [(label, s.points, region) for label, s, region in sets],
            f"FRS, T = {args.T:g} s, {args.sampler} sampler, n = {args.n_traj}"))


def run(args) -> None:
    if args.axes is not None:
        from verification.commands.frs_coupled import run_coupled

        return run_coupled(args)
    models = models_from_args(args)
    if args.uncertain is not None:
        from verification.commands.uncertain_runs import run_frs_command

        return run_frs_command(args, models)
    mem, steps = sample_work(args.n_traj, args.T, args.dt, args.realizations)
    check_work(args, f"{len(models)} model(s) x {args.realizations} set(s) x {args.n_traj} "
               f"trajectories x {step_count(args.T, args.dt):.3g} steps",
               memory_bytes=mem, steps=steps * len(models))
    # imported before the timing (wall_s measures the work, not the start-up)
    import numpy.random  # noqa: F401
    import shapely  # noqa: F401
    if args.boundary == "alpha":
        import alphashape  # noqa: F401
    sets, summaries = [], []
    for m in models:
        bar = progress(range(args.realizations), args, desc=f"frs {m.name}")
        s, region, summary = _one(m, args, bar)
        sets.append((f"{m.name} ({m.actuator})", s, region))
        summaries.append(summary)
    if args.out is not None:                 # an empty --out is refused by io.staged
        write_outputs(args.out, sets, summaries, args)
    result = summaries[0] if len(summaries) == 1 else {"sets": summaries}
    lines = [f"{s['params']['model']:>13} ({s['params']['actuator']}): area "
             f"{s['area_rad2_s']:.3f} rad^2/s = {s['area_deg2_s']:.0f} deg^2/s, theta "
             f"[{s['theta_min_deg']:.2f}, {s['theta_max_deg']:.2f}] deg, q "
             f"[{s['q_min_deg_s']:.1f}, {s['q_max_deg_s']:.1f}] deg/s, {s['wall_s']:.3f} s"
             + "".join(f"\n  warning: {w}" for w in s["warnings"]) for s in summaries]
    emit(args, result, "\n".join(lines))
