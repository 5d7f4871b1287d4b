"""Recoveries in a flight log: each full-stick manoeuvre followed until the drone is back in the
safe box (SPEC §12).

A full-stick manoeuvre (:func:`sysid.manoeuvres.detect_manoeuvres`) ends in a recovery: the
pilot brings the drone back to level, and a 360 deg flip ends at ``theta = 2 pi``. From the
manoeuvre's start the angle is integrated from the bias-corrected gyro, from the initial angle
the validation uses (the logged attitude, or 0), on the manoeuvre's uniform grid, until the
state enters a box around the nearest ``2 pi k`` after the rate's peak, or ``max_s`` passes, or
the next manoeuvre begins.

The box is :data:`FLIGHT_BOX` (20 deg, 20 deg/s) by default: a freestyle flight returns to
forward flight at a few tens of degrees of pitch and rarely holds the rate within the 1 deg/s
of the study's safe box (:data:`ocp.target.SAFE_BOX`, which ``RecoveryConfig(box=SAFE_BOX)``
selects). The minimum-time bound of :mod:`verification.brs_validation` holds for any box.

The integrated angle drifts. With a logged attitude the drift is measured (the largest
difference over the recovery, modulo a turn). Without one, the *closing error* bounds it from
the flight: once the rate has come back to rest (``|q| <`` ``rest_deg_s``) after its peak, the
integrated angle minus the nearest ``2 pi k`` (it also holds the pilot's own offset from
level). A recovery that never enters the box within ``max_s``, or whose log ends first, is
kept with its reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sysid.errors import InputError
from sysid.flight_log import FlightLog
from sysid.manoeuvres import Detection, Manoeuvre

__all__ = ["FLIGHT_BOX", "Recovery", "RecoveryConfig", "follow_recoveries"]

#: the default box a recovery ends in, half-widths (theta [rad], q [rad/s]): 20 deg, 20 deg/s
FLIGHT_BOX: tuple[float, float] = (math.radians(20.0), math.radians(20.0))


@dataclass(frozen=True)
class RecoveryConfig:
    """How far a recovery is followed.

    Attributes
    ----------
    max_s : longest time after the manoeuvre's start [s]
    box : half-widths ``(theta [rad], q [rad/s])`` of the box around every ``2 pi k``
    rest_deg_s : the rate counts as back at rest below this [deg/s] (closing error)
    """

    max_s: float = 3.0
    box: tuple[float, float] = FLIGHT_BOX
    rest_deg_s: float = 20.0

    def __post_init__(self) -> None:
        for name, v in (("max_s", self.max_s), ("rest_deg_s", self.rest_deg_s),
                        ("box theta", self.box[0]), ("box q", self.box[1])):
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name} = {v!r} is invalid: must be a finite number > 0")


@dataclass(frozen=True)
class Recovery:
    """One manoeuvre followed to the safe box.

    Attributes
    ----------
    manoeuvre : the manoeuvre it follows
    t : (n,) times since the manoeuvre's start [s], up to the entry (or the limit)
    theta, q : (n,) integrated angle [rad] and rate [rad/s]
    w : (n, 4) rotor state (units of the log)
    t_safe : time of entry into the box since the start [s], or None
    target_k : the ``k`` of the ``2 pi k`` entered (or nearest at the end)
    closing_error : integrated angle minus the nearest ``2 pi k`` when the rate came back to
        rest [rad], or None (it never did); it holds the pilot's own offset from level
        besides the integration's drift
    drift : largest |integrated - logged attitude| over the recovery [rad], or None (no
        attitude in the log)
    reason : why the recovery was not followed to the box (None when it was)
    box : the box's half-widths (theta [rad], q [rad/s])
    """

    manoeuvre: Manoeuvre
    t: np.ndarray
    theta: np.ndarray
    q: np.ndarray
    w: np.ndarray
    t_safe: float | None
    target_k: int
    closing_error: float | None
    drift: float | None = None
    reason: str | None = None
    box: tuple[float, float] = FLIGHT_BOX

    def summary(self) -> dict:
        """JSON-ready: times [s], angles [deg]."""
        return {"manoeuvre": self.manoeuvre.index, "direction": self.manoeuvre.name,
                "t_start_s": self.manoeuvre.t_start, "t_safe_s": self.t_safe,
                "target_deg": 360.0 * self.target_k,
                "closing_error_deg": None if self.closing_error is None
                else math.degrees(self.closing_error),
                "drift_deg": None if self.drift is None else math.degrees(self.drift),
                "reason": self.reason}


def _closing_error(theta: np.ndarray, q: np.ndarray, rest: float) -> float | None:
    """Angle minus the nearest ``2 pi k`` at the first rest after the rate's peak."""
    peak = int(np.argmax(np.abs(q)))
    calm = np.flatnonzero(np.abs(q[peak:]) < rest)
    if calm.size == 0:
        return None
    th = theta[peak + calm[0]]
    return float(th - 2 * np.pi * np.round(th / (2 * np.pi)))


def _follow(log: FlightLog, m: Manoeuvre, q_log: np.ndarray, cfg: RecoveryConfig,
            t_next: float) -> Recovery:
    from scipy.integrate import cumulative_trapezoid

    dt = m.dt
    span = min(cfg.max_s, log.t[-1] - m.t_start, t_next - m.t_start)
    n = int(math.floor(span / dt)) + 1
    t = np.arange(n) * dt
    tg = m.t_start + t
    q = np.interp(tg, log.t, q_log)
    theta = m.theta[0] + cumulative_trapezoid(q, t, initial=0.0)
    w = np.column_stack([np.interp(tg, log.t, log.w[:, i]) for i in range(4)])
    k = np.round(theta / (2 * np.pi))
    inside = (np.abs(theta - 2 * np.pi * k) < cfg.box[0]) & (np.abs(q) < cfg.box[1])
    # the box counts after the rate's peak (the start lies inside or near it)
    peak = int(np.argmax(np.abs(q)))
    after = np.flatnonzero(inside & (np.arange(n) > peak))
    closing = _closing_error(theta, q, math.radians(cfg.rest_deg_s))
    end = int(after[0]) + 1 if after.size else n
    drift = None
    if log.theta is not None:                # the logged attitude, modulo a turn
        d = theta[:end] - np.interp(tg[:end], log.t, np.unwrap(log.theta))
        drift = float(np.max(np.abs((d + np.pi) % (2 * np.pi) - np.pi)))
    if after.size == 0:
        why = (f"not back in the box within {cfg.max_s:g} s" if span == cfg.max_s else
               "the next manoeuvre begins before the drone is back in the box"
               if t_next < log.t[-1] else
               "the log ends before the drone is back in the box")
        return Recovery(m, t, theta, q, w, None, int(k[-1]), closing, drift, why, cfg.box)
    return Recovery(m, t[:end], theta[:end], q[:end], w[:end], float(t[end - 1]),
                    int(k[end - 1]), closing, drift, None, cfg.box)


def follow_recoveries(log: FlightLog, detection: Detection,
                      config: RecoveryConfig | None = None) -> list[Recovery]:
    """Each manoeuvre of ``detection`` followed to the safe box (module docstring).

    Parameters
    ----------
    log : FlightLog
        The log the manoeuvres were detected on, with its best rotor state as ``w``
        (:func:`verification.validation.rotor_state_log`).
    detection : Detection
        Its manoeuvres; ``bias_deg_s`` is removed from the gyro as the detector did.
    config : RecoveryConfig, optional

    Returns
    -------
    list of Recovery
        In manoeuvre order; one that could not be followed has its ``reason``.
    """
    cfg = config or RecoveryConfig()
    q_log = log.q - math.radians(detection.bias_deg_s)
    ms = detection.manoeuvres
    nexts = [n.t_start for n in ms[1:]] + [math.inf] * bool(ms)
    return [_follow(log, m, q_log, cfg, t_next) for m, t_next in zip(ms, nexts, strict=True)]
