"""Validation benchmarks: `sfe validate --fit` and `sfe study --log` on the real flight log.

Targets (issue 16): `sfe validate` on a 150 s log <= 60 s; `sfe study --log` <= 3 min (from
scratch: identification, envelope parts, validation). Measures, on
``../shared/data/betaflight/LOG00016.BFL`` (154 s at 1 kHz), the whole
`sfe validate LOG --fit --out DIR` as a process (wall time): reading, identification, manoeuvre
detection, two predicted sets per manoeuvre, tables and figures.

Run: ``python -m bench.validate``
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time

from bench.common import REAL_LOG


def _sfe(*argv: str) -> tuple[dict, float]:
    """Run `sfe ARGV --json` as a process; (its JSON, wall time [s])."""
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", "import sys; from verification.cli import "
                          "main; sys.exit(main())", *argv, "--json"], check=True,
                         capture_output=True, text=True)
    return json.loads(res.stdout), time.perf_counter() - t0


def main() -> None:
    if not REAL_LOG.exists():
        print(f"real log not found at {REAL_LOG}: skipped")
        return
    with tempfile.TemporaryDirectory() as d:
        s, wall = _sfe("validate", str(REAL_LOG), "--fit", "--out", f"{d}/val")
        st, wall_st = _sfe("study", "--log", str(REAL_LOG), "--out", f"{d}/study")
    print(f"sfe validate {REAL_LOG.name} --fit --out: {wall:.1f} s wall (target <= 60 s); "
          f"{s['n_manoeuvres']} manoeuvres, containment "
          + ", ".join(f"{k} {100 * v['containment']:.1f} %" for k, v in s["predictions"].items()))
    print(f"sfe study --log {REAL_LOG.name}: {wall_st:.1f} s wall (target <= 180 s); "
          + ", ".join(f"{r['prediction']} containment {r['containment_pct']:.1f} %"
                      for r in st["validation"] if "prediction" in r))


if __name__ == "__main__":
    main()
