"""`sfe frs --uncertain` and `sfe brs --uncertain`: the probabilistic FRS and BRS of one or more
models (:mod:`verification.uncertainty`) from the command's options, with their outputs."""

from __future__ import annotations

import numpy as np

from reach.probabilistic import LEVELS
from sysid.models import PitchModel
from verification.uncertainty import (
    UncertainRun,
    brs_summary,
    contour_rows,
    frs_summary,
    probability_figure,
    regions_of,
    run_uncertain,
)

__all__ = ["run_frs_command", "run_brs_command", "CONTOUR_COLUMNS"]

#: columns of the contour CSV files
CONTOUR_COLUMNS = ["level", "part", "ring", "theta_deg", "q_deg_s"]


def _check_cli(args, models: list[PitchModel]) -> None:
    """Refuse option combinations and models ``--uncertain`` cannot serve (InputError,
    ModelError: status 2, one line)."""
    from sysid.errors import InputError, ModelError

    if getattr(args, "realizations", 1) > 1:
        raise InputError("--uncertain samples one set per parameter draw: use --realizations 1")
    if args.boundary != "hull":
        raise InputError("--uncertain bounds every draw's set by its convex hull: "
                         "--boundary alpha is not supported")
    for m in models:
        if m.covariance is None:
            raise ModelError(f"model {m.name!r} has no covariance of (M0, M1, M2): --uncertain "
                             "needs a [covariance] matrix in the model file")
        if args.tau_rel_sd > 0 and m.tau_s is None:
            raise InputError(f"model {m.name!r} has no rotor lags (actuator none): "
                             "--tau-rel-sd needs them")


def _sampler(args) -> dict:
    return dict(sampler=args.sampler, dt=args.dt, scheme=args.scheme, p_c=args.pc,
                n_switch=args.n_switch, switches=args.switches)


def _run(args, model: PitchModel) -> UncertainRun:
    from verification.cli_common import progress

    return run_uncertain(model, args.uncertain, args.T, args.n_traj, nodes=args.grid,
                         tau_rel_sd=args.tau_rel_sd, seed=args.seed,
                         progress=lambda it: progress(it, args, desc=f"draws {model.name}"),
                         **_sampler(args))


def _frs_line(s: dict) -> str:
    lv = {round(100 * r["level"]): r for r in s["levels"]}
    d = s["draws"]
    h = lv[50]["hausdorff_to_nominal"]
    return (f"{s['model']:>13} ({s['actuator']}): {d['n_draws']} draws ({d['n_rejected']} "
            f"rejected); area nominal {s['nominal']['area_rad2_s']:.3f}, 5 % "
            f"{lv[5]['area_rad2_s']:.3f}, 50 % {lv[50]['area_rad2_s']:.3f}, 95 % "
            f"{lv[95]['area_rad2_s']:.3f} rad^2/s; 50 % region within "
            f"{'-' if h is None else f'{h:.3g}'} of nominal; {s['wall_s']:.2f} s")


def run_frs_command(args, models: list[PitchModel]) -> None:
    """``sfe frs --uncertain N``: the probabilistic FRS of each model (JSON, ``--out``)."""
    from reach.probabilistic import uncertain_work
    from reach.simulate import step_count
    from verification import io
    from verification.cli_common import check_work, emit

    _check_cli(args, models)
    mem, steps = uncertain_work(args.uncertain, args.n_traj, args.T, args.dt,
                                float(args.grid) ** 2, lags_drawn=args.tau_rel_sd > 0)
    check_work(args, f"{len(models)} model(s) x {args.uncertain} draws x {args.n_traj} "
               f"trajectories x {step_count(args.T, args.dt):.3g} steps, {args.grid}^2 nodes",
               memory_bytes=mem, steps=steps * len(models))
    runs = [_run(args, m) for m in models]
    summaries = [frs_summary(r) for r in runs]
    if args.out is not None:
        with io.staged(args.out) as d:
            used: set[str] = set()
            for r, s in zip(runs, summaries):
                stem = _stem(f"frs_uncertain_{r.model.name}_{r.model.actuator}", used)
                io.write_npz(d / f"{stem}.npz", theta_rad=r.frs.x1, q_rad_s=r.frs.x2,
                             p_frs=r.frs.p, coeffs=r.u.draws.coeffs,
                             tau_s=np.zeros((0, 4)) if r.u.draws.tau is None else r.u.draws.tau,
                             params=io.dumps(s["params"]))
                io.write_csv(d / f"{stem}_contours.csv", contour_rows(regions_of(r)),
                             CONTOUR_COLUMNS)
                io.write_json(d / f"{stem}.json", s)
            io.write_figure(d / "frs_uncertain.png", probability_figure(
                [(f"{r.model.name} ({r.model.actuator})", r.frs, r.nominal, regions_of(r))
                 for r in runs],
                f"P_FRS, T = {args.T:g} s, {args.sampler} sampler, n = {args.n_traj}"))
    emit(args, summaries[0] if len(summaries) == 1 else {"sets": summaries},
         "\n".join(_frs_line(s) for s in summaries))




def _stem(text: str, used: set[str]) -> str:
    from verification import io

    stem = io.safe_name(text)
    while stem in used:                          # two models of the same name
        stem += "_"
    used.add(stem)
    return stem


def run_brs_command(args, model: PitchModel) -> None:
    """``sfe brs --uncertain N``: return-time quantiles, ``P_BRS`` and ``P_SFE``."""
    from reach.grid_brs import ReturnTimeMap, map_work
    from reach.probabilistic import uncertain_work
    from sysid.errors import InputError
    from verification import io
    from verification.cli_common import check_work, emit, progress

    if args.law != "optimal":
        raise InputError("--uncertain maps the exact law's return times of every draw: use "
                         "--law optimal")
    if args.plant != "per-motor":
        raise InputError("--uncertain solves the exact law on each draw's lumped model (no "
                         "simulated plant): leave --plant at per-motor")
    _check_cli(args, [model])
    nodes = float(args.grid) ** 2
    mem, steps = uncertain_work(args.uncertain, args.n_traj, args.T, args.dt, nodes,
                                lags_drawn=args.tau_rel_sd > 0)
    m_map, s_map = map_work(args.grid, args.grid, exact=True, wraps=args.wraps)
    check_work(args, f"{args.uncertain} draws x ({args.n_traj} trajectories over {args.T:g} s "
               f"and exact return times on {args.grid}^2 nodes with {args.wraps} wraps)",
               memory_bytes=mem + m_map + 8.0 * args.uncertain * nodes,
               steps=steps + args.uncertain * s_map)
    run = _run(args, model)
    run.add_return_times(args.T_back, args.wraps,
                         lambda it: progress(it, args, desc=f"return times {model.name}"))
    s = brs_summary(run)
    if args.out is not None:
        from verification.plots import return_time_map_figure

        with io.staged(args.out) as d:
            stem = io.safe_name(f"brs_uncertain_{model.name}_{model.actuator}")
            io.write_npz(d / f"{stem}.npz", theta_rad=run.frs.x1, q_rad_s=run.frs.x2,
                         p_frs=run.frs.p, p_brs=run.brs.p, p_sfe=run.sfe.p,
                         time_quantiles_s=np.where(np.isinf(run.quantiles), np.nan,
                                                   run.quantiles),
                         levels=np.asarray(LEVELS), coeffs=run.u.draws.coeffs,
                         params=io.dumps(s["params"]))
            for name, m in (("brs", run.brs), ("sfe", run.sfe)):
                io.write_csv(d / f"{stem}_{name}_contours.csv",
                             contour_rows({p: m.region(p) for p in LEVELS}), CONTOUR_COLUMNS)
            io.write_json(d / f"{stem}.json", s)
            io.write_figure(d / f"{stem}.png", probability_figure(
                [("P_FRS", run.frs, run.nominal, regions_of(run)),
                 (f"P(t <= {args.T_back:g} s)", run.brs, None),
                 ("P_SFE", run.sfe, run.nominal)],
                f"{model.name} ({model.actuator}): FRS({args.T:g} s), exact-law return times "
                "(slice a = 0)"))
            q = np.where(np.isinf(run.quantiles), np.nan, run.quantiles)
            io.write_figure(d / f"{stem}_times.png", return_time_map_figure(
                [(f"{round(100 * p)} % quantile of the return time", ReturnTimeMap(
                    run.frs.x1, run.frs.x2, q[i], 0.0, "quantile over draws"))
                 for i, p in enumerate(LEVELS)], [args.T_back]))
    q50 = s["return_time_quantiles_s"]["50"]
    fmt = {k: "-" if q50[k] is None else f"{q50[k]:.3f}" for k in ("min", "median", "max")}
    a = s["sfe_node_area_rad2_s"]
    emit(args, s, f"{model.name} ({model.actuator}): {args.uncertain} draws "
         f"({s['draws']['n_rejected']} rejected); median return time over the FRS nodes min "
         f"{fmt['min']} / median {fmt['median']} / max {fmt['max']} s, 5-95 % spread at most "
         f"{s['max_spread_5_95_s'] or float('nan'):.3g} s; SFE(T_B = {args.T_back:g} s) area of "
         f"the draws 5 / 50 / 95 % {a['5']:.3f} / {a['50']:.3f} / {a['95']:.3f} rad^2/s "
         f"(nominal {a['nominal']:.3f}, grid nodes); "
         f"{s['frs_wall_s'] + s['return_wall_s']:.2f} s")
