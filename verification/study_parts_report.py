"""The report text of the study's FRS parts (:mod:`verification.study_parts`), rendered from
their results: every sentence with a number is computed from them."""

from __future__ import annotations

import math

import numpy as np

from reach.frs_sweep import pct_change
from reach.plant import THESIS_SCHEME as SCHEME
from verification.plots import frs_figure, sweep_figure, tuning_figure
from verification.report import Report
from verification.study_config import StudyConfig, lag_set
from verification.thesis_values import THESIS_NEUTRAL_AREA, THESIS_SHRINK, THESIS_XII

__all__ = ["render_frs", "render_windows", "render_tuning"]


def render_frs(cfg: StudyConfig, res, names: dict) -> Report:
    """The FRS part's report from its :class:`~verification.study_parts.FrsPart`."""
    rows = res.rows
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
    _thesis_text(rep, cfg, res.thesis_rows, names)
    _shrink_text(rep, cfg, res.shrink)
    neutral = next((r for r in rows if r["model"] == "neutral" and r["actuator"] == "default"),
                   None)
    if neutral and math.isclose(cfg.T, 0.1):
        rep.text(f"Neutral with the default actuator dynamics (dt = {cfg.dt:g} s): area "
                 f"{neutral['area_rad2_s']:.3f} rad^2/s against the thesis' "
                 f"{THESIS_NEUTRAL_AREA} "
                 f"({pct_change(neutral['area_rad2_s'], THESIS_NEUTRAL_AREA):+.2f} %).")
    for act, sets in res.sets.items():
        rep.add_figure(f"frs_{act}.png", frs_figure(sets, f"FRS at T = {cfg.T:g} s, actuator: "
                                                    f"{act}"), f"FRS per configuration ({act})")
    return rep


def _thesis_text(rep: Report, cfg: StudyConfig, thesis_rows: list[dict], names: dict) -> None:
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


def _shrink_text(rep: Report, cfg: StudyConfig, shrink: list[dict]) -> None:
    if not shrink:
        return
    means = {k: float(np.mean([s[f"{k}_shrink_pct"] for s in shrink]))
             for k in ("area", "theta", "q")}
    rep.text(f"Effect of the {lag_set(cfg)} actuator dynamics on the area and the ranges of "
             f"theta and q: on average over the {len(shrink)} model(s) the set shrinks by "
             f"{means['area']:.1f} % / {means['theta']:.1f} % / {means['q']:.1f} % (area / "
             f"theta / q); the thesis reports about {THESIS_SHRINK['area']:g} % / "
             f"{THESIS_SHRINK['theta']:g} % / {THESIS_SHRINK['q']:g} % for its default "
             "set.")
    rep.table(shrink, [(k, k) for k in shrink[0]], ".3g")


def render_windows(cfg: StudyConfig, rows: list[dict], acts: list[str]) -> Report:
    """The windows part's report from its sweep rows."""
    rep = Report("")
    rep.text(f"FRS areas and extremes for windows {', '.join(f'{w:g}' for w in cfg.windows)} s "
             f"(actuator sets {', '.join(acts)}); sampler {rows[0]['sampler']}, "
             f"{cfg.n_traj} trajectories, dt = {cfg.dt:g} s, {SCHEME} integration.")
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
    return rep


def render_tuning(cfg: StudyConfig, res, act: str) -> Report:
    """The tuning part's report from its :class:`~verification.study_parts.TuningPart`."""
    best, params = res.best, res.params
    rep = Report("")
    rep.text(f"Thesis sampler tuning with the {act} actuator set at T = {cfg.T:g} s, dt = "
             f"{cfg.dt:g} s, {SCHEME} integration: p_c in {list(cfg.tune_pc)}, N_switch in "
             f"{list(cfg.tune_nswitch)} %, {cfg.tune_realizations} realizations x "
             f"{cfg.tune_n_traj} trajectories. A setting has converged when its mean extremes "
             f"are within {100 * params['tol']:g} % of the constant-input corners; the choice is "
             "the converged setting of largest mean area (the largest mean area of all "
             f"settings where none converged). Rerun with `sfe frs-tune --model M --actuator "
             f"{act} --scheme {SCHEME}`.")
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
    if res.spreads:
        rep.text(f"The mean areas of the converged settings lie within {max(res.spreads):.2f} % "
                 "of the chosen one (largest spread over the models), against a realization-to-"
                 f"realization standard deviation of up to "
                 f"{max(100 * b['area_std_rad2_s'] / b['area_mean_rad2_s'] for b in best):.2f} "
                 "% of the chosen setting's area.")
    show = "neutral" if "neutral" in res.rows else next(iter(res.rows))
    rep.add_figure("tuning.png", tuning_figure(res.rows[show], f"Tuning, {show} ({act})"),
                   f"Area and extremes against p_c and N_switch, {show}")
    return rep
