"""Identification benchmark: reading and fitting the real flight log end to end.

Targets (issue 15): reading a 3 MB blackbox log <= 15 s; `sfe sysid fit` on LOG00016 <= 30 s end
to end. Measures, on ``../shared/data/betaflight/LOG00016.BFL`` (3.4 MB, 154 s at 1 kHz):

1. :func:`sysid.logs.read_blackbox` (orangebox decoding, wrap correction, frame checks);
2. the whole `sfe sysid fit LOG --model-out F --report DIR` as a process (wall time).

Run: ``python -m bench.sysid``
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time

from bench.common import REAL_LOG
from sysid.logs import read_blackbox


def main() -> None:
    if not REAL_LOG.exists():
        print(f"real log not found at {REAL_LOG}: skipped")
        return
    t0, c0 = time.perf_counter(), time.process_time()
    log = read_blackbox(REAL_LOG)
    print(f"read {REAL_LOG.name} ({REAL_LOG.stat().st_size / 1e6:.1f} MB, {log.n} frames): "
          f"{time.perf_counter() - t0:.1f} s wall, {time.process_time() - c0:.1f} s CPU "
          "(target <= 15 s)")
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([sys.executable, "-c", "import sys; from verification.cli import main; "
                        "sys.exit(main())", "sysid", "fit", str(REAL_LOG),
                        "--model-out", f"{d}/m.toml", "--report", f"{d}/rep"], check=True,
                       stdout=subprocess.DEVNULL)
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
        # CPU time beside the wall time: the machine is shared, and the wall time grows with
        # the load of other jobs
        print(f"sfe sysid fit {REAL_LOG.name} --model-out --report: "
              f"{time.perf_counter() - t0:.1f} s wall, {cpu:.1f} s CPU (target <= 30 s)")


if __name__ == "__main__":
    main()
