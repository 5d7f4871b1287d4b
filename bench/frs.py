"""FRS benchmarks: `sfe frs` as a whole cold process, its sizes, and the full thesis tuning grid
for one configuration.

Targets (issue: fast start): ``sfe frs --model neutral --T 0.1 --n-traj 1000`` as a cold process
<= 1.5 s (median of 5) and its reported ``wall_s`` (first call included) <= 0.05 s.

Run: ``python -m bench.frs``
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time

from bench.common import median_time
from reach.frs import estimate, sample
from reach.frs_tuning import tune
from sysid.models import load_model

FRS_ARGV = ["frs", "--model", "neutral", "--T", "0.1", "--n-traj", "1000", "--json"]


def cold_process(repeat: int = 5) -> tuple[float, float]:
    """Median wall time [s] of `sfe frs ...` as a new process, and the median of its wall_s."""
    walls, reported = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-m", "verification.cli", *FRS_ARGV],
                             check=True, capture_output=True, text=True).stdout
        walls.append(time.perf_counter() - t0)
        reported.append(json.loads(out)["wall_s"])
    return statistics.median(walls), statistics.median(reported)


def main() -> None:
    wall, reported = cold_process()
    print(f"sfe {' '.join(FRS_ARGV)}: cold process median {wall:.2f} s (target 1.5 s), "
          f"wall_s median {reported * 1e3:.1f} ms (target 50 ms)")
    m = load_model("neutral", "default")
    for boundary in ("hull", "alpha"):
        t = median_time(lambda b=boundary: estimate(sample(m, 0.1, 1000), b))
        print(f"frs neutral T=0.1 n=1000 switch sampler + {boundary:5s}: median {t * 1e3:6.1f} ms")
    t = median_time(lambda: estimate(sample(m, 0.1, 1000, sampler="thesis", p_c=0.5)))
    print(f"frs neutral T=0.1 n=1000 thesis sampler + hull: median {t * 1e3:6.1f} ms")
    t0 = time.perf_counter()
    res = tune(m)
    print(f"tuning grid 11 p_c x 10 N_switch x 10 realizations x 1000 traj: "
          f"{time.perf_counter() - t0:.1f} s (best p_c={res['best']['p_c']}, "
          f"N_switch={res['best']['n_switch_pct']})")


if __name__ == "__main__":
    main()
