"""Flight-log readers: the workbench CSV schema and Betaflight blackbox files (science §7).

Every reader returns a :class:`FlightLog` in SI units (time [s], rates [rad/s]) with the four
rotor signals of motors 1-4 in the units of the log (eRPM, or motor-command units when the
motor outputs proxy the rotor speeds). Motors are numbered as Betaflight quad-X: 1 rear-right,
2 front-right, 3 rear-left, 4 front-left, so ``Uq = w2 + w4 - w1 - w3``.

CSV schema (one header line, comma separated, ``#`` comment lines allowed before it; the file
must end with a line end, so a file cut inside its last number is refused):

=========== ======== ==========================================================
column      unit     meaning
=========== ======== ==========================================================
time        s        sample time, strictly increasing
q           deg/s    pitch rate, positive nose up
p, r        deg/s    optional roll and yaw rates (body axes, x fwd, z down)
w1 .. w4    eRPM     rotor speeds of motors 1-4
cmd1 .. 4   eRPM     optional commanded rotor speeds (needed for the actuator fit)
throttle    1        optional pilot throttle, 0 (idle) to 1 (full)
ax, ay, az  g        optional specific force (accelerometer), body axes
armed       0/1      optional arming state
stick       1        optional pitch stick, fraction of full deflection in [-1, 1],
                     positive nose up (manoeuvre detection)
theta       deg      optional pitch attitude, positive nose up (manoeuvre start angle)
=========== ======== ==========================================================

Blackbox: ``time`` [us], ``gyroADC[0..2]`` [deg/s], ``motor[0..3]`` (commands), and when present
``eRPM[0..3]``, ``rcCommand[3]`` (throttle, 1000-2000), ``rcCommand[1]`` (pitch stick, -500 to
500, positive nose *down*: ``stick = -rcCommand[1] / 500``), ``accSmooth[0..2]`` (``acc_1G`` per g)
and ``flightModeFlags`` (bit 0 = the arm switch). Betaflight's gyro pitch axis is positive
nose *down* (its PID output raises the rear motors for a positive pitch rate error), so
``q = -gyroADC[1]``; roll ``p = gyroADC[0]`` and yaw ``r = -gyroADC[2]`` follow Betaflight's
mixer convention (yaw reversed).

Rotor speeds come from the ``eRPM[0..3]`` fields when logged, else from ``debug[0..3]`` when the
header's ``debug_mode`` is one that carries them (:func:`debug_rpm`), else the motor commands
proxy them; ``meta["rotor_source"]`` says which, ``meta["notes"]`` why debug fields were ignored.
Betaflight logs ``eRPM[]`` in counts of 100 electrical rpm; the reader keeps that logged unit
("eRPM" in this package) and converts RPM debug values to it.

Decoding repairs and drops (counted in ``meta["frames"]``, never fatal on their own):
orangebox 0.4.0 decodes an unsigned I-frame field that holds a negative difference to its
predictor (``rcCommand[3]`` below ``minthrottle``) as ``2**32 + x``; such values are mapped back
to ``x``. Frames with a value outside its field's physical range (:data:`FIELD_RANGES`) or whose
time does not increase are dropped.
"""

from __future__ import annotations

import logging
import math
import re
import struct
import warnings
from dataclasses import dataclass, field
from operator import itemgetter
from pathlib import Path

import numpy as np
from orangebox.errors import InvalidHeaderException

from sysid.errors import LogError, WorkbenchWarning
from sysid.files import regular_input
from sysid.models import UQ_SIGNS

__all__ = ["FlightLog", "TruncatedLogWarning", "read_log", "read_csv", "read_blackbox",
           "check_timing", "debug_rpm", "debug_mode_name", "firmware_version"]

INPUTS: tuple[str, ...] = ("rpm", "motor")
FORMATS: tuple[str, ...] = ("csv", "blackbox")
BLACKBOX_SUFFIXES: tuple[str, ...] = (".bbl", ".bfl", ".txt")
CSV_REQUIRED: tuple[str, ...] = ("time", "q", "w1", "w2", "w3", "w4")
CSV_OPTIONAL: tuple[str, ...] = ("p", "r", "cmd1", "cmd2", "cmd3", "cmd4", "throttle", "ax",
                                 "ay", "az", "armed", "stick", "theta")

#: plausible sample rates [Hz] and span [s] of a flight log: outside them the time column is
#: in the wrong unit (ms, us) or broken, and resampling would need absurd memory
RATE_RANGE_HZ: tuple[float, float] = (20.0, 100_000.0)
MAX_SPAN_S: float = 6 * 3600.0

#: physical range of each decoded blackbox field (after the 32-bit wrap correction); a frame
#: with a value outside is corrupt. gyro: sensors saturate at +-2000 deg/s (4000 is margin);
#: motor and throttle: outputs are 0-2047 (DShot) or 1000-2000 us; acc: +-16 g at acc_1G 4096.
FIELD_RANGES: dict[str, tuple[float, float]] = {
    "gyroADC": (-4000.0, 4000.0),
    "motor": (0.0, 2100.0),
    "eRPM": (0.0, 1e6),
    "rcCommand[3]": (0.0, 2100.0),
    "rcCommand[1]": (-500.0, 500.0),
    "accSmooth": (-70000.0, 70000.0),
    # read only when they carry rotor speeds (int16 in the log): negative is invalid telemetry
    "debug": (0.0, 32767.0),
}
WRAP = 2 ** 32

#: Betaflight's debug mode names, all versions together (as ``debugModeNames`` in
#: ``build/debug.c`` grew); :func:`debug_mode_name` removes and renames entries by version
_DEBUG_NAMES: tuple[str, ...] = (
    "NONE", "CYCLETIME", "BATTERY", "GYRO", "ACCELEROMETER", "MIXER", "AIRMODE", "PIDLOOP",
    "NOTCH", "RC_INTERPOLATION", "VELOCITY", "DTERM_FILTER", "ANGLERATE", "ESC_SENSOR",
    "SCHEDULER", "STACK", "ESC_SENSOR_RPM", "ESC_SENSOR_TMP", "ALTITUDE", "FFT", "FFT_TIME",
    "FFT_FREQ", "RX_FRSKY_SPI", "GYRO_RAW", "DUAL_GYRO", "DUAL_GYRO_RAW", "DUAL_GYRO_COMBINED",
    "DUAL_GYRO_DIFF", "MAX7456_SIGNAL", "MAX7456_SPICLOCK", "SBUS", "FPORT", "RANGEFINDER",
    "RANGEFINDER_QUALITY", "LIDAR_TF", "ADC_INTERNAL", "RUNAWAY_TAKEOFF", "SDIO",
    "CURRENT_SENSOR", "USB", "SMARTAUDIO", "RTH", "ITERM_RELAX", "ACRO_TRAINER", "RC_SMOOTHING",
    "RX_SIGNAL_LOSS", "RC_SMOOTHING_RATE", "ANTI_GRAVITY", "DYN_LPF", "RX_SPECTRUM_SPI",
    "DSHOT_RPM_TELEMETRY", "RPM_FILTER", "D_MIN", "AC_CORRECTION", "AC_ERROR",
    "DUAL_GYRO_SCALED", "DSHOT_RPM_ERRORS", "CRSF_LINK_STATISTICS_UPLINK",
    "CRSF_LINK_STATISTICS_PWR", "CRSF_LINK_STATISTICS_DOWN", "BARO", "GPS_RESCUE_THROTTLE_PID",
    "DYN_IDLE", "FF_LIMIT", "FF_INTERPOLATED", "BLACKBOX_OUTPUT", "GYRO_SAMPLE", "RX_TIMING",
    "D_LPF", "VTX_TRAMP", "GHST", "GHST_MSP", "SCHEDULER_DETERMINISM", "TIMING_ACCURACY",
    "RX_EXPRESSLRS_SPI", "RX_EXPRESSLRS_PHASELOCK", "RX_STATE_TIME", "GPS_RESCUE_VELOCITY",
    "GPS_RESCUE_HEADING", "GPS_RESCUE_TRACKING", "GPS_CONNECTION", "ATTITUDE", "VTX_MSP",
    "GPS_DOP", "FAILSAFE", "GYRO_CALIBRATION", "ANGLE_MODE", "ANGLE_TARGET", "CURRENT_ANGLE",
    "DSHOT_TELEMETRY_COUNTS", "RPM_LIMIT", "RC_STATS", "MAG_CALIB", "MAG_TASK_RATE",
    "EZLANDING",
)
#: (first version, edit) of the name list: ("-", name) removes it, (old, new) renames it,
#: ("+", name, before) inserts name before another ("" appends it)
_DEBUG_EDITS: tuple[tuple[tuple[int, ...], tuple[str, ...]], ...] = (
    ((3, 3), ("-", "MIXER")), ((3, 3), ("-", "AIRMODE")), ((3, 3), ("-", "VELOCITY")),
    ((3, 3), ("-", "DTERM_FILTER")), ((3, 4), ("GYRO", "GYRO_FILTERED")),
    ((3, 4), ("NOTCH", "GYRO_SCALED")), ((4, 0), ("+", "RX_SFHSS_SPI", "GYRO_RAW")),
    ((4, 1), ("-", "DUAL_GYRO")), ((4, 1), ("-", "DUAL_GYRO_COMBINED")),
    ((4, 3), ("FF_INTERPOLATED", "FEEDFORWARD")), ((4, 3), ("FF_LIMIT", "FEEDFORWARD_LIMIT")),
    ((2025, 12), ("D_MIN", "D_MAX")), ((2025, 12), ("-", "GYRO_SCALED")),
    ((2025, 12), ("+", "OPTICALFLOW", "LIDAR_TF")),
    ((2025, 12), ("GPS_RESCUE_THROTTLE_PID", "AUTOPILOT_ALTITUDE")),
    *(((2025, 12), ("+", n, "")) for n in ("TPA", "S_TERM", "SPA", "TASK", "GIMBAL",
                                            "WING_SETPOINT", "AUTOPILOT_POSITION", "CHIRP",
                                            "FLASH_TEST_PRBS", "MAVLINK_TELEMETRY")),
)
#: (version, last name): firmware older than version knows no mode after that name (3.x ends
#: at RC_SMOOTHING_RATE; the RPM modes came with bidirectional DShot in 4.1)
_DEBUG_LAST: tuple[tuple[tuple[int, ...], str], ...] = (((4, 0), "RC_SMOOTHING_RATE"),
                                                       ((4, 1), "RX_SPECTRUM_SPI"))
#: debug modes whose debug[0..3] are the speeds of motors 1-4, with the factor to the logged
#: eRPM unit (100 eRPM per count). DSHOT_RPM_TELEMETRY: the decoded bidirectional-DShot value,
#: already in that unit (dshot.c: 60e6 / 100 / period). RPM_FILTER: the rotation frequency of
#: each motor [Hz] after the RPM filter's PT1 low-pass, rounded to 1 Hz; eRPM = Hz * 60 *
#: poles / 2, so the factor is 60 * poles / 2 / 100 (needs the ``motor_poles`` header).
RPM_DEBUG_MODES: dict[str, str] = {
    "DSHOT_RPM_TELEMETRY": "decoded bidirectional-DShot telemetry, 100 eRPM per count",
    "RPM_FILTER": "motor rotation frequency [Hz] after the RPM filter's low-pass",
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


class TruncatedLogWarning(WorkbenchWarning):
    """A blackbox log stopped decoding before its end (cut or corrupt); the frames before
    the failure are used and ``meta["frames"]["stopped_at"]`` says why."""


#: what the blackbox decoder raises on a cut frame or garbage bytes (measured on 400 cut and
#: bit-flipped copies of the real logs); anything else is a bug and keeps its traceback
_DECODE_ERRORS = (TypeError, ValueError, IndexError, KeyError, EOFError, ArithmeticError,
                  struct.error, InvalidHeaderException)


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


#: physical range of the fields of every log, in FlightLog units: the blackbox reader's gyro and
#: eRPM ranges (FIELD_RANGES) for the rates and the rotor speeds and commands
_GYRO = tuple(math.radians(v) for v in FIELD_RANGES["gyroADC"])
LOG_RANGES: dict[str, tuple[float, float]] = {
    "q": _GYRO, "p": _GYRO, "r": _GYRO, "w": FIELD_RANGES["eRPM"], "cmd": FIELD_RANGES["eRPM"],
}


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
              "theta": log.theta}
    shapes = {"time": (n,), "q": (n,), "w": (n, 4), "cmd": (n, 4), "p": (n,), "r": (n,),
              "throttle": (n,), "acc": (n, 3), "armed": (n,), "stick": (n,), "theta": (n,)}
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


# --- Betaflight debug modes ---------------------------------------------------------------
def firmware_version(revision: str) -> tuple[int, ...] | None:
    """Betaflight version from the ``Firmware revision`` header, None for other firmware.

    >>> firmware_version("Betaflight 4.3.1 (8d4f005e9) STM32F7X2"), firmware_version("INAV 7.1")
    ((4, 3, 1), None)
    """
    m = re.match(r"\s*Betaflight\s+(\d+)\.(\d+)(?:\.(\d+))?", revision or "")
    return None if m is None else tuple(int(g or 0) for g in m.groups())


def debug_mode_name(mode: int, version: tuple[int, ...]) -> str | None:
    """Name of Betaflight debug mode number ``mode`` in firmware ``version`` (None if unknown).

    The numbers shift between versions (modes were removed and inserted), so the same number
    means different things: ESC_SENSOR_RPM is 16 before 3.3 and 12 from 3.3 on; RPM_FILTER is
    46 from 4.1 on and does not exist in 3.x.

    >>> debug_mode_name(45, (4, 3, 1)), debug_mode_name(46, (4, 1, 0)), debug_mode_name(12, (3, 4))
    ('DSHOT_RPM_TELEMETRY', 'RPM_FILTER', 'ESC_SENSOR_RPM')
    """
    names = list(_DEBUG_NAMES)
    for since, edit in _DEBUG_EDITS:
        if version < since:
            continue
        if edit[0] == "-":
            names.remove(edit[1])
        elif edit[0] == "+":
            names.insert(names.index(edit[2]) if edit[2] else len(names), edit[1])
        else:
            names[names.index(edit[0])] = edit[1]
    for before, last in _DEBUG_LAST:
        if version < before and last in names:
            del names[names.index(last) + 1:]
    return names[mode] if 0 <= mode < len(names) else None


def debug_rpm(headers: dict, names: list[str]) -> tuple[float | None, str]:
    """Whether ``debug[0..3]`` of a blackbox log carry the rotor speeds, and in what unit.

    Parameters
    ----------
    headers : dict
        Parsed ``H`` lines (``Firmware revision``, ``debug_mode``, ``motor_poles``).
    names : list of str
        Main-frame field names.

    Returns
    -------
    scale : float or None
        Factor from the debug value to the logged eRPM unit (100 eRPM per count,
        :data:`RPM_DEBUG_MODES`), or None when the debug fields are not rotor speeds.
    description : str
        The mode, its number and unit, or why the fields are not rotor speeds.

    Examples
    --------
    >>> hd = {"Firmware revision": "Betaflight 4.2.9", "debug_mode": 46, "motor_poles": 14}
    >>> scale, what = debug_rpm(hd, [f"debug[{i}]" for i in range(4)])
    >>> scale, what[:26]
    (4.2, 'debug mode 46 (RPM_FILTER)')
    """
    if _field_block(names, "debug", 4) is None:
        return None, "no debug[0..3] fields"
    mode = headers.get("debug_mode")
    if not isinstance(mode, int):
        return None, "debug[0..3] logged, but no numeric debug_mode header"
    revision = str(headers.get("Firmware revision", ""))
    version = firmware_version(revision)
    if version is None:
        return None, (f"debug[0..3] logged in debug mode {mode} of firmware {revision!r}, which "
                      "is not Betaflight: the mode's meaning is unknown")
    name = debug_mode_name(mode, version)
    what = f"debug mode {mode} ({name or 'unknown in Betaflight ' + '.'.join(map(str, version))})"
    if name not in RPM_DEBUG_MODES:
        why = (" (serial ESC telemetry, polled one motor at a time by a 100 Hz task: too slow "
               "for the rotor dynamics)" if name == "ESC_SENSOR_RPM" else "")
        return None, f"debug[0..3] hold {what}, not rotor speeds{why}"
    if name == "DSHOT_RPM_TELEMETRY":
        return 1.0, f"{what}: {RPM_DEBUG_MODES[name]}"
    poles = headers.get("motor_poles")
    if not (isinstance(poles, int) and poles >= 2):
        return None, f"debug[0..3] hold {what}, but the motor_poles header is missing"
    scale = 60.0 * poles / 2.0 / 100.0
    return scale, (f"{what}: {RPM_DEBUG_MODES[name]}, x {scale:g} (60 s/min x {poles} poles / 2"
                   " / 100)")


# --- CSV ----------------------------------------------------------------------------------
def read_csv(path: str | Path) -> FlightLog:
    """Read a log in the workbench CSV schema (module docstring).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    FlightLog
        Rates converted from deg/s to rad/s; ``input = "rpm"``.

    Raises
    ------
    LogError
        Unreadable file, missing columns, rows with a wrong number of fields or no final line
        end (a truncated file), non-numeric values, NaNs, time that does not increase, or a time
        column that is not in seconds (:func:`check_timing`).
    """
    path = Path(path)
    try:
        text = regular_input(path, "log file").read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise LogError(f"cannot read log {path}: {getattr(exc, 'strerror', None) or exc}"
                       ) from None
    except ValueError as exc:
        raise LogError(str(exc)) from None
    lines = text.splitlines()
    header_i = next((i for i, ln in enumerate(lines)
                     if ln.strip() and not ln.lstrip().startswith("#")), None)
    if header_i is None:
        raise LogError(f"{path}: empty CSV log (no header line)")
    cols = [c.strip() for c in lines[header_i].split(",")]
    missing = [c for c in CSV_REQUIRED if c not in cols]
    if missing:
        raise LogError(f"{path}: missing column(s) {', '.join(missing)} (required: "
                       f"{', '.join(CSV_REQUIRED)}; optional: {', '.join(CSV_OPTIONAL)})")
    if len(set(cols)) != len(cols):
        raise LogError(f"{path}: duplicate column names in the header")
    ncol = len(cols)
    body = [ln for ln in lines[header_i + 1:] if ln.strip() and not ln.lstrip().startswith("#")]
    if not body:
        raise LogError(f"{path}: no data rows")
    if not text.endswith(("\n", "\r")):
        raise LogError(f"{path}: the last data row has no line end (truncated file?)")
    counts = np.fromiter((ln.count(",") + 1 for ln in body), dtype=np.int64, count=len(body))
    wrong = np.flatnonzero(counts != ncol)
    if wrong.size:
        k = int(wrong[0])
        what = "truncated file?" if k == len(body) - 1 else "malformed row"
        raise LogError(f"{path}: data row {k + 1} has {counts[k]} fields, header has {ncol} "
                       f"({what})")
    try:
        data = np.array([ln.split(",") for ln in body], dtype=float)
    except ValueError as exc:
        raise LogError(f"{path}: non-numeric value in the data ({exc})") from None
    c = {name: data[:, i] for i, name in enumerate(cols)}
    deg = math.pi / 180.0

    def block(names):
        return np.stack([c[k] for k in names], axis=1) if all(k in c for k in names) else None

    armed = c.get("armed")
    return FlightLog(
        t=c["time"].copy(),
        q=c["q"] * deg,
        w=block([f"w{i}" for i in range(1, 5)]),
        cmd=block([f"cmd{i}" for i in range(1, 5)]),
        p=c["p"] * deg if "p" in c else None,
        r=c["r"] * deg if "r" in c else None,
        input="rpm",
        source=str(path),
        meta={"format": "csv", "columns": cols, "rotor_source": "CSV columns w1..w4",
              "notes": []},
        throttle=c.get("throttle"),
        acc=block(["ax", "ay", "az"]),
        armed=None if armed is None else armed > 0.5,
        stick=c.get("stick"),
        theta=c["theta"] * deg if "theta" in c else None,
    )


# --- Betaflight blackbox ------------------------------------------------------------------
def _field_block(names: list[str], base: str, count: int) -> list[str] | None:
    want = [f"{base}[{i}]" for i in range(count)]
    return want if all(w in names for w in want) else None


def _range_of(name: str) -> tuple[float, float]:
    return FIELD_RANGES.get(name) or FIELD_RANGES[name.split("[")[0]]


def _clean_frames(data: np.ndarray, wanted: list[str]) -> tuple[np.ndarray, dict]:
    """Wrap correction, then drop frames out of range or with non-increasing time.

    ``data`` has the columns ``wanted`` (``time`` first; NaN where a slow field was not yet
    logged). Returns the kept rows and the counts.
    """
    counts: dict = {"decoded": int(data.shape[0]), "wrap_corrected": {}, "dropped": {}}
    bad = np.zeros(data.shape[0], dtype=bool)
    for j, name in enumerate(wanted):
        if name in ("time", "flightModeFlags"):
            continue
        col = data[:, j]
        wrapped = col >= WRAP // 2
        if wrapped.any():
            col[wrapped] -= WRAP
            counts["wrap_corrected"][name] = int(wrapped.sum())
        lo, hi = _range_of(name)
        out = ~((col >= lo) & (col <= hi))
        if out.any():
            counts["dropped"][f"{name} out of [{lo:g}, {hi:g}]"] = int((out & ~bad).sum())
            bad |= out
    keep = np.flatnonzero(~bad)
    t = data[keep, 0]
    # time must increase: keep a frame only if it is later than every kept frame before it
    later = np.concatenate([[True], t[1:] > np.maximum.accumulate(t)[:-1]])
    if not later.all():
        counts["dropped"]["time not increasing"] = int((~later).sum())
    keep = keep[later]
    counts["kept"] = int(keep.size)
    return data[keep], counts


def _rotor_speeds(input: str | None, erpm: list[str] | None, debug_scale: float | None,
                  debug_what: str) -> tuple[list[str] | None, str, list[str]]:
    """The fields that hold the rotor speeds (eRPM, else RPM debug fields, else None), the
    sentence that says so for ``meta["rotor_source"]``, and notes on debug fields not used."""
    debug = [f"debug[{i}]" for i in range(4)]
    has_debug = not debug_what.startswith("no debug")
    if erpm is not None:
        notes = ([f"debug[0..3] not used ({debug_what}): the eRPM[0..3] fields are"]
                 if has_debug else [])
        return erpm, "eRPM[0..3] fields (bidirectional-DShot telemetry)", notes
    if debug_scale is not None:
        if input == "motor":
            return None, "", [f"debug[0..3] not used ({debug_what}): input motor was asked for"]
        return debug, f"debug[0..3] fields, {debug_what}", []
    return None, "", [f"debug[0..3] not used: {debug_what}"] if has_debug else []


def read_blackbox(path: str | Path, input: str | None = None, log_index: int = 1) -> FlightLog:
    """Read one log of a Betaflight blackbox file (.bbl/.bfl) with orangebox 0.4.0.

    Parameters
    ----------
    path : str or Path
    input : {"rpm", "motor"} or None
        ``"rpm"``: rotor speeds from the ``eRPM[0..3]`` telemetry fields, or from ``debug[0..3]``
        when the debug mode carries them (:func:`debug_rpm`; commands from ``motor[0..3]``);
        ``"motor"``: the motor commands ``motor[0..3]`` proxy the rotor speeds (no separate
        commands). ``None`` picks ``"rpm"`` when rotor speeds are logged, else ``"motor"``.
    log_index : int
        1-based index of the log within the file.

    Returns
    -------
    FlightLog
        ``t`` from ``time`` [us -> s], rates from ``gyroADC`` [deg/s -> rad/s] with the sign
        convention of the module docstring; ``throttle`` from ``rcCommand[3]`` mapped from
        1000-2000 to 0-1, ``acc`` from ``accSmooth`` [g], ``armed`` from ``flightModeFlags`` bit 0
        (each when logged). ``meta["frames"]`` counts decoded, wrap-corrected, dropped (by
        reason) and kept frames; ``meta["rotor_source"]`` says where ``w`` came from,
        ``meta["debug_mode"]`` is the header's number and ``meta["notes"]`` lists debug fields
        that were logged but not used, and why.

    Raises
    ------
    LogError
        Unreadable or corrupt file, a bad ``log_index``, fewer than 10 usable frames, missing
        gyro or motor fields.
    """
    from orangebox import Parser
    from orangebox.reader import Reader

    path = Path(path)
    src = str(path)
    if input is not None and input not in INPUTS:
        raise LogError(f"input = {input!r} is invalid: choose one of {', '.join(INPUTS)}")
    try:
        regular_input(path, "log file")
    except ValueError as exc:
        raise LogError(str(exc)) from None
    logging.getLogger("orangebox").setLevel(logging.CRITICAL)
    try:
        reader = Reader(src)
        count = int(reader.log_count)
        if count < 1:
            raise LogError(f"{src}: no blackbox log found (not a blackbox file?)")
        if not 1 <= log_index <= count:
            raise LogError(f"{src}: log index {log_index} is out of range: the file has {count} "
                           f"log(s), use 1..{count}")
        reader.set_log_index(log_index)
        parser = Parser(reader)
        names = parser.field_names
        headers = parser.headers
    except LogError:
        raise
    except OSError as exc:
        raise LogError(f"cannot read log {src}: {exc.strerror or exc}") from None
    except _DECODE_ERRORS as exc:
        raise LogError(f"{src}: corrupt blackbox header ({type(exc).__name__}: {exc})") from None

    gyro = _field_block(names, "gyroADC", 3)
    motor = _field_block(names, "motor", 4)
    erpm = _field_block(names, "eRPM", 4)
    debug_scale, debug_what = debug_rpm(headers, names)
    acc = _field_block(names, "accSmooth", 3)
    thr = ["rcCommand[3]"] if "rcCommand[3]" in names else []
    pitch_stick = ["rcCommand[1]"] if "rcCommand[1]" in names else []
    flags = ["flightModeFlags"] if "flightModeFlags" in names else []
    if "time" not in names:
        raise LogError(f"{src}: log {log_index} has no 'time' field")
    if gyro is None:
        raise LogError(f"{src}: log {log_index} has no gyro fields gyroADC[0..2]")
    speeds, rotor_source, notes = _rotor_speeds(input, erpm, debug_scale, debug_what)
    if input is None:
        input = "rpm" if speeds is not None else "motor"
    if input == "rpm" and speeds is None:
        raise LogError(f"{src}: log {log_index} has no eRPM telemetry (eRPM[0..3]) and no rotor "
                       f"speeds in debug fields ({debug_what}); use --input motor to proxy "
                       "rotor speeds by the motor commands")
    if motor is None and (input == "motor" or speeds is None):
        raise LogError(f"{src}: log {log_index} has no motor fields motor[0..3]")
    if input == "motor":
        rotor_source = "none: the motor commands motor[0..3] proxy the rotor speeds"
    wanted = (["time", *gyro] + (speeds if input == "rpm" else []) + (motor or []) + thr
              + pitch_stick + (acc or []) + flags)
    index = {n: i for i, n in enumerate(names)}
    cols = [index[n] for n in wanted]
    rows: list = []
    error = None
    pick = itemgetter(*cols)
    try:
        for fr in parser.frames():
            rows.append(pick(fr.data))
    except _DECODE_ERRORS as exc:  # the decoder's ways to fail on a cut frame or garbage bytes
        error = f"{type(exc).__name__}: {exc}"
        warnings.warn(f"{src}: decoding stopped after {len(rows)} frames ({error}); the rest "
                      "of the log is not used", TruncatedLogWarning, stacklevel=2)
    if len(rows) < 10:
        why = f" ({error})" if error else ""
        raise LogError(f"{src}: log {log_index} has only {len(rows)} decodable frames "
                       f"(truncated or corrupt file){why}")
    n_fast = len(wanted) - len(flags)
    try:
        data = np.array([r[:n_fast] for r in rows], dtype=float)
        if flags:   # slow fields are '' until the first slow frame
            slow = np.array([np.nan if r[-1] == "" else r[-1] for r in rows], dtype=float)
            data = np.column_stack([data, slow])
    except (TypeError, ValueError):
        raise LogError(f"{src}: non-numeric values in frame data (corrupt file)") from None
    data, frames = _clean_frames(data, wanted)
    if error is not None:
        frames["stopped_at"] = error
    if data.shape[0] < 10:
        raise LogError(f"{src}: log {log_index} has only {data.shape[0]} usable frames after "
                       f"dropping corrupt ones ({frames['dropped']})")
    col = {n: data[:, j] for j, n in enumerate(wanted)}
    t_us = col["time"]
    deg = math.pi / 180.0
    g = np.stack([col[n] for n in gyro], axis=1) * deg
    mot = np.stack([col[n] for n in motor], axis=1) if motor else None
    if input == "rpm":
        scale = 1.0 if speeds is erpm else debug_scale
        w, cmd = scale * np.stack([col[n] for n in speeds], axis=1), mot
    else:
        w, cmd = mot, None
    throttle = None
    if thr:
        throttle = np.clip((col["rcCommand[3]"] - 1000.0) / 1000.0, 0.0, 1.0)
    stick = -col["rcCommand[1]"] / 500.0 if pitch_stick else None
    acc_g = None
    if acc:
        one_g = float(headers.get("acc_1G", 0) or 0)
        if one_g > 0:
            acc_g = np.stack([col[n] for n in acc], axis=1) / one_g
    armed = None
    if flags:
        f = col["flightModeFlags"]
        if np.isfinite(f).any():
            # before the first slow frame: the first logged state
            first = f[np.flatnonzero(np.isfinite(f))[0]]
            f = np.where(np.isfinite(f), f, first).astype(np.int64)
            armed = (f & 1) == 1
    mo = headers.get("motorOutput")
    meta = {
        "format": "blackbox",
        "log_index": log_index,
        "log_count": count,
        "firmware": headers.get("Firmware revision", ""),
        "craft": headers.get("Craft name", ""),
        "motor_output": mo if isinstance(mo, list) else None,
        "frames": frames,
        "t0_us": float(t_us[0]),
        "rotor_source": rotor_source,
        "debug_mode": headers.get("debug_mode"),
        "notes": notes,
    }
    return FlightLog(t=(t_us - t_us[0]) * 1e-6, q=-g[:, 1], w=w, cmd=cmd, p=g[:, 0],
                     r=-g[:, 2], input=input, source=src, meta=meta, throttle=throttle,
                     acc=acc_g, armed=armed, stick=stick)


# --- dispatch -----------------------------------------------------------------------------
def detect_format(path: str | Path) -> str:
    """``"csv"`` or ``"blackbox"`` from the file extension (.csv; .bbl/.bfl/.txt)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        return "csv"
    if suffix in BLACKBOX_SUFFIXES:
        return "blackbox"
    raise LogError(f"cannot tell the format of {path} from its extension {suffix or '(none)'!r}:"
                   " use --format csv|blackbox")


def read_log(path: str | Path, fmt: str | None = None, input: str | None = None,
             log_index: int = 1) -> FlightLog:
    """Read a flight log of either format.

    Parameters
    ----------
    path : str or Path
        A regular file (a FIFO or device is refused without being opened).
    fmt : {"csv", "blackbox"} or None
        None detects the format from the extension.
    input : {"rpm", "motor"} or None
        Rotor-speed source (blackbox only; a CSV always holds rotor speeds). ``"motor"`` on a CSV
        uses its ``cmd1..cmd4`` columns as the proxy.
    log_index : int
        1-based log index within a multi-log blackbox file.

    Raises
    ------
    LogError
        For every problem with the file or its content (the message says which).
    """
    try:
        regular_input(path, "log file")
    except ValueError as exc:
        raise LogError(str(exc)) from None
    fmt = fmt or detect_format(path)
    if fmt not in FORMATS:
        raise LogError(f"format = {fmt!r} is invalid: choose one of {', '.join(FORMATS)}")
    if fmt == "blackbox":
        return read_blackbox(path, input=input, log_index=log_index)
    if log_index != 1:
        raise LogError("--log-index applies to blackbox files only (a CSV holds one log)")
    log = read_csv(path)
    if input == "motor":
        if log.cmd is None:
            raise LogError(f"{path}: --input motor needs the cmd1..cmd4 columns")
        meta = {**log.meta, "rotor_source": "none: the CSV commands cmd1..cmd4 proxy the rotor "
                "speeds"}
        return FlightLog(t=log.t, q=log.q, w=log.cmd, cmd=None, p=log.p, r=log.r,
                         input="motor", source=log.source, meta=meta,
                         throttle=log.throttle, acc=log.acc, armed=log.armed,
                         stick=log.stick, theta=log.theta)
    return log
