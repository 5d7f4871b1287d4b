"""Estimation (science §7): OLS pitching-moment model, actuator time constants, stepwise
regression and residual autocorrelation (the export of an identified model is
:mod:`sysid.export`).

Metrics follow science §7: ``NRMSE = RMSE / (y_max - y_min)``, ``R^2 = 1 - RSS / TSS`` and
``R^2_adj = 1 - (1 - R^2) (N - 1) / (N - k - 1)`` with ``k`` the number of regressors
*excluding* the bias column.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from sysid.errors import InputError, LogError
from sysid.flight_log import FlightLog
from sysid.models import UQ_SIGNS
from sysid.moment import moment_basis
from sysid.preprocess import Prepared, concat, derivative, first_order_lag, lowpass, resample

COEFFS: tuple[str, ...] = ("M0", "M1", "M2")
#: moment structures: the thesis' linear form in Uq (science §7), the linear form with one
#: slope for both directions (``M1 = M2 = M``), and the rotor-thrust form
STRUCTURES: dict[str, tuple[str, ...]] = {"linear": COEFFS, "symmetric": ("M0", "M"),
                                          "thrust": ("M0", "kF", "kA")}


# --- metrics and OLS ----------------------------------------------------------------------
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


# --- pitching-moment model ----------------------------------------------------------------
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


# --- residual analysis --------------------------------------------------------------------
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


# --- actuator time constants --------------------------------------------------------------
@dataclass(frozen=True)
class ActuatorFit:
    """First-order lag fits of motors 1-4: speeds ``y = k z + b``, ``tau z' + z = u``.

    Attributes
    ----------
    tau_s : (4,) [s]; std_s : (4,) standard deviation of tau [s]
    gain : (4, 2) ``(k, b)`` from command units to speed units (``(1, 0)`` by construction
        for the ``"derivative"`` method, which assumes equal units)
    sim : per motor :func:`fit_metrics` of the lag simulated from ``u`` against ``y``
    deriv : per motor :func:`fit_metrics` of the ``y'`` regression (``"derivative"`` only)
    method : ``"output-error"`` or ``"derivative"``
    """

    tau_s: np.ndarray
    std_s: np.ndarray
    gain: np.ndarray
    sim: list[dict[str, float]]
    deriv: list[dict[str, float]] = field(default_factory=list)
    method: str = "output-error"


#: search range of the actuator time constant [s]
TAU_RANGE_S = (1e-3, 1.0)


def fit_actuators(log: FlightLog, rate_hz: float = 500.0, cutoff_rad_s: float = 10.0,
                  order: int = 4, trim_s: float = 0.5, method: str = "output-error"
                  ) -> ActuatorFit:
    """Per-motor time constants from logged commands ``u`` and rotor speeds ``y``.

    ``"output-error"`` (default): the commands, held between their samples
    (:func:`sysid.preprocess.hold_means`), pass through a unit-gain first-order lag ``z``
    (exact ZOH); for each ``tau`` the speeds are fitted as ``y = k z + b`` by least squares (so
    commands and speeds may be in different units, as Betaflight's motor outputs and eRPM),
    and ``tau`` minimizes the residual sum of squares (a log-spaced grid refined by a bounded
    1-D search). Noise on the measured speeds enters only the residual, so it does not bias
    ``tau``. The standard deviation is the Gauss-Newton one with the effective sample size
    of the residuals (:func:`effective_size`).

    ``"derivative"`` (science §7, the thesis): both signals low-passed forward-backward at
    ``cutoff_rad_s``, ``1/tau`` the OLS slope of ``y'`` on ``u - y``. It needs equal units, and
    noise on ``y`` in the regressor biases ``tau`` upwards (about 2 % on the synthetic logs).

    Parameters
    ----------
    log : FlightLog
        Needs ``cmd`` (commands) and ``w`` (measured speeds), i.e. ``input = "rpm"``.
    rate_hz : float
        Resampling rate [Hz].
    cutoff_rad_s, order : float, int
        Low-pass of the ``"derivative"`` method [rad/s] (thesis: 10 rad/s) and its order.
    trim_s : float
        Samples this close to either end are left out (filter and initial-state transients) [s].
    method : {"output-error", "derivative"}

    Raises
    ------
    LogError
        No commands in the log, the commands never vary, or the fit is not a lag.
    InputError
        Unknown method.
    """
    if method not in ("output-error", "derivative"):
        raise InputError(f"method = {method!r} is invalid: choose output-error or derivative")
    if log.cmd is None:
        raise LogError(f"{log.source}: the actuator fit needs commanded and measured rotor "
                       "speeds (CSV cmd1..cmd4 with w1..w4, or blackbox eRPM telemetry with "
                       "--input rpm)")
    t, x = resample(log.t, np.concatenate([log.w, log.cmd], axis=1), rate_hz)
    dt = 1.0 / rate_hz
    nt = int(round(trim_s * rate_hz))
    sel = slice(nt, len(t) - nt) if len(t) > 4 * nt + 10 else slice(0, len(t))
    if method == "derivative":
        return _fit_actuators_derivative(log, x, dt, sel, rate_hz, cutoff_rad_s, order)
    from scipy.optimize import minimize_scalar

    from sysid.preprocess import hold_means

    u_all = hold_means(log.t, log.cmd, t)
    taus, stds, gains, sim = [], [], [], []
    for i in range(4):
        y, u = x[sel, i], u_all[:, i]
        if not np.ptp(u[sel]) > 0:
            raise LogError(f"{log.source}: motor {i + 1} command never varies: no lag to fit")

        def fitted(tau: float, u=u, y=y) -> tuple[float, np.ndarray, np.ndarray]:
            return _affine_lag_fit(u, y, tau, dt, sel)

        grid = np.geomspace(max(TAU_RANGE_S[0], dt / 4), TAU_RANGE_S[1], 41)
        rss = np.array([fitted(tau)[0] for tau in grid])
        b = int(np.argmin(rss))
        if b in (0, grid.size - 1):
            raise LogError(f"{log.source}: motor {i + 1} lag fit ends at the search bound "
                           f"{grid[b]:.4g} s: commands and speeds do not follow a first-order "
                           "lag in the range searched")
        res = minimize_scalar(lambda lt: fitted(math.exp(lt))[0],
                              bounds=(math.log(grid[b - 1]), math.log(grid[b + 1])),
                              method="bounded", options={"xatol": 1e-6})
        tau = math.exp(res.x)
        rss_t, kb, e = fitted(tau)
        if not kb[0] > 0:
            raise LogError(f"{log.source}: motor {i + 1}: the speeds fall as the commands "
                           f"rise (gain {kb[0]:.3g}): not a lag")
        # Gauss-Newton variance of tau with the fitted gain held, inflated for correlation
        h = 1e-4 * tau
        jac = (kb[0] * (first_order_lag(u, tau + h, dt) - first_order_lag(u, tau - h, dt))
               [sel] / (2 * h))
        var = rss_t / max(1, e.size - 3) / float(jac @ jac) * e.size / effective_size(e)
        taus.append(tau)
        stds.append(math.sqrt(var))
        gains.append(kb)
        sim.append(fit_metrics(y, y - e, 3))
    return ActuatorFit(np.array(taus), np.array(stds), np.array(gains), sim)


def _affine_lag_fit(u: np.ndarray, y: np.ndarray, tau: float, dt: float, sel: slice
                    ) -> tuple[float, np.ndarray, np.ndarray]:
    """``(RSS, (k, b), residuals)`` of ``y = k lag_tau(u) + b`` on the samples ``sel``."""
    z = first_order_lag(u, tau, dt)[sel]
    A = np.column_stack([z, np.ones_like(z)])
    kb, *_ = np.linalg.lstsq(A, y, rcond=None)
    e = y - A @ kb
    return float(e @ e), kb, e


def _fit_actuators_derivative(log: FlightLog, x: np.ndarray, dt: float, sel: slice,
                              rate_hz: float, cutoff_rad_s: float, order: int) -> ActuatorFit:
    """The science §7 regression of ``y'`` on ``u - y`` (see :func:`fit_actuators`)."""
    xf = lowpass(x, rate_hz, cutoff_rad_s / (2 * math.pi), order)
    taus, stds, deriv, sim = [], [], [], []
    for i in range(4):
        y, u = xf[:, i], xf[:, 4 + i]
        yd = derivative(y, dt)[sel]
        x1 = (u - y)[sel]
        if not np.any(np.abs(x1) > 1e-9):
            raise LogError(f"{log.source}: motor {i + 1} command never differs from its speed")
        res = ols(x1[:, None], yd, ("1/tau",), has_bias=False, hac_lags=0)
        inv_tau = float(res.theta[0])
        if not inv_tau > 0:
            raise LogError(f"{log.source}: motor {i + 1} lag fit gives 1/tau = {inv_tau:.4g} "
                           "1/s (not > 0): commands and speeds do not follow a first-order lag")
        tau = 1.0 / inv_tau
        taus.append(tau)
        stds.append(float(res.std[0]) / inv_tau**2)
        deriv.append(res.metrics)
        ysim = first_order_lag(x[:, 4 + i], tau, dt, float(x[0, i]))
        sim.append(fit_metrics(x[sel, i], ysim[sel], 1))
    return ActuatorFit(np.array(taus), np.array(stds), np.tile([1.0, 0.0], (4, 1)), sim, deriv,
                       "derivative")


# --- stepwise regression ------------------------------------------------------------------
def candidate_pool(variables: dict[str, np.ndarray], max_order: int = 4,
                   scales: dict[str, float] | None = None
                   ) -> tuple[list[str], np.ndarray, dict[str, float]]:
    """All monomials of the variables up to total degree ``max_order`` (no constant).

    Each variable is divided by a scale first (default: its largest magnitude) so the columns
    are O(1). Products of ``Uq_plus`` and ``Uq_minus`` (identically zero) are skipped.

    Parameters
    ----------
    variables : dict of name -> array (N,)
    max_order : int
    scales : dict of name -> float, optional
        Reuse the training scales for validation data.

    Returns
    -------
    names : list of str
        Like ``"Uq_plus^2*q"``.
    X : array, shape (N, m)
    scales : dict of name -> float
    """
    keys = list(variables)
    if scales is None:
        scales = {k: float(np.max(np.abs(variables[k]))) or 1.0 for k in keys}
    scaled = {k: np.asarray(variables[k], float) / scales[k] for k in keys}
    names, cols = [], []
    for deg in range(1, max_order + 1):
        for combo in itertools.combinations_with_replacement(keys, deg):
            if "Uq_plus" in combo and "Uq_minus" in combo:
                continue
            parts = []
            for k in dict.fromkeys(combo):
                c = combo.count(k)
                parts.append(k if c == 1 else f"{k}^{c}")
            names.append("*".join(parts))
            cols.append(np.prod([scaled[k] for k in combo], axis=0))
    return names, np.stack(cols, axis=1), scales


@dataclass(frozen=True)
class StepwiseResult:
    """Selected terms of :func:`stepwise` with the OLS fit of the final model.

    Attributes
    ----------
    terms : selected term names (besides the bias); history : list of ("add"|"drop", term, R^2)
    fit : :class:`OLSResult` of ``[1, terms]``; stop_reason : why the search ended
    validation : :func:`fit_metrics` on validation data (empty if none)
    """

    terms: list[str]
    history: list[tuple[str, str, float]]
    fit: OLSResult
    stop_reason: str
    validation: dict[str, float]


def _partial_f(rss_small: float, rss_big: float, n: int, p_big: int) -> float:
    dof = n - p_big
    return (rss_small - rss_big) / (rss_big / dof) if rss_big > 0 and dof > 0 else math.inf


def _rss(X: np.ndarray, y: np.ndarray) -> float:
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    e = y - X @ beta
    return float(e @ e)


def stepwise(X: np.ndarray, y: np.ndarray, names: list[str], max_terms: int = 15,
             f_in: float = 4.0, f_out: float = 3.9, X_val: np.ndarray | None = None,
             y_val: np.ndarray | None = None) -> StepwiseResult:
    """Forward-backward stepwise regression with an always-present bias (science §7).

    Each forward step adds the candidate with the largest RSS reduction if its partial F
    exceeds ``f_in``; each backward step drops the selected term with the smallest partial F
    if below ``f_out``. The search stops at ``max_terms`` terms, when no candidate passes
    ``f_in``, or when a term removed earlier would re-enter.

    Parameters
    ----------
    X : array, shape (N, m)
        Candidate columns (:func:`candidate_pool`).
    y : array, shape (N,)
    names : list of str, length m
    max_terms : int
    f_in, f_out : float
        Partial-F thresholds (``f_out < f_in`` avoids cycling).
    X_val, y_val : arrays, optional
        Validation data for the final model's metrics.
    """
    n, m = X.shape
    ones = np.ones((n, 1))
    selected: list[int] = []
    removed: set[int] = set()
    history: list[tuple[str, str, float]] = []
    tss = float(((y - y.mean()) ** 2).sum())
    rss = tss
    stop = "no candidate passes f_in"
    while True:
        if len(selected) >= max_terms:
            stop = f"reached {max_terms} terms"
            break
        Q, _ = np.linalg.qr(np.hstack([ones, X[:, selected]]))
        e = y - Q @ (Q.T @ y)
        R = X - Q @ (Q.T @ X)
        rr = np.einsum("ij,ij->j", R, R)
        gain = np.where(rr > 1e-12 * np.einsum("ij,ij->j", X, X) + 1e-300,
                        (R.T @ e) ** 2 / np.maximum(rr, 1e-300), -np.inf)
        gain[selected] = -np.inf
        j = int(np.argmax(gain))
        if not np.isfinite(gain[j]):
            break
        new_rss = rss - float(gain[j])
        if _partial_f(rss, new_rss, n, len(selected) + 2) < f_in:
            break
        if j in removed:
            stop = f"removed term {names[j]} would re-enter"
            break
        selected.append(j)
        rss = new_rss
        history.append(("add", names[j], 1 - rss / tss))
        # backward: drop the weakest term while it does not help
        while len(selected) > 1:
            base = np.hstack([ones, X[:, selected]])
            rss_full = _rss(base, y)
            drops = [_rss(np.delete(base, 1 + i, axis=1), y) for i in range(len(selected))]
            fs = [_partial_f(d, rss_full, n, len(selected) + 1) for d in drops]
            i = int(np.argmin(fs))
            if fs[i] >= f_out:
                break
            gone = selected.pop(i)
            removed.add(gone)
            rss = drops[i]
            history.append(("drop", names[gone], 1 - rss / tss))
    terms = [names[i] for i in selected]
    A = np.hstack([ones, X[:, selected]])
    fit = ols(A, y, ("1", *terms), has_bias=True, hac_lags=0)
    val: dict[str, float] = {}
    if X_val is not None and y_val is not None and len(y_val) > len(selected) + 2:
        Av = np.hstack([np.ones((len(y_val), 1)), X_val[:, selected]])
        val = fit_metrics(y_val, Av @ fit.theta, len(selected))
    return StepwiseResult(terms, history, fit, stop, val)


#: variables of the stepwise pool (:func:`stepwise_moment`)
STEPWISE_VARIABLES: tuple[str, ...] = ("Uq_plus", "Uq_minus", "q", "W", "Uq2")


def pool_size(n_variables: int, max_order: int) -> float:
    """Upper bound on the number of monomials of :func:`candidate_pool` (a float: no overflow).

    >>> pool_size(2, 4)
    14.0
    """
    return float(math.comb(n_variables + max_order, max_order) - 1)


def stepwise_moment(prep: Prepared, max_order: int = 4, max_terms: int = 15) -> StepwiseResult:
    """Stepwise regression of the measured ``M_y`` over the polynomial pool of
    ``Uq_plus, Uq_minus, q``, the collective deviation ``W = mean(w) - median(mean(w))`` and
    the rotor-thrust input ``Uq2 = w2^2 + w4^2 - w1^2 - w3^2`` (training segments; metrics also
    on the validation segments).

    Parameters
    ----------
    prep : Prepared
    max_order : int
        Highest total degree of the candidate monomials.
    max_terms : int
        Stop at this many terms (besides the bias).
    """
    (w_train,) = concat(prep.train, prep.w)
    ref = float(np.median(w_train.mean(axis=1)))

    def variables(segs):
        uq, q, w = concat(segs, prep.uq, prep.q, prep.w)
        return {"Uq_plus": np.maximum(uq, 0.0), "Uq_minus": np.minimum(uq, 0.0), "q": q,
                "W": w.mean(axis=1) - ref, "Uq2": (w * w) @ UQ_SIGNS}

    names, X, scales = candidate_pool(variables(prep.train), max_order)
    (y,) = concat(prep.train, prep.moment)
    X_val = y_val = None
    if prep.validation:
        _, X_val, _ = candidate_pool(variables(prep.validation), max_order, scales)
        (y_val,) = concat(prep.validation, prep.moment)
    return stepwise(X, y, names, max_terms=max_terms, X_val=X_val, y_val=y_val)
