"""Identification that cannot be fitted to its validation (science §8, §10).

:func:`fit_held_out` identifies a log's model with every full-stick manoeuvre held out of the
fit, so that the model is compared with manoeuvres it never saw. When the flight without its
manoeuvres is too short to identify a model (the fit fails), :func:`fit_each_held_out`
identifies one model per manoeuvre with only that manoeuvre held out: leave one manoeuvre out.
:func:`held_out_models` tries the first and falls back to the second, saying which it used.
"""

from __future__ import annotations

from dataclasses import replace

from sysid.axis_view import axis_view
from sysid.errors import InputError, LogError, ModelError
from sysid.flight_log import FlightLog
from sysid.manoeuvres import DetectConfig, detect_manoeuvres
from sysid.models import PitchModel

__all__ = ["HOLDOUTS", "fit_each_held_out", "fit_held_out", "held_out_models"]

#: hold-out schemes: all manoeuvres at once, one at a time, or all and else one at a time
HOLDOUTS: tuple[str, ...] = ("auto", "all", "each")


def fit_held_out(log: FlightLog, detect: DetectConfig | None = None, I_yy: float | None = None,
                 *, lag="identify", config=None, name: str | None = None,
                 method: str = "auto", structure: str = "auto",
                 spans: tuple[tuple[float, float], ...] | None = None, axis: str = "pitch"):
    """Identify the model of ``log`` with its manoeuvres held out of the fit.

    The manoeuvres' times depend on the stick and the gyro only, so they are found on the log
    as logged; their windows (:meth:`sysid.manoeuvres.Detection.spans`) are labelled ``held
    out`` and neither train nor validate the model that is then compared with them.

    Parameters
    ----------
    log : FlightLog
    detect : DetectConfig, optional
        Manoeuvre thresholds (as :func:`verification.validation.validate_log` will use them).
    I_yy, lag, config, name, method, structure
        As :func:`sysid.identify.fit_log` (``config.holdout_s`` is replaced).
    spans : tuple of (start, end) [s], optional
        The spans to hold out instead of every manoeuvre's window.
    axis : {"pitch", "roll"}
        The axis to identify; its manoeuvres are the ones held out.

    Returns
    -------
    model : PitchModel
    report : sysid.identify.FitReport
        Its ``summary["held_out_s"]`` lists the spans, ``summary["samples"]`` counts them.

    Raises
    ------
    ModelError
        When the fit gives no valid model (the reason from the fit).
    LogError
        As :func:`sysid.identify.fit_log`.
    """
    from sysid.identify import fit_log
    from sysid.preprocess import PrepConfig

    if spans is None:
        spans = detect_manoeuvres(axis_view(log, axis), detect).spans()
    model, rep = fit_log(log, I_yy, lag=lag, config=replace(config or PrepConfig(),
                                                              holdout_s=spans), name=name,
                         method=method, structure=structure, axis=axis)
    if model is None:
        raise ModelError(rep.model_error or "the fit gives no valid model")
    return model, rep


def fit_each_held_out(log: FlightLog, detect: DetectConfig | None = None, **fit
                      ) -> tuple[list[PitchModel], list]:
    """One model per manoeuvre, each fitted with only that manoeuvre's window held out
    (leave one manoeuvre out); ``fit`` as :func:`fit_held_out`. Returns the models and the
    fit reports, in manoeuvre order."""
    spans = detect_manoeuvres(axis_view(log, fit.get("axis", "pitch")), detect).spans()
    out = [fit_held_out(log, detect, spans=(span,), **fit) for span in spans]
    return [m for m, _ in out], [r for _, r in out]


def held_out_models(log: FlightLog, detect: DetectConfig | None = None, holdout: str = "auto",
                    **fit) -> tuple[PitchModel, list[PitchModel] | None, object, str]:
    """The model(s) to validate ``log``'s manoeuvres with, and how they were held out.

    ``holdout = "all"``: :func:`fit_held_out`; ``"each"``: :func:`fit_each_held_out`;
    ``"auto"``: all at once, and one at a time when the flight without its manoeuvres does
    not identify a model.

    Returns
    -------
    model : PitchModel
        The model of all manoeuvres held out, or that of the first manoeuvre.
    models : list of PitchModel or None
        Leave one out: one model per manoeuvre (else None).
    report : sysid.identify.FitReport
        The report of ``model``'s fit.
    note : str
        Which hold-out was used and why.
    """
    if holdout not in HOLDOUTS:
        raise InputError(f"holdout = {holdout!r} is invalid: choose one of {', '.join(HOLDOUTS)}")
    if holdout != "each":
        try:
            model, rep = fit_held_out(log, detect, **fit)
            return model, None, rep, "all manoeuvres held out of one fit"
        except (LogError, ModelError) as exc:
            if holdout == "all":
                raise
            why = str(exc)
    else:
        why = None
    models, reps = fit_each_held_out(log, detect, **fit)
    if not models:
        raise LogError("no manoeuvres to leave out" + (f" (and {why})" if why else ""))
    note = "leave one manoeuvre out: one fit per manoeuvre, with only it held out"
    return models[0], models, reps[0], note + (f" (the fit without every manoeuvre failed: "
                                               f"{why})" if why else "")
