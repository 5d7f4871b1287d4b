"""The report text of the roll part of `sfe study --log` (:mod:`verification.study_roll`),
rendered from its results: every sentence with a number is computed from them."""

from __future__ import annotations

import numpy as np

from verification.report import Report

__all__ = ["render_roll"]


def _authority_sentence(row: dict) -> str:
    """The roll model's full-stick acceleration against the flight's, one sentence."""
    med = row["authority_ratio_median"] or {}
    ratios = {k: v for k, v in med.items() if v is not None and np.isfinite(v)}
    if not ratios:
        return "No full-stick roll gave a finite authority ratio."
    worst = max(ratios, key=ratios.get)
    text = ", ".join(f"{k} {v:.2f}" for k, v in ratios.items())
    if ratios[worst] > 1.2:
        return (f"Measured / model peak roll acceleration over {row['authority_events']} "
                f"full-stick rolls: {text}. The model is {ratios[worst]:.1f}x short of the "
                f"flight in the {worst} direction: its roll envelope is too small there, "
                "and the validation below shows it.")
    return (f"Measured / model peak roll acceleration over {row['authority_events']} "
            f"full-stick rolls: {text}, within 20 % of the flight.")


def _roll_section(rep: Report, cfg, run, row: dict) -> None:
    from sysid.report import timeline_png
    from verification import io
    from verification.plots import frs_figure, return_time_map_figure
    from verification.study_brs_report import MAP_HORIZONS
    from verification.study_log_report import render_validation
    from verification.study_log_setup import validation_config, validation_rows

    c = ", ".join(f"{k} = {v:.4g} +- {row['std'][k]:.2g}" for k, v in row["coefficients"].items())
    rep.text(f"{run.log}: the roll axis ({row['estimator']} estimator, full-stick rolls held "
             f"out): {c} (per unit inertia, rad/s^2 per motor-command unit), validation R^2 "
             f"{row['r2']:.3f}; rotor lag {row['tau_note']}. Roll acceleration at full stick "
             f"{row['u_lo_rad_s2']:.0f} to {row['u_hi_rad_s2']:.0f} rad/s^2, against "
             f"{row['pitch_linear_u_lo_rad_s2']:.0f} to {row['pitch_linear_u_hi_rad_s2']:.0f} "
             "rad/s^2 of the pitch axis (linear structure) of the same log. "
             + _authority_sentence(row))
    rep.figure(f"timeline_{io.safe_name(run.roll.name)}.png", timeline_png(run.fit),
               f"Flight timeline of {run.log} for the roll fit")
    f, pf = row["frs"], row["pitch_linear_frs"]
    share = f["area_deg2_s"] / pf["area_deg2_s"]
    rep.text(f"FRS from hover at T = {cfg.T:g} s (exact scheme): roll phi "
             f"{f['theta_min_deg']:.1f} to {f['theta_max_deg']:.1f} deg, p "
             f"{f['q_min_deg_s']:.0f} to {f['q_max_deg_s']:.0f} deg/s, area "
             f"{f['area_deg2_s']:.0f} deg^2/s ({share:.2f} of the pitch axis's "
             f"{pf['area_deg2_s']:.0f}). BRS(T) of the exact law on the roll map: "
             + ", ".join(f"{a:.2f} rad^2/s at {T} s" for T, a in row["brs_area_rad2_s"].items())
             + ".")
    rep.add_figure(f"roll_frs_{io.safe_name(run.name)}.png", frs_figure(
        [("roll (phi, p)", run.frs.points, _hull(run.frs.points)),
         ("pitch, linear (theta, q)", run.pitch_frs.points, _hull(run.pitch_frs.points))],
        f"{run.name}: roll and pitch FRS, T = {cfg.T:g} s"),
        "Roll FRS (axes read phi [deg], p [deg/s]) beside the pitch FRS")
    rep.add_figure(f"roll_brs_{io.safe_name(run.name)}.png",
                   return_time_map_figure([(f"{run.name} roll, exact law", run.brs_map)],
                                          MAP_HORIZONS),
                   "Exact minimum return time of the roll axis (axes read phi [deg], "
                   "p [deg/s])")
    vcfg = validation_config(cfg)
    rows, tables = validation_rows(run.log, run.roll.name, run.detection, run.validation, vcfg)
    sub = render_validation(vcfg, rows, tables, [(run.log, run.roll.name, run.detection,
                                                  run.validation)])
    rep.blocks += sub.blocks


def _hull(points):
    from reach.geometry import boundary

    return boundary(points)


def _coupled_section(rep: Report, cfg, run, row: dict) -> None:
    from verification import io
    from verification.plots_coupled import coupled_frs_figure, coupled_time_figure

    env = row["coupled"]
    under = env["pitch_under_roll"]
    base = under[0]["area_deg2_s"] or float("nan")
    rep.text(f"{run.log}: {env['params']['n_traj']} trajectories on the vertices of the rotor "
             f"box (collective and yaw free), T = {cfg.T:g} s, from the rotor state that trims "
             "both axes. The pitch FRS with the roll input held at a share of its authority "
             "keeps this share of its area: "
             + ", ".join(f"{100 * u['roll_demand']:.0f} % roll: "
                         f"{u['area_deg2_s'] / base:.2f}" for u in under)
             + f". The 4-D hull's volume is {env['hull_volume_4d']:.4g} rad^2 (rad/s)^2.")
    if run.envelope.authority is not None:
        a = run.envelope.authority
        trim = run.roll.M0 / run.roll.inertia           # no roll differential
        mid = min(a, key=lambda r: abs(r["a_roll_rad_s2"] - trim))
        rep.text(f"Pitch authority left: with no roll differential (roll acceleration "
                 f"{mid['a_roll_rad_s2']:.0f} rad/s^2) {mid['a_pitch_lo_rad_s2']:.0f} to "
                 f"{mid['a_pitch_hi_rad_s2']:.0f} rad/s^2; at full right roll "
                 f"({a[-1]['a_roll_rad_s2']:.0f} rad/s^2) {a[-1]['a_pitch_lo_rad_s2']:.0f} to "
                 f"{a[-1]['a_pitch_hi_rad_s2']:.0f} rad/s^2 (closed form, reach.coupled).")
    rep.add_figure(f"coupled_frs_{io.safe_name(run.name)}.png",
                   coupled_frs_figure(run.envelope, f"{run.name}: pitch and roll"),
                   "Coupled FRS: projections, pitch under a roll demand, authority left")
    for key, (axis, t) in run.times.items():
        s = row["coupled_min_time"][key]
        what = ("both axes at rest off level" if key == "angles"
                else "both axes level with rates")
        rep.text(f"Coupled minimum time, {what} ({s['nodes']} nodes): the best fixed split of "
                 f"the rotors takes {s['upper_over_uncoupled_median']:.2f}x (median, "
                 f"{s['upper_over_uncoupled_max']:.2f}x at most) the slower axis alone with "
                 f"full authority; the interval [lower, upper] that holds the exact time is "
                 f"at most {100 * s['interval_width_max']:.1f} % wide, closed on "
                 f"{100 * s['exact_fraction']:.1f} % of the nodes.")
        deg = np.degrees(axis)
        labels = (("theta [deg]", "phi [deg]") if key == "angles"
                  else ("q [deg/s]", "p [deg/s]"))
        rep.add_figure(f"coupled_time_{key}_{io.safe_name(run.name)}.png",
                       coupled_time_figure(deg, deg, t, *labels, f"{run.name}: {what}"),
                       f"Coupled minimum time, {what}")


def render_roll(cfg, runs: list, rows: list[dict]) -> Report:
    """The roll part's report: per log a roll section and a coupled section."""
    rep = Report("")
    table = [{"log": r["log"], **({"skipped": r["skipped"]} if "skipped" in r else
              {"model": r["model"], "estimator": r["estimator"],
               "u_hi_rad_s2": r["u_hi_rad_s2"], "u_lo_rad_s2": r["u_lo_rad_s2"],
               **{f"containment_{k}": v for k, v in r["containment"].items()}})}
             for r in rows]
    keys = list(dict.fromkeys(k for t in table for k in t))
    rep.table(table, [(k, k) for k in keys])
    for run, row in zip(runs, rows, strict=True):
        if run.reason is not None:
            rep.text(f"{run.reason}: the roll axis is not studied.")
            continue
        _roll_section(rep, cfg, run, row)
    rep.heading("Pitch and roll sharing the rotors", 2)
    for run, row in zip(runs, rows, strict=True):
        if run.reason is None:
            _coupled_section(rep, cfg, run, row)
    return rep
