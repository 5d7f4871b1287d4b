"""Least squares with the statistics identification needs (science §7): fit metrics, OLS with
Newey-West (HAC) covariances, effective sample sizes and residual autocorrelation.

Metrics follow science §7: ``NRMSE = RMSE / (y_max - y_min)``, ``R^2 = 1 - RSS / TSS`` and
``R^2_adj = 1 - (1 - R^2) (N - 1) / (N - k - 1)`` with ``k`` the number of regressors
*excluding* the bias column.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sysid.errors import LogError

__all__ = ["fit_metrics", "OLSResult", "ols", "newey_west_lags", "newey_west_bandwidth",
           "effective_size", "hac_covariance", "segment_groups", "autocorrelation"]


def fit_metrics(y: np.ndarray, yhat: np.ndarray, k: int) -> dict[str, float]:
    """NRMSE, RMSE, R^2 and adjusted R^2 of a prediction.

    Parameters
    ----------
    y, yhat : array, shape (N,)
        Measured and predicted values.
    k : int
        Number of regressors excluding the bias (for the adjusted R^2).

    Returns
    -------
    dict
        ``{"n", "rmse", "nrmse", "r2", "r2_adj"}``.
    """
    y, yhat = np.asarray(y, float), np.asarray(yhat, float)
    n = y.shape[0]
    e = y - yhat
    rss = float(e @ e)
    tss = float(((y - y.mean()) ** 2).sum())
    rmse = math.sqrt(rss / n) if n else float("nan")
    span = float(y.max() - y.min()) if n else 0.0
    r2 = 1.0 - rss / tss if tss > 0 else float("nan")
    r2_adj = 1.0 - (1.0 - r2) * (n - 1) / (n - k - 1) if n - k - 1 > 0 else float("nan")
    return {"n": int(n), "rmse": rmse, "nrmse": rmse / span if span > 0 else float("nan"),
            "r2": r2, "r2_adj": r2_adj}


@dataclass(frozen=True)
class OLSResult:
    """Ordinary least squares ``z = A theta + eps``.

    Attributes
    ----------
    theta : (k,) estimates; cov : (k, k) ``eps^T eps / (N - k) (A^T A)^-1``; std : (k,)
    cov_hac : (k, k) Newey-West (Bartlett kernel) covariance, robust to correlated residuals;
    hac_lags : its lag window
    residuals : (N,); names : regressor names; metrics : :func:`fit_metrics` on the data
    """

    theta: np.ndarray
    cov: np.ndarray
    residuals: np.ndarray
    names: tuple[str, ...]
    metrics: dict[str, float]
    cov_hac: np.ndarray | None = None
    hac_lags: int = 0

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov))

    @property
    def std_hac(self) -> np.ndarray | None:
        return None if self.cov_hac is None else np.sqrt(np.diag(self.cov_hac))


def newey_west_lags(n: int) -> int:
    """Newey-West rule of thumb ``floor(4 (n / 100)^(2/9))`` for the HAC lag window (also the
    pre-whitening window of :func:`newey_west_bandwidth`)."""
    return int(4 * (n / 100.0) ** (2.0 / 9.0))


def _lag_products(g: np.ndarray, lag: int, groups: np.ndarray | None) -> np.ndarray:
    """``sum_t g[t] g[t - lag]^T`` over pairs in the same group (segment), shape (k, k)."""
    if groups is None:
        return g[lag:].T @ g[:-lag]
    same = (groups[lag:] == groups[:-lag]).astype(float)
    return (g[lag:] * same[:, None]).T @ g[:-lag]


def newey_west_bandwidth(g: np.ndarray, groups: np.ndarray | None = None,
                         skip: int = 1) -> int:
    """Automatic Bartlett lag window of Newey & West (1994, Rev. Econ. Stud. 61, 631).

    With ``h_t`` the sum of the standardized score columns (the bias column(s) ``skip``ped),
    ``s0 = sum_{|j|<=n} sigma_j``, ``s1 = sum_{|j|<=n} |j| sigma_j`` over ``n =``
    :func:`newey_west_lags` autocovariances ``sigma_j`` of ``h``, the lag is
    ``floor(1.1447 ((s1 / s0)^2 N)^(1/3))``. It grows with the residual correlation, where the
    rule of thumb stays at a fixed size (about 9 lags at 4,000 samples, however correlated).

    Parameters
    ----------
    g : array, shape (N, k)
        Scores ``A * e``.
    groups : array of int, shape (N,), optional
        Segment of each sample: only pairs within a segment enter the autocovariances.
    skip : int
        Leading columns left out of ``h`` (the bias).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> white = rng.normal(size=(20000, 2))
    >>> ar = np.zeros_like(white)
    >>> for t in range(1, 20000):
    ...     ar[t] = 0.9 * ar[t - 1] + white[t]
    >>> newey_west_bandwidth(white, skip=0) < 30 < 60 < newey_west_bandwidth(ar, skip=0)
    True
    """
    n_obs = g.shape[0]
    cols = g[:, skip:] if g.shape[1] > skip else g
    sd = cols.std(axis=0)
    h = (cols / np.where(sd > 0, sd, 1.0)).sum(axis=1)
    h = h - h.mean()
    pre = max(1, newey_west_lags(n_obs))
    sig = np.array([float(h @ h)] + [float(_lag_products(h[:, None], j, groups)[0, 0])
                                     for j in range(1, pre + 1)]) / n_obs
    j = np.arange(1, pre + 1)
    s0 = sig[0] + 2.0 * sig[1:].sum()
    s1 = 2.0 * (j * sig[1:]).sum()
    if not s0 > 0:
        return pre
    lags = int(1.1447 * ((s1 / s0) ** 2 * n_obs) ** (1.0 / 3.0))
    return int(min(max(lags, 1), n_obs // 4))


def effective_size(e: np.ndarray, groups: np.ndarray | None = None) -> float:
    """Effective number of independent samples of correlated residuals ``e`` (N,):
    ``N / (1 + 2 sum_l w_l rho_l)``, Bartlett weights over the automatic window of
    :func:`newey_west_bandwidth`, products only within ``groups`` (segments).

    >>> rng = np.random.default_rng(0)
    >>> round(effective_size(rng.normal(size=4000)) / 4000, 1)
    1.0
    """
    e = np.asarray(e, float) - np.mean(e)
    lags = newey_west_bandwidth(e[:, None], groups, skip=0)
    var = float(e @ e)
    rho = np.array([float(_lag_products(e[:, None], j, groups)[0, 0]) / var
                    for j in range(1, min(lags, e.size - 1) + 1)])
    w = 1.0 - np.arange(1, rho.size + 1) / (lags + 1.0)
    return e.size / max(1.0, 1.0 + 2.0 * float(np.sum(w * rho)))


def hac_covariance(A: np.ndarray, e: np.ndarray, lags: int,
                   groups: np.ndarray | None = None) -> np.ndarray:
    """Newey-West covariance ``(A^T A)^-1 S (A^T A)^-1`` with Bartlett weights.

    Parameters
    ----------
    A : array, shape (N, k)
    e : array, shape (N,)
        Residuals.
    lags : int
        Largest lag in ``S = sum_l w_l (Gamma_l + Gamma_l^T)``, ``w_l = 1 - l / (lags + 1)``.
    groups : array of int, shape (N,), optional
        Segment of each sample when ``A`` concatenates separate segments of a log: products of
        samples from different segments (not neighbours in time) are left out of ``Gamma_l``.
    """
    g = A * e[:, None]
    s = g.T @ g
    for lag in range(1, min(lags, g.shape[0] - 1) + 1):
        gam = _lag_products(g, lag, groups)
        s += (1.0 - lag / (lags + 1.0)) * (gam + gam.T)
    inv = np.linalg.inv(A.T @ A)
    return inv @ s @ inv


def segment_groups(segments: list[tuple[int, int]]) -> np.ndarray:
    """Segment index of each sample of the concatenation of ``segments`` (:func:`concat`).

    >>> segment_groups([(0, 2), (5, 8)]).tolist()
    [0, 0, 1, 1, 1]
    """
    return np.repeat(np.arange(len(segments)), [hi - lo for lo, hi in segments])


def ols(A: np.ndarray, z: np.ndarray, names: tuple[str, ...] | None = None,
        has_bias: bool = True, hac_lags: int | None = None,
        groups: np.ndarray | None = None) -> OLSResult:
    """OLS estimate ``theta = (A^T A)^-1 A^T z`` with the science §7 covariance.

    Parameters
    ----------
    A : array, shape (N, k)
        Regressors (column 0 the bias when ``has_bias``).
    z : array, shape (N,)
        Measurements.
    names : tuple of str, optional
    has_bias : bool
        Whether column 0 is the bias (it is excluded from ``k`` in the adjusted R^2).
    hac_lags : int or None
        Lags of the Newey-West covariance; None chooses them from the data
        (:func:`newey_west_bandwidth`), 0 skips it.
    groups : array of int, shape (N,), optional
        Segment of each row when ``A`` concatenates separate segments (:func:`segment_groups`):
        the Newey-West sums use only pairs of rows within a segment.

    Examples
    --------
    >>> A = np.array([[1.0, 0.0], [1.0, 1.0], [1.0, 2.0]])
    >>> r = ols(A, np.array([1.0, 3.0, 5.0]), hac_lags=0)
    >>> np.round(r.theta, 6).tolist()
    [1.0, 2.0]
    """
    A = np.asarray(A, float)
    z = np.asarray(z, float)
    n, k = A.shape
    if n <= k:
        raise LogError(f"only {n} samples for {k} regressors: not enough data to fit")
    ata = A.T @ A
    norm = np.sqrt(np.diag(ata))
    # collinearity on unit-norm columns: the raw condition number also grows with the units
    if not np.all(norm > 0) or np.linalg.cond(ata / np.outer(norm, norm)) > 1e12:
        raise LogError("regressors are collinear (e.g. Uq never positive or never negative): "
                       "the log does not excite the model")
    theta = np.linalg.solve(ata, A.T @ z)
    e = z - A @ theta
    cov = float(e @ e) / (n - k) * np.linalg.inv(ata)
    g = A * e[:, None]
    lags = newey_west_bandwidth(g, groups, int(has_bias)) if hac_lags is None else hac_lags
    cov_hac = hac_covariance(A, e, lags, groups) if lags > 0 else None
    names = names or tuple(f"x{i}" for i in range(k))
    return OLSResult(theta, cov, e, tuple(names), fit_metrics(z, A @ theta, k - int(has_bias)),
                     cov_hac, lags)


def autocorrelation(e: np.ndarray, max_lag: int = 50) -> dict:
    """Sample autocorrelation of residuals with the 95% white-noise bounds.

    Parameters
    ----------
    e : array, shape (N,)
    max_lag : int

    Returns
    -------
    dict
        ``{"lags": (L+1,), "acf": (L+1,), "bound": 1.96 / sqrt(N), "frac_outside": fraction of
        lags 1..L outside the bounds}``.
    """
    e = np.asarray(e, float) - np.mean(e)
    n = e.shape[0]
    max_lag = int(min(max_lag, n - 1))
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfft(e, nfft)
    ac = np.fft.irfft(f * np.conj(f), nfft)[: max_lag + 1]
    ac = ac / ac[0] if ac[0] > 0 else ac
    bound = 1.96 / math.sqrt(n)
    outside = float(np.mean(np.abs(ac[1:]) > bound)) if max_lag > 0 else 0.0
    return {"lags": np.arange(max_lag + 1), "acf": ac, "bound": bound, "frac_outside": outside}
