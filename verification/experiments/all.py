"""`sfe verify all`: every verification experiment into one directory, with an index page."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

from verification import io
from verification.cli_common import add_executor_args, executor_from_args
from verification.experiment_config import ExperimentResult, RunOptions, cli_flags
from verification.report import Report

NAME = "all"
HELP = "run every verification experiment into one directory with an index page"
#: runs beside the experiments' defaults: folder -> (experiment, settings)
VARIANTS = {"levelset-lumped": ("levelset", {"system": "lumped", "model": "neutral"})}
#: the output directory without --out
DEFAULT_OUT = "sfe-verify"


@dataclass(frozen=True)
class Config(RunOptions):
    """Settings of `sfe verify all` (those of every experiment it runs)."""


def add_arguments(p) -> None:
    p.set_defaults(all_default_out=DEFAULT_OUT)
    add_executor_args(p)


def run(opts: Config) -> ExperimentResult:
    """Run every other experiment into ``opts.out/NAME`` (and each of :data:`VARIANTS` into
    its folder) and write ``index.{md,html,json}``."""
    from verification.commands.verify import experiments

    out = Path(opts.out or DEFAULT_OUT)
    shown = Path(opts.final_out or out)                       # where the files end up
    index = Report("Verification index")
    index.text("Each experiment's own report is in its folder; rerun one with the command "
               "shown.")
    results, rows = {}, []
    # one cluster for every experiment that runs on an executor (--workers starts it once)
    with executor_from_args(opts) as ex:
        runs = [(n, n, {}) for n in experiments() if n != NAME]
        runs += [(folder, n, extra) for folder, (n, extra) in VARIANTS.items()]
        for folder, name, extra in runs:
            mod = experiments()[name]
            argv = ["verify", name, *cli_flags(extra), "--seed", str(opts.seed)]
            argv += ["--quick"] if opts.quick else []
            argv += ["--quiet"] if opts.quiet or opts.json else []
            t0 = time.perf_counter()
            sub = mod.Config(**extra, seed=opts.seed, quick=opts.quick,
                             quiet=opts.quiet or opts.json, out=str(out / folder),
                             max_memory_gb=opts.max_memory_gb, max_steps=opts.max_steps)
            if getattr(mod, "USES_EXECUTOR", False) and ex.backend != "serial":
                sub = replace(sub, scheduler=ex.address)
                argv += ([f"--workers {ex.workers}"] if ex.workers
                         else [f"--scheduler {ex.scheduler}"])
            argv += ["--out", str(shown / folder)]
            res = mod.run(sub).to_json()
            wall = time.perf_counter() - t0
            results[folder] = res
            reports = sorted(p.name for p in (out / folder).glob("*.md"))
            rows.append({"experiment": folder, "command": "sfe " + " ".join(argv),
                         "wall_s": wall, "report": f"{folder}/{reports[0]}" if reports else "-"})
    index.table(rows, [("experiment", "experiment"), ("command", "command"),
                       ("wall_s", "wall [s]"), ("report", "report")], ".3g")
    paths = index.write(out, "index")
    io.write_json(out / "index.json", {"experiments": rows})
    return ExperimentResult.of({"experiments": rows, "index": str(shown / paths["html"].name),
            "results": {k: {kk: vv for kk, vv in v.items() if kk != "rows"}
                        for k, v in results.items()}})
