"""The parts of `sfe study`, each a function ``StudyConfig -> PartResult``.

``PARTS`` maps a part name to (title, function, the config fields it depends on); the fields
form the part's cache key, so changing an unrelated setting does not re-run a part.
"""

from __future__ import annotations

import numpy as np

from ocp.feedback import ThesisLaw, make_law
from reach.frs import estimate, sample
from reach.frs_sweep import pct_change, sweep
from reach.frs_tuning import tune
from reach.recovery import return_times
from sysid.models import load_model
from verification.plots import frs_figure, return_time_figure, sweep_figure, tuning_figure
from verification.report import Report
from verification.study import PartResult, StudyConfig

#: SPEC 1.4, thesis Table XII (model without actuator dynamics), T = 0.1 s
THESIS_XII = {
    "aft": (-64.23, 120.91, -1271.92, 2394.18, 68.11),
    "half-aft": (-99.35, 133.11, -1967.32, 2635.83, 107.32),
    "neutral": (-124.32, 117.65, -2461.80, 2329.66, 116.52),
    "half-forward": (-122.24, 96.91, -2420.67, 1919.04, 95.59),
    "forward": (-95.27, 51.68, -1886.57, 1023.41, 42.90),
}
#: SPEC §2, thesis Table IX: optimal (p_c, N_switch %)
THESIS_IX = {"aft": (0.3, 90), "half-aft": (0.4, 90), "neutral": (0.5, 100),
             "half-forward": (0.5, 100), "forward": (0.4, 90)}
#: SPEC: neutral set at T = 0.1 s with actuator dynamics [rad*rad/s]
THESIS_NEUTRAL_AREA = 18.85
#: SPEC 1.4: actuator dynamics shrink area / angle extremes / rate extremes by about
THESIS_SHRINK = {"area": 85.0, "theta": 60.0, "q": 47.0}
FRS_KEYS = ("model", "actuator", "T_s", "area_rad2_s", "area_deg2_s", "theta_min_deg",
            "theta_max_deg", "q_min_deg_s", "q_max_deg_s", "centroid_deg")


def _range_shrink(lag: dict, nolag: dict, lo: str, hi: str) -> float:
    """How much smaller [%] the range ``[lo, hi]`` is with actuator dynamics."""
    return -pct_change(lag[hi] - lag[lo], nolag[hi] - nolag[lo])


def part_frs(cfg: StudyConfig) -> PartResult:
    rows = sweep(cfg.models, cfg.actuators, [cfg.T], n_traj=cfg.n_traj, dt=cfg.dt,
                 seed=cfg.seed)
    rep = Report("")
    rep.text(f"Monte Carlo FRS from hover at T = {cfg.T:g} s, switch-time boundary sampler, "
             f"{cfg.n_traj} trajectories, semi-implicit Euler dt = {cfg.dt:g} s (the thesis' "
             "scheme), convex hull. Rerun a row with `sfe frs --model M --actuator A "
             f"--T {cfg.T:g} --n-traj {cfg.n_traj}`.")
    rep.table(rows, [("model", "model"), ("actuator", "actuator"),
                     ("area_rad2_s", "area [rad^2/s]"), ("area_deg2_s", "area [deg^2/s]"),
                     ("theta_min_deg", "theta min [deg]"), ("theta_max_deg", "theta max [deg]"),
                     ("q_min_deg_s", "q min [deg/s]"), ("q_max_deg_s", "q max [deg/s]"),
                     ("centroid_deg", "centroid [deg, deg/s]"),
                     ("pct_vs_neutral_area_rad2_s", "area vs neutral [%]"),
                     ("pct_vs_no_actuator_area_rad2_s", "area vs no lag [%]")], ".4g")
    by = {(r["model"], r["actuator"]): r for r in rows}
    thesis_rows = []
    for m in cfg.models:
        r = by.get((m, "none"))
        if r is None or m not in THESIS_XII or abs(cfg.T - 0.1) > 1e-12 or cfg.dt != 0.001:
            continue
        t = THESIS_XII[m]
        ours = (r["theta_min_deg"], r["theta_max_deg"], r["q_min_deg_s"], r["q_max_deg_s"],
                r["area_rad2_s"])
        for key, o, th in zip(("theta min [deg]", "theta max [deg]", "q min [deg/s]",
                               "q max [deg/s]", "area [rad^2/s]"), ours, t):
            thesis_rows.append({"model": m, "quantity": key, "ours": o, "thesis": th,
                                "diff_pct": pct_change(o, th)})
    if thesis_rows:
        rep.text("Against thesis Table XII (model without actuator dynamics; SPEC notes the "
                 "table's With/Without headers are swapped and its area unit is rad*rad/s). "
                 "M1 and M2 are printed to 2-3 significant digits, so about 1 % is expected.")
        rep.table(thesis_rows, [("model", "model"), ("quantity", "quantity"),
                                ("ours", "ours"), ("thesis", "thesis Table XII"),
                                ("diff_pct", "difference [%]")], ".4g")
    shrink = []
    for m in cfg.models:
        lag, nolag = by.get((m, "default")), by.get((m, "none"))
        if lag and nolag:
            shrink.append({
                "model": m,
                "area_shrink_pct": -pct_change(lag["area_rad2_s"], nolag["area_rad2_s"]),
                "theta_shrink_pct": _range_shrink(lag, nolag, "theta_min_deg", "theta_max_deg"),
                "q_shrink_pct": _range_shrink(lag, nolag, "q_min_deg_s", "q_max_deg_s"),
                "thesis_area_pct": THESIS_SHRINK["area"],
                "thesis_theta_pct": THESIS_SHRINK["theta"], "thesis_q_pct": THESIS_SHRINK["q"]})
    if shrink:
        rep.text("Effect of the default actuator dynamics (range of theta and q, and area), "
                 "against the thesis' 'about 85 % / 60 % / 47 %'.")
        rep.table(shrink, [(k, k) for k in shrink[0]], ".3g")
    neutral = by.get(("neutral", "default"))
    if neutral and abs(cfg.T - 0.1) < 1e-12:
        rep.text(f"Neutral with default actuator dynamics: area {neutral['area_rad2_s']:.3f} "
                 f"rad^2/s against the thesis' {THESIS_NEUTRAL_AREA} "
                 f"({pct_change(neutral['area_rad2_s'], THESIS_NEUTRAL_AREA):+.2f} %).")
    for act in [a for a in ("none", "default") if a in cfg.actuators]:
        sets = []
        for m in cfg.models:
            s = sample(load_model(m, act), cfg.T, cfg.n_traj, dt=cfg.dt, seed=cfg.seed)
            sets.append((m, s.points, estimate(s)[0]))
        rep.add_figure(f"frs_{act}.png", frs_figure(sets, f"FRS at T = {cfg.T:g} s, actuator: "
                                                    f"{act}"), f"FRS per configuration ({act})")
    frs = [{k: r[k] for k in FRS_KEYS} for r in rows]
    return PartResult({"frs": frs, "frs_vs_thesis": thesis_rows, "actuator_effect": shrink},
                      {"frs": rows, "frs_vs_thesis": thesis_rows, "actuator_effect": shrink},
                      rep)


def part_windows(cfg: StudyConfig) -> PartResult:
    acts = [a for a in cfg.actuators if a in ("none", "default")] or list(cfg.actuators)
    rows = sweep(cfg.models, acts, cfg.windows, n_traj=cfg.n_traj, dt=cfg.dt, seed=cfg.seed)
    rep = Report("")
    rep.text(f"FRS areas and extremes for windows {', '.join(f'{w:g}' for w in cfg.windows)} s "
             f"({', '.join(acts)}); same sampler and sizes as above.")
    rep.table(rows, [("model", "model"), ("actuator", "actuator"), ("T_s", "T [s]"),
                     ("area_rad2_s", "area [rad^2/s]"), ("area_deg2_s", "area [deg^2/s]"),
                     ("theta_min_deg", "theta min"), ("theta_max_deg", "theta max"),
                     ("q_min_deg_s", "q min"), ("q_max_deg_s", "q max"),
                     ("pct_vs_neutral_area_rad2_s", "vs neutral [%]"),
                     ("pct_vs_no_actuator_area_rad2_s", "vs no lag [%]")], ".4g")
    rep.add_figure("windows.png", sweep_figure(rows), "FRS area against the time window")
    return PartResult({"windows": [{k: r[k] for k in FRS_KEYS} for r in rows]},
                      {"windows": rows}, rep)


def part_tuning(cfg: StudyConfig) -> PartResult:
    rep = Report("")
    rep.text(f"Thesis sampler tuning (SPEC §2) with the default actuator set at T = {cfg.T:g} s:"
             f" p_c in {list(cfg.tune_pc)}, N_switch in {list(cfg.tune_nswitch)} %, "
             f"{cfg.tune_realizations} realizations x {cfg.tune_n_traj} trajectories. A "
             "setting has converged when its mean extremes are within 1 % of the constant-input"
             " corners; the choice is the converged setting of largest mean area. Rerun with "
             "`sfe frs-tune --model M`.")
    best, all_rows = [], {}
    for m in cfg.models:
        res = tune(load_model(m, "default"), cfg.T, dt=cfg.dt, n_traj=cfg.tune_n_traj,
                   realizations=cfg.tune_realizations, pc_grid=cfg.tune_pc,
                   nswitch_grid=cfg.tune_nswitch, seed=cfg.seed)
        b = res["best"]
        th = THESIS_IX.get(m, (None, None))
        best.append({"model": m, "p_c": b["p_c"], "n_switch_pct": b["n_switch_pct"],
                     "area_mean_rad2_s": b["area_mean"], "area_std_rad2_s": b["area_std"],
                     "thesis_p_c": th[0], "thesis_n_switch_pct": th[1],
                     "converged_settings": sum(r["converged"] for r in res["rows"]),
                     "settings": len(res["rows"])})
        all_rows[m] = res["rows"]
    rep.table(best, [(k, k) for k in best[0]], ".4g")
    rep.text("The area is flat over a wide band of settings (see the figure), so the chosen "
             "optimum moves between neighbouring settings with the seed and the grid; compare "
             "areas rather than the exact (p_c, N_switch).")
    show = "neutral" if "neutral" in all_rows else cfg.models[0]
    rep.add_figure("tuning.png", tuning_figure(all_rows[show], f"Tuning, {show} (default)"),
                   f"Area and extremes against p_c and N_switch, {show}")
    return PartResult({"tuning": best}, {"tuning_best": best,
                                         **{f"tuning_{m}": r for m, r in all_rows.items()}}, rep)


def part_brs(cfg: StudyConfig) -> PartResult:
    rep = Report("")
    rep.text(f"Return times of T = {cfg.T:g} s FRS end states ({cfg.brs_n_traj} per model, "
             "switch sampler) until the safe box |theta| < 5 deg, |q| < 1 deg/s. Plant: the "
             "per-motor pitch model with the default lags; the laws act on the lumped model. "
             "thesis: bang toward the thesis surface, trim on it (margin 2 dt); optimal: the "
             "exact two-switch time-optimal law, re-planned every 5 ms, angle wraps |k| <= 1. "
             "Time limit 3 s. Rerun with `sfe brs --model M --law L --n-traj N`.")
    rows = []
    for m in cfg.models:
        model = load_model(m, "default")
        s = sample(model, cfg.T, cfg.brs_n_traj, dt=cfg.dt, seed=cfg.seed)
        panels = []
        for law_name in cfg.laws:
            law = make_law(law_name, model.lumped(), cfg.dt)
            rec = return_times(model, law, s.theta, s.q, w0=s.w, dt=cfg.dt, t_max=3.0)
            st = rec.stats()
            rows.append({"model": m, "law": law_name, "min_s": st["min"],
                         "median_s": st["median"], "p95_s": st["p95"], "max_s": st["max"],
                         "n_states": int(s.theta.size), "n_unrecovered": rec.n_unrecovered})
            panels.append((f"{m}: {law_name} (max {st['max'] or float('nan'):.3f} s)", s.theta,
                           s.q, rec.time))
        rep.add_figure(f"brs_{m}.png", return_time_figure(panels), f"Return times, {m}")
    rep.blocks.insert(1, ("table", ["model", "law", "min [s]", "median [s]", "p95 [s]",
                                    "max [s]", "states", "not recovered"],
                          [[r["model"], r["law"]] + [f"{r[k]:.3f}" if r[k] is not None else "-"
                                                     for k in ("min_s", "median_s", "p95_s",
                                                               "max_s")]
                           + [str(r["n_states"]), str(r["n_unrecovered"])] for r in rows]))
    return PartResult({"brs": rows}, {"brs_return_times": rows}, rep)


def part_brs_maps(cfg: StudyConfig) -> PartResult:
    from reach.grid_brs import exact_map, law_map
    from reach.recovery import SAFE_Q, SAFE_THETA
    from verification.plots import return_time_map_figure

    horizons = (0.1, 0.2, 0.3)
    th = np.radians(np.linspace(-60.0, 60.0, 61))
    q = np.radians(np.linspace(-1200.0, 1200.0, 61))
    rep = Report("")
    rep.text("Grid BRS of the lumped model (default lags) over theta in [-60, 60] deg, q in "
             "[-1200, 1200] deg/s at a = 0 (61 x 61 nodes): the exact solver's time to hover, "
             "and the thesis law in closed loop (lumped plant, dt = 1 ms, margin 2 dt, limit "
             "2 s) until the safe box. BRS(T) areas in rad^2/s; rerun with "
             "`sfe brs-map --model M --law optimal|thesis`.")
    rows, maps = [], {}
    for m in cfg.models:
        lm = load_model(m, "default").lumped()
        ex = exact_map(lm, th, q, wraps=1)
        tl = law_map(lm, ThesisLaw(lm, cfg.dt), th, q, dt=cfg.dt, t_max=2.0,
                     box=(SAFE_THETA, SAFE_Q), wrap=True)
        maps[m] = (ex, tl)
        for T in horizons:
            rows.append({"model": m, "T_s": T, "exact_area_rad2_s": ex.brs_area(T),
                         "thesis_area_rad2_s": tl.brs_area(T),
                         "thesis_unrecovered": int(np.sum(~np.isfinite(tl.time)))})
    rep.table(rows, [(k, k) for k in rows[0]], ".4g")
    show = "neutral" if "neutral" in maps else cfg.models[0]
    ex, tl = maps[show]
    rep.add_figure("brs_maps.png", return_time_map_figure(
        [(f"{show}: exact time to hover", ex), (f"{show}: thesis law to the safe box", tl)],
        horizons), f"Return-time maps and BRS(T) contours, {show}")
    return PartResult({"brs_maps": rows}, {"brs_maps": rows}, rep)


def _verify(name: str, cfg: StudyConfig, extra: list[str] | None = None) -> dict:
    """Run `sfe verify NAME` in-process with the study's sizes."""
    from verification.cli import build_parser

    argv = ["verify", name, "--seed", str(cfg.seed), "--quiet"] + (extra or [])
    if cfg.verify_quick:
        argv.append("--quick")
    from verification.commands.verify import experiments

    return experiments()[name].run(build_parser().parse_args(argv))


def part_ocp(cfg: StudyConfig) -> PartResult:
    res = _verify("ocp", cfg, ["--n", str(cfg.ocp_n)])
    rep = Report("")
    rep.text(f"CasADi direct multiple shooting (IPOPT, N = {res['N_intervals']} intervals, RK4)"
             f" against the exact two-switch solution, on {res['n']} states of the "
             f"T = {res['T_frs_s']:g} s FRS of {res['model']} ({res['actuator']}), corners "
             "included. Rerun with `sfe verify ocp --n N --out DIR`.")
    keys = ["success_rate_warm", "success_rate_naive", "max_rel_error", "median_rel_error",
            "switch_agreement_rate", "max_switch_error_intervals", "median_solve_s_warm",
            "median_solve_s_naive", "median_at_bound_fraction", "build_s"]
    stats = {k: res.get(k) for k in keys}
    rep.table([stats], [(k, k) for k in keys], ".4g")
    pm = res.get("per_motor") or []
    if pm:
        rep.text("Per-motor 6-state problem (four rotor commands, the four lags, the piecewise "
                 "moment) at the FRS corners of every configuration, beside the lumped analytic "
                 "time. The lumped model replaces the four lags by their mean and the rotor "
                 "speeds by one acceleration state, so the per-motor optimum differs by a few "
                 "percent either way: faster where the shortest lags dominate the needed "
                 "moment, slower where the slow front/aft pair limits it.")
        rep.table(pm, [("config", "config"), ("corner", "corner"), ("theta_deg", "theta [deg]"),
                       ("q_deg_s", "q [deg/s]"), ("t_per_motor_s", "per-motor t_f [s]"),
                       ("t_lumped_analytic_s", "lumped analytic [s]"), ("ratio", "ratio"),
                       ("status", "status")], ".4g")
    summary_rows = [{k: r[k] for k in ("theta_deg", "q_deg_s", "a_rad_s2", "t_ocp_s",
                                       "t_analytic_s", "rel_error", "status", "solve_s")}
                    for r in res["rows"]]
    return PartResult({"ocp": {"stats": stats, "rows": summary_rows, "per_motor": pm}},
                      {"ocp_rows": summary_rows, "ocp_per_motor": pm}, rep)


def part_verification(cfg: StudyConfig) -> PartResult:
    from verification.commands.verify import experiments

    rep = Report("")
    mode = "--quick" if cfg.verify_quick else "default sizes"
    rep.text(f"Double-integrator verification (SPEC §6), `sfe verify NAME` at {mode}.")
    out: dict = {}
    fm = _verify("frs-mc", cfg)
    sel = [r for r in fm["rows"] if r["n_traj"] in (500, 1000)]
    rep.heading("MC FRS against the closed form", 3)
    rep.text(f"The thesis reports a worst average area error of {fm['thesis_worst_area_error_pct']}"
             " % (N_traj = 500, dt = 0.01); our faithful reading of its sampler gives the thesis "
             "rows below. The switch sampler with exact integration is one to three orders "
             "smaller.")
    rep.table(sel, [("sampler", "sampler"), ("scheme", "scheme"), ("n_traj", "n_traj"),
                    ("T_s", "T [s]"), ("dt_s", "dt [s]"),
                    ("area_error_pct_mean", "area error [%]"),
                    ("area_error_pct_std", "std [%]"),
                    ("hausdorff_norm_mean", "Hausdorff / area")], ".3g")
    out["frs_mc"] = fm["rows"]
    bg = _verify("brs-grid", cfg)
    rep.heading("Grid BRS against the closed form", 3)
    rep.text("Wrongly classified grid states over the sets T = 1, 1.5, 2, 2.5 s: the exact law "
             "(event-based) has none; the thesis law is best at margin 2 dt.")
    rep.table(bg["rows"], [("law", "law"), ("spacing", "spacing"), ("dt_s", "dt [s]"),
                           ("margin_dt", "margin [dt]"), ("n_wrong", "wrong"),
                           ("n_total", "total"), ("pct_wrong", "% wrong")], ".3g")
    out["brs_grid"] = bg["rows"]
    if "levelset" in experiments():
        ls = _verify("levelset", cfg)
        rep.heading("Level-set baseline against the closed form", 3)
        rows = ls.get("rows", [])
        if rows:
            rep.table(rows, [(k, k) for k in rows[0] if not isinstance(rows[0][k], (dict,
                                                                                     list))],
                      ".3g")
        out["levelset"] = rows
    return PartResult({"verification": out},
                      {f"verify_{k}": v for k, v in out.items()}, rep)


PARTS = {
    "frs": ("FRS per configuration and actuator set", part_frs,
            ("models", "actuators", "T", "n_traj", "dt", "seed")),
    "windows": ("Time-window effect", part_windows,
                ("models", "actuators", "windows", "n_traj", "dt", "seed")),
    "tuning": ("MC-parameter tuning of the thesis sampler", part_tuning,
               ("models", "T", "dt", "seed", "tune_pc", "tune_nswitch", "tune_realizations",
                "tune_n_traj")),
    "brs": ("Return times (the thesis' BRS): thesis law against the exact law", part_brs,
            ("models", "T", "dt", "seed", "laws", "brs_n_traj")),
    "brs_maps": ("Grid BRS maps per configuration", part_brs_maps, ("models", "dt")),
    "ocp": ("Optimal control (CasADi) against the analytic solution", part_ocp,
            ("ocp_n", "seed", "verify_quick")),
    "verification": ("Verification against closed forms", part_verification,
                     ("seed", "verify_quick")),
}
