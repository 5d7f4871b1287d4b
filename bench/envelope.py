"""Envelope benchmarks: database queries per second and the build time of a database.

Targets (issue 18): ``Envelope.contains`` >= 1e6 state queries per second; the build time of a
5 x 5 x 8 database (x_c x s x T_F) on 2 local workers.

Run: ``python -m bench.envelope [--build]`` (``--build`` also times the default database,
serial and on 2 workers, which takes minutes).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import numpy as np


def _median_time(fn, repeats: int = 7) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def queries(path: str, n: int = 1_000_000) -> None:
    from reach.database import Envelope

    env = Envelope(path)
    rng = np.random.default_rng(0)
    th, q = rng.uniform(-1.0, 1.0, n), rng.uniform(-30.0, 30.0, n)
    at = {"x_c": 0.3, "s": 0.75, "T": 0.09}
    for name, fn in (("contains (FRS)", lambda: env.contains(th, q, **at)),
                     ("margin", lambda: env.margin(th, q, **at)),
                     ("contains (SFE, T_back 0.2 s)",
                      lambda: env.contains(th, q, **at, T_back=0.2))):
        t = _median_time(fn, 5)
        print(f"{name}: {n / t / 1e6:.2f} M states/s (median {t:.3f} s for {n:.0e} states)")


def build_times(serial: bool = True) -> None:
    from reach.database import build_database
    from reach.executor import Executor

    with tempfile.TemporaryDirectory() as d:
        runs = [("2 workers", lambda: Executor(workers=2))]
        if serial:
            runs.insert(0, ("serial", lambda: Executor()))
        for label, make in runs:
            path = os.path.join(d, f"{label.replace(' ', '-')}.zarr")
            with make() as ex:
                t0 = time.perf_counter()
                res = build_database(path, executor=ex)
                wall = time.perf_counter() - t0
            print(f"build 5 x 5 x 8 ({res['cells']} cells), {label}: {wall:.1f} s")
        print(f"load average: {os.getloadavg()}")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--db", default=None, help="an existing database (else a small one is built)")
    p.add_argument("--build", action="store_true", help="also time the default build")
    args = p.parse_args()
    if args.db is None:
        from reach.database import DatabaseConfig, build_database

        tmp = tempfile.mkdtemp()
        args.db = os.path.join(tmp, "bench.zarr")
        build_database(args.db, s=(0.6, 1.0),
                       settings=DatabaseConfig(T_forward=(0.05, 0.1, 0.2), n_traj=300, nodes=41))
    queries(args.db)
    if args.build:
        build_times()


if __name__ == "__main__":
    main()
