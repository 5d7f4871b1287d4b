"""One-call identification: a flight log in, a pitch model and a quality report out.

:func:`fit_log` reads a log (or takes a :class:`~sysid.logs.FlightLog`), finds the flights and
the excited samples (:mod:`sysid.phases`), identifies the rotor lag from the gyro when only
motor commands are logged (:mod:`sysid.lag`), fits the thesis' linear moment model and the
rotor-thrust model on the training samples, validates both on separate segments, and builds the
:class:`~sysid.models.PitchModel` of the linear fit. Without ``I_yy`` the model is per unit
inertia (``I_yy = 1``, labelled ``inertia_convention = "per-unit"``): reachable sets and recovery
times depend only on ``M / I_yy``, so such a model gives the same sets as one with any
consistent inertia.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple

from sysid.actuator_fit import fit_actuators
from sysid.authority import authority_check
from sysid.axes import check_axis
from sysid.axis_view import axis_model, axis_view
from sysid.errors import InputError, LogError, ModelError
from sysid.export import identified_model
from sysid.fit_summary import finite_metrics, fit_summary
from sysid.flight_log import FlightLog
from sysid.lag import LagFit, fit_lag
from sysid.logs import read_log
from sysid.models import LAG_CHOICES, PitchModel, load_tau_set
from sysid.moment_fit import MomentFit
from sysid.preprocess import Prepared, PrepConfig, prepare
from sysid.selection import (
    METHODS,
    STRUCTURE_CHOICES,
    choose,
    choose_structure,
    condition_number,
    fit_estimators,
    fit_with,
)

__all__ = ["FitReport", "fit_log", "LAG_CHOICES"]


@dataclass(frozen=True)
class FitReport:
    """What :func:`fit_log` found, with the objects behind it.

    Attributes
    ----------
    summary : dict
        JSON-ready: coefficients and standard deviations, train and validation metrics of both
        structures, residual ACF, the lag (with its interval), samples used and why the others
        were not, the flight spans, units and the inertia convention.
    log : FlightLog; prep : Prepared (with the lag applied); fit : MomentFit (linear);
    thrust : MomentFit (rotor-thrust structure) or None; lag : LagFit or None
    model_error : why no model could be built (None when ``fit_log`` returned one)
    """

    summary: dict
    log: FlightLog
    prep: Prepared
    fit: MomentFit
    thrust: MomentFit | None
    lag: LagFit | None
    model_error: str | None = None


def fit_log(path_or_log: str | Path | FlightLog, I_yy: float | None = None, *,
            fmt: str | None = None, input: str | None = None, log_index: int = 1,
            lag: str | tuple[float, float, float, float] = "identify",
            config: PrepConfig | None = None, covariance: str = "hac",
            name: str | None = None, method: str = "auto", structure: str = "auto",
            axis: str = "pitch") -> tuple[PitchModel | None, FitReport]:
    """Identify the model of one axis of a flight log (pitch by default).

    Parameters
    ----------
    path_or_log : str, Path or FlightLog
        A CSV or Betaflight blackbox file (:func:`sysid.logs.read_log`), or a log in memory.
    I_yy : float or None
        Inertia about the axis [kg m^2] (I_yy for pitch, I_xx for roll); None identifies per
        unit inertia (``I_yy = 1``, labelled).
    fmt, input, log_index
        Passed to :func:`sysid.logs.read_log`.
    lag : {"identify", "default", "updated", "none"} or 4 floats
        Rotor lag of a motor-command log: from the gyro (:func:`sysid.lag.fit_lag`), a thesis
        set, none, or given [s]. With measured speeds only ``"identify"`` (from them).
    config : PrepConfig, optional
        Processing parameters; its ``I_yy`` is replaced by the ``I_yy`` argument.
    covariance : {"hac", "ols"}
        Reported and written to the model (Newey-West or the science §7 formula).
    name : str, optional (default: the log's file stem)
    method : {"auto", "ols", "iv", "oe"}
        Moment estimator (:mod:`sysid.selection`): ``auto`` takes ``iv`` (consistent in closed
        loop) with a stick and strong instruments, else ``ols``; every estimator's result is
        in ``summary["estimators"]``, the reason in ``method_reason``.
    structure : {"auto", "linear", "thrust"}
        :func:`sysid.selection.choose_structure` (``auto``: thrust for motor commands, linear
        for rotor speeds). A roll model is linear (a ``[roll]`` table holds L0, L1, L2).
    axis : {"pitch", "roll"}
        Roll reads the roll rate, the roll stick and ``Up`` through the same code
        (:func:`sysid.axis_view.axis_view`); the model has ``axis = "roll"``.

    Returns
    -------
    model : PitchModel or None
        None if the fit does not make a valid model (the reason: ``report.model_error``).
    report : FitReport

    Raises
    ------
    LogError
        Unreadable log, no flight, too little airborne excitation, collinear regressors; a roll
        axis of a log without a roll rate. InputError: invalid arguments.

    Examples
    --------
    >>> import numpy as np
    >>> from reach import SynthConfig, synthesize
    >>> from sysid import load_model
    >>> syn = synthesize(load_model("neutral"), 0, SynthConfig(duration_s=8.0))
    >>> log = FlightLog(t=syn.t, q=np.radians(syn.q_deg_s[:, 0]), w=syn.w[:, 0],
    ...                 cmd=syn.cmd[:, 0], source="syn")
    >>> model, report = fit_log(log, I_yy=0.000916)
    >>> round(model.M1 / 9.8e-05, 1), report.summary["inertia_convention"]
    (1.0, 'given')
    """
    _check_choices(method, structure, covariance, lag)
    structure = _axis_structure(axis, structure, config)
    log = axis_view(_flight_log(path_or_log, fmt, input, log_index, lag), axis)
    cfg = replace(config or PrepConfig(), I_yy=I_yy)
    prep, lag_fit, tau_note = _with_rotor_lag(prepare(log, cfg), log, lag)
    tau_lag = prep.tau_s
    est = _estimate(prep, log, method, structure)
    prep, tau_model, tau_note = _model_lag(est, prep, log, cfg.rate_hz, tau_note)
    name = name or Path(log.source or "log").stem
    est, model, info, error = _usable_model(est, prep, log, name, tau_model, covariance, method,
                                            structure)
    summary = fit_summary(log, prep, est.fit, est.linear, est.thrust, lag_fit, covariance,
                       cfg.inertia_convention == "per-unit", tau_model, tau_note)
    summary.update(hover=info if model is not None else {"error": error},
                   usable=model is not None, axis=axis)
    _compare(summary, est, prep, log, tau_lag, covariance)
    if axis != "pitch":
        summary["structure_reason"] = "linear: the structure of a model file's [roll] table"
        model = None if model is None else axis_model(model, axis)
    return model, FitReport(summary, log, prep, est.fit, est.thrust, lag_fit, error)


def _model_lag(est, prep: Prepared, log: FlightLog, rate_hz: float, tau_note: str):
    """The data, rotor lags and lag note of the model: the output-error fit's own lag when it
    was chosen, then the lags fitted from commands and speeds (:func:`_actuator_lags`)."""
    tau_model = prep.tau_s
    if est.prep is not prep:                     # the output-error fit has its own lag
        prep, tau_model = est.prep, est.prep.tau_s
        tau_note = f"identified by output error with the moment model: {tau_model[0]:.4f} s"
    tau_model, tau_note = _actuator_lags(log, rate_hz, tau_model, tau_note)
    return prep, tau_model, tau_note


def _axis_structure(axis: str, structure: str, config: PrepConfig | None) -> str:
    """The structure to fit on ``axis``; InputError for what a roll model cannot hold."""
    check_axis(axis)
    if axis == "pitch":
        return structure
    if structure == "thrust":
        raise InputError("structure = 'thrust' is invalid for the roll axis: a model file's "
                         "[roll] table holds the linear structure (L0, L1, L2)")
    if config is not None and config.ixx_minus_izz != 0:
        raise InputError("the gyroscopic term (ixx_minus_izz) is for the pitch axis only")
    return "linear"


def _flight_log(path_or_log, fmt: str | None, input: str | None, log_index: int, lag
                ) -> FlightLog:
    """The log to fit (read when given a path); a rotor lag given for measured speeds is an
    InputError."""
    log = path_or_log if isinstance(path_or_log, FlightLog) else \
        read_log(path_or_log, fmt, input, log_index)
    if log.input == "rpm" and not (isinstance(lag, str) and lag == "identify"):
        raise InputError(f"{log.source}: the log has measured rotor speeds; a rotor lag "
                         "(--lag) applies to motor-command logs only")
    return log


def _check_choices(method: str, structure: str, covariance: str, lag) -> None:
    """InputError naming the first argument of :func:`fit_log` outside its choices."""
    if method not in METHODS:
        raise InputError(f"method = {method!r} is invalid: choose one of {', '.join(METHODS)}")
    if structure not in STRUCTURE_CHOICES:
        raise InputError(f"structure = {structure!r} is invalid: choose one of "
                         f"{', '.join(STRUCTURE_CHOICES)}")
    if covariance not in ("hac", "ols"):
        raise InputError(f"covariance = {covariance!r} is invalid: choose hac or ols")
    if isinstance(lag, str) and lag not in LAG_CHOICES:
        raise InputError(f"lag = {lag!r} is invalid: choose one of {', '.join(LAG_CHOICES)} "
                         "or give 4 time constants")


def _actuator_lags(log: FlightLog, rate_hz: float, tau_s, note: str) -> tuple:
    """The model's rotor lags [s] and the note on where they came from: fitted from commands
    and speeds when the log has both, else ``tau_s`` and ``note`` unchanged."""
    if log.cmd is None:
        return tau_s, note
    try:
        return (tuple(float(x) for x in fit_actuators(log, rate_hz=rate_hz).tau_s),
                "fitted from commands and rotor speeds")
    except LogError as exc:
        return tau_s, f"actuator fit failed: {exc}"


class _Estimates(NamedTuple):
    """Every estimator's fit and the choices among them (:mod:`sysid.selection`), with the
    prepared log of the chosen fit (re-lagged when output error fitted its own lag)."""

    fits: dict[str, MomentFit]
    notes: dict[str, str]
    chosen: str
    reason: str
    linear: MomentFit
    thrust: MomentFit | None
    fit: MomentFit
    structure_reason: str
    prep: Prepared


def _estimate(prep: Prepared, log: FlightLog, method: str, structure: str) -> _Estimates:
    """Fit the estimators, choose one, fit its rotor-thrust structure, choose the structure."""
    fits, notes = fit_estimators(prep, method)
    chosen, reason = choose(fits, method, notes)
    linear = fits[chosen]
    p = prep
    if linear.method == "oe" and linear.instruments.get("tau_s") is not None:
        p = prep.with_lag(_own_lag(linear, prep.tau_s))
    try:
        thrust = fit_with(p, chosen, "thrust")
    except (LogError, InputError):
        thrust = None
    fit, why = choose_structure(linear, thrust, structure, log.input)
    return _Estimates(fits, notes, chosen, reason, linear, thrust, fit, why, p)


def _usable_model(est: _Estimates, prep: Prepared, log: FlightLog, name: str, tau, covariance,
                  method: str, structure: str):
    """The model of the chosen fit; when it is not a usable model and the choice was
    automatic, the linear structure of the same estimator, then OLS (the reasons say so).
    Returns ``(estimates, model or None, trim info, error or None)``."""
    tried = [(est.fit, None)]
    if est.fit is not est.linear and structure == "auto":
        tried.append((est.linear, "structure"))
    if method == "auto" and est.chosen != "ols" and "ols" in est.fits:
        tried.append((est.fits["ols"], "method"))
    errors = []
    for f, what in tried:
        try:
            model, info = identified_model(f, prep, log, name, tau, covariance)
        except ModelError as exc:
            errors.append(f"{f.method} {f.structure}: {exc}")
            continue
        if what == "structure":
            est = est._replace(fit=f, structure_reason=f"{f.structure}: the rotor-thrust model "
                               f"is not usable ({errors[0]})")
        elif what == "method":
            est = est._replace(fit=f, linear=f, thrust=None, chosen="ols",
                               reason="ols (fallback): " + "; ".join(errors)
                               + "; OLS is biased towards zero in closed loop")
        return est, model, info, None
    return est, None, {}, errors[0]


def _compare(summary: dict, est: _Estimates, prep: Prepared, log: FlightLog, tau,
             covariance: str) -> None:
    """Add the choices, every estimator side by side and each structure's authority."""
    summary["method"], summary["method_reason"] = est.chosen, est.reason
    summary["structure_reason"] = est.structure_reason
    events = _events(log, prep)
    summary["estimators"] = _estimator_table(est.fits, est.notes, prep, log, tau, covariance,
                                             events)
    for f in (est.linear, est.thrust):
        if f is not None:
            summary["structures"][f.structure].update(
                _authority(f, prep, log, tau, covariance, events))


def _with_rotor_lag(prep: Prepared, log: FlightLog, lag
                    ) -> tuple[Prepared, LagFit | None, str]:
    """The prepared log with the rotor lag of ``lag`` applied (motor-command logs), the lag
    fit when identified from the gyro, and a note on where the lag came from."""
    if log.input != "motor":
        return prep, None, "measured rotor speeds: no lag applied"
    if lag == "identify":
        lag_fit = fit_lag(prep)
        lo, hi = lag_fit.interval_s
        note = (f"identified from the gyro: {lag_fit.tau_s:.4f} s, "
                f"{100 * lag_fit.level:.0f}% profile-likelihood interval [{lo:.4f}, {hi:.4f}] s"
                + (" (open at the search bound: not identified)"
                   if lag_fit.open_low or lag_fit.open_high else ""))
        return prep.with_lag(lag_fit.tau_s), lag_fit, note
    taus = load_tau_set(lag) if isinstance(lag, str) else tuple(map(float, lag))
    note = ("none: raw motor commands" if taus is None else
            f"assumed, not identified: {lag if isinstance(lag, str) else 'given'}")
    return prep.with_lag(taus), None, note


def _own_lag(fit: MomentFit, tau_model):
    """The rotor lags of a fit's model: the output-error fit identifies its own."""
    tau = (fit.instruments or {}).get("tau_s") if fit.method == "oe" else None
    return tau_model if tau is None else (tau,) * 4


def _events(log: FlightLog, prep: Prepared) -> tuple[list[tuple[float, int, float]], list[bool]]:
    """Full-stick events of the log and whether each was held out of the fit."""
    from sysid.manoeuvres import DetectConfig, detect_manoeuvres

    det = detect_manoeuvres(log, DetectConfig(bias_window_s=prep.config.bias_window_s))
    held = [any(a <= m.t_start <= b for a, b in prep.config.holdout_s) for m in det.manoeuvres]
    return [(m.t_start, m.direction, m.t_full) for m in det.manoeuvres], held


def _authority(f: MomentFit, prep: Prepared, log: FlightLog, tau, covariance: str,
               events: tuple) -> dict:
    """``{"authority": ...}`` of the model of ``f`` on the full-stick ``events`` (and whether
    they were held out of the fit), or ``{"model_error": ...}``."""
    starts, held = events
    try:
        m, _ = identified_model(f, prep, log, f.method, _own_lag(f, tau), covariance)
    except ModelError as exc:
        return {"model_error": str(exc)}
    a = authority_check(prep, m, starts)
    a["held_out"] = bool(held) and all(held)
    return {"authority": a}


def _estimator_table(fits: dict[str, MomentFit], notes: dict[str, str], prep: Prepared,
                     log: FlightLog, tau_model, covariance: str, events: tuple) -> dict:
    """Per estimator: coefficients, std, metrics, its model's authority on the events."""
    out = {}
    for name, f in fits.items():
        out[name] = {"structure": f.structure, "coefficients": f.coefficients,
                     "std": f.std_hac or f.std, "train": finite_metrics(f.train),
                     "validation": finite_metrics(f.validation), "details": f.instruments,
                     "condition_number": condition_number(prep, f), "note": notes.get(name),
                     **_authority(f, prep, log, tau_model, covariance, events)}
    for name, note in notes.items():
        out.setdefault(name, {"note": note})
    return out


