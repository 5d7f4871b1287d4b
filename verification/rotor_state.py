"""The rotor state of a flight for validation: a motor-command log's commands through the
model's lag, and the rotor range of each manoeuvre direction measured from the flight (thesis
Table XIV method)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from sysid.flight_log import FlightLog
from sysid.manoeuvres import Manoeuvre
from sysid.models import FRONT, PitchModel

__all__ = ["rotor_state_log", "rotor_ranges", "ROTOR_SMOOTH_S"]

#: span of the smoothing of measured rotor speeds in the rotor-state estimate [s]
ROTOR_SMOOTH_S = 0.02


def rotor_state_log(log: FlightLog, model: PitchModel) -> FlightLog:
    """The log with its best estimate of the rotor state as ``w``.

    * Motor-command log, lagged model: the commands through the model's lags (the commands
      kept as ``cmd``).
    * Measured speeds with commands, lagged model: the commands through the lags plus the
      measured offset from them, averaged over ``ROTOR_SMOOTH_S`` (20 ms): the speed noise of
      one sample would otherwise move the start of every predicted set (with 10 eRPM of noise
      the true model's containment from the initial state fell to 92-98 % on synthetic logs).
    * Measured speeds without commands: the speeds smoothed by a quadratic Savitzky-Golay
      filter over the same span.
    * Otherwise the log as it is.
    """
    from scipy.ndimage import uniform_filter1d
    from scipy.signal import savgol_filter

    from sysid.preprocess import first_order_lag

    dt = 1.0 / log.rate_hz
    n = max(3, int(round(ROTOR_SMOOTH_S / dt)) | 1)
    if log.input != "motor" and log.cmd is None:
        return replace(log, w=savgol_filter(log.w, n, 2, axis=0)) if log.n > n else log
    if model.tau_s is None:
        return log
    cmd = log.w if log.input == "motor" else log.cmd
    lagged = np.column_stack([first_order_lag(cmd[:, i], tau, dt)
                              for i, tau in enumerate(model.tau_s)])
    if log.input == "motor":
        return replace(log, w=lagged, cmd=log.w)
    return replace(log, w=lagged + uniform_filter1d(log.w - lagged, n, axis=0, mode="nearest"))


def rotor_ranges(manoeuvres: list[Manoeuvre]) -> dict[str, tuple[float, float] | None]:
    """Per direction, the mean of the measured rotor extremes (thesis Table XIV method).

    For pitch up: ``(mean of the aft minima, mean of the front maxima)``; for pitch down:
    ``(mean of the front minima, mean of the aft maxima)``, over each manoeuvre's span up to its
    steady-state time, of the commands when logged, else of the rotor signals. None for a
    direction without manoeuvres.
    """
    out: dict[str, tuple[float, float] | None] = {"up": None, "down": None}
    for name, d in (("up", 1), ("down", -1)):
        lo, hi = [], []
        for m in (m for m in manoeuvres if m.direction == d):
            sig = m.cmd if m.cmd is not None else m.w
            span = sig[: max(2, int(np.searchsorted(m.t, m.t_steady, "right")))]
            rising, falling = (FRONT, ~FRONT) if d > 0 else (~FRONT, FRONT)
            hi.append(float(span[:, rising].max()))
            lo.append(float(span[:, falling].min()))
        if hi:
            out[name] = (float(np.mean(lo)), float(np.mean(hi)))
    return out
