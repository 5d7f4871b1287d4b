"""Reader of the workbench CSV log schema (science §7).

One header line, comma separated, ``#`` comment lines allowed before it; the file must end with
a line end, so a file cut inside its last number is refused:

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
roll_stick  1        optional roll stick, fraction of full deflection in [-1, 1],
                     positive right side down (the sign of p)
=========== ======== ==========================================================
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sysid.errors import LogError
from sysid.files import regular_input
from sysid.flight_log import FlightLog

__all__ = ["read_csv", "CSV_REQUIRED", "CSV_OPTIONAL"]

CSV_REQUIRED: tuple[str, ...] = ("time", "q", "w1", "w2", "w3", "w4")
CSV_OPTIONAL: tuple[str, ...] = ("p", "r", "cmd1", "cmd2", "cmd3", "cmd4", "throttle", "ax",
                                 "ay", "az", "armed", "stick", "theta", "roll_stick")


def read_csv(path: str | Path) -> FlightLog:
    """Read a log in the workbench CSV schema (:mod:`sysid.csv_log`).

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
        stick=c.get("stick"), roll_stick=c.get("roll_stick"),
        theta=c["theta"] * deg if "theta" in c else None,
    )
