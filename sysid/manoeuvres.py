"""Full-stick pitch manoeuvres in a flight log (science §8, thesis Chapter IX).

A manoeuvre is a stretch where the pitch stick is at or beyond ``full_frac`` of its range in one
direction for at least ``min_hold_s``. Its **start** is where the stick began that move: walking
back from the first full-stick sample while the deflection keeps falling, to the first sample
of the rise beyond ``start_frac`` (at most ``max_rise_s`` back). From the start, over
``window_s``, the manoeuvre holds the measured pitch rate ``q(t)`` (bias removed), the pitch
angle ``theta(t) = theta0 + int q dt`` (``theta0`` from the logged attitude when the log has
one, else 0, and the manoeuvre says which) and the rotor signals, on a uniform grid at the
log's median sample rate.

The **steady-state time** is where the rate stopped growing: the first time after the peak of the
smoothed angular acceleration (towards the manoeuvre) at which it falls below ``steady_frac`` of
that peak. Beyond it the rate loop, not the motors' limits, shapes the motion: the thesis excludes
those spans from the comparison with the envelope. The **saturation time** is how long the
differential command ``Uq`` (of the commands when logged, else of the rotor signals) stayed
within ``sat_frac`` of its extreme towards the manoeuvre: the bang input of the envelope.

A manoeuvre that starts at a pitch rate above ``max_start_rate_deg_s`` (or, with a logged
attitude, an angle beyond ``max_start_angle_deg``) is rejected, with the reason, and so is one
whose window runs past the end of the log. A log without a pitch stick channel, or without a
full-stick stretch, gives no manoeuvres and says why (:attr:`Detection.reason`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sysid.errors import InputError
from sysid.flight_log import FlightLog
from sysid.models import UQ_SIGNS
from sysid.preprocess import stationary_bias

#: where each axis's stick comes from, for the messages
STICK_FIELDS: dict[str, str] = {"pitch": "rcCommand[1] or a stick column",
                                "roll": "rcCommand[0] or a roll_stick column"}

__all__ = ["DetectConfig", "Detection", "Manoeuvre", "detect_manoeuvres"]


@dataclass(frozen=True)
class DetectConfig:
    """Thresholds of :func:`detect_manoeuvres`.

    Attributes
    ----------
    full_frac : stick deflection that counts as full, fraction of its range (0.9)
    min_hold_s : shortest full-stick hold [s]
    start_frac : deflection below which the stick has not begun its move
    max_rise_s : longest stick travel looked back from full deflection [s]
    window_s : analysed time after the start [s] (the thesis' largest window, 0.2 s)
    steady_frac : the rate stopped growing when the smoothed acceleration falls below this
        fraction of its peak
    smooth_s : span of the Savitzky-Golay smoothing of the acceleration [s]
    sat_frac : ``Uq`` within this fraction of its extreme counts as saturated
    max_start_rate_deg_s : largest |q| at the start of an accepted manoeuvre [deg/s]
    max_start_angle_deg : largest |theta| at the start, when the attitude is logged [deg]
    bias_window_s : stationary window for the gyro bias [s] after the log start, or None
    """

    full_frac: float = 0.9
    min_hold_s: float = 0.05
    start_frac: float = 0.05
    max_rise_s: float = 0.5
    window_s: float = 0.2
    steady_frac: float = 0.1
    smooth_s: float = 0.011
    sat_frac: float = 0.05
    max_start_rate_deg_s: float = 100.0
    max_start_angle_deg: float = 30.0
    bias_window_s: tuple[float, float] | None = (0.0, 0.25)

    def __post_init__(self) -> None:
        for k in ("full_frac", "start_frac", "steady_frac", "sat_frac"):
            v = getattr(self, k)
            if not (math.isfinite(v) and 0 < v < 1):
                raise InputError(f"{k} = {v!r} is invalid: must lie in (0, 1)")
        if not self.start_frac < self.full_frac:
            raise InputError(f"start_frac = {self.start_frac!r} must be below full_frac = "
                             f"{self.full_frac!r}")
        for k in ("min_hold_s", "max_rise_s", "window_s", "smooth_s", "max_start_rate_deg_s",
                  "max_start_angle_deg"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{k} = {v!r} is invalid: must be a finite number > 0")


@dataclass(frozen=True)
class Manoeuvre:
    """One detected manoeuvre, on a uniform grid from its start.

    Attributes
    ----------
    index : 1-based number in the log
    direction : +1 pitch up, -1 pitch down
    t_start : log time where the stick began its move [s]
    t_full : log time of the first full-stick sample [s]
    hold_s : time held at full stick [s]
    t_steady : time after the start at which the rate stopped growing [s]
    t_saturated : time after the start until which ``Uq`` stayed at its extreme [s]
    t : (n,) times since the start [s]; theta : (n,) [rad]; q : (n,) [rad/s]
    w : (n, 4) rotor signals (units of the log); cmd : (n, 4) commands or None
    theta0_source : ``"attitude"`` (logged) or ``"assumed 0"``
    """

    index: int
    direction: int
    t_start: float
    t_full: float
    hold_s: float
    t_steady: float
    t_saturated: float
    t: np.ndarray
    theta: np.ndarray
    q: np.ndarray
    w: np.ndarray
    cmd: np.ndarray | None
    theta0_source: str

    @property
    def name(self) -> str:
        """``"up"`` or ``"down"``."""
        return "up" if self.direction > 0 else "down"

    @property
    def dt(self) -> float:
        """Grid step [s]."""
        return float(self.t[1] - self.t[0])

    @property
    def initial_state(self) -> tuple[float, float, np.ndarray]:
        """``(theta0 [rad], q0 [rad/s], w0 (4,))`` at the start."""
        return float(self.theta[0]), float(self.q[0]), self.w[0].copy()

    def summary(self) -> dict:
        """JSON-ready description in deg and deg/s."""
        return {"index": self.index, "direction": self.name, "t_start_s": self.t_start,
                "t_full_s": self.t_full, "rise_s": self.t_full - self.t_start,
                "hold_s": self.hold_s, "t_steady_s": self.t_steady,
                "t_saturated_s": self.t_saturated,
                "theta0_deg": math.degrees(self.theta[0]), "theta0_source": self.theta0_source,
                "q0_deg_s": math.degrees(self.q[0]), "w0": self.w[0].tolist(),
                "q_peak_deg_s": math.degrees(float(np.max(self.direction * self.q)))}


@dataclass(frozen=True)
class Detection:
    """What :func:`detect_manoeuvres` found.

    Attributes
    ----------
    manoeuvres : accepted manoeuvres, in log order
    rejected : one dict per full-stick stretch not used, with its time and the reason
    reason : why there are no manoeuvres (None when there are some)
    config : the thresholds used; bias_deg_s : gyro bias removed [deg/s]
    bias_note : where the bias came from (:func:`sysid.preprocess.stationary_bias`)
    """

    manoeuvres: list[Manoeuvre]
    rejected: list[dict] = field(default_factory=list)
    reason: str | None = None
    config: DetectConfig = field(default_factory=DetectConfig)
    bias_deg_s: float = 0.0
    bias_note: str = ""

    def spans(self) -> tuple[tuple[float, float], ...]:
        """Log-time span ``(start, end)`` [s] of each manoeuvre's window, for holding the
        manoeuvres out of an identification (:attr:`sysid.preprocess.PrepConfig.holdout_s`)."""
        return tuple((m.t_start, m.t_start + float(m.t[-1])) for m in self.manoeuvres)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open index runs ``[a, b)`` where ``mask`` is True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def _start_index(s: np.ndarray, t: np.ndarray, k: int, cfg: DetectConfig) -> int:
    """Walk back from full deflection ``s[k]`` (signed towards the manoeuvre) to the move's
    start: the first sample of the rise beyond ``start_frac`` (the first the controller saw)."""
    j = k
    while (j > 0 and s[j - 1] > cfg.start_frac and s[j - 1] <= s[j]
           and t[k] - t[j - 1] <= cfg.max_rise_s):
        j -= 1
    return j


def _steady_time(tg: np.ndarray, qd: np.ndarray, cfg: DetectConfig) -> float:
    """Time after the start where the rate (towards the manoeuvre) stopped growing."""
    from scipy.signal import savgol_filter

    dt = float(tg[1] - tg[0])
    n = max(5, int(round(cfg.smooth_s / dt)) | 1)
    if qd.size <= n:
        return float(tg[-1])
    acc = savgol_filter(qd, n, 2, deriv=1, delta=dt)
    peak = int(np.argmax(acc))
    if acc[peak] <= 0:
        return 0.0
    below = np.flatnonzero(acc[peak:] < cfg.steady_frac * acc[peak])
    return float(tg[peak + below[0]]) if below.size else float(tg[-1])


def _saturated_time(tg: np.ndarray, uq: np.ndarray, cfg: DetectConfig) -> float:
    """End of the first run where ``uq`` (towards the manoeuvre) is within ``sat_frac`` of its
    extreme over the window; 0 if it never gets there from the start's side."""
    top = float(np.max(uq))
    at = uq >= top - cfg.sat_frac * abs(top)
    first = int(np.argmax(at))
    end = np.flatnonzero(~at[first:])
    return float(tg[first + end[0] - 1]) if end.size else float(tg[-1])


def _start_angle(log: FlightLog, t0: float, cfg: DetectConfig) -> tuple[float, str, str | None]:
    """Pitch angle at the start [rad], its source, and the rejection reason (None: accepted)."""
    if log.theta is None:
        return 0.0, "assumed 0", None
    att = float(np.interp(t0, log.t, log.theta))
    theta0 = (att + math.pi) % (2 * math.pi) - math.pi
    if abs(theta0) > math.radians(cfg.max_start_angle_deg):
        return theta0, "attitude", (f"starts at {math.degrees(theta0):.0f} deg, beyond "
                                    f"{cfg.max_start_angle_deg:g} deg")
    return theta0, "attitude", None


def _candidate(log: FlightLog, q: np.ndarray, direction: int, a: int, hold: float,
               cfg: DetectConfig) -> Manoeuvre | dict:
    """The manoeuvre of a full-stick stretch starting at sample ``a``, or its rejection
    (a dict with ``reason``). ``q`` is the bias-corrected pitch rate [rad/s], shape (N,)."""
    from scipy.integrate import cumulative_trapezoid

    t, dt = log.t, 1.0 / log.rate_hz
    s = direction * log.stick
    j = _start_index(s, t, a, cfg)
    where = {"t_full_s": float(t[a]), "direction": "up" if direction > 0 else "down",
             "hold_s": hold}
    if t[j] + cfg.window_s + dt > t[-1]:
        return {**where, "reason": "the log ends within the window"}
    # the grid covers the whole window (the log's step rarely divides it)
    rel = np.arange(int(math.ceil(cfg.window_s / dt - 1e-9)) + 1) * dt
    tg = t[j] + rel
    qg = np.interp(tg, t, q)
    if abs(qg[0]) > math.radians(cfg.max_start_rate_deg_s):
        return {**where, "reason": f"starts at {math.degrees(qg[0]):.0f} deg/s, above "
                f"{cfg.max_start_rate_deg_s:g} deg/s"}
    theta0, source, why = _start_angle(log, tg[0], cfg)
    if why is not None:
        return {**where, "reason": why}
    wg = np.column_stack([np.interp(tg, t, log.w[:, i]) for i in range(4)])
    cg = (None if log.cmd is None else
          np.column_stack([np.interp(tg, t, log.cmd[:, i]) for i in range(4)]))
    uq = direction * ((wg if cg is None else cg) @ UQ_SIGNS)
    return Manoeuvre(0, direction, float(t[j]), float(t[a]), hold,
                     _steady_time(rel, direction * qg, cfg), _saturated_time(rel, uq, cfg), rel,
                     theta0 + cumulative_trapezoid(qg, rel, initial=0.0), qg, wg, cg, source)


def detect_manoeuvres(log: FlightLog, config: DetectConfig | None = None) -> Detection:
    """Find the full-stick pitch manoeuvres of a log (module docstring).

    Parameters
    ----------
    log : FlightLog
        Needs the pitch stick (``log.stick``: Betaflight ``rcCommand[1]`` or a CSV ``stick``
        column).
    config : DetectConfig, optional

    Returns
    -------
    Detection
        With no manoeuvres, ``reason`` says why (no stick channel, the stick never reached
        full deflection for long enough, or every candidate rejected).

    Examples
    --------
    >>> t = np.arange(2000) * 0.001
    >>> stick = np.where((t > 1.0) & (t < 1.3), 1.0, 0.0)
    >>> q = np.where(t > 1.0, np.minimum(t - 1.0, 0.15) * 100.0, 0.0)
    >>> log = FlightLog(t=t, q=q, w=np.full((2000, 4), 1000.0), stick=stick)
    >>> d = detect_manoeuvres(log)
    >>> len(d.manoeuvres), d.manoeuvres[0].name, round(d.manoeuvres[0].t_steady, 2)
    (1, 'up', 0.15)
    """
    cfg = config or DetectConfig()
    if log.stick is None:
        axis = log.meta.get("axis", "pitch")
        return Detection([], [], f"{log.source or 'log'} has no {axis} stick channel "
                         f"({STICK_FIELDS[axis]}): no manoeuvres to detect", cfg)
    t = log.t
    bias, bias_note = 0.0, "no gyro bias removed (the log is shorter than the bias window)"
    if cfg.bias_window_s is not None and t[-1] - t[0] >= cfg.bias_window_s[1]:
        bias, bias_note = stationary_bias(t, log.q, cfg.bias_window_s)
    q = log.q - bias
    found, rejected = [], []
    n_full = 0
    for direction in (1, -1):
        for a, b in _runs(direction * log.stick >= cfg.full_frac):
            hold = float(t[b - 1] - t[a]) + 1.0 / log.rate_hz
            if hold < cfg.min_hold_s:
                continue
            n_full += 1
            got = _candidate(log, q, direction, a, hold, cfg)
            (found if isinstance(got, Manoeuvre) else rejected).append(got)
    found.sort(key=lambda m: m.t_start)
    found = [Manoeuvre(i + 1, *(getattr(m, f) for f in Manoeuvre.__dataclass_fields__
                                if f != "index")) for i, m in enumerate(found)]
    reason = None
    if not found:
        reason = (f"the {log.meta.get('axis', 'pitch')} stick never reached "
                  f"{100 * cfg.full_frac:g} % of its range for "
                  f"{cfg.min_hold_s:g} s" if n_full == 0 else
                  f"all {n_full} full-stick stretches were rejected ("
                  + "; ".join(sorted({r['reason'] for r in rejected})) + ")")
    return Detection(found, rejected, reason, cfg, math.degrees(bias), bias_note)
