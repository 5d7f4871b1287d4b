"""Validation benchmark: `sfe validate --fit` on the real flight log end to end.

Target (issue 16): `sfe validate` on a 150 s log <= 60 s. Measures, on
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


def main() -> None:
    if not REAL_LOG.exists():
        print(f"real log not found at {REAL_LOG}: skipped")
        return
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-c", "import sys; from verification.cli import "
                              "main; sys.exit(main())", "validate", str(REAL_LOG), "--fit", "--out",
                              f"{d}/val", "--json"], check=True, capture_output=True, text=True)
        wall = time.perf_counter() - t0
    s = json.loads(res.stdout)
    print(f"sfe validate {REAL_LOG.name} --fit --out: {wall:.1f} s wall (target <= 60 s); "
          f"{s['n_manoeuvres']} manoeuvres, containment "
          + ", ".join(f"{k} {100 * v['containment']:.1f} %" for k, v in s["predictions"].items()))


if __name__ == "__main__":
    main()
