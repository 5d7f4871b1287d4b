"""Uncertain models: parameter sets of a pitch model drawn from its covariance.

A :class:`~sysid.models.PitchModel` may carry the covariance of its moment coefficients
``(M0, M1, M2)`` (the thesis' for the built-in configurations, science §1.4; the Newey-West
covariance of ``sfe sysid fit`` for a fitted model). :func:`draw_parameters` draws ``n`` sets

* ``(M0, M1, M2) ~ Normal(nominal, covariance)`` (any positive semidefinite covariance, also a
  singular or zero one), and optionally
* each rotor lag ``tau_i ~ tau_i,nominal (1 + tau_rel_sd z_i)``, ``z_i`` standard normal,
  independent per motor and draw,

from one seeded :class:`numpy.random.Generator`. A draw that is not a physical pitch model is
rejected and replaced by a new one (the accepted draws follow the normal law truncated to the
physical set), and the rejections are counted by rule (:data:`REJECTION_RULES`):
``M1 <= 0``, ``M2 <= 0``, bang accelerations that do not bracket zero, a lag ``<= 0``, and a
lag or bang acceleration outside the plausible ranges a model file must meet
(:data:`sysid.models.PLAUSIBLE`), so every accepted draw is a valid :class:`PitchModel`.

Everything else of the model is kept: inertia, rotor limits and the hover speeds (the measured
trim; a drawn ``M0`` leaves the small hover moment it implies, about 0.05 % of the bang moment
per standard deviation for the thesis' configurations).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

import numpy as np

from sysid.errors import InputError, ModelError
from sysid.models import (
    PLAUSIBLE,
    DoubleIntegrator,
    LumpedModel,
    PitchModel,
    UntrimmedHoverWarning,
    require_pitch_model,
)
from sysid.moment import COEFFICIENT_NAMES, moment_basis

__all__ = ["ParameterDraws", "REJECTION_RULES", "draw_parameters"]

#: why a draw is not a physical pitch model (the keys of ``ParameterDraws.rejected_by``)
REJECTION_RULES: tuple[str, ...] = ("M1<=0", "M2<=0", "bang_not_bracketing_0", "tau<=0",
                                    "implausible")
#: give up when fewer than this fraction of the draws are physical
MIN_ACCEPTANCE = 0.01
#: the draws' generator is seeded with ``[seed, DRAW_STREAM]``: a stream of its own, independent
#: of the input sampler's generator seeded with the same ``seed``
DRAW_STREAM = 19


@dataclass(frozen=True)
class ParameterDraws:
    """Accepted parameter draws of a pitch model.

    Attributes
    ----------
    model : PitchModel
        The nominal model (its covariance is the one drawn from).
    coeffs : array (n, 3)
        ``(M0, M1, M2)`` of each draw [N m, N m/eRPM, N m/eRPM].
    tau : array (n, 4) or None
        Rotor lags of each draw [s]; None when the lags were not drawn (every draw keeps the
        model's ``tau_s``).
    n_rejected : int
        Draws rejected as non-physical before ``n`` were accepted.
    rejected_by : dict
        Rejections per rule of :data:`REJECTION_RULES` (a draw may break several).
    tau_rel_sd : float
        Relative standard deviation of the lags (0: not drawn).
    seed : int
        Seed of the generator.
    """

    model: PitchModel
    coeffs: np.ndarray
    tau: np.ndarray | None
    n_rejected: int
    rejected_by: dict
    tau_rel_sd: float
    seed: int

    @property
    def n(self) -> int:
        """Number of accepted draws."""
        return int(self.coeffs.shape[0])

    def pitch_model(self, i: int) -> PitchModel:
        """Draw ``i`` as a :class:`PitchModel` (without covariance; same name and limits)."""
        tau = self.model.tau_s if self.tau is None else tuple(float(t) for t in self.tau[i])
        with warnings.catch_warnings():     # the kept hover speeds are the measured trim
            warnings.simplefilter("ignore", UntrimmedHoverWarning)
            return self.model.with_coefficients(
                self.coeffs[i], tau_s=tau, covariance=None,
                actuator=self.model.actuator if self.tau is None else "custom")

    def lumped(self, i: int) -> LumpedModel | DoubleIntegrator:
        """Draw ``i``'s lumped model (science §1.3), as the exact law takes it."""
        return self.pitch_model(i).lumped()

    def summary(self) -> dict:
        """JSON-ready description: counts, the drawn law and the draws' sample moments."""
        c = self.coeffs
        out = {"n_draws": self.n, "n_rejected": self.n_rejected,
               "rejected_by": dict(self.rejected_by), "seed": self.seed,
               "tau_rel_sd": self.tau_rel_sd,
               "coeff_mean": c.mean(axis=0).tolist(),
               "coeff_std": (c.std(axis=0, ddof=1) if self.n > 1 else np.zeros(3)).tolist(),
               "covariance": [list(r) for r in self.model.covariance]}
        if self.tau is not None:
            out["tau_mean_s"] = self.tau.mean(axis=0).tolist()
        return out


def _rules(model: PitchModel) -> tuple[str, ...]:
    """:data:`REJECTION_RULES` with the coefficient names of the model's structure."""
    names = COEFFICIENT_NAMES[model.structure]
    return (f"{names[1]}<=0", f"{names[2]}<=0", *REJECTION_RULES[2:])


def _rejections(model: PitchModel, coeffs: np.ndarray, tau: np.ndarray | None
                ) -> tuple[np.ndarray, dict]:
    """Mask (m,) of the physical draws and the count of each broken rule."""
    _, c1, c2 = coeffs.T
    none = np.zeros(len(coeffs), bool)
    # science §1.3: the bang accelerations u_hi > 0 > u_lo (the moment is linear in coeffs)
    u_hi, u_lo = (coeffs @ moment_basis(np.stack([model.bang_commands(s) for s in (1, -1)]),
                                        model.structure, model.axis).T / model.inertia).T
    a_lo, a_hi = PLAUSIBLE["accel"]
    t_lo, t_hi = PLAUSIBLE["tau_s"]
    implausible = ~((a_lo <= np.abs(u_hi)) & (np.abs(u_hi) <= a_hi)
                    & (a_lo <= np.abs(u_lo)) & (np.abs(u_lo) <= a_hi))
    if tau is not None:
        implausible |= np.any((tau < t_lo) | (tau > t_hi), axis=1)
    rules = _rules(model)
    broken = {rules[0]: c1 <= 0, rules[1]: c2 <= 0,
              "bang_not_bracketing_0": ~((u_hi > 0) & (u_lo < 0)),
              "tau<=0": np.any(tau <= 0, axis=1) if tau is not None else none,
              "implausible": implausible}
    bad = np.logical_or.reduce(list(broken.values()))
    return ~bad, {k: int(v.sum()) for k, v in broken.items()}


def _checked(model: PitchModel, n, seed, tau_rel_sd, covariance) -> PitchModel:
    """The model to draw from (with ``covariance`` if given), after the argument checks of
    :func:`draw_parameters`."""
    require_pitch_model(model, "draw_parameters")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"n = {n!r} is invalid: need an integer >= 1 draws")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed = {seed!r} is invalid: need an integer >= 0")
    if not (math.isfinite(tau_rel_sd) and tau_rel_sd >= 0):
        raise InputError(f"tau_rel_sd = {tau_rel_sd!r} is invalid: need a finite number >= 0")
    if tau_rel_sd > 0 and model.tau_s is None:
        raise InputError(f"model {model.name!r} has no rotor lags to draw (tau_rel_sd > 0 "
                         "needs tau_s)")
    if covariance is not None:
        model = replace(model, covariance=covariance)    # validated (ModelError) as a file's
    if model.covariance is None:
        raise ModelError(f"model {model.name!r} has no covariance of (M0, M1, M2) to draw from "
                         "(a [covariance] matrix in the model file, as sfe sysid fit writes)")
    return model


def draw_parameters(model: PitchModel, n: int, *, seed: int = 0, tau_rel_sd: float = 0.0,
                    covariance=None) -> ParameterDraws:
    """Draw ``n`` physical parameter sets of ``model`` (see the module docstring).

    Parameters
    ----------
    model : PitchModel
        With a covariance of ``(M0, M1, M2)`` (or give ``covariance``).
    n : int
        Accepted draws wanted (>= 1).
    seed : int
        Seed (>= 0) of the draws (the Generator is seeded with ``[seed, DRAW_STREAM]``).
    tau_rel_sd : float
        Relative standard deviation of each rotor lag (>= 0; 0 keeps the model's lags). Needs a
        model with lags.
    covariance : 3x3 array, optional
        Covariance to draw from instead of the model's (validated as a model file's is).

    Returns
    -------
    ParameterDraws

    Raises
    ------
    ModelError
        If the model has no covariance, or ``covariance`` is not a symmetric positive
        semidefinite 3x3 matrix.
    InputError
        For a bad ``n``, ``seed`` or ``tau_rel_sd``, lags drawn for a model without lags, or
        when fewer than :data:`MIN_ACCEPTANCE` of the draws are physical.

    Examples
    --------
    >>> from sysid import load_model
    >>> d = draw_parameters(load_model("neutral"), 500, seed=1)
    >>> d.coeffs.shape, d.n_rejected
    ((500, 3), 0)
    >>> bool(abs(d.coeffs[:, 1].std() / 2.025016e-13 ** 0.5 - 1) < 0.1)   # sd of M1
    True
    """
    model = _checked(model, n, seed, tau_rel_sd, covariance)
    cov = np.asarray(model.covariance, dtype=float)
    # a factor L with L L^T = cov that also exists for a singular (or zero) covariance
    s, u = np.linalg.eigh(0.5 * (cov + cov.T))
    factor = u * np.sqrt(np.clip(s, 0.0, None))
    mean = model.coefficients
    tau_nom = None if model.tau_s is None else np.asarray(model.tau_s, dtype=float)
    rng = np.random.default_rng([seed, DRAW_STREAM])
    coeffs, taus = [], []
    accepted = drawn = 0
    rejected_by = dict.fromkeys(_rules(model), 0)
    while accepted < n:
        m = max(16, int(1.1 * (n - accepted)))
        c = mean + rng.standard_normal((m, 3)) @ factor.T
        t = tau_nom * (1.0 + tau_rel_sd * rng.standard_normal((m, 4))) if tau_rel_sd else None
        ok, _ = _rejections(model, c, t)
        idx = np.flatnonzero(ok)
        if idx.size >= n - accepted:           # draws past the n-th accepted one are unused
            cut = idx[n - accepted - 1] + 1
            c, t = c[:cut], None if t is None else t[:cut]
        ok, broken = _rejections(model, c, t)
        for k, v in broken.items():
            rejected_by[k] += v
        drawn += len(c)
        coeffs.append(c[ok])
        if t is not None:
            taus.append(t[ok])
        accepted += int(ok.sum())
        if drawn >= 1000 and accepted < MIN_ACCEPTANCE * drawn:
            raise InputError(f"model {model.name!r}: only {accepted} of {drawn} parameter draws "
                             "are physical and plausible (M1, M2 > 0, bang accelerations "
                             "bracketing 0, lags > 0): the covariance is too wide for this model")
    return ParameterDraws(model, np.concatenate(coeffs), np.concatenate(taus) if taus else None,
                          drawn - accepted, rejected_by, float(tau_rel_sd), int(seed))
