"""Coupled pitch-roll FRS benchmark: `sfe frs --axes pitch,roll --n-traj 2000` as a whole cold
process, and the library call behind it.

Target (issue 29): the command under 2 s on 2 cores (median of 5 cold processes). The model
is the neutral thesis configuration with a mirrored roll table (a symmetric frame), written to
a temporary file: the built-in configurations have no roll data.

Run: ``python -m bench.coupled``
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import median_time
from sysid.axis_view import axis_model
from sysid.export import with_roll_table
from sysid.models import load_model
from verification.coupled_envelope import coupled_envelope

#: the target of the cold command [s]
TARGET_S = 2.0


def main() -> None:
    pitch = load_model("neutral", "default")
    roll = axis_model(pitch, "roll")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "neutral_roll.toml"
        path.write_text(with_roll_table(pitch.to_toml(), roll))
        argv = [sys.executable, "-m", "verification.cli", "frs", "--model", str(path),
                "--axes", "pitch,roll", "--n-traj", "2000", "--json"]
        walls = []
        for _ in range(5):
            t0 = time.perf_counter()
            subprocess.run(argv, check=True, capture_output=True)
            walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    met = "met" if wall < TARGET_S else "NOT met"
    print(f"sfe frs --axes pitch,roll --n-traj 2000 (T 0.1 s): cold process median {wall:.2f} s "
          f"(target < {TARGET_S:g} s: {met})")
    t = median_time(lambda: coupled_envelope(pitch, roll, 0.1, 2000, dt=0.001, scheme="exact"),
                    repeat=3)
    print(f"coupled_envelope, 2000 trajectories: median {t:.3f} s (the 4-D set, three roll "
          "demands, the authority curve)")


if __name__ == "__main__":
    main()
