"""Shared pieces of the benchmark scripts: medians of repeated runs, the real flight log."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from pathlib import Path

#: the real 154 s Betaflight log beside the repository (not shipped with the project)
REAL_LOG = (Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "betaflight"
            / "LOG00016.BFL")


def median_time(fn: Callable[[], object], repeat: int = 7, warmup: int = 1) -> float:
    """Median wall time [s] of ``fn()`` over ``repeat`` runs after ``warmup`` runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)
