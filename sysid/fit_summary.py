"""The JSON summary of an identification (:func:`sysid.identify.fit_log`): coefficients and
their standard errors, fit metrics, the samples used, the flight phases, the rotor lag and the
log's provenance."""

from __future__ import annotations

import math

from sysid.flight_log import FlightLog
from sysid.lag import LagFit
from sysid.moment_fit import MomentFit
from sysid.ols import autocorrelation
from sysid.preprocess import Prepared, sample_accounting

__all__ = ["fit_summary", "finite_metrics", "as_linear"]


def finite_metrics(d: dict) -> dict:
    """``d`` with non-finite float values as None (JSON-ready metrics)."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in d.items()}


def _units(log: FlightLog, per_unit: bool) -> dict[str, str]:
    rotor = "eRPM" if log.input == "rpm" else "motor-command unit"
    m = "rad/s^2" if per_unit else "N m"
    return {"M0": m, "M1": f"{m} per {rotor}", "M2": f"{m} per {rotor}",
            "kF": f"{m} per {rotor}^2", "kA": f"{m} per {rotor}^2"}


def as_linear(d: dict | None) -> dict | None:
    """A symmetric fit's ``{M0, M}`` as ``{M0, M1, M2}`` (the model-file form)."""
    return d if d is None or "M" not in d else {"M0": d["M0"], "M1": d["M"], "M2": d["M"]}


def fit_summary(log: FlightLog, prep: Prepared, fit: MomentFit, linear: MomentFit,
             thrust: MomentFit | None, lag: LagFit | None, covariance: str, per_unit: bool,
             tau_model: tuple[float, ...] | None, tau_note: str) -> dict:
    hac = as_linear(fit.std_hac)
    std = hac if covariance == "hac" and hac is not None else as_linear(fit.std)
    head = fit.headline
    acf = fit.acf
    structures = {}
    for f in (linear, thrust):
        if f is not None:
            structures[f.structure] = {"coefficients": f.coefficients, "std_hac": f.std_hac,
                                       "train": finite_metrics(f.train),
                                       "validation": finite_metrics(f.validation)}
    segs = prep.segment_times()
    out = {
        "n_samples": fit.train["n"],
        "n_validation": fit.validation.get("n", 0),
        "validation_kind": ("cross-validated over the time blocks" if fit.method != "ols"
                            else "held-out time blocks"),
        "coefficients": as_linear(fit.coefficients),
        "structure": fit.structure,
        "std": std,
        "std_method": covariance if hac is not None else "ols",
        "std_ols": as_linear(fit.std),
        "std_hac": hac,
        "hac_lags": fit.ols.hac_lags,
        "r2": head["r2"], "r2_adj": head["r2_adj"], "nrmse": head["nrmse"],
        "metrics_on": "validation" if fit.validation else "train",
        "train": finite_metrics(fit.train),
        "validation": finite_metrics(fit.validation),
        "structures": structures,
        "segments": len(prep.segments),
        "segment_times_s": segs,
        "train_segments_s": prep.segment_times(prep.train),
        "validation_segments_s": prep.segment_times(prep.validation),
        "samples": sample_accounting(prep),
        "held_out_s": [list(span) for span in prep.config.holdout_s],
        "flights_s": [[float(prep.t[a]), float(prep.t[b - 1])] for a, b in prep.phases.flights],
        "phase_evidence": prep.phases.evidence,
        "excitation_threshold": prep.phases.threshold,
        "timeline": prep.phases.spans(prep.t),
        "residual_acf": {"bound": acf["bound"], "frac_outside": acf["frac_outside"],
                         "lag1": float(acf["acf"][1]) if len(acf["acf"]) > 1 else None},
        "I_yy": prep.config.inertia,
        "inertia_convention": prep.config.inertia_convention,
        "input": log.input,
        "units": _units(log, per_unit),
        "gyro_bias_deg_s": math.degrees(prep.bias),
        "gyro_bias_note": prep.bias_note,
        "tau_s": None if tau_model is None else list(tau_model),
        "tau_note": tau_note,
        "lag": None if lag is None else {
            "tau_s": lag.tau_s, "interval_s": list(lag.interval_s), "level": lag.level,
            "open_low": lag.open_low, "open_high": lag.open_high, "n": lag.n,
            "n_eff": lag.n_eff, "method": "output error of the moment model, 1-D search, "
                                           "profile likelihood with N_eff"},
        "log": {"source": log.source, "n_raw": log.n, "duration_s": log.duration_s,
                "rate_hz": log.rate_hz, **{k: v for k, v in log.meta.items()
                                           if k in ("format", "log_index", "log_count",
                                                    "firmware", "frames", "rotor_source",
                                                    "debug_mode", "notes")}},
    }
    out["residual_acf"]["acf"] = autocorrelation(fit.ols.residuals, 50)["acf"].tolist()
    return out
