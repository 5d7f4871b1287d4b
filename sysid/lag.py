"""Rotor lag from the gyro when only motor commands are logged (no eRPM).

The commands reach the rotors through a first-order lag ``tau w' + w = cmd``; the moment the
rotors make is what the gyro's derivative measures. For each candidate ``tau`` the commands are
passed through the lag, the moment model is fitted by OLS on the training samples, and the
residual sum of squares ``RSS(tau)`` is recorded: the *output error* of the moment model
(measured ``I_yy q'`` against the model fed with the lagged commands). ``tau`` minimizes it, by a
grid search refined with a bounded 1-D minimization.

Interval: the profile likelihood of ``tau`` with Gaussian errors,
``LR(tau) = N_eff log(RSS(tau) / RSS_min)``, against the chi^2(1) quantile. The residuals of
filtered, differentiated data are correlated, so ``N`` is replaced by an effective sample size
``N_eff = N / (1 + 2 sum_l (1 - l/(L+1)) rho_l)`` with the residual autocorrelation ``rho_l``
within the training segments and the Bartlett window of the Newey-West covariance (``L``
lags by the automatic bandwidth, :func:`sysid.ols.effective_size`). The coefficients'
covariance is conditional on ``tau``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sysid.errors import InputError
from sysid.moment_fit import regressors
from sysid.ols import effective_size, segment_groups
from sysid.preprocess import Prepared, concat

__all__ = ["LagFit", "fit_lag"]


@dataclass(frozen=True)
class LagFit:
    """Rotor lag identified from the gyro (:func:`fit_lag`).

    Attributes
    ----------
    tau_s : identified lag [s]
    interval_s : (lo, hi) profile-likelihood interval [s]; an end that does not close within the
        search range is reported as the range's end, with ``open_low`` / ``open_high`` set
    level : confidence level of the interval
    grid_s : (G,) searched lags [s]; rss : (G,) RSS of the moment model at each
    n, n_eff : training samples and effective sample size
    open_low, open_high : the interval reaches the end of the search range
    structure : moment structure fitted at each lag
    """

    tau_s: float
    interval_s: tuple[float, float]
    level: float
    grid_s: np.ndarray
    rss: np.ndarray
    n: int
    n_eff: float
    open_low: bool
    open_high: bool
    structure: str


def _rss(prep: Prepared, tau: float, structure: str, z: np.ndarray) -> tuple[float, np.ndarray]:
    p = prep.with_lag(tau)
    A = regressors(p, structure, p.train)
    theta, *_ = np.linalg.lstsq(A, z, rcond=None)
    e = z - A @ theta
    return float(e @ e), e


def fit_lag(prep: Prepared, structure: str = "linear", tau_max_s: float = 0.2,
            step_s: float = 0.002, level: float = 0.95) -> LagFit:
    """Identify one rotor lag common to the four motors from the gyro (module docstring).

    Parameters
    ----------
    prep : Prepared
        Prepared log whose rotor signals are the motor commands as logged.
    structure : {"linear", "thrust"}
        Moment structure fitted at each lag.
    tau_max_s : float
        Largest lag searched [s] (the search starts at 0).
    step_s : float
        Grid step [s].
    level : float
        Confidence level of the interval, in (0, 1).

    Returns
    -------
    LagFit
    """
    if not (0 < step_s < tau_max_s <= 2.0):
        raise InputError(f"need 0 < step_s < tau_max_s <= 2 s, got step_s = {step_s!r}, "
                         f"tau_max_s = {tau_max_s!r}")
    if not 0 < level < 1:
        raise InputError(f"level = {level!r} is invalid: must lie in (0, 1)")
    from scipy.optimize import brentq, minimize_scalar
    from scipy.stats import chi2

    (z,) = concat(prep.train, prep.moment)
    grid = np.arange(0.0, tau_max_s + 0.5 * step_s, step_s)
    rss = np.array([_rss(prep, float(tau), structure, z)[0] for tau in grid])
    i = int(np.argmin(rss))
    lo, hi = grid[max(0, i - 1)], grid[min(len(grid) - 1, i + 1)]
    if hi > lo:
        res = minimize_scalar(lambda tau: _rss(prep, tau, structure, z)[0], bounds=(lo, hi),
                              method="bounded", options={"xatol": 1e-5})
        tau_hat, rss_min = (float(res.x), float(res.fun)) if res.fun < rss[i] else \
            (float(grid[i]), float(rss[i]))
    else:
        tau_hat, rss_min = float(grid[i]), float(rss[i])
    _, e = _rss(prep, tau_hat, structure, z)
    n = int(z.size)
    n_eff = effective_size(e, segment_groups(prep.train))
    crit = float(chi2.ppf(level, 1))

    def excess(tau: float) -> float:
        return n_eff * math.log(_rss(prep, tau, structure, z)[0] / rss_min) - crit

    lr = n_eff * np.log(np.maximum(rss, rss_min) / rss_min)
    # each end: the first grid point beyond tau_hat whose LR exceeds crit brackets the root
    below = np.flatnonzero((grid < tau_hat) & (lr > crit))
    above = np.flatnonzero((grid > tau_hat) & (lr > crit))
    low = brentq(excess, grid[below[-1]], tau_hat, xtol=1e-6) if below.size else 0.0
    high = brentq(excess, tau_hat, grid[above[0]], xtol=1e-6) if above.size else float(grid[-1])
    return LagFit(tau_hat, (float(low), float(high)), level, grid, rss, n, n_eff,
                  not below.size, not above.size, structure)
