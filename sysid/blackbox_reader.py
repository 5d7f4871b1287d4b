"""Reader of Betaflight blackbox files (.bbl/.bfl) with orangebox 0.4.0 (science §7).

Blackbox: ``time`` [us], ``gyroADC[0..2]`` [deg/s], ``motor[0..3]`` (commands), and when present
``eRPM[0..3]``, ``rcCommand[3]`` (throttle, 1000-2000), ``rcCommand[1]`` (pitch stick, -500 to
500, positive nose *down*: ``stick = -rcCommand[1] / 500``), ``rcCommand[0]`` (roll stick,
positive as ``p``: ``roll_stick = rcCommand[0] / 500``), ``accSmooth[0..2]`` (``acc_1G`` per g)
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
import struct
import warnings
from dataclasses import dataclass
from operator import itemgetter
from pathlib import Path

import numpy as np
from orangebox.errors import InvalidHeaderException

from sysid.betaflight_debug import debug_rpm, field_block
from sysid.errors import LogError, WorkbenchWarning
from sysid.files import regular_input
from sysid.flight_log import GYRO_RANGE_DEG_S, INPUTS, ROTOR_RANGE, FlightLog

__all__ = ["read_blackbox", "TruncatedLogWarning", "FIELD_RANGES", "BLACKBOX_SUFFIXES"]

BLACKBOX_SUFFIXES: tuple[str, ...] = (".bbl", ".bfl", ".txt")

#: physical range of each decoded blackbox field (after the 32-bit wrap correction); a frame
#: with a value outside is corrupt. gyro and eRPM: as every log (``sysid.flight_log``);
#: motor and throttle: outputs are 0-2047 (DShot) or 1000-2000 us; acc: +-16 g at acc_1G 4096.
FIELD_RANGES: dict[str, tuple[float, float]] = {
    "gyroADC": GYRO_RANGE_DEG_S,
    "motor": (0.0, 2100.0),
    "eRPM": ROTOR_RANGE,
    "rcCommand[3]": (0.0, 2100.0),
    "rcCommand[1]": (-500.0, 500.0),
    "rcCommand[0]": (-500.0, 500.0),
    "accSmooth": (-70000.0, 70000.0),
    # read only when they carry rotor speeds (int16 in the log): negative is invalid telemetry
    "debug": (0.0, 32767.0),
}
WRAP = 2 ** 32


class TruncatedLogWarning(WorkbenchWarning):
    """A blackbox log stopped decoding before its end (cut or corrupt); the frames before
    the failure are used and ``meta["frames"]["stopped_at"]`` says why."""


#: what the blackbox decoder raises on a cut frame or garbage bytes (measured on 400 cut and
#: bit-flipped copies of the real logs); anything else is a bug and keeps its traceback
_DECODE_ERRORS = (TypeError, ValueError, IndexError, KeyError, EOFError, ArithmeticError,
                  struct.error, InvalidHeaderException)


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
    path = Path(path)
    src = str(path)
    if input is not None and input not in INPUTS:
        raise LogError(f"input = {input!r} is invalid: choose one of {', '.join(INPUTS)}")
    try:
        regular_input(path, "log file")
    except ValueError as exc:
        raise LogError(str(exc)) from None
    parser, count = _open(src, log_index)
    fields = _Fields.select(parser.field_names, parser.headers, input, f"{src}: log {log_index}")
    data, frames = _decode(parser, fields, src, log_index)
    col = {n: data[:, j] for j, n in enumerate(fields.wanted)}
    meta = _meta(parser.headers, log_index, count, frames, col["time"], fields)
    return _assemble(col, fields, parser.headers, src, meta)


def _open(src: str, log_index: int):
    """The orangebox parser of log ``log_index`` of file ``src``, and the file's log count."""
    from orangebox import Parser
    from orangebox.reader import Reader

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
    except LogError:
        raise
    except OSError as exc:
        raise LogError(f"cannot read log {src}: {exc.strerror or exc}") from None
    except _DECODE_ERRORS as exc:
        raise LogError(f"{src}: corrupt blackbox header ({type(exc).__name__}: {exc})") from None
    return parser, count


@dataclass(frozen=True)
class _Fields:
    """The frame fields a log is read from (None or empty where the log lacks them)."""

    input: str
    gyro: list[str]
    motor: list[str] | None
    speeds: list[str] | None
    speed_scale: float
    rotor_source: str
    notes: list[str]
    thr: list[str]
    stick: list[str]
    roll_stick: list[str]
    acc: list[str] | None
    flags: list[str]

    @property
    def wanted(self) -> list[str]:
        """Columns in decoding order: ``time`` first, the slow ``flightModeFlags`` last."""
        return (["time", *self.gyro] + (self.speeds if self.input == "rpm" else [])
                + (self.motor or []) + self.thr + self.stick + self.roll_stick + (self.acc or [])
                + self.flags)

    @classmethod
    def select(cls, names: list[str], headers: dict, input: str | None, what: str) -> _Fields:
        """The fields of a log with frame ``names``; ``what`` names the log in errors."""
        gyro = field_block(names, "gyroADC", 3)
        motor = field_block(names, "motor", 4)
        erpm = field_block(names, "eRPM", 4)
        debug_scale, debug_what = debug_rpm(headers, names)
        if "time" not in names:
            raise LogError(f"{what} has no 'time' field")
        if gyro is None:
            raise LogError(f"{what} has no gyro fields gyroADC[0..2]")
        speeds, rotor_source, notes = _rotor_speeds(input, erpm, debug_scale, debug_what)
        if input is None:
            input = "rpm" if speeds is not None else "motor"
        if input == "rpm" and speeds is None:
            raise LogError(f"{what} has no eRPM telemetry (eRPM[0..3]) and no rotor speeds in "
                           f"debug fields ({debug_what}); use --input motor to proxy rotor "
                           "speeds by the motor commands")
        if motor is None and (input == "motor" or speeds is None):
            raise LogError(f"{what} has no motor fields motor[0..3]")
        if input == "motor":
            rotor_source = "none: the motor commands motor[0..3] proxy the rotor speeds"
        present = [n for n in ("rcCommand[3]", "rcCommand[1]", "rcCommand[0]", "flightModeFlags")
               if n in names]
        return cls(input=input, gyro=gyro, motor=motor, speeds=speeds,
                   speed_scale=1.0 if speeds is erpm else (debug_scale or 1.0),
                   rotor_source=rotor_source, notes=notes,
                   thr=[n for n in present if n == "rcCommand[3]"],
                   stick=[n for n in present if n == "rcCommand[1]"],
                   roll_stick=[n for n in present if n == "rcCommand[0]"],
                   acc=field_block(names, "accSmooth", 3),
                   flags=[n for n in present if n == "flightModeFlags"])


def _decode(parser, fields: _Fields, src: str, log_index: int) -> tuple[np.ndarray, dict]:
    """Decode every frame into an array with the columns ``fields.wanted``, cleaned
    (:func:`_clean_frames`); a decoding failure keeps the frames before it, with a warning."""
    what = f"{src}: log {log_index}"
    wanted, flags = fields.wanted, fields.flags
    index = {n: i for i, n in enumerate(parser.field_names)}
    pick = itemgetter(*[index[n] for n in wanted])
    rows: list = []
    error = None
    try:
        for fr in parser.frames():
            rows.append(pick(fr.data))
    except _DECODE_ERRORS as exc:  # the decoder's ways to fail on a cut frame or garbage bytes
        error = f"{type(exc).__name__}: {exc}"
        warnings.warn(f"{src}: decoding stopped after {len(rows)} frames ({error}); the rest "
                      "of the log is not used", TruncatedLogWarning, stacklevel=3)
    if len(rows) < 10:
        why = f" ({error})" if error else ""
        raise LogError(f"{what} has only {len(rows)} decodable frames (truncated or corrupt "
                       f"file){why}")
    n_fast = len(wanted) - len(flags)
    try:
        data = np.array([r[:n_fast] for r in rows], dtype=float)
        if flags:   # slow fields are '' until the first slow frame
            slow = np.array([np.nan if r[-1] == "" else r[-1] for r in rows], dtype=float)
            data = np.column_stack([data, slow])
    except (TypeError, ValueError):
        raise LogError(f"{src}: non-numeric values in frame data (corrupt "
                       "file)") from None
    data, frames = _clean_frames(data, wanted)
    if error is not None:
        frames["stopped_at"] = error
    if data.shape[0] < 10:
        raise LogError(f"{what} has only {data.shape[0]} usable frames after dropping corrupt "
                       f"ones ({frames['dropped']})")
    return data, frames


#: the rate-controller settings a replay needs (:mod:`sysid.rate_settings`)
CONTROLLER_HEADERS = ("rc_rates", "rc_expo", "rates", "rates_type", "rollPID", "pitchPID",
                      "pidsum_limit", "looptime", "pid_process_denom")


def _meta(headers: dict, log_index: int, count: int, frames: dict, t_us: np.ndarray,
          fields: _Fields) -> dict:
    mo = headers.get("motorOutput")
    return {
        "format": "blackbox",
        "log_index": log_index,
        "log_count": count,
        "firmware": headers.get("Firmware revision", ""),
        "craft": headers.get("Craft name", ""),
        "motor_output": mo if isinstance(mo, list) else None,
        "frames": frames,
        "t0_us": float(t_us[0]),
        "rotor_source": fields.rotor_source,
        "debug_mode": headers.get("debug_mode"),
        "notes": fields.notes,
        "controller": {k: headers[k] for k in CONTROLLER_HEADERS if k in headers},
    }


def _armed(flags: np.ndarray) -> np.ndarray | None:
    """Arm switch (bit 0) of ``flightModeFlags``; before the first slow frame, the first state."""
    if not np.isfinite(flags).any():
        return None
    first = flags[np.flatnonzero(np.isfinite(flags))[0]]
    return (np.where(np.isfinite(flags), flags, first).astype(np.int64) & 1) == 1


def _assemble(col: dict, fields: _Fields, headers: dict, src: str, meta: dict) -> FlightLog:
    """The FlightLog of decoded columns ``col`` (SI units, the module's sign conventions)."""
    def stack(names):
        return np.stack([col[n] for n in names], axis=1)

    t_us = col["time"]
    g = stack(fields.gyro) * (math.pi / 180.0)
    mot = stack(fields.motor) if fields.motor else None
    if fields.input == "rpm":
        w, cmd = fields.speed_scale * stack(fields.speeds), mot
    else:
        w, cmd = mot, None
    throttle = (np.clip((col["rcCommand[3]"] - 1000.0) / 1000.0, 0.0, 1.0) if fields.thr
                else None)
    stick = -col["rcCommand[1]"] / 500.0 if fields.stick else None
    roll_stick = col["rcCommand[0]"] / 500.0 if fields.roll_stick else None
    one_g = float(headers.get("acc_1G", 0) or 0)
    acc_g = stack(fields.acc) / one_g if fields.acc and one_g > 0 else None
    armed = _armed(col["flightModeFlags"]) if fields.flags else None
    return FlightLog(t=(t_us - t_us[0]) * 1e-6, q=-g[:, 1], w=w, cmd=cmd, p=g[:, 0],
                     r=-g[:, 2], input=fields.input, source=src, meta=meta, throttle=throttle,
                     acc=acc_g, armed=armed, stick=stick, roll_stick=roll_stick)
