"""Recovery benchmarks: exact solver throughput and `sfe brs` per law.

Run: ``python -m bench.recovery``

Targets: ``ocp.min_time`` >= 1e6 states/s on one core with wraps on (the default,
``ocp.target.DEFAULT_WRAPS``), on 100,000 random lumped states of neutral, with the compiled
backend (issue 32; the numpy backend had 1e5 as its target, issue 13); ``sfe brs`` with the
exact law on 1000 FRS states in at most 0.2 s.
"""

from __future__ import annotations

import numpy as np

from bench.common import median_time
from ocp import DEFAULT_WRAPS, ExactLaw, ThesisLaw, min_time
from reach.frs import sample
from reach.recovery import return_times
from sysid.models import load_model

#: the throughput target of the exact solver with wraps on, per backend [states/s]
TARGET_STATES_PER_S = {"numba": 1e6, "numpy": 1e5}


def main() -> None:
    model = load_model("neutral", "default")
    lm = model.lumped()
    rng = np.random.default_rng(0)
    n = 100_000
    th, q = rng.uniform(-2.5, 2.5, n), rng.uniform(-45, 45, n)
    a = rng.uniform(lm.u_lo, lm.u_hi, n)
    min_time(lm, th[:10], q[:10], a[:10])                   # load the compiled kernel
    for backend, target in TARGET_STATES_PER_S.items():
        for wraps in sorted({0, DEFAULT_WRAPS, 2}):
            t = median_time(lambda w=wraps, b=backend: min_time(lm, th, q, a, wraps=w,
                                                                backend=b), repeat=7)
            met = "met" if n / t >= target else "NOT met"
            verdict = "" if wraps != DEFAULT_WRAPS else f" (target {target:.0e}: {met})"
            print(f"exact solver ({backend}), {n} states, wraps={wraps}: median {t:.3f} s = "
                  f"{n / t:,.0f} states/s{verdict}")
    s = sample(model, 0.1, 1000)
    for law in (ThesisLaw(lm, 0.001), ExactLaw(lm, 0.001)):
        t = median_time(lambda lw=law: return_times(model, lw, s.theta, s.q, w0=s.w),
                        repeat=3)
        print(f"brs neutral 1000 FRS states, {law.name:8s} law: median {t:.2f} s")


if __name__ == "__main__":
    main()
