"""A flight controller's rate settings from a Betaflight log's header: the stick-to-setpoint
rate curve and the rate PID, for replaying the pilot's stick (``sfe protect``).

* **Rate curve** (Betaflight rates, the only type before firmware 4.2 and ``rates_type = 0``
  after): with the stick ``s`` in [-1, 1], expo ``e`` and super rate ``r_s`` (both / 100) and
  the RC rate ``r`` (/ 100, steeper above 2)::

      s_e = s |s|^3 e + s (1 - e)
      setpoint = 200 r s_e / clip(1 - |s| r_s, 0.01, 1)   [deg/s], clipped to +-1998

* **Rate PID** (Betaflight 3.x/4.x scaling): ``P = 0.032029 Kp e``, ``I = 0.244381 Ki int e dt``
  and ``D = 0.000529 Kd d(-gyro)/dt`` with the rate error ``e`` in deg/s; the sum is limited
  to ``pidsum_limit`` and the mixer takes ``sum / 1000`` of the motor range per motor.

Units: stick in [-1, 1]; setpoints in rad/s when returned as arrays of this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sysid.betaflight_debug import firmware_version
from sysid.errors import LogError
from sysid.flight_log import FlightLog

__all__ = ["RateCurve", "RatePid", "SETPOINT_LIMIT_DEG_S", "rate_curve", "rate_pid"]

#: Betaflight's largest rate setpoint [deg/s]
SETPOINT_LIMIT_DEG_S = 1998.0
#: Betaflight's PID term scales (per unit of the header gains)
P_SCALE, I_SCALE, D_SCALE = 0.032029, 0.244381, 0.000529
#: the mixer's divisor of the PID sum (a sum of 1000 is the whole motor range)
MIXER_SCALE = 1000.0
_AXIS_INDEX = {"roll": 0, "pitch": 1}


@dataclass(frozen=True)
class RateCurve:
    """One axis's Betaflight rate curve (module docstring): RC rate, expo and super rate as in
    the header (per cent)."""

    rc_rate: float
    expo: float
    super_rate: float

    def setpoint(self, stick: np.ndarray) -> np.ndarray:
        """Rate setpoints [rad/s] of sticks in [-1, 1] (any shape)."""
        s = np.clip(np.asarray(stick, float), -1.0, 1.0)
        a = np.abs(s)
        e = self.expo / 100.0
        s_e = s * a**3 * e + s * (1.0 - e)
        r = self.rc_rate / 100.0
        if r > 2.0:
            r += 14.54 * (r - 2.0)
        rate = 200.0 * r * s_e / np.clip(1.0 - a * self.super_rate / 100.0, 0.01, 1.0)
        return np.radians(np.clip(rate, -SETPOINT_LIMIT_DEG_S, SETPOINT_LIMIT_DEG_S))

    @property
    def full_stick_deg_s(self) -> float:
        """The setpoint at full stick [deg/s]."""
        return float(np.degrees(self.setpoint(1.0)))


@dataclass(frozen=True)
class RatePid:
    """A rate PID whose output is the differential ``dU`` (``Uq`` or ``Up``) of the model's
    rotor units: ``dU = kp e + ki int e dt - kd dq/dt`` (derivative on the measurement),
    ``|dU| <= limit``. Gains per rad/s, per rad and per rad/s^2; ``source`` says where they
    came from."""

    kp: float
    ki: float
    kd: float
    limit: float
    source: str

    def output(self, err: float, integ: float, dq: float, dt: float) -> float:
        """``dU`` for the rate error ``err`` [rad/s], its integral [rad] and the measured
        rate's change ``dq`` over the step ``dt`` [s]; clipped to the limit."""
        u = self.kp * err + self.ki * integ - self.kd * dq / dt
        return min(max(u, -self.limit), self.limit)


def _header(log: FlightLog) -> dict:
    ctl = log.meta.get("controller")
    if not ctl:
        raise LogError(f"{log.source}: the log has no rate settings (a Betaflight header with "
                       "rc_rates, rc_expo and rates is needed to replay the stick)")
    return ctl


def rate_curve(log: FlightLog, axis: str = "pitch") -> RateCurve:
    """The log's rate curve of ``axis`` from its header; LogError where the header lacks it,
    or holds a rates type other than Betaflight's."""
    h = _header(log)
    missing = [k for k in ("rc_rates", "rc_expo", "rates") if k not in h]
    if missing:
        raise LogError(f"{log.source}: the header lacks {', '.join(missing)}: the rate curve "
                       "is unknown")
    if "rates_type" not in h:
        version = firmware_version(str(log.meta.get("firmware", "")))
        if version is None or version >= (4, 2):
            raise LogError(f"{log.source}: the header lacks rates_type (firmware "
                           f"{log.meta.get('firmware')!r}): the rate curve is unknown")
    elif _numbers(log, h, "rates_type", 1)[0] != 0:
        raise LogError(f"{log.source}: rates_type {h['rates_type']} is not supported (only "
                       "Betaflight rates, type 0)")
    i = _AXIS_INDEX[axis]
    return RateCurve(*(_numbers(log, h, k, 3)[i] for k in ("rc_rates", "rc_expo", "rates")))


def _numbers(log: FlightLog, h: dict, key: str, n: int, broadcast: bool = True
             ) -> list[float]:
    """Header ``key`` as ``n`` numbers (with ``broadcast``, a single number counts for every
    axis); LogError if it is not."""
    v = h[key]
    vals = list(v) if isinstance(v, (list, tuple)) else ([v] * n if broadcast else [v])
    try:
        out = [float(x) for x in vals[:n]]
    except (TypeError, ValueError):
        out = []
    if len(out) < n or not all(math.isfinite(x) for x in out):
        raise LogError(f"{log.source}: header {key} = {v!r} is invalid: need {n} numbers")
    return out


def rate_pid(log: FlightLog, motor_range: float, axis: str = "pitch",
             fallback: tuple[float, float, float] | None = None) -> RatePid:
    """The log's rate PID of ``axis`` in the model's units: ``motor_range`` is the model's
    rotor range (max - min); the PID sum ``x`` moves every motor by ``x / 1000`` of it, so
    ``dU = 4 x / 1000 * range``. Without gains in the header, ``fallback`` (kp, ki, kd in the
    model's units, :class:`reach.synth_config.ManoeuvreConfig`'s) is used and stated; with
    neither, LogError."""
    h = log.meta.get("controller") or {}
    key = f"{axis}PID"
    if key not in h:
        if fallback is None:
            raise LogError(f"{log.source}: the header lacks {key}: no rate PID to replay")
        kp, ki, kd = fallback
        return RatePid(kp, ki, kd, 2.0 * motor_range, "the synthetic loop's gains (the log's "
                       f"header has no {key})")
    p, i, d = _numbers(log, h, key, 3, broadcast=False)
    pidsum = _numbers(log, h, "pidsum_limit", 1)[0] if "pidsum_limit" in h else 500.0
    if pidsum < MIXER_SCALE / 2:
        raise LogError(f"{log.source}: pidsum_limit {pidsum:g} < {MIXER_SCALE / 2:g}: the rate "
                       "loop cannot reach the rotor box's corners, which the filter's recovery "
                       "commands")
    # dU per PID unit, times the P/I/D scale per deg/s (deg, deg/s^2): per rad/s (rad, rad/s^2)
    per_rad = 4.0 * motor_range / MIXER_SCALE * 180.0 / math.pi
    limit = 4.0 * motor_range / MIXER_SCALE * pidsum
    return RatePid(P_SCALE * p * per_rad, I_SCALE * i * per_rad, D_SCALE * d * per_rad, limit,
                   f"the log's {key} {[p, i, d]} (pidsum_limit {pidsum:g})")
