"""Level-set benchmarks and the accuracy table of docs/levelset.md.

Run: ``python -m bench.levelset`` (timings + peak memory; ``--memory`` for memory only;
``--lumped`` for the 101^3 lumped-lag BRS at T = 0.3 s),
``python -m bench.levelset --table``
(area error / underestimation for N in {201, 401, 801}, T in {1, 1.5, 2, 2.5}: WENO5 with local
and global Lax-Friedrichs, first order, and the min-time solver).

Timings of the 801^2 runs are single runs (each takes a minute or more), the min-time solve
is a median of 3. Peak memory is ``ru_maxrss`` of a fresh child process per case.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import time

from bench.common import median_time

T_LIST = (1.0, 1.5, 2.0, 2.5)


def _di(n: int):
    from reach.levelset import Ball, DoubleIntegratorDynamics, Grid

    return Grid.from_bounds(-3.0, 3.0, n, ndim=2), DoubleIntegratorDynamics(), \
        Ball((0.0, 0.0), 0.01)


def time_dependent(n: int, T: float, save=(), scheme: str = "weno5", time_order: int = 3,
                   **kw):
    from reach.levelset import SolverSettings, solve

    g, dyn, tgt = _di(n)
    return g, solve(g, dyn, tgt, T, save_times=save,
                    settings=SolverSettings(scheme=scheme, time_order=time_order, **kw))


def min_time_run(n: int, T: float):
    from reach.levelset import solve_min_time

    g, dyn, tgt = _di(n)
    return g, solve_min_time(g, dyn, tgt, T)


def memory_case(case: str) -> None:
    """Run one case in this (fresh) process and print its peak RSS."""
    from reach.levelset import Ball, Grid, LumpedLagDynamics, solve, solve_min_time
    from sysid.models import load_model

    if case == "2d":
        time_dependent(801, 0.05)
    elif case == "2d-mintime":
        min_time_run(801, 2.5)
    else:
        lump = load_model("neutral", "default").lumped()
        g = Grid.from_bounds([-1.0, -20.0, -500.0], [1.0, 20.0, 500.0], [101, 101, 101])
        dyn = LumpedLagDynamics(lump)
        if case == "3d":
            solve(g, dyn, Ball((0.0, 0.0, 0.0), 0.1), 3 * 1e-4)
        else:
            solve_min_time(g, dyn, Ball((0.0, 0.0, 0.0), 0.1), 0.002)
    print(f"{_peak_mb():.0f}")


def lumped_brs(n: int = 101, T: float = 0.3) -> None:
    """Time-dependent BRS tube of the lumped lag model (neutral, default lags) on an ``n^3``
    (theta, q, a) grid to ``T`` [s] with the solver's defaults (WENO5, RK3, local LF,
    float64, full grid); prints its wall time and this process's peak memory (run it in a
    fresh process: ``python -m bench.levelset --lumped``)."""
    from reach.levelset import Ball, Grid, LumpedLagDynamics, solve
    from sysid.models import load_model

    lump = load_model("neutral", "default").lumped()
    g = Grid.from_bounds([-1.0, -20.0, -500.0], [1.0, 20.0, 500.0], [n, n, n])
    dyn, target = LumpedLagDynamics(lump), Ball((0.0, 0.0, 0.0), 0.1)
    solve(Grid.from_bounds(-1.0, 1.0, 9, ndim=3), dyn, Ball((0.0, 0.0, 0.0), 0.5), 1e-4)
    t0 = time.perf_counter()
    r = solve(g, dyn, target, T)
    wall = time.perf_counter() - t0
    print(f"lumped BRS {n}^3, T = {T:g} s: {wall:.1f} s ({r.n_steps} steps), peak memory "
          f"{_peak_mb():.0f} MB, {int((r.values <= 0).sum())} nodes inside", flush=True)


def _peak_mb() -> float:
    """Peak resident memory of this process [MB]: ``VmHWM`` (reset by exec, unlike
    ``ru_maxrss``, which a child started by fork + exec inherits from its parent)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def memory() -> None:
    for case, label in (("2d", "2D 801^2 time-dependent WENO5"),
                        ("2d-mintime", "2D 801^2 min-time"),
                        ("3d", "3D 101^3 time-dependent WENO5 (3 steps)"),
                        ("3d-mintime", "3D 101^3 min-time (lumped, short horizon)")):
        out = subprocess.run([sys.executable, "-m", "bench.levelset", "--memory-case", case],
                             capture_output=True, text=True, check=True).stdout.strip()
        print(f"peak memory {label}: {out} MB", flush=True)


def bench() -> None:
    for label, kw in (("float64, full grid", {}),
                      ("float64, active box", {"active_box": True}),
                      ("float32, full grid", {"dtype": "float32"}),
                      ("float32, active box", {"dtype": "float32", "active_box": True})):
        for diss in ("local", "global"):
            if diss == "global" and label != "float64, full grid":
                continue
            t0 = time.perf_counter()
            g, r = time_dependent(801, 2.5, dissipation=diss, **kw)
            wall = time.perf_counter() - t0
            err = _area_error(g, r.values, 2.5)
            print(f"time-dependent N=801 T=2.5 WENO5+RK3 LF-{diss}, {label}: {wall:7.1f} s "
                  f"({r.n_steps} steps, single run), area error {err:.2f} %", flush=True)
    t = median_time(lambda: min_time_run(801, 2.5), repeat=3, warmup=0)
    _, m = min_time_run(801, 2.5)
    print(f"min-time N=801 horizon 2.5: median {t:.1f} s over 3 ({m.n_iter} iterations)",
          flush=True)
    memory()


def _reference(T: float):
    """The exact BRS of the r = 0.01 disk clipped to the domain (at T = 2.5 its tips reach
    x1 = -+3.125)."""
    from shapely.geometry import box

    from verification.references import disk_reachable_set

    return disk_reachable_set("brs", T, 0.01).intersection(box(-3.0, -3.0, 3.0, 3.0))


def _area_error(g, values, T: float) -> float:
    from reach.geometry import compare_sets
    from reach.levelset import sublevel_polygon

    return compare_sets(sublevel_polygon(g, values), _reference(T))["area_error_pct"]


def table() -> None:
    from reach.geometry import compare_sets
    from reach.levelset import sublevel_polygon

    refs = {T: _reference(T) for T in T_LIST}
    print("| method | N | T [s] | area | exact area | area error % | underestimate % | wall s |")
    print("|---|---|---|---|---|---|---|---|")
    for n in (201, 401, 801):
        runs = []
        for name, kw in (("WENO5+RK3, LF local", {"dissipation": "local"}),
                         ("WENO5+RK3, LF global", {"dissipation": "global"}),
                         ("first order+RK1, LF local",
                          {"dissipation": "local", "scheme": "first", "time_order": 1})):
            t0 = time.perf_counter()
            g, r = time_dependent(n, 2.5, save=T_LIST, **kw)
            runs.append((name, {T: r.snapshots[T] for T in T_LIST}, time.perf_counter() - t0))
        t0 = time.perf_counter()
        g, m = min_time_run(n, 2.5)
        runs.append(("min-time (SL)", {T: m.value(T) for T in T_LIST},
                     time.perf_counter() - t0))
        for name, vals, wall in runs:
            for T in T_LIST:
                c = compare_sets(sublevel_polygon(g, vals[T]), refs[T])
                print(f"| {name} | {n} | {T:g} | {c['area']:.4f} | {c['area_true']:.4f} | "
                      f"{c['area_error_pct']:.2f} | {c['underestimate_pct']:.2f} | "
                      f"{wall:.1f} |", flush=True)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--table", action="store_true")
    p.add_argument("--memory", action="store_true", help="only the peak-memory cases")
    p.add_argument("--memory-case", choices=("2d", "2d-mintime", "3d", "3d-mintime"))
    p.add_argument("--lumped", action="store_true",
                   help="only the 101^3 lumped BRS at T = 0.3 s (time and peak memory)")
    a = p.parse_args()
    if a.lumped:
        lumped_brs()
    elif a.memory_case:
        memory_case(a.memory_case)
    elif a.table:
        table()
    elif a.memory:
        memory()
    else:
        bench()


if __name__ == "__main__":
    main()
