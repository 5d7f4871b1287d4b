"""Every estimator of the moment model side by side, and the choice among them (science §10).

:func:`fit_estimators` fits the linear structure with each estimator that the log allows:
``ols`` (:func:`sysid.moment_fit.fit_moment`), ``iv`` and ``oe`` (:mod:`sysid.closed_loop`).
Front/rear coefficients the data cannot separate are regularised to symmetry: when the relative
standard deviation of ``M1`` or ``M2`` exceeds :data:`SEPARATION_REL_SD`, the fit is repeated
with one slope for both directions (``M1 = M2``), and the fit says so.

:func:`choose` picks the estimator of the model. ``"auto"`` takes ``iv`` when the log has a
pitch stick and the instruments are strong, because it is the one estimator of the three that
is consistent in closed loop: on synthetic rate-mode logs with a known truth OLS and OE are
biased towards zero and IV is not, and on real flights only IV gives models whose full-stick
acceleration and envelope match the held-out manoeuvres (docs/sysid.md, the tables). Without a
stick it falls back to ``ols`` and says that the result is biased in closed loop.
"""

from __future__ import annotations

import math

import numpy as np

from sysid.choices import METHODS, STRUCTURE_CHOICES
from sysid.closed_loop import fit_moment_iv, fit_moment_oe, iv_samples
from sysid.errors import InputError, LogError
from sysid.moment_fit import MomentFit, fit_moment, regressors
from sysid.phases import runs
from sysid.preprocess import Prepared

__all__ = ["METHODS", "SEPARATION_REL_SD", "STRUCTURE_CHOICES", "choose", "choose_structure",
           "condition_number", "fit_estimators", "fit_with"]

#: relative standard deviation of M1 or M2 above which the two are not separated
SEPARATION_REL_SD = 0.25


def fit_with(prep: Prepared, method: str, structure: str = "linear") -> MomentFit:
    """One estimator (``ols``, ``iv`` or ``oe``) of one structure."""
    if method == "ols":
        return fit_moment(prep, structure=structure)
    if method == "iv":
        return fit_moment_iv(prep, structure)
    if method == "oe":
        return fit_moment_oe(prep, structure)
    raise InputError(f"method = {method!r} is invalid: choose one of {', '.join(METHODS)}")


def condition_number(prep: Prepared, fit: MomentFit) -> float:
    """Condition number of the fit's regressors with unit-norm columns, on its samples (the
    excited training samples for OLS, every usable sample for IV and OE): how far the data
    separate the coefficients (1 = orthogonal; the OLS fit refuses above 1e6, i.e. a Gram
    condition of 1e12)."""
    segs = prep.train if fit.method == "ols" else runs(iv_samples(prep)[0])
    A = regressors(prep, fit.structure, segs)
    return float(np.linalg.cond(A / np.maximum(np.linalg.norm(A, axis=0), 1e-300)))


def _separation(fit: MomentFit) -> str | None:
    """Why the data do not separate M1 and M2 (None when they do): a relative standard
    deviation above :data:`SEPARATION_REL_SD`.

    A Wald test of ``M1 = M2`` is not used: it merged slopes that differ by a few % (their
    difference within its std) and the merged fit's std no longer covered that difference (on
    the synthetic rate-mode logs of docs/sysid.md, scatter / std 1.5-1.9 with it, 1.06-1.15
    without)."""
    c, sd = fit.coefficients, fit.std_hac or fit.std
    rel = {k: (sd[k] / c[k] if c[k] > 0 else math.inf) for k in ("M1", "M2")}
    worst = max(rel, key=rel.get)
    if rel[worst] > SEPARATION_REL_SD:
        return (f"{worst} = {c[worst]:.4g} +- {sd[worst]:.2g} (relative sd "
                f"{100 * rel[worst]:.0f} % > {100 * SEPARATION_REL_SD:.0f} %)")
    return None


def _regularised(prep: Prepared, method: str) -> tuple[MomentFit, str | None]:
    fit = fit_with(prep, method)
    why = _separation(fit)
    if why is None:
        return fit, None
    return fit_with(prep, method, "symmetric"), (
        f"{why}; condition number of [1, Uq+, Uq-] {condition_number(prep, fit):.3g}: the "
        "data do not separate the two directions, so one slope serves both (M1 = M2)")


def fit_estimators(prep: Prepared, method: str = "auto"
                   ) -> tuple[dict[str, MomentFit], dict[str, str]]:
    """Fit every estimator the log allows (``method = "auto"``) or only ``method``.

    Returns
    -------
    fits : dict of name -> MomentFit
        Each regularised to symmetry where the data do not separate M1 and M2 (its
        ``structure`` is then ``"symmetric"``).
    notes : dict of name -> str
        Why an estimator was regularised, or why it could not be fitted.

    Raises
    ------
    InputError, LogError
        When the one requested ``method`` cannot be fitted (no stick for ``iv``, weak
        instruments, too few samples).
    """
    if method not in METHODS:
        raise InputError(f"method = {method!r} is invalid: choose one of {', '.join(METHODS)}")
    names = ("ols", "iv", "oe") if method == "auto" else (method,)
    fits, notes = {}, {}
    for name in names:
        try:
            fits[name], note = _regularised(prep, name)
        except (InputError, LogError) as exc:
            if method != "auto" or name == "ols":
                raise
            notes[name] = f"not fitted: {exc}"
            continue
        if note is not None:
            notes[name] = note
    return fits, notes


def choose(fits: dict[str, MomentFit], method: str, notes: dict[str, str]) -> tuple[str, str]:
    """The estimator of the model and the reason, one sentence (module docstring)."""
    if method != "auto":
        return method, f"{method}: requested"
    if "iv" in fits:
        F = min(fits["iv"].instruments["first_stage_F"].values())
        return "iv", (f"iv (default): consistent in closed loop; the stick is a strong "
                      f"instrument (smallest first-stage F = {F:.0f})")
    why = notes.get("iv", "iv not fitted")
    return "ols", (f"ols (fallback): {why}; equation-error OLS is biased towards zero in "
                   "closed loop (rate mode), so the model's authority is likely too small")



def choose_structure(linear: MomentFit, thrust: MomentFit | None, structure: str = "auto",
                     log_input: str = "rpm") -> tuple[MomentFit, str]:
    """The structure of the model file: ``"linear"`` (the linear or symmetric fit),
    ``"thrust"``, or ``"auto"``: the rotor-thrust structure for a motor-command log
    (``log_input = "motor"``), the linear one for measured rotor speeds.

    Motor commands are not rotor speeds: thrust grows with the square of the speed, and the
    speed is roughly affine in the command above idle (science §10), so the effectiveness of a
    differential grows with the collective. The free-flight validation R^2 cannot choose
    between the structures in closed loop (on LOG00016 it prefers the linear one, whose
    full-stick acceleration is 2x short of the flight's, and on a synthetic rate-mode log of a
    linear model it prefers the rotor-thrust one), so the choice is by the log's rotor signal;
    docs/sysid.md has the held-out comparison. Rotor-speed logs keep the thesis' structure.

    Raises
    ------
    LogError
        ``structure = "thrust"`` when the rotor-thrust structure could not be fitted.
    """
    if structure not in STRUCTURE_CHOICES:
        raise InputError(f"structure = {structure!r} is invalid: choose one of "
                         f"{', '.join(STRUCTURE_CHOICES)}")
    if structure == "linear":
        return linear, f"{linear.structure}: requested"
    if structure == "thrust":
        if thrust is None:
            raise LogError("the rotor-thrust structure could not be fitted on this log")
        return thrust, "thrust: requested"
    if log_input != "motor":
        return linear, (f"{linear.structure} (default for measured rotor speeds, the thesis' "
                        "structure)")
    if thrust is None:
        return linear, (f"{linear.structure}: the rotor-thrust structure (the default for motor "
                        "commands) could not be fitted")
    return thrust, ("thrust (default for motor commands: thrust grows with the square of the "
                    "rotor speed, so the effectiveness of a differential grows with the "
                    "collective)")
