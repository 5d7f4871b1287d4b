"""The pitching-moment fit (science §7): regressors of each moment structure and their OLS."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sysid.errors import InputError
from sysid.moment import moment_basis
from sysid.ols import OLSResult, autocorrelation, fit_metrics, ols, segment_groups
from sysid.preprocess import Prepared, concat

__all__ = ["COEFFS", "STRUCTURES", "MomentFit", "fit_moment", "regressors",
           "moment_regressors", "thrust_regressors"]

COEFFS: tuple[str, ...] = ("M0", "M1", "M2")
#: moment structures: the thesis' linear form in Uq (science §7), the linear form with one
#: slope for both directions (``M1 = M2 = M``), and the rotor-thrust form
STRUCTURES: dict[str, tuple[str, ...]] = {"linear": COEFFS, "symmetric": ("M0", "M"),
                                          "thrust": ("M0", "kF", "kA")}


def moment_regressors(uq: np.ndarray) -> np.ndarray:
    """``A = [1, max(Uq, 0), min(Uq, 0)]``, shape (N, 3) (the thesis' linear structure)."""
    uq = np.asarray(uq, float)
    return np.stack([np.ones_like(uq), np.maximum(uq, 0.0), np.minimum(uq, 0.0)], axis=1)


def thrust_regressors(w: np.ndarray) -> np.ndarray:
    """``A = [1, w2^2 + w4^2, -(w1^2 + w3^2)]``, shape (N, 3): the rotor-thrust structure.

    Rotor thrust grows with the square of the rotor speed, so ``M_y = M0 + kF (w2^2 + w4^2) -
    kA (w1^2 + w3^2)`` with the front and aft arms in ``kF`` and ``kA`` (both > 0; they differ
    when the centre of gravity is off the middle). ``w`` has shape (N, 4), motors 1-4
    (:func:`sysid.moment.moment_basis`).

    Examples
    --------
    >>> thrust_regressors(np.array([[1.0, 2.0, 3.0, 4.0]])).tolist()
    [[1.0, 20.0, -10.0]]
    """
    return moment_basis(w, "thrust")


def regressors(prep: Prepared, structure: str, segs: list[tuple[int, int]]) -> np.ndarray:
    """Regressors of ``structure`` (:data:`STRUCTURES`) on the samples of ``segs``, (N, 3).

    The measured ``q'`` is a central difference, ``(q[k+1] - q[k-1]) / (2 dt)``, which is the
    mean of the true ``q'`` over ``[t[k-1], t[k+1]]``; the regressors get the same window (its
    trapezoid rule, weights 1/4, 1/2, 1/4), so that the fit is not attenuated by the
    difference's smoothing (an error of ``(2 pi f dt)^2 / 6`` at frequency ``f`` otherwise).
    """
    if structure not in STRUCTURES:
        raise InputError(f"structure = {structure!r} is invalid: choose one of "
                         f"{', '.join(STRUCTURES)}")
    if structure == "thrust":
        A = thrust_regressors(prep.w)
    else:
        A = moment_regressors(prep.uq)
        if structure == "symmetric":
            A = np.stack([A[:, 0], A[:, 1] + A[:, 2]], axis=1)
    A[1:-1] = 0.25 * A[:-2] + 0.5 * A[1:-1] + 0.25 * A[2:]
    (out,) = concat(segs, A)
    return out


@dataclass(frozen=True)
class MomentFit:
    """OLS fit of the pitching moment on the training segments.

    ``structure = "linear"``: ``M_y = M0 + M1 Uq_plus + M2 Uq_minus`` (science §7);
    ``"thrust"``: ``M_y = M0 + kF (w2^2 + w4^2) - kA (w1^2 + w3^2)`` (:func:`thrust_regressors`).

    Attributes
    ----------
    ols : :class:`OLSResult` on the training samples
    train, validation : :func:`fit_metrics` dicts (validation empty without a validation set)
    acf : residual autocorrelation of the training fit (:func:`autocorrelation`)
    structure : ``"linear"``, ``"symmetric"`` or ``"thrust"``
    method : ``"ols"``, ``"iv"`` or ``"oe"`` (:mod:`sysid.closed_loop`); ``ols`` holds the
        estimates of any method
    instruments : estimator details (IV: first-stage F per regressor; OE: windows, lag)
    """

    ols: OLSResult
    train: dict[str, float]
    validation: dict[str, float]
    acf: dict = field(repr=False)
    structure: str = "linear"
    method: str = "ols"
    instruments: dict | None = None

    @property
    def names(self) -> tuple[str, ...]:
        """Coefficient names of the structure."""
        return STRUCTURES[self.structure]

    @property
    def coefficients(self) -> dict[str, float]:
        """Estimates by name."""
        return {n: float(v) for n, v in zip(self.names, self.ols.theta, strict=True)}

    @property
    def std(self) -> dict[str, float]:
        """science §7 (white-residual) standard deviations by name."""
        return {n: float(v) for n, v in zip(self.names, self.ols.std, strict=True)}

    @property
    def std_hac(self) -> dict[str, float] | None:
        """Newey-West standard deviations by name (None without HAC lags)."""
        s = self.ols.std_hac
        return None if s is None else {n: float(v) for n, v in zip(self.names, s, strict=True)}

    @property
    def headline(self) -> dict[str, float]:
        """Validation metrics when there is a validation set, else training metrics."""
        return self.validation if self.validation else self.train


def fit_moment(prep: Prepared, hac_lags: int | None = None, acf_lags: int = 50,
               structure: str = "linear") -> MomentFit:
    """OLS of the measured moment on the regressors of ``structure`` (science §7).

    Parameters
    ----------
    prep : Prepared
        Output of :func:`sysid.preprocess.prepare` (with the rotor lag applied, if any).
    hac_lags : int or None
        Newey-West lags (None: chosen from the data, :func:`newey_west_bandwidth`, with lag
        products only within each training segment).
    acf_lags : int
        Lags of the residual autocorrelation.
    structure : {"linear", "thrust"}
        Moment structure (:class:`MomentFit`).
    """
    (z,) = concat(prep.train, prep.moment)
    res = ols(regressors(prep, structure, prep.train), z, STRUCTURES[structure], has_bias=True,
              hac_lags=hac_lags, groups=segment_groups(prep.train))
    val: dict[str, float] = {}
    if prep.validation:
        (zv,) = concat(prep.validation, prep.moment)
        if zv.shape[0] > 4:
            val = fit_metrics(zv, regressors(prep, structure, prep.validation) @ res.theta,
                              len(res.theta) - 1)
    return MomentFit(res, res.metrics, val, autocorrelation(res.residuals, acf_lags), structure)
