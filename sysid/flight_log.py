"""The flight log in memory: :class:`FlightLog` in SI units and its checks (science §7).

Every reader (:mod:`sysid.csv_log`, :mod:`sysid.blackbox_reader`, dispatched by
:func:`sysid.logs.read_log`) returns a :class:`FlightLog`: time [s], rates [rad/s], and the four
rotor signals of motors 1-4 in the units of the log (eRPM, or motor-command units when the
motor outputs proxy the rotor speeds). Motors are numbered as Betaflight quad-X: 1 rear-right,
2 front-right, 3 rear-left, 4 front-left, so ``Uq = w2 + w4 - w1 - w3``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sysid.errors import LogError
from sysid.models import UQ_SIGNS

__all__ = ["FlightLog", "check_timing", "validate", "INPUTS", "GYRO_RANGE_DEG_S",
           "ROTOR_RANGE", "LOG_RANGES"]

INPUTS: tuple[str, ...] = ("rpm", "motor")

#: plausible sample rates [Hz] and span [s] of a flight log: outside them the time column is
#: in the wrong unit (ms, us) or broken, and resampling would need absurd memory
RATE_RANGE_HZ: tuple[float, float] = (20.0, 100_000.0)
MAX_SPAN_S: float = 6 * 3600.0

#: gyro range [deg/s]: sensors saturate at +-2000 deg/s (4000 is margin); rotor speeds and
#: commands [eRPM or command units]
GYRO_RANGE_DEG_S: tuple[float, float] = (-4000.0, 4000.0)
ROTOR_RANGE: tuple[float, float] = (0.0, 1e6)
#: physical range of the fields of every log, in FlightLog units
_GYRO = tuple(math.radians(v) for v in GYRO_RANGE_DEG_S)
LOG_RANGES: dict[str, tuple[float, float]] = {
    "q": _GYRO, "p": _GYRO, "r": _GYRO, "w": ROTOR_RANGE, "cmd": ROTOR_RANGE,
}


@dataclass(frozen=True)
class FlightLog:
    """One flight log in SI units.

    Parameters
    ----------
    t : array, shape (N,)
        Sample times [s], strictly increasing, starting where the log starts.
    q : array, shape (N,)
        Pitch rate [rad/s], positive nose up.
    w : array, shape (N, 4)
        Rotor speeds of motors 1-4 [eRPM], or motor commands when ``input == "motor"``.
    cmd : array, shape (N, 4), or None
        Commanded rotor speeds (same units as ``w``), if logged separately from ``w``.
    p, r : array, shape (N,), or None
        Roll and yaw rates [rad/s], if logged.
    input : {"rpm", "motor"}
        What ``w`` is: measured rotor speeds or motor commands used as a proxy.
    source : str
        File the log came from.
    meta : dict
        Reader details (format, log index, firmware, limits of the motor outputs, frame counts).
    throttle : array, shape (N,), or None
        Pilot throttle, 0 (idle) to 1 (full), if logged.
    acc : array, shape (N, 3), or None
        Specific force from the accelerometer [g], body axes, if logged.
    armed : array of bool, shape (N,), or None
        Arming state, if logged.
    stick : array, shape (N,), or None
        Pitch stick as a fraction of full deflection, in [-1, 1], positive nose up, if logged.
    roll_stick : array, shape (N,), or None
        Roll stick as a fraction of full deflection, in [-1, 1], positive right side down (the
        sign of ``p``), if logged.
    theta : array, shape (N,), or None
        Pitch attitude [rad], positive nose up, if logged.

    Examples
    --------
    >>> t = np.arange(100) * 0.002
    >>> log = FlightLog(t=t, q=np.zeros(100), w=np.full((100, 4), 1000.0))
    >>> log.n, round(log.rate_hz), float(log.uq[0])
    (100, 500, 0.0)
    """

    t: np.ndarray
    q: np.ndarray
    w: np.ndarray
    cmd: np.ndarray | None = None
    p: np.ndarray | None = None
    r: np.ndarray | None = None
    input: str = "rpm"
    source: str = ""
    meta: dict = field(default_factory=dict, compare=False)
    throttle: np.ndarray | None = None
    acc: np.ndarray | None = None
    armed: np.ndarray | None = None
    stick: np.ndarray | None = None
    theta: np.ndarray | None = None
    roll_stick: np.ndarray | None = None

    def __post_init__(self) -> None:
        validate(self)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def uq(self) -> np.ndarray:
        """``Uq = w2 + w4 - w1 - w3``, shape (N,) (units of ``w``)."""
        return self.w @ UQ_SIGNS

    @property
    def rate_hz(self) -> float:
        """Median sample rate [Hz]."""
        return float(1.0 / np.median(np.diff(self.t)))


def check_timing(t: np.ndarray, source: str = "log") -> None:
    """Refuse sample times that cannot belong to a flight log in seconds.

    Parameters
    ----------
    t : array, shape (N,)
        Strictly increasing times [s].
    source : str
        Name for the message.

    Raises
    ------
    LogError
        Median sample rate outside :data:`RATE_RANGE_HZ` (time in ms or us, say) or a span above
        :data:`MAX_SPAN_S` (a gap of years) -- checked before anything is resampled.
    """
    rate = 1.0 / float(np.median(np.diff(t)))
    lo, hi = RATE_RANGE_HZ
    if not lo <= rate <= hi:
        hint = " (is the time column in milliseconds or microseconds?)" if rate < lo else ""
        raise LogError(f"{source}: median sample rate {rate:.4g} Hz is implausible for a flight "
                       f"log (expected {lo:g} to {hi:g} Hz){hint}; time must be in seconds")
    span = float(t[-1] - t[0])
    if span > MAX_SPAN_S:
        gap = np.diff(t)
        k = int(np.argmax(gap))
        raise LogError(f"{source}: the log spans {span:.4g} s (more than {MAX_SPAN_S:g} s; largest "
                       f"gap {gap[k]:.4g} s at t = {t[k]:.6g} s): time must be in seconds")


def _check_ranges(log: FlightLog, src: str) -> None:
    for name, (lo, hi) in LOG_RANGES.items():
        a = getattr(log, name)
        if a is None:
            continue
        out = (a < lo) | (a > hi)
        if out.any():
            row = int(np.argwhere(out)[0][0])
            deg = name in ("q", "p", "r")
            v = math.degrees(float(np.ravel(a[row])[0])) if deg else float(np.ravel(a[row])[0])
            unit = "deg/s" if deg else "(rotor units)"
            rng = (f"{math.degrees(lo):g} to {math.degrees(hi):g} deg/s" if deg
                   else f"{lo:g} to {hi:g}")
            raise LogError(f"{src}: field {name} = {v:.4g} {unit} at sample {row} is "
                           f"implausible: expected {rng}")


def validate(log: FlightLog) -> None:
    """Check shapes, finiteness and time order of a :class:`FlightLog`; raise :class:`LogError`."""
    src = log.source or "log"
    t = log.t
    if t.ndim != 1 or t.shape[0] < 10:
        raise LogError(f"{src}: needs at least 10 samples, got {t.shape[0] if t.ndim else 0}")
    n = t.shape[0]
    arrays = {"time": t, "q": log.q, "w": log.w, "cmd": log.cmd, "p": log.p, "r": log.r,
              "throttle": log.throttle, "acc": log.acc, "armed": log.armed, "stick": log.stick,
              "roll_stick": log.roll_stick,
              "theta": log.theta}
    shapes = {"time": (n,), "q": (n,), "w": (n, 4), "cmd": (n, 4), "p": (n,), "r": (n,),
              "throttle": (n,), "acc": (n, 3), "armed": (n,), "stick": (n,), "theta": (n,),
              "roll_stick": (n,)}
    for name, a in arrays.items():
        if a is None:
            continue
        if a.shape != shapes[name]:
            raise LogError(f"{src}: field {name} has shape {a.shape}, expected {shapes[name]}")
        bad = ~np.isfinite(a)
        if bad.any():
            row = int(np.argwhere(bad)[0][0])
            raise LogError(f"{src}: field {name} has NaN or infinite values (first at sample "
                           f"{row}, t = {t[row] if np.isfinite(t[row]) else 'nan'} s)")
    _check_ranges(log, src)
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise LogError(f"{src}: time is not strictly increasing at sample {k + 1} "
                       f"({t[k]:.6f} s -> {t[k + 1]:.6f} s)")
    check_timing(t, src)
    if log.input not in INPUTS:
        raise LogError(f"{src}: input = {log.input!r} is invalid: choose one of "
                       f"{', '.join(INPUTS)}")
