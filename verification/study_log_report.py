"""The report text of `sfe study --log`'s parts (:mod:`verification.study_log`), rendered
from their results: every sentence with a number is computed from them."""

from __future__ import annotations

import math

from verification.report import Report

__all__ = ["render_identification", "render_monitor", "render_validation"]


def render_identification(rows: list[dict], fits: list, axis: str = "pitch") -> Report:
    """The identification part's report from its rows and the ``(name, FitReport)`` of each
    log, of the study's ``axis``."""
    from sysid.report import timeline_png
    from verification import io

    rep = Report("")
    rep.text(f"Each log is read whole; the airborne, excited samples identify the {axis} model "
             "per unit inertia (moments in rad/s^2, inertia 1: the reachable sets and return "
             "times depend only on moment / inertia), with the rotor lag identified from the "
             "gyro for a motor-command log or fitted from commands and speeds when the log has "
             "them. "
             "The windows of the full-stick manoeuvres found in the log are held out of both "
             "training and validation of the fit. Rerun one with `sfe sysid fit LOG --report "
             "DIR`.")
    for r, (name, fit) in zip(rows, fits):
        s = fit.summary
        smp = s["samples"]
        rep.text(f"{r['log']}: {r['duration_s']:.1f} s, {r['airborne_s']:.1f} s airborne; the "
                 f"fit ({s['method']}) used {s['n_samples']} samples at {smp['rate_hz']:g} Hz, "
                 f"validated on {s['n_validation']} ({s['validation_kind']}), {r['held_out']} "
                 "samples of "
                 f"{r['manoeuvres_held_out']} manoeuvre window(s) held out. Rotor lag: "
                 f"{s['tau_note']}. R^2 {r['r2']:.3f}, NRMSE {r['nrmse']:.3f} on "
                 f"{r['metrics_on']} data. Estimator: {s['method_reason']}. Structure: "
                 f"{s['structure_reason']}.")
        rep.figure(f"timeline_{io.safe_name(name)}.png", timeline_png(fit),
                   f"Flight timeline of {r['log']}: samples used, held out and excluded")
    rep.table(rows, [("log", "log"), ("used", "samples used"), ("held_out", "held out"),
                     ("estimator", "estimator"), ("structure", "structure"),
                     ("coefficients", "coefficients (per unit inertia)"),
                     ("tau_mean_s", "mean tau [s]"), ("tau_interval_s", "tau interval [s]"),
                     ("r2", "R^2"), ("nrmse", "NRMSE")], ".4g")
    return rep


def render_validation(vcfg, rows: list[dict], tables: dict, runs: list,
                      brs: dict | None = None) -> Report:
    """The validation part's report from its rows, error tables and the ``(log, model name,
    Detection, Validation)`` of each log, with each model's BRS check (``brs``: name ->
    :class:`verification.brs_validation.BrsCheck`) when given."""
    rep = Report("")
    rep.text(f"Full-stick manoeuvres of each log against the FRS of its identified model "
             f"(identified lags), predicted from hover with the measured rotor range (the "
             f"thesis' method) and from each manoeuvre's measured initial state; "
             f"{vcfg.n_traj} trajectories per set, dt = {vcfg.dt:g} s, windows "
             f"{', '.join(f'{w:g}' for w in vcfg.windows_s)} s. Error = direction x (predicted"
             " extreme - measured), negative = underestimation; containment counts measured "
             f"states inside FRS(t) within {vcfg.tol_deg:g} deg and {vcfg.tol_deg_s:g} deg/s, "
             "up to each manoeuvre's steady-state time. Rerun one with `sfe validate LOG "
             "--model MODEL.toml --out DIR`.")
    for path, name, detection, val in runs:
        if not detection.manoeuvres:
            rep.text(f"{path}: 0 manoeuvres: {detection.reason}.")
            continue
        n_up = sum(m.direction > 0 for m in detection.manoeuvres)
        peaks = [m.summary()["q_peak_deg_s"] for m in detection.manoeuvres]
        starts = [abs(m.summary()["q0_deg_s"]) for m in detection.manoeuvres]
        best = max(val.summary["predictions"].items(), key=lambda kv: kv[1]["containment"])
        rep.text(f"{path}: {len(detection.manoeuvres)} manoeuvres ({n_up} up), "
                 f"{len(detection.rejected)} full-stick stretch(es) rejected; start rates "
                 f"{min(starts):.0f}-{max(starts):.0f} deg/s, peak rates {min(peaks):.0f}-"
                 f"{max(peaks):.0f} deg/s. Containment is highest from the {best[0]} "
                 f"prediction, {100 * best[1]['containment']:.1f} %.")
        _saturation_text(rep, detection, vcfg)
        _prediction_blocks(rep, name, val, tables)
        if brs and name in brs:
            _brs_blocks(rep, path, name, brs[name])
    rep.blocks.insert(1, ("table", *_cells(rows)))
    return rep


def _brs_blocks(rep: Report, path: str, name: str, check) -> None:
    """The BRS check's paragraph and figure (:mod:`verification.brs_validation_report`)."""
    from verification import io
    from verification.brs_validation_report import brs_figure, brs_text

    rep.text(f"{path}: " + brs_text(check.summary) + " Rerun with `sfe validate LOG --model "
             "MODEL.toml --brs --out DIR`.")
    if check.traces:
        rep.add_figure(f"brs_validation_{io.safe_name(name)}.png", brs_figure(check),
                       f"{name}: measured time to level against the exact minimum time")


def _saturation_text(rep: Report, detection, vcfg) -> None:
    """How long the manoeuvres held the extreme command, against the first window."""
    first = min(vcfg.windows_s)
    sat = [m.t_saturated for m in detection.manoeuvres]
    rep.text(f"{sum(t >= first for t in sat)} of {len(sat)} manoeuvres kept the extreme "
             f"differential command up to the first window ({first:g} s; saturated for "
             f"{1e3 * min(sat):.0f}-{1e3 * max(sat):.0f} ms)."
             + (" Beyond its saturation time the rate loop, not the motor limits, shapes a "
                "manoeuvre, so the envelope (what the motors could do) is expected to lie "
                "beyond the flight there; containment, not the size of a positive error, is "
                "the check that matters." if min(sat) < max(vcfg.windows_s) else ""))


def _prediction_blocks(rep: Report, name: str, val, tables: dict) -> None:
    """Per prediction: the saturated windows' worst rate error, the error table, the
    figures."""
    from verification import io
    from verification.validation_report import frs_windows_figure, trace_figure

    for pred in val.tables:
        err = tables[f"validation_{io.safe_name(name)}_{pred}"]
        sat = [r for r in err if r.get("n_saturated")]
        if sat:
            worst = min(sat, key=lambda r: r["err_q_pct_mean"]
                        if math.isfinite(r["err_q_pct_mean"]) else math.inf)
            rep.text(f"{name}, prediction {pred}: over the windows where a manoeuvre was "
                     f"still saturated, the most negative mean rate error is "
                     f"{worst['err_q_pct_mean']:+.1f} % ({worst['direction']}, T = "
                     f"{worst['T_s']:g} s).")
        rep.table(err, [(k, k) for k in err[0]] if err else None, ".3g")
        rep.add_figure(f"validation_traces_{io.safe_name(name)}_{pred}.png",
                       trace_figure(val.results, pred),
                       f"{name}: manoeuvres and predicted extremes ({pred})")
        rep.add_figure(f"validation_frs_{io.safe_name(name)}_{pred}.png",
                       frs_windows_figure(val.results, pred),
                       f"{name}: FRS at the windows with the measured states ({pred})")


def _cells(rows: list[dict]) -> tuple[list[str], list[list[str]]]:
    from verification.report import fmt

    keys = list(dict.fromkeys(k for r in rows for k in r))
    return keys, [[fmt(r.get(k), ".4g") for k in keys] for r in rows]


def render_monitor(runs: list) -> Report:
    """The monitor part's report from the ``(log, model name, Monitor)`` of each log."""
    from verification import io
    from verification.monitor_report import monitor_text, timeline_figure

    rep = Report("")
    for path, name, mon in runs:
        rep.text(f"{path} against {name}: " + monitor_text(mon.summary) + " Rerun with `sfe "
                 "monitor LOG --model MODEL.toml --out DIR` (docs/protection.md).")
        rep.add_figure(f"monitor_{io.safe_name(name)}.png", timeline_figure(mon),
                       f"{name}: minimum return time over the flight against T_back")
    return rep

