"""Executor benchmark: the thesis' full tuning grid serially and on local Dask workers.

The grid per configuration is :data:`reach.frs_tuning.PC_GRID` x :data:`NSWITCH_GRID` (110
settings, one task each) x 10 realizations x 1000 trajectories at T = 0.1 s. For each
configuration the serial run and the run on the workers alternate (so a change of the machine's
load hits both), and their rows must be identical. Target on a 2-core machine: speedup >= 1.7
with 2 workers, cluster start included.

Per-task overhead is reported three ways: the round trip of no-op tasks sent one per chunk
(scheduler and client time per task); the extra wall time per tuning task,
``(workers x parallel wall - serial wall) / tasks``; and the extra CPU time per tuning task
(workers' and client's CPU seconds against the serial run's), which a busy machine does not
distort the way it distorts wall times.

Run: ``python -m bench.executor`` (options: ``--models aft``, ``--workers 2``). The machine's
load average is printed before and after: on a busy machine the speedup is not meaningful.
"""

from __future__ import annotations

import argparse
import os
import time

from reach.executor import Executor, task_seed
from reach.frs_tuning import NSWITCH_GRID, PC_GRID, tune
from sysid.models import CONFIG_NAMES, load_model


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def worker_cpu(ex: Executor) -> float:
    """CPU seconds used so far by all worker processes."""
    return sum(ex._connect().run(time.process_time).values())


def noop_overhead(ex: Executor, n: int = 2000) -> tuple[float, float, float]:
    """Per task [s] of ``n`` no-op tasks sent one per chunk: wall time, CPU time of this
    process (client and scheduler) and of the workers."""
    ex.chunk = 1
    ex.map(task_seed, [{"seed": i} for i in range(100)])          # warm up
    t0, c0, w0 = time.perf_counter(), time.process_time(), worker_cpu(ex)
    ex.map(task_seed, [{"seed": i} for i in range(n)])
    wall, cpu, wcpu = (time.perf_counter() - t0, time.process_time() - c0,
                       worker_cpu(ex) - w0)
    ex.chunk = None
    return wall / n, cpu / n, wcpu / n


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", default=list(CONFIG_NAMES))
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    n_tasks = len(PC_GRID) * len(NSWITCH_GRID)
    print(f"{os.cpu_count()} cores, {load()}")
    t0 = time.perf_counter()
    ex = Executor(workers=args.workers).__enter__()
    start = time.perf_counter() - t0
    print(f"LocalCluster of {args.workers} workers: started in {start:.2f} s")
    try:
        wall, cpu, wcpu = noop_overhead(ex)
        print(f"no-op tasks, one per chunk: {wall * 1e3:.2f} ms wall, CPU {cpu * 1e3:.2f} ms "
              f"client + scheduler, {wcpu * 1e3:.2f} ms workers, per task")
        # the workers import the tuning code once (not counted)
        tune(load_model("neutral"), pc_grid=[0.5], nswitch_grid=[100.0], executor=ex)
        serial_total, par_total = 0.0, 0.0
        for name in args.models:
            m = load_model(name)
            t0, c0 = time.perf_counter(), time.process_time()
            ref = tune(m)
            ts, cs = time.perf_counter() - t0, time.process_time() - c0
            t0, c0, w0 = time.perf_counter(), time.process_time(), worker_cpu(ex)
            par = tune(m, executor=ex)
            tp, cp = time.perf_counter() - t0, time.process_time() - c0 + worker_cpu(ex) - w0
            serial_total, par_total = serial_total + ts, par_total + tp
            extra = (args.workers * tp - ts) / n_tasks
            extra_cpu = (cp - cs) / n_tasks
            print(f"{name:>13}: serial {ts:6.2f} s, {args.workers} workers {tp:6.2f} s, speedup "
                  f"{ts / tp:4.2f}; extra wall {extra * 1e3:6.2f} ms/task "
                  f"({100 * extra / (ts / n_tasks):4.1f} % of a task), extra CPU "
                  f"{extra_cpu * 1e3:6.2f} ms/task ({100 * extra_cpu / (cs / n_tasks):4.1f} % of "
                  f"its {cs / n_tasks * 1e3:.0f} ms); identical rows: "
                  f"{par['rows'] == ref['rows']}")
    finally:
        ex.close()
    print(f"all {len(args.models)}: serial {serial_total:.1f} s, {args.workers} workers "
          f"{par_total:.1f} s (+ {start:.1f} s cluster start): speedup "
          f"{serial_total / par_total:.2f} without the start, "
          f"{serial_total / (par_total + start):.2f} with it (target 1.7)")
    print(load())


if __name__ == "__main__":
    main()
