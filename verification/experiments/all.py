"""`sfe verify all`: every verification experiment into one directory, with an index page."""

from __future__ import annotations

import time
from pathlib import Path

from verification import io
from verification.cli_common import add_executor_args, executor_from_args
from verification.report import Report

NAME = "all"
HELP = "run every verification experiment into one directory with an index page"
#: runs beside the experiments' defaults: folder -> (experiment, arguments)
VARIANTS = {"levelset-lumped": ("levelset", ["--system", "lumped", "--model", "neutral"])}


def add_arguments(p) -> None:
    p.set_defaults(all_default_out="sfe-verify")
    add_executor_args(p)


def run(args) -> dict:
    """Run every other experiment into ``args.out/NAME`` (and each of :data:`VARIANTS` into
    its folder) and write ``index.{md,html,json}``."""
    from verification.cli import build_parser
    from verification.commands.verify import experiments

    out = Path(args.out or args.all_default_out)
    shown = Path(getattr(args, "final_out", None) or out)     # where the files end up
    index = Report("Verification index")
    index.text("Each experiment's own report is in its folder; rerun one with the command "
               "shown.")
    results, rows = {}, []
    # one cluster for every experiment that runs on an executor (--workers starts it once)
    with executor_from_args(args) as ex:
        runs = [(n, n, []) for n in experiments() if n != NAME]
        runs += [(folder, n, extra) for folder, (n, extra) in VARIANTS.items()]
        for folder, name, extra in runs:
            argv = ["verify", name, *extra, "--seed", str(args.seed)]
            argv += ["--quick"] if args.quick else []
            argv += ["--quiet"] if args.quiet or args.json else []
            t0 = time.perf_counter()
            sub_args = build_parser().parse_args(argv + ["--out", str(out / folder)])
            if hasattr(sub_args, "scheduler") and ex.backend != "serial":
                sub_args.scheduler = ex.address
                argv += ([f"--workers {ex.workers}"] if ex.workers
                         else [f"--scheduler {ex.scheduler}"])
            argv += ["--out", str(shown / folder)]
            res = experiments()[name].run(sub_args)
            wall = time.perf_counter() - t0
            results[folder] = res
            reports = sorted(p.name for p in (out / folder).glob("*.md"))
            rows.append({"experiment": folder, "command": "sfe " + " ".join(argv),
                         "wall_s": wall, "report": f"{folder}/{reports[0]}" if reports else "-"})
    index.table(rows, [("experiment", "experiment"), ("command", "command"),
                       ("wall_s", "wall [s]"), ("report", "report")], ".3g")
    paths = index.write(out, "index")
    io.write_json(out / "index.json", {"experiments": rows})
    return {"experiments": rows, "index": str(shown / paths["html"].name),
            "results": {k: {kk: vv for kk, vv in v.items() if kk != "rows"}
                        for k, v in results.items()}}
