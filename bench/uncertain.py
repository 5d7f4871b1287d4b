"""Probabilistic FRS benchmark: 1000 parameter draws x 1000 trajectories at T = 0.1 s.

Target (issue: probabilistic envelopes): the draws, every draw's FRS end states, their hulls,
the fraction map on the default 101 x 101 grid and the 5/50/95 % regions <= 10 s (median).
Also timed: the same with drawn lags (every draw x trajectory simulated), and the exact-law
return times of 100 draws on the `sfe brs --uncertain` default 61 x 61 grid. The machine's
load (``uptime``) is printed before and after, since the timings depend on it.

Run: ``python -m bench.uncertain``
"""

from __future__ import annotations

import os

from bench.common import median_time
from reach.probabilistic import (
    LEVELS,
    frs_grid,
    frs_hulls,
    return_time_draws,
    sample_uncertain,
)
from reach.uncertain import draw_parameters
from sysid.models import load_model

N_DRAWS, N_TRAJ, T, NODES = 1000, 1000, 0.1, 101


def probabilistic_frs(model, tau_rel_sd: float = 0.0):
    """Draws, end states, hulls, the P_FRS map and the level regions (the work of
    `sfe frs --uncertain`)."""
    draws = draw_parameters(model, N_DRAWS, tau_rel_sd=tau_rel_sd)
    u = sample_uncertain(draws, T, N_TRAJ)
    x1, x2 = frs_grid(u, NODES)
    hulls = frs_hulls(u)
    return hulls.contains_grid(x1, x2).mean(axis=0), [hulls.level_region(p) for p in LEVELS]


def load() -> str:
    """The 1, 5 and 15 minute load averages (2 cores: above 2 the machine is busy)."""
    return ", ".join(f"{v:.2f}" for v in os.getloadavg())


def main() -> None:
    m = load_model("neutral")
    print(f"load average before: {load()}")
    t = median_time(lambda: probabilistic_frs(m), repeat=5)
    print(f"P_FRS neutral {N_DRAWS} draws x {N_TRAJ} traj, T = {T:g} s, {NODES}^2 grid, "
          "3 regions: "
          f"median {t:.2f} s (target 10 s)")
    t = median_time(lambda: probabilistic_frs(m, 0.1), repeat=3)
    print(f"  the same with drawn lags (tau sd 10 %, every draw simulated): median {t:.2f} s")
    draws = draw_parameters(m, 100)
    x1, x2 = frs_grid(sample_uncertain(draws, T, N_TRAJ), 61)
    t = median_time(lambda: return_time_draws(draws, x1, x2), repeat=3)
    print(f"exact-law return times, 100 draws x 61^2 nodes: median {t:.2f} s")
    print(f"load average after: {load()}")


if __name__ == "__main__":
    main()
