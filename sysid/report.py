"""The identification report of :func:`sysid.identify.fit_log`: Markdown text and figures.

Figures are drawn on :class:`matplotlib.figure.Figure` objects (no pyplot, no backend change).
:func:`report_files` returns the bytes of ``report.md``, ``timeline.png``, ``fit.png`` and
``acf.png``; the caller writes them (the CLI writes them as one staged set).
"""

from __future__ import annotations

import io

import numpy as np

from sysid.identify import FitReport
from sysid.phases import LABELS

__all__ = ["report_files"]

#: timeline colour of each sample label
COLORS = {"gap": "black", "ground": "0.85", "take-off": "C4", "landing": "C6", "impact": "C3",
          "held out": "C9", "not excited": "0.6", "train": "C2", "validation": "C1"}


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def _fmt(v) -> str:
    return "n/a" if v is None else f"{v:.4f}"


def timeline_png(rep: FitReport) -> bytes:
    """Timeline of the flight: pitch rate, throttle or mean motor signal, and the label of every
    sample (used for training, validation, or excluded and why)."""
    from matplotlib.figure import Figure

    prep = rep.prep
    fig = Figure(figsize=(11, 5))
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True, height_ratios=[3, 2, 1])
    ax1.plot(prep.t, np.degrees(prep.q), lw=0.4, color="C0")
    ax1.set_ylabel("q [deg/s]")
    ax1.set_title("flight timeline: samples used (train, validation) and excluded")
    ax2.plot(prep.t, prep.w_logged.mean(axis=1), lw=0.5, color="C3")
    ax2.set_ylabel("mean rotor signal")
    for span in prep.phases.spans(prep.t):
        ax3.axvspan(span["start_s"], span["end_s"] + 1.0 / prep.config.rate_hz,
                    color=COLORS[span["label"]], lw=0)
    from matplotlib.patches import Patch

    counts = prep.phases.counts()
    ax3.legend(handles=[Patch(color=COLORS[n], label=f"{n} ({counts[n]})") for n in LABELS],
               ncol=4, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.6))
    ax3.set_yticks([])
    ax3.set_xlabel("time [s]")
    return _png(fig)


def fit_png(rep: FitReport) -> bytes:
    """Measured and modelled moment with the training and validation segments, and Uq."""
    from matplotlib.figure import Figure

    from sysid.moment_fit import regressors

    prep, fit = rep.prep, rep.fit
    pred = regressors(prep, fit.structure, [(0, prep.t.size)]) @ fit.ols.theta
    fig = Figure(figsize=(10, 6))
    axes = fig.subplots(2, 1, sharex=True)
    axes[0].plot(prep.t, prep.moment, lw=0.5, color="0.5", label="measured $I_{yy} \\dot q$")
    axes[0].plot(prep.t, pred, lw=0.6, color="C0", label=f"{fit.structure} model ({fit.method})")
    for segs, color in ((prep.train, "C2"), (prep.validation, "C1")):
        for lo, hi in segs:
            axes[0].axvspan(prep.t[lo], prep.t[hi - 1], color=color, alpha=0.15, lw=0)
    axes[0].set_ylabel(f"M_y [{rep.summary['units']['M0']}]")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("pitching moment (green: training, orange: validation)")
    axes[1].plot(prep.t, prep.uq, lw=0.5, color="C3")
    axes[1].set_ylabel("Uq")
    axes[1].set_xlabel("time [s]")
    return _png(fig)


def acf_png(rep: FitReport) -> bytes:
    """Residual autocorrelation of the training fit with the 95% white-noise bounds."""
    from matplotlib.figure import Figure

    acf = rep.fit.acf
    fig = Figure(figsize=(7, 3.5))
    ax = fig.subplots()
    ax.vlines(acf["lags"], 0, acf["acf"], color="C0")
    for s in (1, -1):
        ax.axhline(s * acf["bound"], ls="--", color="C3", lw=0.8)
    ax.set_xlabel(f"lag [samples at {rep.prep.config.rate_hz:g} Hz]")
    ax.set_ylabel("residual autocorrelation")
    return _png(fig)


def report_markdown(rep: FitReport) -> str:
    """``report.md``: every number in it comes from ``rep.summary``."""
    s = rep.summary
    c, sd, so, u = s["coefficients"], s["std"], s["std_ols"], s["units"]
    smp = s["samples"]
    lines = ["# System identification report", "",
             f"Log: `{s['log']['source']}` ({s['log'].get('format', '?')}, "
             f"{s['log']['duration_s']:.2f} s, {s['log']['rate_hz']:.0f} Hz raw), input: "
             f"**{s['input']}**.", ""]
    if s["log"].get("rotor_source"):
        lines += [f"Rotor speeds: {s['log']['rotor_source']}."]
        lines += [f"Note: {n}." for n in s["log"].get("notes") or []]
        lines += [""]
    if s["log"].get("frames"):
        fr = s["log"]["frames"]
        lines += [f"Frames: {fr.get('decoded')} decoded, {fr.get('kept')} kept; wrap-corrected: "
                  f"{fr.get('wrap_corrected') or 'none'}; dropped: {fr.get('dropped') or 'none'}.",
                  ""]
    inertia = ("per unit inertia (I_yy = 1 by convention; coefficients are M_y / I_yy)"
               if s["inertia_convention"] == "per-unit" else f"I_yy = {s['I_yy']} kg m^2 (given)")
    lines += [f"Inertia: {inertia}. Gyro bias removed: {s['gyro_bias_deg_s']:.3f} deg/s.", "",
              "## Samples", "",
              f"Flights: {', '.join(f'{a:.2f}-{b:.2f} s' for a, b in s['flights_s'])} "
              f"({s['phase_evidence']}).", "",
              f"Of {smp['total']} samples at {smp['rate_hz']:g} Hz, {smp['airborne']} lie in "
              f"flights; {smp['used']} were used ({smp['train']} training, {smp['validation']} "
              "validation). The rest, by reason:", "", "| label | samples |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in smp["by_label"].items()]
    lines += ["", f"Excitation threshold: rolling RMS of Uq about its median above "
              f"{s['excitation_threshold']:.4g} (a percentile over the usable airborne "
              "samples).", "", "![timeline](timeline.png)", "",
              f"## Model file: {s['structure']} structure, {s['method']} estimator", "",
              f"Estimator: {s['method_reason']}.", "", f"Structure: {s['structure_reason']}.",
              "",
              "| parameter | estimate | std (" + s["std_method"] + ") | std (OLS, science §7) "
              "| unit |",
              "|---|---|---|---|---|"]
    lines += [f"| {k} | {c[k]:.6g} | {sd[k]:.3g} | {so[k]:.3g} | {u[k]} |" for k in c]
    if s.get("hac_lags"):
        lines += ["", f"Newey-West lag window: {s['hac_lags']} samples (Newey-West 1994 automatic "
                  "bandwidth; lag products only within each training segment)."]
    lines += ["", "| structure | data | N | R^2 | adj. R^2 | NRMSE |", "|---|---|---|---|---|---|"]
    for name, st in s["structures"].items():
        if not isinstance(st, dict):
            continue
        for part in ("train", "validation"):
            m = st.get(part) or {}
            if m:
                lines.append(f"| {name} | {part} | {m['n']} | {_fmt(m['r2'])} | "
                             f"{_fmt(m['r2_adj'])} | {_fmt(m['nrmse'])} |")
    lines += ["", f"Validation rows: {s['validation_kind']}."]
    th = s["structures"].get("thrust")
    if th:
        lines += ["", "Rotor-thrust structure: "
                  + ", ".join(f"{k} = {v:.4g} {u[k]}" for k, v in th["coefficients"].items())]
    lines += ["", "| structure | measured / model peak acceleration (up, down) | R^2 of the 0.05 s "
              "rate change |", "|---|---|---|"]
    for name, st in s["structures"].items():
        a = st.get("authority") if isinstance(st, dict) else None
        if a:
            lines.append(f"| {name} | " + ", ".join(_fmt(a["ratio_median"][d])
                                                   for d in ("up", "down"))
                         + f" | {_fmt(a['rate_change_r2'].get('0.05'))} |")
    lines += _estimator_lines(s)
    acf = s["residual_acf"]
    lines += ["", f"Residual ACF: lag 1 = {acf['lag1']:.3f}; {100 * acf['frac_outside']:.0f}% of "
              f"lags 1-50 outside +-{acf['bound']:.3g} (a white residual has about 5%).", "",
              f"Rotor lag: {s['tau_note']}.", "", "![fit](fit.png)", "",
              "![residual ACF](acf.png)", ""]
    if rep.model_error:
        lines += [f"No model file: {rep.model_error}", ""]
    return "\n".join(lines)


def _estimator_lines(s: dict) -> list[str]:
    """The estimators side by side, with their full-stick authority (:mod:`sysid.authority`)."""
    lines = ["", "## Estimators side by side", "",
             "| estimator | structure | coefficients | condition number | validation R^2 | "
             "measured / model peak acceleration (up, down) | R^2 of the 0.05 / 0.1 / 0.2 s "
             "rate change | note |",
             "|---|---|---|---|---|---|---|---|"]
    for name, e in s["estimators"].items():
        if "coefficients" not in e:
            lines.append(f"| {name} | | | | | | | {e.get('note') or ''} |")
            continue
        a = e.get("authority") or {}
        ratio = ", ".join(_fmt(a.get("ratio_median", {}).get(d)) for d in ("up", "down"))
        r2 = " / ".join(_fmt(v) for v in (a.get("rate_change_r2") or {}).values())
        coeffs = ", ".join(f"{k} = {v:.4g}" for k, v in e["coefficients"].items())
        lines.append(f"| {name} | {e['structure']} | {coeffs} | {e['condition_number']:.3g} | "
                     f"{_fmt((e.get('validation') or {}).get('r2'))} | {ratio or 'n/a'} | "
                     f"{r2 or 'n/a'} | {e.get('note') or e.get('model_error') or ''} |")
    held = [e["authority"]["held_out"] for e in s["estimators"].values() if e.get("authority")]
    lines += ["", "Authority: the full-stick manoeuvres of the log were "
              + ("held out of the fit." if held and all(held) else "part of the fit data "
                 "(fit with the manoeuvres held out, as `sfe validate --fit` does, to judge "
                 "the model on data it was not fitted to).")]
    return lines


def report_files(rep: FitReport) -> dict[str, bytes]:
    """The report set: ``report.md`` and the three figures, as bytes by file name."""
    return {"report.md": report_markdown(rep).encode(), "timeline.png": timeline_png(rep),
            "fit.png": fit_png(rep), "acf.png": acf_png(rep)}
