"""Simulator benchmark: 10,000 trajectories x 100 steps with per-motor lag.

Run: ``python -m bench.simulate``
"""

from __future__ import annotations

import numpy as np

from bench.common import median_time
from reach.simulate import simulate
from sysid.models import load_model


def main() -> None:
    m = load_model("neutral", "default")
    signs = np.sign(np.random.default_rng(0).standard_normal((100, 10_000)))
    for scheme in ("euler", "exact"):
        t = median_time(lambda s=scheme: simulate(m, signs, 0.001, scheme=s))
        print(f"simulate 10000 traj x 100 steps, lag, {scheme:5s}: median {t * 1e3:7.1f} ms")


if __name__ == "__main__":
    main()
