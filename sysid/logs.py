"""Flight-log readers: the workbench CSV schema and Betaflight blackbox files (SPEC §7).

Every reader returns a :class:`FlightLog` in SI units (time [s], rates [rad/s]) with the four
rotor signals of motors 1-4 in the units of the log (eRPM, or motor-command units when the
motor outputs proxy the rotor speeds). Motors are numbered as Betaflight quad-X: 1 rear-right,
2 front-right, 3 rear-left, 4 front-left, so ``Uq = w2 + w4 - w1 - w3``.

CSV schema (one header line, comma separated, ``#`` comment lines allowed before it):

=========== ======== ==========================================================
column      unit     meaning
=========== ======== ==========================================================
time        s        sample time, strictly increasing
q           deg/s    pitch rate, positive nose up
p, r        deg/s    optional roll and yaw rates (body axes, x fwd, z down)
w1 .. w4    eRPM     rotor speeds of motors 1-4
cmd1 .. 4   eRPM     optional commanded rotor speeds (needed for the actuator fit)
=========== ======== ==========================================================

Blackbox: ``time`` [us], ``gyroADC[0..2]`` [deg/s], ``motor[0..3]`` (commands) and, when present,
``eRPM[0..3]``. Betaflight's gyro pitch axis is positive nose *down* (its PID output raises the
rear motors for a positive pitch rate error), so ``q = -gyroADC[1]``; roll ``p = gyroADC[0]``
and yaw ``r = -gyroADC[2]`` follow Betaflight's mixer convention (yaw reversed).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sysid.errors import LogError
from sysid.models import UQ_SIGNS

INPUTS: tuple[str, ...] = ("rpm", "motor")
FORMATS: tuple[str, ...] = ("csv", "blackbox")
BLACKBOX_SUFFIXES: tuple[str, ...] = (".bbl", ".bfl", ".txt")
CSV_REQUIRED: tuple[str, ...] = ("time", "q", "w1", "w2", "w3", "w4")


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
        Reader details (format, log index, firmware, limits of the motor outputs, ...).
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

    def __post_init__(self) -> None:
        validate(self)

    @property
    def n(self) -> int:
        return int(self.t.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def uq(self) -> np.ndarray:
        """``Uq = w2 + w4 - w1 - w3``, shape (N,) (units of ``w``)."""
        return self.w @ UQ_SIGNS

    @property
    def rate_hz(self) -> float:
        """Median sample rate [Hz]."""
        return float(1.0 / np.median(np.diff(self.t)))


def validate(log: FlightLog) -> None:
    """Check shapes, finiteness and time order of a :class:`FlightLog`; raise :class:`LogError`."""
    src = log.source or "log"
    t = log.t
    if t.ndim != 1 or t.shape[0] < 10:
        raise LogError(f"{src}: needs at least 10 samples, got {t.shape[0] if t.ndim else 0}")
    n = t.shape[0]
    arrays = {"time": t, "q": log.q, "w": log.w, "cmd": log.cmd, "p": log.p, "r": log.r}
    shapes = {"time": (n,), "q": (n,), "w": (n, 4), "cmd": (n, 4), "p": (n,), "r": (n,)}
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
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise LogError(f"{src}: time is not strictly increasing at sample {k + 1} "
                       f"({t[k]:.6f} s -> {t[k + 1]:.6f} s)")
    if log.input not in INPUTS:
        raise LogError(f"{src}: input = {log.input!r} is invalid: choose one of "
                       f"{', '.join(INPUTS)}")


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
        Unreadable file, missing columns, rows with a wrong number of fields (a truncated
        file), non-numeric values, NaNs, or time that does not increase.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise LogError(f"cannot read log {path}: {getattr(exc, 'strerror', None) or exc}"
                       ) from None
    lines = text.splitlines()
    header_i = next((i for i, ln in enumerate(lines)
                     if ln.strip() and not ln.lstrip().startswith("#")), None)
    if header_i is None:
        raise LogError(f"{path}: empty CSV log (no header line)")
    cols = [c.strip() for c in lines[header_i].split(",")]
    missing = [c for c in CSV_REQUIRED if c not in cols]
    if missing:
        raise LogError(f"{path}: missing column(s) {', '.join(missing)} (required: "
                       f"{', '.join(CSV_REQUIRED)}; optional: p, r, cmd1..cmd4)")
    if len(set(cols)) != len(cols):
        raise LogError(f"{path}: duplicate column names in the header")
    ncol = len(cols)
    body = [ln for ln in lines[header_i + 1:] if ln.strip() and not ln.lstrip().startswith("#")]
    counts = np.fromiter((ln.count(",") + 1 for ln in body), dtype=np.int64, count=len(body))
    wrong = np.flatnonzero(counts != ncol)
    if wrong.size:
        k = int(wrong[0])
        what = "truncated file?" if k == len(body) - 1 else "malformed row"
        raise LogError(f"{path}: data row {k + 1} has {counts[k]} fields, header has {ncol} "
                       f"({what})")
    if not body:
        raise LogError(f"{path}: no data rows")
    try:
        data = np.array([ln.split(",") for ln in body], dtype=float)
    except ValueError as exc:
        raise LogError(f"{path}: non-numeric value in the data ({exc})") from None
    c = {name: data[:, i] for i, name in enumerate(cols)}
    deg = math.pi / 180.0
    has_cmd = all(f"cmd{i}" in c for i in range(1, 5))
    return FlightLog(
        t=c["time"].copy(),
        q=c["q"] * deg,
        w=np.stack([c[f"w{i}"] for i in range(1, 5)], axis=1),
        cmd=np.stack([c[f"cmd{i}"] for i in range(1, 5)], axis=1) if has_cmd else None,
        p=c["p"] * deg if "p" in c else None,
        r=c["r"] * deg if "r" in c else None,
        input="rpm",
        source=str(path),
        meta={"format": "csv", "columns": cols},
    )


# --- Betaflight blackbox ------------------------------------------------------------------
def _field_block(names: list[str], base: str, count: int) -> list[str] | None:
    want = [f"{base}[{i}]" for i in range(count)]
    return want if all(w in names for w in want) else None


def blackbox_log_count(path: str | Path) -> int:
    """Number of logs in a blackbox file (each arm/disarm cycle is one log)."""
    from orangebox.reader import Reader

    try:
        return int(Reader(str(path)).log_count)
    except OSError as exc:
        raise LogError(f"cannot read log {path}: {exc.strerror}") from None
    except Exception as exc:  # orangebox raises bare exceptions on garbage
        raise LogError(f"{path}: not a readable blackbox file ({type(exc).__name__}: {exc})"
                       ) from None


def read_blackbox(path: str | Path, input: str | None = None, log_index: int = 1) -> FlightLog:
    """Read one log of a Betaflight blackbox file (.bbl/.bfl) with orangebox 0.4.0.

    Parameters
    ----------
    path : str or Path
    input : {"rpm", "motor"} or None
        ``"rpm"``: rotor speeds from the ``eRPM[0..3]`` telemetry fields (commands from
        ``motor[0..3]``); ``"motor"``: the motor commands ``motor[0..3]`` proxy the rotor speeds
        (no separate commands). ``None`` picks ``"rpm"`` when eRPM fields exist, else ``"motor"``.
    log_index : int
        1-based index of the log within the file.

    Returns
    -------
    FlightLog
        ``t`` from ``time`` [us -> s], rates from ``gyroADC`` [deg/s -> rad/s] with the sign
        convention of the module docstring.

    Raises
    ------
    LogError
        Unreadable or corrupt file, a bad ``log_index``, no frames (truncated), missing fields,
        time that does not increase, NaNs.
    """
    from orangebox import Parser
    from orangebox.reader import Reader

    path = Path(path)
    src = str(path)
    if input is not None and input not in INPUTS:
        raise LogError(f"input = {input!r} is invalid: choose one of {', '.join(INPUTS)}")
    logging.getLogger("orangebox").setLevel(logging.ERROR)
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
    except Exception as exc:
        raise LogError(f"{src}: corrupt blackbox header ({type(exc).__name__}: {exc})") from None

    gyro = _field_block(names, "gyroADC", 3)
    motor = _field_block(names, "motor", 4)
    erpm = _field_block(names, "eRPM", 4)
    if "time" not in names:
        raise LogError(f"{src}: log {log_index} has no 'time' field")
    if gyro is None:
        raise LogError(f"{src}: log {log_index} has no gyro fields gyroADC[0..2]")
    if input is None:
        input = "rpm" if erpm is not None else "motor"
    if input == "rpm" and erpm is None:
        raise LogError(f"{src}: log {log_index} has no eRPM telemetry (eRPM[0..3]); use "
                       "--input motor to proxy rotor speeds by the motor commands")
    if motor is None and (input == "motor" or erpm is None):
        raise LogError(f"{src}: log {log_index} has no motor fields motor[0..3]")
    wanted = ["time", *gyro] + (erpm if input == "rpm" else []) + (motor or [])
    index = {n: i for i, n in enumerate(names)}
    cols = [index[n] for n in wanted]
    try:
        rows = [[fr.data[i] for i in cols] for fr in parser.frames()]
    except Exception as exc:
        raise LogError(f"{src}: corrupt or truncated frame data in log {log_index} "
                       f"({type(exc).__name__}: {exc})") from None
    if len(rows) < 10:
        raise LogError(f"{src}: log {log_index} has only {len(rows)} decodable frames "
                       "(truncated or corrupt file)")
    try:
        data = np.array(rows, dtype=float)
    except ValueError:
        raise LogError(f"{src}: non-numeric values in frame data (corrupt file)") from None
    t_us = data[:, 0]
    g = data[:, 1:4] * (math.pi / 180.0)
    k = 4
    if input == "rpm":
        w, k = data[:, k:k + 4], k + 4
        cmd = data[:, k:k + 4] if motor is not None else None
    else:
        w, cmd = data[:, k:k + 4], None
    stats = getattr(parser, "_ctx", None)
    meta = {
        "format": "blackbox",
        "log_index": log_index,
        "log_count": count,
        "firmware": headers.get("Firmware revision", ""),
        "craft": headers.get("Craft name", ""),
        "motor_output": headers.get("motorOutput"),
        "frames": len(rows),
        "frame_stats": dict(stats.stats) if stats is not None else {},
        "t0_us": float(t_us[0]),
    }
    return FlightLog(t=(t_us - t_us[0]) * 1e-6, q=-g[:, 1], w=w, cmd=cmd, p=g[:, 0],
                     r=-g[:, 2], input=input, source=src, meta=meta)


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
    fmt : {"csv", "blackbox"} or None
        None detects the format from the extension.
    input : {"rpm", "motor"} or None
        Rotor-speed source (blackbox only; a CSV always holds rotor speeds). ``"motor"`` on a CSV
        uses its ``cmd1..cmd4`` columns as the proxy.
    log_index : int
        1-based log index within a multi-log blackbox file.
    """
    if not Path(path).exists():
        raise LogError(f"log file {path} does not exist")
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
        return FlightLog(t=log.t, q=log.q, w=log.cmd, cmd=None, p=log.p, r=log.r,
                         input="motor", source=log.source, meta=log.meta)
    return log
