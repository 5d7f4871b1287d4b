"""FRS benchmarks: `sfe frs` sizes and the full thesis tuning grid for one configuration.

Run: ``python -m bench.frs``
"""

from __future__ import annotations

import time

from bench.common import median_time
from reach.frs import estimate, sample
from reach.frs_tuning import tune
from sysid.models import load_model


def main() -> None:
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
