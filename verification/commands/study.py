"""`sfe study`: the complete study on the built-in configurations (the main job)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from verification.cli_common import (
    add_executor_args,
    check_work,
    emit,
    executor_from_args,
    int_at_least,
    progress,
)


def register(sub) -> None:
    p = sub.add_parser("study", help="run the whole study and write the report (main job)",
                       description="FRS per configuration, time windows, actuator effect, "
                       "MC tuning, return times (thesis law, exact law without and with angle "
                       "flips), grid BRS maps, OCP vs analytic and a verification summary; "
                       "writes report.html, report.md, figures/, tables/*.csv and summary.json "
                       "together with sfe-manifest.json. Finished parts are cached and reused.")
    p.add_argument("--out", default="sfe-study", help="output directory (sfe-study)")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="small sizes, <= 60 s (default)")
    size.add_argument("--full", action="store_true", help="the thesis' sizes")
    p.add_argument("--config", default=None, help="study settings TOML (see README)")
    p.add_argument("--log", action="append", default=None, metavar="LOG",
                   help="study the drone of this flight log (repeatable): identification with "
                   "its manoeuvres held out, envelope of the identified model, validation "
                   "against the manoeuvres")
    p.add_argument("--axis", choices=("pitch", "roll"), default=None,
                   help="with --log: the axis the log study identifies and studies (pitch; "
                   "roll: the logs' roll axis through the same parts)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar or log lines")
    p.add_argument("--jobs", type=int_at_least(1), default=None,
                   help="tasks run at once, each in its own process: the parts, and the "
                   "verification's four experiments (default: 2 on a machine with 2 or more "
                   "cores); with --workers or --scheduler their sweeps run on the cluster; the "
                   "numbers do not depend on it")
    add_executor_args(p)
    p.set_defaults(func=run)


def run(args) -> None:
    from verification.study import check_jobs, load_study_config, run_study, study_work
    from verification.study_jobs import default_jobs

    cfg = load_study_config(args.config, full=args.full, logs=args.log, axis=args.axis)
    ex = executor_from_args(args)                   # connects only when entered, below
    jobs = check_jobs(default_jobs() if args.jobs is None else args.jobs)
    memory, steps = study_work(cfg, jobs)
    check_work(args, "the study's Monte Carlo sampling", memory_bytes=memory, steps=steps)
    t0 = time.perf_counter()
    quiet = args.quiet or args.json

    def log(msg: str) -> None:
        if not quiet:
            sys.stderr.write(f"sfe study: {msg}\n")

    with ex:
        summary = run_study(args.out, cfg, lambda it, **kw: progress(it, args, **kw), log,
                            executor=ex, jobs=jobs)
    summary["wall_s"] = time.perf_counter() - t0
    out = Path(args.out)
    emit(args, summary, f"wrote {out / 'report.html'}, {out / 'report.md'}, "
         f"{out / 'tables'}/*.csv and {out / 'summary.json'} in {summary['wall_s']:.1f} s"
         + (f" (reused: {', '.join(summary['reused_parts'])})" if summary["reused_parts"]
            else ""))
