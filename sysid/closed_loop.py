"""Estimators of the moment model that stay consistent in closed loop (science §10).

In rate mode the flight controller drives ``Uq`` against the disturbance moments (propwash,
aerodynamic moments, vibration), so the regressor of equation-error OLS is correlated with its
error and the slopes are biased towards zero (Ljung, *System Identification*, ch. 13). Two
alternatives sit beside OLS (:func:`sysid.estimate.fit_moment`):

``iv``
    Two-stage least squares with the pilot's reference as instruments: the pitch stick's
    positive and negative parts at the delays :data:`INSTRUMENT_DELAYS_S`. The stick moves
    ``Uq`` through the rate loop but does not respond to the disturbance within those delays.
    The samples are all usable airborne samples (excited or not: selecting on ``Uq`` would
    select on the disturbance), outside the validation blocks and the held-out spans. The
    first-stage F statistic of each regressor measures the instruments' strength; below
    :data:`WEAK_F` they are weak and the estimate is refused.
``oe``
    Output error: the rate simulated from the measured rate at the start of windows of
    ``horizon_s`` (0.1 s) through the lagged commands and the moment model, fitted to the
    measured rate with ``scipy.optimize.least_squares`` (coefficients and one common lag). No
    differentiation of the gyro; still biased in closed loop, because the disturbance that the
    loop answers stays in the simulated error.
"""

from __future__ import annotations

import math

import numpy as np

from sysid.errors import InputError, LogError
from sysid.estimate import (
    STRUCTURES,
    MomentFit,
    OLSResult,
    autocorrelation,
    fit_metrics,
    hac_covariance,
    newey_west_bandwidth,
    regressors,
    segment_groups,
)
from sysid.phases import QUIET, TRAIN, VALID, runs, validation_blocks
from sysid.preprocess import Prepared, concat

__all__ = ["INSTRUMENT_DELAYS_S", "OE_HORIZON_S", "WEAK_F", "fit_moment_iv", "fit_moment_oe",
           "iv_samples", "stick_instruments", "tsls"]

#: delays of the stick instruments [s]: the rate loop passes the stick to ``Uq`` within tens
#: of ms, and the lags let the first stage build the stick's rate of change
INSTRUMENT_DELAYS_S: tuple[float, ...] = (0.0, 0.01, 0.02, 0.04, 0.06)
#: first-stage F below this is a weak instrument (Staiger & Stock's rule of thumb)
WEAK_F = 10.0
#: horizon of the output-error windows [s]
OE_HORIZON_S = 0.1


def stick_instruments(stick: np.ndarray, rate_hz: float,
                      delays_s: tuple[float, ...] = INSTRUMENT_DELAYS_S) -> np.ndarray:
    """Instrument matrix ``[1, s+(t - d), s-(t - d), ...]``, shape (K, 1 + 2 len(delays)).

    ``s+ = max(s, 0)`` and ``s- = min(s, 0)`` of the stick ``s`` (K,) delayed by each ``d``
    [s] (the first sample repeated before the log starts), on a grid of ``rate_hz`` [Hz].

    >>> stick_instruments(np.array([0.0, 1.0, -1.0]), 100.0, (0.0, 0.01)).tolist()
    [[1.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0, 0.0], [1.0, 0.0, -1.0, 1.0, 0.0]]
    """
    s = np.asarray(stick, float)
    cols = [np.ones_like(s)]
    for d in delays_s:
        k = int(round(d * rate_hz))
        sd = np.concatenate([np.full(min(k, s.size), s[0]), s[:s.size - k]]) if k else s
        cols += [np.maximum(sd, 0.0), np.minimum(sd, 0.0)]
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


def iv_samples(prep: Prepared) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """Training and validation ranges of the closed-loop estimators: every usable airborne
    sample (excited or not), split by the validation blocks of :mod:`sysid.phases`."""
    usable = np.isin(prep.phases.label, (QUIET, TRAIN, VALID))
    c = prep.config.phases
    blocks = (validation_blocks(prep.t.size, prep.config.rate_hz, prep.phases.flights, c)
              if c.validation_fraction > 0 else np.zeros(prep.t.size, bool))
    return runs(usable & ~blocks), runs(usable & blocks)


def _validation_metrics(prep: Prepared, structure: str, theta: np.ndarray,
                        segs: list[tuple[int, int]]) -> dict[str, float]:
    if not segs:
        return {}
    (zv,) = concat(segs, prep.moment)
    if zv.shape[0] <= 4:
        return {}
    return fit_metrics(zv, regressors(prep, structure, segs) @ theta, 2)


def fit_moment_iv(prep: Prepared, structure: str = "linear",
                  delays_s: tuple[float, ...] = INSTRUMENT_DELAYS_S, acf_lags: int = 50
                  ) -> MomentFit:
    """Two-stage least squares of the measured moment with the stick as instruments.

    Parameters
    ----------
    prep : Prepared
        With ``prep.stick`` (the log's pitch stick) and the rotor lag applied.
    structure : {"linear", "thrust"}
    delays_s : delays of the stick instruments [s]
    acf_lags : lags of the residual autocorrelation

    Returns
    -------
    MomentFit
        ``method = "iv"``; ``instruments`` holds the first-stage F per regressor, the delays
        and whether any F is below :data:`WEAK_F`.

    Raises
    ------
    InputError
        The log has no pitch stick channel.
    LogError
        Weak instruments (a first-stage F below :data:`WEAK_F`), too few samples.
    """
    if prep.stick is None:
        raise InputError("the iv estimator needs the pitch stick (rcCommand[1], or a CSV "
                         "stick column): this log has none; use --method ols or oe")
    train, val = iv_samples(prep)
    Z = stick_instruments(prep.stick, prep.config.rate_hz, delays_s)
    (z, Zt) = concat(train, prep.moment, Z)
    if not np.ptp(Zt[:, 1:], axis=0).any():
        raise LogError("the pitch stick never moves on the training samples: no instrument")
    res, F = tsls(regressors(prep, structure, train), Zt, z, STRUCTURES[structure],
                  segment_groups(train))
    weakest = min(F.values())
    info = {"first_stage_F": F, "delays_s": list(delays_s), "n_instruments": Zt.shape[1],
            "weak": weakest < WEAK_F, "threshold_F": WEAK_F}
    if weakest < WEAK_F:
        raise LogError(f"weak instruments: first-stage F = {weakest:.3g} (< {WEAK_F:g}) for "
                       f"{min(F, key=F.get)}: the stick does not move the motors enough on "
                       "these samples; use --method ols or oe")
    return MomentFit(res, res.metrics, _validation_metrics(prep, structure, res.theta, val),
                     autocorrelation(res.residuals, acf_lags), structure, "iv", info)


def _oe_windows(segs: list[tuple[int, int]], k: int) -> np.ndarray:
    """Start indices of the windows of ``k`` steps inside ``segs``, half overlapping."""
    step = max(1, k // 2)
    starts = [np.arange(a, b - k, step) for a, b in segs if b - a > k]
    return np.concatenate(starts) if starts else np.zeros(0, np.intp)


def fit_moment_oe(prep: Prepared, structure: str = "linear", horizon_s: float = OE_HORIZON_S,
                  acf_lags: int = 50) -> MomentFit:
    """Output-error fit: the rate over windows of ``horizon_s`` simulated from the measured
    rate at each window's start and the lagged commands (module docstring).

    For a motor-command log the common rotor lag is fitted with the coefficients (its value is
    in ``MomentFit.instruments["tau_s"]``); a log with measured speeds keeps them as they are.
    The metrics are those of the moment, as for the other estimators; the rate error is in
    ``instruments["rate_rmse_rad_s"]``.
    """
    from scipy.optimize import least_squares

    if not (math.isfinite(horizon_s) and horizon_s > 0):
        raise InputError(f"horizon_s = {horizon_s!r} is invalid: must be > 0 s")
    train, val = iv_samples(prep)
    dt = 1.0 / prep.config.rate_hz
    k = max(2, int(round(horizon_s / dt)))
    starts = _oe_windows(train, k)
    if starts.size < 10:
        raise LogError(f"only {starts.size} output-error windows of {horizon_s:g} s in the "
                       "training samples: not enough data to fit")
    steps = np.arange(1, k + 1)
    # the rate change times I_yy is the integral of the moment
    dq = prep.config.inertia * (prep.q[starts[:, None] + steps]
                                - prep.q[starts[:, None]]).ravel()
    lagged = prep.w_hold is not None

    def design(tau: float | None) -> np.ndarray:
        p = prep.with_lag(tau) if lagged else prep
        A = regressors(p, structure, [(0, p.t.size)])
        C = np.concatenate([np.zeros((1, A.shape[1])), np.cumsum(A, axis=0) * dt])
        return (C[starts[:, None] + steps] - C[starts][:, None, :]).reshape(-1, A.shape[1])

    def coefficients(tau: float | None) -> tuple[np.ndarray, np.ndarray]:
        D = design(tau)
        theta, *_ = np.linalg.lstsq(D, dq, rcond=None)
        return theta, dq - D @ theta

    tau0 = prep.tau_s[0] if prep.tau_s else 0.02
    if lagged:
        sol = least_squares(lambda x: coefficients(math.exp(x[0]))[1], [math.log(tau0)],
                            bounds=([math.log(1e-3)], [math.log(0.2)]), x_scale=[0.3])
        tau = math.exp(float(sol.x[0]))
        p = prep.with_lag(tau)
    else:
        tau, p = None, prep
    theta, e = coefficients(tau)
    D = design(tau)
    names = STRUCTURES[structure]
    cov = float(e @ e) / max(1, e.size - len(names)) * np.linalg.inv(D.T @ D)
    (z,) = concat(train, p.moment)
    A = regressors(p, structure, train)
    res = OLSResult(theta, cov, z - A @ theta, names, fit_metrics(z, A @ theta, 2))
    info = {"horizon_s": horizon_s, "n_windows": int(starts.size), "tau_s": tau,
            "rate_rmse_rad_s": math.sqrt(float(e @ e) / e.size) / prep.config.inertia}
    return MomentFit(res, res.metrics, _validation_metrics(p, structure, theta, val),
                     autocorrelation(res.residuals, acf_lags), structure, "oe", info)

