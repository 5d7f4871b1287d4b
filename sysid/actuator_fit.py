"""Actuator time constants (science §7): first-order lag fits of the four motors from logged
commands and rotor speeds."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sysid.errors import InputError, LogError
from sysid.flight_log import FlightLog
from sysid.ols import effective_size, fit_metrics, ols
from sysid.preprocess import derivative, first_order_lag, lowpass, resample

__all__ = ["ActuatorFit", "fit_actuators", "TAU_RANGE_S"]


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
    from sysid.preprocess import hold_means

    u_all = hold_means(log.t, log.cmd, t)
    fits = [_fit_motor(u_all[:, i], x[sel, i], dt, sel, f"{log.source}: motor {i + 1}")
            for i in range(4)]
    taus, stds, gains, sim = zip(*fits)
    return ActuatorFit(np.array(taus), np.array(stds), np.array(gains), list(sim))


def _fit_motor(u: np.ndarray, y: np.ndarray, dt: float, sel: slice, what: str
               ) -> tuple[float, float, np.ndarray, dict[str, float]]:
    """Output-error lag fit of one motor: ``(tau, std, (k, b), metrics)`` (:func:`fit_actuators`).

    ``u`` is the held command on the whole resampled grid, ``y`` the speeds on ``sel``.
    """
    from scipy.optimize import minimize_scalar

    if not np.ptp(u[sel]) > 0:
        raise LogError(f"{what} command never varies: no lag to fit")

    def fitted(tau: float) -> tuple[float, np.ndarray, np.ndarray]:
        return _affine_lag_fit(u, y, tau, dt, sel)

    grid = np.geomspace(max(TAU_RANGE_S[0], dt / 4), TAU_RANGE_S[1], 41)
    rss = np.array([fitted(tau)[0] for tau in grid])
    b = int(np.argmin(rss))
    if b in (0, grid.size - 1):
        raise LogError(f"{what} lag fit ends at the search bound {grid[b]:.4g} s: commands and "
                       "speeds do not follow a first-order lag in the range searched")
    res = minimize_scalar(lambda lt: fitted(math.exp(lt))[0],
                          bounds=(math.log(grid[b - 1]), math.log(grid[b + 1])),
                          method="bounded", options={"xatol": 1e-6})
    tau = math.exp(res.x)
    rss_t, kb, e = fitted(tau)
    if not kb[0] > 0:
        raise LogError(f"{what}: the speeds fall as the commands rise (gain {kb[0]:.3g}): not a "
                       "lag")
    # Gauss-Newton variance of tau with the fitted gain held, inflated for correlation
    h = 1e-4 * tau
    jac = (kb[0] * (first_order_lag(u, tau + h, dt) - first_order_lag(u, tau - h, dt))[sel]
           / (2 * h))
    var = rss_t / max(1, e.size - 3) / float(jac @ jac) * e.size / effective_size(e)
    return tau, math.sqrt(var), kb, fit_metrics(y, y - e, 3)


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
