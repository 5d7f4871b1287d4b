"""Recovery benchmarks: exact solver throughput and `sfe brs` per law.

Run: ``python -m bench.recovery``
"""

from __future__ import annotations

import numpy as np

from bench.common import median_time
from ocp.feedback import ExactLaw, ThesisLaw
from ocp.lumped import min_time
from reach.frs import sample
from reach.recovery import return_times
from sysid.models import load_model


def main() -> None:
    model = load_model("neutral", "default")
    lm = model.lumped()
    rng = np.random.default_rng(0)
    n = 100_000
    th, q = rng.uniform(-2.5, 2.5, n), rng.uniform(-45, 45, n)
    a = rng.uniform(lm.u_lo, lm.u_hi, n)
    for wraps in (0, 1):
        t = median_time(lambda w=wraps: min_time(lm, th, q, a, wraps=w), repeat=3)
        print(f"exact solver, {n} states, wraps={wraps}: median {t:.3f} s = "
              f"{n / t:,.0f} states/s")
    s = sample(model, 0.1, 1000)
    for law in (ThesisLaw(lm, 0.001), ExactLaw(lm, 0.001)):
        t = median_time(lambda lw=law: return_times(model, lw, s.theta, s.q, w0=s.w),
                        repeat=3)
        print(f"brs neutral 1000 FRS states, {law.name:8s} law: median {t:.2f} s")


if __name__ == "__main__":
    main()
