"""Estimators of the moment model that stay consistent in closed loop (science §10).

In rate mode the flight controller drives ``Uq`` against the disturbance moments (propwash,
aerodynamic moments, vibration), so the regressor of equation-error OLS is correlated with its
error and the slopes are biased towards zero (Ljung, *System Identification*, ch. 13). Two
alternatives sit beside OLS (:func:`sysid.moment_fit.fit_moment`):

``iv``
    Two-stage least squares with the pilot's reference as instruments: the pitch stick's
    positive and negative parts at the delays :data:`INSTRUMENT_DELAYS_S`, and those of its
    changes over :data:`CHANGE_SPANS_S` (:func:`stick_instruments`). The stick moves
    ``Uq`` through the rate loop but does not respond to the disturbance within those delays.
    The samples are all usable airborne samples (excited or not: selecting on ``Uq`` would
    select on the disturbance) outside the held-out spans. The
    first-stage F statistic of each regressor measures the instruments' strength; below
    :data:`WEAK_F` they are weak and the estimate is refused.
``oe``
    Output error: the rate simulated from the measured rate at the start of windows of
    ``horizon_s`` (0.1 s) through the lagged commands and the moment model, fitted to the
    measured rate with ``scipy.optimize.least_squares`` (coefficients and one common lag). No
    differentiation of the gyro; still biased in closed loop, because the disturbance that the
    loop answers stays in the simulated error.

Both fit on every usable sample; their validation metrics are cross-validated over the time
blocks of :func:`sysid.phases.block_folds` (each block fold predicted by the fit on the
others), so that no sample is both fitted and validated.
"""

from __future__ import annotations

import math

import numpy as np

from sysid.errors import InputError, LogError
from sysid.moment_fit import STRUCTURES, MomentFit, regressors
from sysid.ols import (
    OLSResult,
    autocorrelation,
    fit_metrics,
    hac_covariance,
    newey_west_bandwidth,
    segment_groups,
)
from sysid.phases import QUIET, TRAIN, VALID, block_folds, runs
from sysid.preprocess import Prepared, concat

__all__ = ["CHANGE_DELAYS_S", "CHANGE_SPANS_S", "INSTRUMENT_DELAYS_S", "OE_HORIZON_S",
           "WEAK_F", "fit_moment_iv", "fit_moment_oe", "iv_samples", "stick_instruments",
           "tsls"]

#: delays of the stick instruments [s]: the rate loop passes the stick to ``Uq`` within tens
#: of ms, and the lags let the first stage build the stick's rate of change
INSTRUMENT_DELAYS_S: tuple[float, ...] = (0.0, 0.01, 0.02, 0.04, 0.06)
#: spans of the stick changes among the instruments [s], and their delays [s]
CHANGE_SPANS_S: tuple[float, ...] = (0.01, 0.02, 0.04)
CHANGE_DELAYS_S: tuple[float, ...] = (0.0, 0.02)
#: first-stage F below this is a weak instrument (Staiger & Stock's rule of thumb)
WEAK_F = 10.0
#: horizon of the output-error windows [s]
OE_HORIZON_S = 0.1


def _delayed(x: np.ndarray, k: int, fill: float) -> np.ndarray:
    """``x`` delayed by ``k`` samples, ``fill`` before the start."""
    return np.concatenate([np.full(min(k, x.size), fill), x[:x.size - k]]) if k else x


def stick_instruments(stick: np.ndarray, rate_hz: float,
                      delays_s: tuple[float, ...] = INSTRUMENT_DELAYS_S,
                      changes_s: tuple[float, ...] = CHANGE_SPANS_S,
                      change_delays_s: tuple[float, ...] = CHANGE_DELAYS_S) -> np.ndarray:
    """Instrument matrix ``[1, s+(t - d), s-(t - d), ..., c+(t - e), c-(t - e), ...]``.

    ``s+ = max(s, 0)`` and ``s- = min(s, 0)`` of the stick ``s`` (K,) delayed by each ``d``
    [s] (the first sample repeated before the log starts), and the positive and negative parts
    of its changes ``c = s(t) - s(t - h)`` over each span ``h`` of ``changes_s``, delayed by
    each ``e`` of ``change_delays_s``; on a grid of ``rate_hz`` [Hz]. The rate loop turns a
    stick change into a ``Uq`` of the same sign, so the parts of the changes separate the
    pitch-up slope ``M1`` from the pitch-down slope ``M2``; the levels alone barely do (on
    synthetic rate-mode logs the std of M1 and M2 fell from 10-12 % to about 3 %).

    >>> stick_instruments(np.array([0.0, 1.0, -1.0]), 100.0, (0.0, 0.01), (), ()).tolist()
    [[1.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0, 0.0], [1.0, 0.0, -1.0, 1.0, 0.0]]
    >>> stick_instruments(np.array([0.0, 1.0, -1.0]), 100.0, (), (0.01,), (0.0,))[:, 1:].tolist()
    [[0.0, 0.0], [1.0, 0.0], [0.0, -2.0]]
    """
    s = np.asarray(stick, float)
    cols = [np.ones_like(s)]
    for d in delays_s:
        sd = _delayed(s, int(round(d * rate_hz)), s[0])
        cols += [np.maximum(sd, 0.0), np.minimum(sd, 0.0)]
    for h in changes_s:
        c = s - _delayed(s, max(1, int(round(h * rate_hz))), s[0])
        for e in change_delays_s:
            ce = _delayed(c, int(round(e * rate_hz)), 0.0)
            cols += [np.maximum(ce, 0.0), np.minimum(ce, 0.0)]
    return np.stack(cols, axis=1)


def tsls(A: np.ndarray, Z: np.ndarray, z: np.ndarray, names: tuple[str, ...],
         groups: np.ndarray | None = None) -> tuple[OLSResult, dict[str, float]]:
    """Two-stage least squares ``z = A theta + e`` with instruments ``Z``.

    First stage: ``A_hat = Z (Z^T Z)^-1 Z^T A``; second: ``theta = (A_hat^T A)^-1 A_hat^T z``.
    The covariance is ``s^2 (A_hat^T A_hat)^-1`` with the structural residuals
    ``e = z - A theta``, and its Newey-West version with ``A_hat`` in the sandwich.

    Parameters
    ----------
    A : array, shape (N, k)
        Regressors, column 0 the bias.
    Z : array, shape (N, m), m >= k
        Instruments, column 0 the bias.
    z : array, shape (N,)
    names : k regressor names
    groups : array of int, shape (N,), optional
        Segment of each row (Newey-West products only within a segment).

    Returns
    -------
    result : OLSResult
        Estimates, covariances, residuals and :func:`sysid.estimate.fit_metrics`.
    first_stage_F : dict
        Per regressor but the bias, the F statistic of its first-stage regression on the
        instruments (joint significance of the non-constant instruments).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> s = rng.normal(size=20000)                    # exogenous reference
    >>> d = rng.normal(size=20000)                    # disturbance
    >>> u = s - 0.8 * d                               # the loop answers the disturbance
    >>> y = 2.0 * u + d
    >>> A = np.column_stack([np.ones_like(u), u])
    >>> res, F = tsls(A, np.column_stack([np.ones_like(s), s]), y, ("c", "b"))
    >>> round(float(res.theta[1]), 2), F["b"] > 1000
    (2.0, True)
    """
    A, Z, z = (np.asarray(x, float) for x in (A, Z, z))
    n, k = A.shape
    if Z.shape[1] < k:
        raise InputError(f"{Z.shape[1]} instruments for {k} regressors: need at least as many")
    if n <= Z.shape[1]:
        raise LogError(f"only {n} samples for {Z.shape[1]} instruments: not enough data to fit")
    P, *_ = np.linalg.lstsq(Z, A, rcond=None)
    Ah = Z @ P
    F = {}
    m = Z.shape[1] - 1
    for j in range(1, k):
        rss1 = float(np.sum((A[:, j] - Ah[:, j]) ** 2))
        rss0 = float(np.sum((A[:, j] - A[:, j].mean()) ** 2))
        F[names[j]] = ((rss0 - rss1) / m) / (rss1 / (n - m - 1)) if rss1 > 0 else math.inf
    gram = Ah.T @ A
    scale = 1.0 / np.maximum(np.linalg.norm(A, axis=0), 1e-300)
    if np.linalg.cond(gram * np.outer(scale, scale)) > 1e12:
        raise LogError("the instruments do not separate the regressors (A_hat^T A is singular)")
    theta = np.linalg.solve(gram, Ah.T @ z)
    e = z - A @ theta
    inv = np.linalg.inv(Ah.T @ Ah)
    cov = float(e @ e) / (n - k) * inv
    lags = newey_west_bandwidth(Ah * e[:, None], groups, 1)
    cov_hac = hac_covariance(Ah, e, lags, groups) if lags > 0 else None
    res = OLSResult(theta, cov, e, tuple(names), fit_metrics(z, A @ theta, k - 1), cov_hac, lags)
    return res, F


def iv_samples(prep: Prepared) -> tuple[np.ndarray, np.ndarray]:
    """The samples of the closed-loop estimators: a mask (K,) of every usable airborne sample
    (excited or not, not held out) and the block fold of each sample (:func:`block_folds`)."""
    usable = np.isin(prep.phases.label, (QUIET, TRAIN, VALID))
    folds = block_folds(prep.t.size, prep.config.rate_hz, prep.phases.flights,
                        prep.config.phases)
    return usable, folds


def _cross_validated(prep: Prepared, fit_on, usable: np.ndarray, folds: np.ndarray
                     ) -> dict[str, float]:
    """Metrics of the moment predicted on each block fold by ``fit_on(segs)`` fitted on the
    other folds; ``fit_on`` returns ``(prepared log with its lag, coefficients, structure)``."""
    if prep.config.phases.validation_fraction == 0:
        return {}
    z_all, z_hat, k = [], [], 0
    for f in np.unique(folds[usable]):
        test = runs(usable & (folds == f))
        try:
            p, theta, structure = fit_on(runs(usable & (folds != f)))
        except LogError:
            continue
        (z,) = concat(test, prep.moment)
        z_all.append(z)
        z_hat.append(regressors(p, structure, test) @ theta)
        k = len(theta) - 1
    if not z_all:
        return {}
    return fit_metrics(np.concatenate(z_all), np.concatenate(z_hat), k)


def _iv_on(prep: Prepared, structure: str, segs: list[tuple[int, int]], Z: np.ndarray
           ) -> tuple[OLSResult, dict[str, float]]:
    (z, Zs) = concat(segs, prep.moment, Z)
    if not np.ptp(Zs[:, 1:], axis=0).any():
        raise LogError("the stick never moves on the training samples: no instrument")
    return tsls(regressors(prep, structure, segs), Zs, z, STRUCTURES[structure],
                segment_groups(segs))


def fit_moment_iv(prep: Prepared, structure: str = "linear",
                  delays_s: tuple[float, ...] = INSTRUMENT_DELAYS_S, acf_lags: int = 50
                  ) -> MomentFit:
    """Two-stage least squares of the measured moment with the stick as instruments.

    Parameters
    ----------
    prep : Prepared
        With ``prep.stick`` (the log's pitch stick) and the rotor lag applied.
    structure : {"linear", "symmetric", "thrust"}
    delays_s : delays of the stick instruments [s]
    acf_lags : lags of the residual autocorrelation

    Returns
    -------
    MomentFit
        ``method = "iv"``; ``instruments`` holds the first-stage F per regressor (all at least
        :data:`WEAK_F`) and the instruments' delays; validation metrics cross-validated over
        the block folds.

    Raises
    ------
    InputError
        The log has no pitch stick channel.
    LogError
        Weak instruments (a first-stage F below :data:`WEAK_F`), too few samples.
    """
    if prep.stick is None:
        raise InputError("the iv estimator needs the axis's stick (pitch: rcCommand[1] or a "
                         "CSV stick column; roll: rcCommand[0] or roll_stick): this log has "
                         "none; use --method ols or oe")
    usable, folds = iv_samples(prep)
    Z = stick_instruments(prep.stick, prep.config.rate_hz, delays_s)
    res, F = _iv_on(prep, structure, runs(usable), Z)
    weakest = min(F.values())
    if weakest < WEAK_F:
        raise LogError(f"weak instruments: first-stage F = {weakest:.3g} (< {WEAK_F:g}) for "
                       f"{min(F, key=F.get)}: the stick does not move the motors enough on "
                       "these samples; use --method ols or oe")
    info = {"first_stage_F": F, "delays_s": list(delays_s),
            "change_spans_s": list(CHANGE_SPANS_S), "change_delays_s": list(CHANGE_DELAYS_S),
            "n_instruments": Z.shape[1], "threshold_F": WEAK_F,
            "validation": "cross-validated over the time blocks"}
    val = _cross_validated(prep, lambda segs: (prep, _iv_on(prep, structure, segs, Z)[0].theta,
                                               structure), usable, folds)
    return MomentFit(res, res.metrics, val, autocorrelation(res.residuals, acf_lags),
                     structure, "iv", info)


def _oe_windows(segs: list[tuple[int, int]], k: int) -> np.ndarray:
    """Start indices of the windows of ``k`` steps inside ``segs``, half overlapping."""
    step = max(1, k // 2)
    starts = [np.arange(a, b - k, step) for a, b in segs if b - a > k]
    return np.concatenate(starts) if starts else np.zeros(0, np.intp)


def _oe_on(prep: Prepared, structure: str, segs: list[tuple[int, int]], horizon_s: float
           ) -> tuple[Prepared, np.ndarray, np.ndarray, dict]:
    """Output-error fit on ``segs``: (log with the fitted lag, coefficients, covariance,
    details)."""
    from scipy.optimize import least_squares

    dt = 1.0 / prep.config.rate_hz
    k = max(2, int(round(horizon_s / dt)))
    starts = _oe_windows(segs, k)
    if starts.size < 10:
        raise LogError(f"only {starts.size} output-error windows of {horizon_s:g} s in the "
                       "training samples: not enough data to fit")
    steps = np.arange(1, k + 1)
    # the rate change times I_yy is the integral of the moment
    dq = prep.config.inertia * (prep.q[starts[:, None] + steps]
                                - prep.q[starts[:, None]]).ravel()
    lagged = prep.w_hold is not None

    def design(p: Prepared) -> np.ndarray:
        A = regressors(p, structure, [(0, p.t.size)])
        C = np.concatenate([np.zeros((1, A.shape[1])), np.cumsum(A, axis=0) * dt])
        return (C[starts[:, None] + steps] - C[starts][:, None, :]).reshape(-1, A.shape[1])

    def solve(p: Prepared) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        D = design(p)
        theta, *_ = np.linalg.lstsq(D, dq, rcond=None)
        return theta, dq - D @ theta, D

    p = prep
    if lagged:
        tau0 = prep.tau_s[0] if prep.tau_s else 0.02
        sol = least_squares(lambda x: solve(prep.with_lag(math.exp(x[0])))[1],
                            [math.log(tau0)], bounds=([math.log(1e-3)], [math.log(0.2)]),
                            x_scale=[0.3])
        p = prep.with_lag(math.exp(float(sol.x[0])))
    theta, e, D = solve(p)
    cov = float(e @ e) / max(1, e.size - D.shape[1]) * np.linalg.inv(D.T @ D)
    info = {"horizon_s": horizon_s, "n_windows": int(starts.size),
            "tau_s": p.tau_s[0] if lagged else None,
            "rate_rmse_rad_s": math.sqrt(float(e @ e) / e.size) / prep.config.inertia}
    return p, theta, cov, info


def fit_moment_oe(prep: Prepared, structure: str = "linear", horizon_s: float = OE_HORIZON_S,
                  acf_lags: int = 50) -> MomentFit:
    """Output-error fit: the rate over windows of ``horizon_s`` simulated from the measured
    rate at each window's start and the lagged commands (module docstring).

    For a motor-command log the common rotor lag is fitted with the coefficients (its value is
    in ``MomentFit.instruments["tau_s"]``); a log with measured speeds keeps them as they are.
    The metrics are those of the moment, as for the other estimators (validation
    cross-validated over the block folds); the rate error is in
    ``instruments["rate_rmse_rad_s"]``.
    """
    if not (math.isfinite(horizon_s) and horizon_s > 0):
        raise InputError(f"horizon_s = {horizon_s!r} is invalid: must be > 0 s")
    usable, folds = iv_samples(prep)
    segs = runs(usable)
    p, theta, cov, info = _oe_on(prep, structure, segs, horizon_s)
    (z,) = concat(segs, p.moment)
    A = regressors(p, structure, segs)
    res = OLSResult(theta, cov, z - A @ theta, STRUCTURES[structure],
                    fit_metrics(z, A @ theta, len(theta) - 1))
    val = _cross_validated(prep, lambda s: (*_oe_on(prep, structure, s, horizon_s)[:2],
                                            structure), usable, folds)
    return MomentFit(res, res.metrics, val, autocorrelation(res.residuals, acf_lags),
                     structure, "oe", info)
