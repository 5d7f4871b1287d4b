"""The parts of `sfe study`, each a function ``StudyConfig -> PartResult``, and the FRS parts
(per configuration, time windows, sampler tuning). The other parts live in ``study_brs``,
``study_envelope``, ``study_verify``, ``study_ocp_compare`` and ``uncertainty``.

``PARTS`` maps a part name to (title, function, the config fields it depends on); the fields
form the part's cache key, so changing an unrelated setting does not re-run a part.

Every sentence of a part's report that states a number, a comparison or a conclusion is
computed from that part's results; the thesis' published values are constants below and are
labelled as the thesis'. Where a statement is conditional, the text says whether it held.
"""

from __future__ import annotations

import math

import numpy as np

from reach.frs import estimate, sample
from reach.frs_sweep import pct_change, sweep
from reach.frs_tuning import tune
from reach.plant import THESIS_SCHEME
from sysid.models import load_model
from verification import io
from verification.plots import frs_figure, sweep_figure, tuning_figure
from verification.report import Report
from verification.study_brs import part_brs, part_brs_maps
from verification.study_config import PART_NAMES, PartResult, StudyConfig, lag_set, model_names
from verification.study_envelope import part_envelope
from verification.study_ocp_compare import part_ocp_compare
from verification.study_verify import part_ocp, part_verification
from verification.uncertainty import part_uncertain

#: thesis Table XII (model without actuator dynamics), T = 0.1 s: theta min/max [deg],
#: q min/max [deg/s], area [rad^2/s]
THESIS_XII = {
    "aft": (-64.23, 120.91, -1271.92, 2394.18, 68.11),
    "half-aft": (-99.35, 133.11, -1967.32, 2635.83, 107.32),
    "neutral": (-124.32, 117.65, -2461.80, 2329.66, 116.52),
    "half-forward": (-122.24, 96.91, -2420.67, 1919.04, 95.59),
    "forward": (-95.27, 51.68, -1886.57, 1023.41, 42.90),
}
#: thesis Table IX: optimal (p_c, N_switch %)
THESIS_IX = {"aft": (0.3, 90), "half-aft": (0.4, 90), "neutral": (0.5, 100),
             "half-forward": (0.5, 100), "forward": (0.4, 90)}
#: the thesis' neutral set at T = 0.1 s with the default actuator dynamics [rad^2/s]
THESIS_NEUTRAL_AREA = 18.85
#: the thesis: actuator dynamics shrink area / angle range / rate range by about [%]
THESIS_SHRINK = {"area": 85.0, "theta": 60.0, "q": 47.0}
FRS_KEYS = ("model", "actuator", "T_s", "scheme", "area_rad2_s", "area_deg2_s",
            "theta_min_deg", "theta_max_deg", "q_min_deg_s", "q_max_deg_s", "centroid_deg")
#: the FRS parts reproduce the thesis' tables: they integrate with its scheme, by name
SCHEME = THESIS_SCHEME

def _range_shrink(lag: dict, nolag: dict, lo: str, hi: str) -> float:
    """How much smaller [%] the range ``[lo, hi]`` is with actuator dynamics."""
    return -pct_change(lag[hi] - lag[lo], nolag[hi] - nolag[lo])


def part_frs(cfg: StudyConfig, executor=None) -> PartResult:
    """FRS per configuration and actuator set at ``cfg.T``, against thesis Table XII."""
    names = model_names(cfg)
    rows = sweep(cfg.models, cfg.actuators, [cfg.T], n_traj=cfg.n_traj, dt=cfg.dt,
                 scheme=SCHEME, seed=cfg.seed, executor=executor)
    rep = Report("")
    rep.text(f"Monte Carlo FRS from hover at T = {cfg.T:g} s, sampler {rows[0]['sampler']}, "
             f"{cfg.n_traj} trajectories, {SCHEME} integration (the thesis' scheme) at dt = "
             f"{cfg.dt:g} s, convex hull, seed {cfg.seed}. Rerun a row with `sfe frs --model M "
             f"--actuator A --T {cfg.T:g} --n-traj {cfg.n_traj} --dt {cfg.dt:g} --scheme {SCHEME} "
             f"--seed {cfg.seed}`.")
    rep.table(rows, [("model", "model"), ("actuator", "actuator"),
                     ("area_rad2_s", "area [rad^2/s]"), ("area_deg2_s", "area [deg^2/s]"),
                     ("theta_min_deg", "theta min [deg]"), ("theta_max_deg", "theta max [deg]"),
                     ("q_min_deg_s", "q min [deg/s]"), ("q_max_deg_s", "q max [deg/s]"),
                     ("centroid_deg", "centroid [deg, deg/s]"),
                     ("pct_vs_neutral_area_rad2_s", "area vs neutral [%]"),
                     ("pct_vs_no_actuator_area_rad2_s", "area vs no lag [%]")], ".4g")
    by = {(r["model"], r["actuator"]): r for r in rows}
    thesis_rows = _vs_thesis(rep, cfg, names, by)
    shrink = _actuator_effect(rep, cfg, names, by)
    neutral = by.get(("neutral", "default"))
    if neutral and math.isclose(cfg.T, 0.1):
        rep.text(f"Neutral with the default actuator dynamics (dt = {cfg.dt:g} s): area "
                 f"{neutral['area_rad2_s']:.3f} rad^2/s against the thesis' "
                 f"{THESIS_NEUTRAL_AREA} "
                 f"({pct_change(neutral['area_rad2_s'], THESIS_NEUTRAL_AREA):+.2f} %).")
    _frs_figures(rep, cfg, names)
    frs = [{k: r[k] for k in FRS_KEYS} for r in rows]
    return PartResult({"frs": frs, "frs_vs_thesis": thesis_rows, "actuator_effect": shrink},
                      {"frs": rows, "frs_vs_thesis": thesis_rows, "actuator_effect": shrink},
                      rep)


def _vs_thesis(rep: Report, cfg: StudyConfig, names: dict, by: dict) -> list[dict]:
    """Rows and text of the comparison with thesis Table XII (no-lag models at T = 0.1 s)."""
    thesis_rows = []
    comparable = math.isclose(cfg.T, 0.1) and math.isclose(cfg.dt, 0.001)
    for name in names.values():
        r = by.get((name, "none"))
        if r is None or name not in THESIS_XII or not comparable:
            continue
        ours = (r["theta_min_deg"], r["theta_max_deg"], r["q_min_deg_s"], r["q_max_deg_s"],
                r["area_rad2_s"])
        for key, o, th in zip(("theta min [deg]", "theta max [deg]", "q min [deg/s]",
                               "q max [deg/s]", "area [rad^2/s]"), ours, THESIS_XII[name]):
            thesis_rows.append({"model": name, "quantity": key, "ours": o, "thesis": th,
                                "diff_pct": pct_change(o, th)})
    if thesis_rows:
        worst = max(thesis_rows, key=lambda r: abs(r["diff_pct"]))
        rep.text("Against thesis Table XII (model without actuator dynamics; the table's "
                 "With/Without headers are swapped and its area unit is rad*rad/s). The largest "
                 f"difference is {worst['diff_pct']:+.2f} % ({worst['model']}, "
                 f"{worst['quantity']}).")
        rep.table(thesis_rows, [("model", "model"), ("quantity", "quantity"),
                                ("ours", "ours"), ("thesis", "thesis Table XII"),
                                ("diff_pct", "difference [%]")], ".4g")
    elif any(n in THESIS_XII for n in names.values()) and "none" in cfg.actuators:
        rep.text(f"No comparison with thesis Table XII: it holds for T = 0.1 s and dt = "
                 f"0.001 s, this run used T = {cfg.T:g} s and dt = {cfg.dt:g} s.")
    return thesis_rows


def _actuator_effect(rep: Report, cfg: StudyConfig, names: dict, by: dict) -> list[dict]:
    """How much the lags shrink the area and the ranges, against the thesis' figures."""
    shrink = []
    lagged = lag_set(cfg)
    for name in names.values():
        lag, nolag = by.get((name, lagged)), by.get((name, "none"))
        if lag and nolag:
            shrink.append({
                "model": name,
                "area_shrink_pct": -pct_change(lag["area_rad2_s"], nolag["area_rad2_s"]),
                "theta_shrink_pct": _range_shrink(lag, nolag, "theta_min_deg", "theta_max_deg"),
                "q_shrink_pct": _range_shrink(lag, nolag, "q_min_deg_s", "q_max_deg_s"),
                "thesis_area_pct": THESIS_SHRINK["area"],
                "thesis_theta_pct": THESIS_SHRINK["theta"], "thesis_q_pct": THESIS_SHRINK["q"]})
    if shrink:
        means = {k: float(np.mean([s[f"{k}_shrink_pct"] for s in shrink]))
                 for k in ("area", "theta", "q")}
        rep.text(f"Effect of the {lagged} actuator dynamics on the area and the ranges of theta "
                 f"and q: on average over the {len(shrink)} model(s) the set shrinks by "
                 f"{means['area']:.1f} % / {means['theta']:.1f} % / {means['q']:.1f} % (area / "
                 f"theta / q); the thesis reports about {THESIS_SHRINK['area']:g} % / "
                 f"{THESIS_SHRINK['theta']:g} % / {THESIS_SHRINK['q']:g} % for its default "
                 "set.")
        rep.table(shrink, [(k, k) for k in shrink[0]], ".3g")
    return shrink


def _frs_figures(rep: Report, cfg: StudyConfig, names: dict) -> None:
    """One figure of the sets of every configuration per actuator set (none, the lagged)."""
    lagged = lag_set(cfg)
    for act in [a for a in ("none", lagged) if a in cfg.actuators]:
        sets = []
        for m, name in names.items():
            s = sample(load_model(m, act), cfg.T, cfg.n_traj, dt=cfg.dt, scheme=SCHEME,
                       seed=cfg.seed)
            sets.append((name, s.points, estimate(s)[0]))
        rep.add_figure(f"frs_{act}.png", frs_figure(sets, f"FRS at T = {cfg.T:g} s, actuator: "
                                                    f"{act}"), f"FRS per configuration ({act})")


def part_windows(cfg: StudyConfig, executor=None) -> PartResult:
    """FRS areas and extremes against the time window."""
    acts = [a for a in cfg.actuators if a in ("none", lag_set(cfg))] or list(cfg.actuators)
    rows = sweep(cfg.models, acts, cfg.windows, n_traj=cfg.n_traj, dt=cfg.dt, scheme=SCHEME,
                 seed=cfg.seed, executor=executor)
    rep = Report("")
    rep.text(f"FRS areas and extremes for windows {', '.join(f'{w:g}' for w in cfg.windows)} s "
             f"(actuator sets {', '.join(acts)}); sampler {rows[0]['sampler']}, "
             f"{cfg.n_traj} trajectories, dt = {cfg.dt:g} s.")
    grows = []
    for (name, act) in dict.fromkeys((r["model"], r["actuator"]) for r in rows):
        areas = [r["area_rad2_s"] for r in sorted(rows, key=lambda r: r["T_s"])
                 if r["model"] == name and r["actuator"] == act]
        grows.append(all(b >= a for a, b in zip(areas, areas[1:])))
    rep.text(f"The area grows with the window for {sum(grows)} of {len(grows)} (model, "
             "actuator) pairs.")
    rep.table(rows, [("model", "model"), ("actuator", "actuator"), ("T_s", "T [s]"),
                     ("area_rad2_s", "area [rad^2/s]"), ("area_deg2_s", "area [deg^2/s]"),
                     ("theta_min_deg", "theta min"), ("theta_max_deg", "theta max"),
                     ("q_min_deg_s", "q min"), ("q_max_deg_s", "q max"),
                     ("pct_vs_neutral_area_rad2_s", "vs neutral [%]"),
                     ("pct_vs_no_actuator_area_rad2_s", "vs no lag [%]")], ".4g")
    rep.add_figure("windows.png", sweep_figure(rows), "FRS area against the time window")
    return PartResult({"windows": [{k: r[k] for k in FRS_KEYS} for r in rows]},
                      {"windows": rows}, rep)


def part_tuning(cfg: StudyConfig, executor=None) -> PartResult:
    """The thesis sampler's (p_c, N_switch) tuning per model, against Table IX."""
    act = lag_set(cfg)
    best, all_rows, spreads, params = [], {}, [], {}
    for m, name in model_names(cfg).items():
        res = tune(load_model(m, act), cfg.T, dt=cfg.dt, scheme=SCHEME, n_traj=cfg.tune_n_traj,
                   realizations=cfg.tune_realizations, pc_grid=cfg.tune_pc,
                   nswitch_grid=cfg.tune_nswitch, seed=cfg.seed, executor=executor)
        b, params = res["best"], res["params"]
        th = THESIS_IX.get(name, (None, None))
        conv = [r for r in res["rows"] if r["converged"]]
        best.append({"model": name, "p_c": b["p_c"], "n_switch_pct": b["n_switch_pct"],
                     "area_mean_rad2_s": b["area_mean"], "area_std_rad2_s": b["area_std"],
                     "best_converged": b["converged"],
                     "thesis_p_c": th[0], "thesis_n_switch_pct": th[1],
                     "converged_settings": len(conv), "settings": len(res["rows"])})
        if len(conv) > 1:
            spreads.append(100.0 * (1 - min(r["area_mean"] for r in conv) / b["area_mean"]))
        all_rows[name] = res["rows"]
    rep = Report("")
    rep.text(f"Thesis sampler tuning with the {act} actuator set at T = {cfg.T:g} s, dt = "
             f"{cfg.dt:g} s: p_c in {list(cfg.tune_pc)}, N_switch in {list(cfg.tune_nswitch)} %,"
             f" {cfg.tune_realizations} realizations x {cfg.tune_n_traj} trajectories. A "
             f"setting has converged when its mean extremes are within {100 * params['tol']:g} %"
             " of the constant-input corners; the choice is the converged setting of largest "
             "mean area (the largest mean area of all settings where none converged). Rerun "
             f"with `sfe frs-tune --model M --actuator {act}`.")
    unconverged = [b["model"] for b in best if not b["best_converged"]]
    counts = ", ".join(f"{b['model']} {b['converged_settings']}/{b['settings']}" for b in best)
    rep.text(f"Settings converged: {counts}."
             + (f" No setting converged for {', '.join(unconverged)}." if unconverged else ""))
    rep.table(best, [(k, k) for k in best[0]], ".4g")
    matches = [b for b in best if b["thesis_p_c"] is not None]
    same = [b["model"] for b in matches if math.isclose(b["p_c"], b["thesis_p_c"])
            and math.isclose(b["n_switch_pct"], b["thesis_n_switch_pct"])]
    if matches:
        rep.text(f"The choice equals thesis Table IX for {len(same)} of {len(matches)} "
                 "model(s)" + (f" ({', '.join(same)})" if same else "") + ".")
    if spreads:
        rep.text(f"The mean areas of the converged settings lie within {max(spreads):.2f} % of "
                 "the chosen one (largest spread over the models), against a realization-to-"
                 f"realization standard deviation of up to "
                 f"{max(100 * b['area_std_rad2_s'] / b['area_mean_rad2_s'] for b in best):.2f} "
                 "% of the chosen setting's area.")
    show = "neutral" if "neutral" in all_rows else next(iter(all_rows))
    rep.add_figure("tuning.png", tuning_figure(all_rows[show], f"Tuning, {show} ({act})"),
                   f"Area and extremes against p_c and N_switch, {show}")
    return PartResult({"tuning": best}, {"tuning_best": best,
                                         **{f"tuning_{io.safe_name(m)}": r
                                            for m, r in all_rows.items()}}, rep)



PARTS = {
    "frs": ("FRS per configuration and actuator set", part_frs,
            ("models", "actuators", "T", "n_traj", "dt", "seed")),
    "windows": ("Time-window effect", part_windows,
                ("models", "actuators", "windows", "n_traj", "dt", "seed")),
    "tuning": ("MC-parameter tuning of the thesis sampler", part_tuning,
               ("models", "actuators", "T", "dt", "seed", "tune_pc", "tune_nswitch",
                "tune_realizations", "tune_n_traj")),
    "brs": ("Return times (the thesis' BRS): thesis law, exact law, exact law with flips",
            part_brs, ("models", "actuators", "T", "dt", "seed", "laws", "brs_n_traj")),
    "brs_maps": ("Grid BRS maps per configuration", part_brs_maps,
                 ("models", "actuators", "dt")),
    "envelope": ("Safe flight envelope: FRS within reach of hover", part_envelope,
                 ("models", "actuators", "T", "n_traj", "dt", "seed")),
    "uncertain": ("Probabilistic envelopes (parameter uncertainty)", part_uncertain,
                  ("models", "actuators", "T", "n_traj", "dt", "seed", "mode")),
    "ocp": ("Optimal control (CasADi) against the analytic solution", part_ocp,
            ("ocp_n", "seed", "verify_quick")),
    "ocp_compare": ("OCP methods side by side against the exact solution", part_ocp_compare,
                    ("models", "actuators", "ocp_n", "seed", "dt", "mode")),
    "verification": ("Verification against closed forms", part_verification,
                     ("seed", "verify_quick")),
}
assert tuple(PARTS) == PART_NAMES, "PART_NAMES must list the parts in order"
