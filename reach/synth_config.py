"""Settings of the synthetic logs: the open-loop identification flight (:class:`SynthConfig`)
and the full-stick manoeuvres flown in rate mode (:class:`ManoeuvreConfig`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sysid.errors import InputError

__all__ = ["SynthConfig", "ManoeuvreConfig", "GROUNDS"]

GROUNDS: tuple[str, ...] = ("stand", "idle")


@dataclass(frozen=True)
class SynthConfig:
    """Excitation, phases and sensor parameters of a synthetic log.

    Attributes
    ----------
    duration_s : flight duration [s]
    dt : simulation and logging step [s] (1 kHz default)
    ground_s : time on the ground (or stand) before the flight, and after a landing [s]
    ground : ``"stand"`` (hover trim on a stand) or ``"idle"`` (idle rotors, take-off ramp)
    takeoff_s : take-off ramp from idle to hover on the ground [s] (``ground = "idle"`` only)
    landing_s : landing transient after the flight [s] (0 = the log ends in flight)
    idle_frac : idle rotor speed as a fraction of the rotor range above its minimum
    hover_throttle : throttle channel at hover, in (0, 1]
    doublet_uq : (min, max) doublet amplitude in ``Uq`` [eRPM]
    doublet_width_s : (min, max) half-width of a doublet [s]
    multisine_uq : peak amplitude of the multisine in ``Uq`` [eRPM]
    multisine_hz : (min, max) frequency band of the multisine [Hz]
    throttle_pulse : collective pulse amplitude per rotor [eRPM]
    gyro_noise_deg_s : white gyro noise std [deg/s]
    gyro_bias_deg_s : constant gyro bias [deg/s]
    rotor_noise_eRPM : white rotor-speed noise std [eRPM]
    acc_noise_g : white accelerometer noise std [g]
    disturbance_Nm : std of a white disturbance moment per step [N m] (0 = none)
    """

    duration_s: float = 30.0
    dt: float = 0.001
    ground_s: float = 1.0
    ground: str = "stand"
    takeoff_s: float = 0.5
    landing_s: float = 0.0
    idle_frac: float = 0.05
    hover_throttle: float = 0.4
    doublet_uq: tuple[float, float] = (300.0, 1500.0)
    doublet_width_s: tuple[float, float] = (0.05, 0.2)
    multisine_uq: float = 800.0
    multisine_hz: tuple[float, float] = (0.5, 8.0)
    throttle_pulse: float = 150.0
    gyro_noise_deg_s: float = 0.3
    gyro_bias_deg_s: float = 1.5
    rotor_noise_eRPM: float = 10.0
    acc_noise_g: float = 0.02
    disturbance_Nm: float = 0.005

    def __post_init__(self) -> None:
        for k in ("duration_s", "dt"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{k} = {v!r} is invalid: must be a finite number > 0 s")
        for k in ("ground_s", "takeoff_s", "landing_s"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{k} = {v!r} is invalid: must be a finite number >= 0 s")
        if self.ground not in GROUNDS:
            raise InputError(f"ground = {self.ground!r} is invalid: choose one of "
                             f"{', '.join(GROUNDS)}")
        if not 0 < self.hover_throttle <= 1:
            raise InputError(f"hover_throttle = {self.hover_throttle!r} is invalid: must lie "
                             "in (0, 1]")

    @property
    def n_samples(self) -> float:
        """Samples of one log (all phases), as a float so that absurd durations do not
        overflow."""
        k_pre = self.ground_s / self.dt + (self.takeoff_s / self.dt if self.ground == "idle"
                                           else 0.0)
        k_post = (self.landing_s + self.ground_s) / self.dt if self.landing_s > 0 else 0.0
        return float(round(k_pre) + round(self.duration_s / self.dt) + 1 + round(k_post)) \
            if math.isfinite(k_pre + self.duration_s / self.dt + k_post) else math.inf


@dataclass(frozen=True)
class ManoeuvreConfig:
    """Full-stick manoeuvres flown through a rate-mode PID loop
    (:func:`reach.synth_manoeuvres.fly_manoeuvres`).

    Attributes
    ----------
    n : manoeuvres, alternating pitch up (first) and pitch down
    dt : simulation and logging step [s]
    ground_s : time on a stand at hover trim before the flight (gyro bias window) [s]
    free_s : free flight before the first manoeuvre: rate commands of random size (at most
        ``free_stick`` of full deflection, zero mean) held for random 0.05-0.3 s, as a pilot
        flies between manoeuvres; data an identification can use when the manoeuvres are
        held out [s]
    free_stick : largest stick of the free flight, fraction of full deflection
    settle_s : levelled flight before each manoeuvre and after the last [s]
    hold_s : full stick held [s]
    ramp_s : stick travel from centre to full deflection [s] (0 = a step)
    setpoint_deg_s : pitch-rate setpoint at full stick [deg/s]
    kp : proportional gain [eRPM of Uq per rad/s of rate error]
    ki : integral gain [eRPM per rad]
    kd : derivative gain on the measured rate [eRPM per rad/s^2]
    level_gain : the pilot's levelling between manoeuvres, rate per angle [1/s]
    level_stick : largest stick of the levelling, fraction of full deflection
    hover_throttle : throttle channel at hover, in (0, 1]
    gyro_noise_deg_s, gyro_bias_deg_s, rotor_noise_eRPM, disturbance_Nm : as
        :class:`SynthConfig` (the loop sees the noisy gyro)
    disturbance_hz : 0 (default): the disturbance is white, ``disturbance_Nm`` per step; > 0:
        a coloured moment (Ornstein-Uhlenbeck, first order) with bandwidth ``disturbance_hz``
        [Hz] and stationary std ``disturbance_Nm`` [N m], as propwash that the rate loop
        rejects: the closed-loop case in which equation-error OLS is biased (science §10)
    """

    n: int = 10
    dt: float = 0.001
    ground_s: float = 1.0
    free_s: float = 0.0
    free_stick: float = 0.3
    settle_s: float = 2.5
    hold_s: float = 0.3
    ramp_s: float = 0.0
    setpoint_deg_s: float = 2000.0
    kp: float = 500.0
    ki: float = 1000.0
    kd: float = 10.0
    level_gain: float = 4.0
    level_stick: float = 0.1
    hover_throttle: float = 0.4
    gyro_noise_deg_s: float = 0.3
    gyro_bias_deg_s: float = 1.5
    rotor_noise_eRPM: float = 10.0
    disturbance_Nm: float = 0.002
    disturbance_hz: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or not isinstance(self.n, (int, np.integer)) or self.n < 1:
            raise InputError(f"n = {self.n!r} is invalid: need an integer >= 1 manoeuvres")
        for k in ("dt", "settle_s", "hold_s", "setpoint_deg_s"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{k} = {v!r} is invalid: must be a finite number > 0")
        for k in ("ground_s", "free_s", "ramp_s", "kp", "ki", "kd", "level_gain",
                  "gyro_noise_deg_s", "rotor_noise_eRPM", "disturbance_Nm", "disturbance_hz"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{k} = {v!r} is invalid: must be a finite number >= 0")
        if not 0 < self.free_stick < 1:
            raise InputError(f"free_stick = {self.free_stick!r} is invalid: must lie in (0, 1)")
        if not 0 < self.level_stick < 1:
            raise InputError(f"level_stick = {self.level_stick!r} is invalid: must lie in (0, 1)")
        if not 0 < self.hover_throttle <= 1:
            raise InputError(f"hover_throttle = {self.hover_throttle!r} is invalid: must lie "
                             "in (0, 1]")

    @property
    def n_samples(self) -> float:
        """Samples of the log, as a float (no overflow for absurd settings)."""
        k = [v / self.dt for v in (self.ground_s, self.settle_s, self.ramp_s, self.hold_s,
                                   self.free_s)]
        if not all(math.isfinite(v) for v in k):
            return math.inf
        g, st, r, h, f = (round(v) for v in k)
        return float(g + f + self.n * (st + r + h) + st + 1)
