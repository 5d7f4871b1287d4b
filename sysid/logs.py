"""Flight-log readers: the workbench CSV schema and Betaflight blackbox files (science §7).

:func:`read_log` dispatches by format to :func:`sysid.csv_log.read_csv` and
:func:`sysid.blackbox_reader.read_blackbox`; both return a :class:`sysid.flight_log.FlightLog`
in SI units. The names of those modules are re-exported here.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

from sysid.betaflight_debug import debug_mode_name, debug_rpm, firmware_version
from sysid.blackbox_reader import BLACKBOX_SUFFIXES, TruncatedLogWarning, read_blackbox
from sysid.csv_log import read_csv
from sysid.errors import LogError
from sysid.files import regular_input
from sysid.flight_log import FlightLog, check_timing
from sysid.log_cache import cached_decode

__all__ = ["FlightLog", "TruncatedLogWarning", "read_log", "read_csv", "read_blackbox",
           "check_timing", "debug_rpm", "debug_mode_name", "firmware_version", "detect_format",
           "LogError"]

FORMATS: tuple[str, ...] = ("csv", "blackbox")


def detect_format(path: str | Path) -> str:
    """``"csv"`` or ``"blackbox"`` from the file extension (.csv; .bbl/.bfl/.txt)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        return "csv"
    if suffix in BLACKBOX_SUFFIXES:
        return "blackbox"
    raise LogError(f"cannot tell the format of {path} from its extension {suffix or '(none)'!r}:"
                   " use --format csv|blackbox")


@functools.lru_cache(maxsize=4)
def _blackbox(path: str, size: int, mtime_ns: int, input: str | None, log_index: int
              ) -> FlightLog:
    """A blackbox file decoded once per content stamp (size, modification time) in a process,
    and once per content across processes (:mod:`sysid.log_cache`): decoding is pure Python
    and takes seconds, and a study reads one log in several parts. The arrays are read-only,
    so that no caller changes what the next one gets."""
    log = cached_decode(path, (input, log_index),
                        lambda: read_blackbox(path, input=input, log_index=log_index))
    for v in vars(log).values():
        if isinstance(v, np.ndarray):
            v.flags.writeable = False
    return log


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
        st = os.stat(path)
        return _blackbox(str(path), st.st_size, st.st_mtime_ns, input, log_index)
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
                         stick=log.stick, theta=log.theta,
                         roll_stick=log.roll_stick)
    return log
