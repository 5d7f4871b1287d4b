"""`sfe study`: the thesis' analysis end to end, with our exact methods beside the thesis'.

A study is a list of parts (:mod:`verification.study_parts`). Each part's result is cached in
``DIR/.cache`` under a key made of the part name, its settings and a hash of the workbench's
source and data files, so a re-run reuses finished parts and an interrupted run resumes where
it stopped; every cache file is written atomically. The report (``report.md``, self-contained
``report.html``, ``figures/*.png``), the tables (``tables/*.csv``) and ``summary.json`` are
assembled from the parts at the end and move into ``DIR`` together, with ``sfe-manifest.json``
written last (:func:`verification.io.staged`): a reader that finds the manifest finds the set it
lists, never a mix of two runs.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path

from sysid import checks
from sysid.errors import InputError
from sysid.files import check_output_target, file_sha256, sources_sha256
from sysid.models import CONFIG_NAMES
from verification import io, result_set
from verification.report import Report
from verification.study_config import (
    LOG_PART_NAMES,
    PART_NAMES,
    STUDY_ACTUATORS,
    PartResult,
    StudyConfig,
    lag_set,
    load_study_config,
)
from verification.study_jobs import can_fork, run_parallel
from verification.study_log import LOG_PARTS
from verification.study_parts import PARTS, SPLIT_PARTS

__all__ = ["PART_NAMES", "LOG_PART_NAMES", "STUDY_ACTUATORS", "StudyConfig", "PartResult",
           "lag_set", "load_study_config", "run_study", "study_work", "code_hash"]

PACKAGES = ("sysid", "ocp", "reach", "verification")
#: files of the final set that are known before the run (checked up front)
FINAL_FILES = ("report.md", "report.html", "summary.json", io.MANIFEST)
FINAL_DIRS = ("tables", "figures", "models")

def code_hash(root: str | Path | None = None) -> str:
    """Hash of the workbench's Python sources and data files (it keys the part cache).

    Parameters
    ----------
    root : path, optional
        Directory holding the packages (default: this installation's).
    """
    return sources_sha256(root if root is not None else Path(__file__).resolve().parents[1],
                          PACKAGES)


def study_work(cfg: StudyConfig, jobs: int = 1) -> tuple[float, float]:
    """Size of the study's sampling work: ``(peak memory [bytes], trajectory-steps)``.

    Counts the Monte Carlo parts that will run (``cfg.selected``): the FRS, windows, tuning,
    return-time samples, safe envelopes and probabilistic envelopes; the maps, the OCP and the
    verification are of fixed, small size. With ``jobs`` parts at once, the peak is that of
    the ``jobs`` largest together.
    """
    from reach.frs import sample_work
    from reach.frs_sweep import sweep_work
    from reach.frs_tuning import tune_work
    from verification.study_uncertain import study_uncertain_work

    # a log study: one identified model per log, with its own lags and without
    n_m, n_a = (len(cfg.logs), 2) if cfg.logs else (len(cfg.models), len(cfg.actuators))
    tune_mem, tune_steps = tune_work(cfg.tune_n_traj, cfg.tune_realizations,
                                     len(cfg.tune_pc) * len(cfg.tune_nswitch), cfg.T, cfg.dt)
    sizes = {"frs": sweep_work(n_m, n_a, [cfg.T], cfg.n_traj, cfg.dt),
             "windows": sweep_work(n_m, n_a, cfg.windows, cfg.n_traj, cfg.dt),
             "tuning": (tune_mem, tune_steps * n_m),
             "brs": sample_work(cfg.brs_n_traj, cfg.T, cfg.dt, n_m),
             "envelope": sweep_work(n_m, n_a, [cfg.T], cfg.n_traj, cfg.dt),
             "uncertain": study_uncertain_work(cfg, n_m)}
    run = [sizes[p] for p in cfg.selected if p in sizes]
    return (sum(sorted(m for m, _ in run)[-jobs:]), sum(s for _, s in run))


def check_jobs(jobs: int) -> int:
    """``jobs`` (parts at once) as an int if :func:`run_study` can run them so: one, or
    several where processes fork (POSIX); else InputError."""
    jobs = checks.integer("jobs", jobs, lo=1)
    if jobs > 1 and not can_fork():
        raise InputError(f"jobs = {jobs} needs processes that fork (POSIX): give jobs = 1")
    return jobs


def _check_out(out: str | Path) -> Path:
    """``out`` as a Path if the study's final set can be written there (checked up front)."""
    if str(out).strip() == "":
        raise InputError("--out is empty: give a directory")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")
    for name in FINAL_FILES:
        check_output_target(out / name)
    for name in FINAL_DIRS:
        if (out / name).exists() and not (out / name).is_dir():
            raise InputError(f"output {out / name} exists and is not a directory")
    return out


def run_study(out: str | Path, cfg: StudyConfig, progress=lambda it, **kw: it,
              log=lambda msg: None, executor=None, jobs: int = 1) -> dict:
    """Run (or resume) the study into ``out``; returns ``summary.json``'s content.

    Parameters
    ----------
    out : path
        Output directory (created). Finished parts are cached in ``out/.cache``.
    cfg : StudyConfig
        Settings (validated).
    progress : callable
        Wraps the iteration over parts (a progress bar).
    log : callable
        Receives one line per part.
    executor : reach.executor.Executor, optional
        Where the sweeps of the parts that take one (``executor`` argument) run; results do
        not depend on it, so it is not part of the cache key. Default: serial.
    jobs : int
        Tasks run at once, each in a worker process (:mod:`verification.study_jobs`): the
        parts, and the pieces of those in :data:`~verification.study_parts.SPLIT_PARTS`. With
        a cluster ``executor`` their sweeps run on it. The numbers do not depend on it.

    Raises
    ------
    InputError
        If ``out`` is empty, not a directory, or an output name exists as something other than
        a regular file; checked before any part runs.
    """
    jobs = check_jobs(jobs)
    out = _check_out(out)
    result_set.recover(out)                               # a swap a killed run left
    cache_dir = out / ".cache"
    for stale in cache_dir.rglob(".*.tmp"):               # left by a killed run's write
        stale.unlink(missing_ok=True)
    code = code_hash()
    asked = cfg                                           # as given (models set below)
    results, reused, models, cfg = _compute_parts(cfg, cache_dir, code, progress, log,
                                                  executor, jobs)
    report = Report(f"Safe flight envelope study: quadcopter {cfg.axis} axis")
    command = ("sfe study " + " ".join(f"--log {p}" for p in cfg.logs)
               + (f" --axis {cfg.axis}" if cfg.axis != "pitch" else "") + f" --{cfg.mode}")
    report.text(f"Generated by `{command.replace('  ', ' ')}` (sfe-workbench, code {code}). "
                "Settings: " + ", ".join(f"{k}={v}" for k, v in asdict(asked).items()
                                         if not (asked.logs and k in ("models", "actuators")))
                + ". "
                "Thesis numbers are the published values of the TU Delft MSc thesis (2023); "
                "'ours' are computed here. Areas in rad*rad/s unless labelled deg*deg/s.")
    summary: dict = {"config": asdict(asked), "code": code, "reused_parts": reused}
    if models:
        summary["models"] = {m: f"models/{io.safe_name(m)}.toml" for m in models}
    with result_set.replaced(out, owned=(*FINAL_FILES, *FINAL_DIRS)) as stage:
        for res in results.values():
            report.blocks += res.report.blocks
            summary.update(res.summary)
            for tname, rows in res.tables.items():
                io.write_csv(stage / "tables" / f"{io.safe_name(tname)}.csv",
                             [_flat(r) for r in rows])
        for mname, path in models.items():
            io.write_text(stage / "models" / f"{io.safe_name(mname)}.toml",
                          Path(path).read_text())
        for m in results["roll"].summary["coupled_models"] if "roll" in results else ():
            io.write_text(stage / "models" / f"{io.safe_name(m['name'])}.toml", m["toml"])
        report.write(stage)
        io.write_json(stage / "summary.json", summary)
    return summary


def _compute_parts(cfg: StudyConfig, cache_dir: Path, code: str, progress, log, executor,
                   jobs: int) -> tuple[dict[str, PartResult], list[str], dict[str, str],
                                       StudyConfig]:
    """Every selected part's result, from the cache or run (``jobs`` at a time after the
    identification, whose models the later parts study): the results in the parts' order,
    the reused parts, the identified models (name -> cached file) and the settings with them.
    """
    digest = _digests()               # a file's content, not its path, keys the parts
    results: dict[str, PartResult] = {}
    reused: list[str] = []
    models: dict[str, str] = {}
    later: list[tuple[str, Path]] = []                   # parts for the worker processes
    serial = jobs <= 1
    for name in progress(list(cfg.selected), desc="study") if serial else cfg.selected:
        keys = (PARTS | LOG_PARTS)[name][2]
        cache = cache_dir / f"{name}-{_part_key(name, cfg, keys, code, digest)}.json"
        if cache.exists():
            results[name] = PartResult.from_json(json.loads(cache.read_text()))
            reused.append(name)
            log(f"{name}: reused from cache")
        elif serial or name == "identification":         # the later parts need its models
            log(f"{name}: running")
            results[name] = _run_part(name, cfg, executor)
            io.write_json(cache, results[name].to_json())
        else:
            later.append((name, cache))
        if name == "identification":
            models = _identified(results[name], cache_dir / "models")
            cfg = replace(cfg, models=tuple(models.values()), actuators=("own", "none"))
    if later:
        log(f"{', '.join(n for n, _ in later)}: running, {jobs} at a time")
        results |= _run_side_by_side(later, cfg, jobs, executor, progress, log)
    return {n: results[n] for n in cfg.selected}, reused, models, cfg


#: the study's tasks (parts, and pieces ``part.piece`` of :data:`SPLIT_PARTS`) by their share
#: of a study's time, the longest first (measured, docs/executor.md): the workers take them in
#: this order, so that the longest does not start last
HEAVY_FIRST = ("verification.levelset_lumped", "ocp_compare", "protection", "roll", "tuning",
               "verification.frs_mc", "verification.brs_grid", "ocp", "uncertain",
               "verification.levelset", "validation", "brs", "monitor")


def _heavy_rank(name: str, piece: str | None) -> int:
    """A task's place in :data:`HEAVY_FIRST`; the tasks not listed come after, in order."""
    label = name if piece is None else f"{name}.{piece}"
    return HEAVY_FIRST.index(label) if label in HEAVY_FIRST else len(HEAVY_FIRST)


def _pieces(name: str, cfg: StudyConfig) -> tuple[str | None, ...]:
    """A part's pieces (:data:`SPLIT_PARTS`); ``(None,)`` for a part that runs whole."""
    return SPLIT_PARTS[name][0](cfg) if name in SPLIT_PARTS else (None,)


def _run_side_by_side(parts: list[tuple[str, Path]], cfg: StudyConfig, jobs: int, executor,
                      progress, log) -> dict[str, PartResult]:
    """Run ``parts`` (name, cache file) ``jobs`` tasks at a time in worker processes, caching
    each part as it completes; a split part is merged here once its pieces are in. With a
    cluster ``executor`` each worker sends its sweeps there (workers then start from a fresh
    fork server: a process with a running Dask client must not fork)."""
    tasks = sorted(((n, p) for n, _ in parts for p in _pieces(n, cfg)),
                   key=lambda t: _heavy_rank(*t))               # the longest first (LPT)
    address = executor.address if executor is not None and executor.backend != "serial" \
        else None
    cache = dict(parts)
    pieces: dict[str, dict] = {n: {} for n in cache}
    expected = Counter(n for n, _ in tasks)                     # tasks per part
    done: dict[str, PartResult] = {}

    def finished(i: int, timed: tuple) -> None:
        (name, piece), (value, seconds) = tasks[i], timed
        log(f"{name if piece is None else f'{name}.{piece}'}: done in {seconds:.1f} s")
        if piece is None:
            res = PartResult.from_json(value)
        else:
            pieces[name][piece] = value
            if len(pieces[name]) < expected[name]:
                return
            res = _titled(name, SPLIT_PARTS[name][2](cfg, pieces[name]))
        io.write_json(cache[name], res.to_json())
        done[name] = res

    run_parallel(_task, [(n, p, cfg, address) for n, p in tasks], jobs, finished,
                 lambda it: progress(it, desc="study", total=len(tasks)),
                 lambda i: f"part {tasks[max(i, 0)][0]}",
                 start="forkserver" if address else "fork", preload=_PRELOAD)
    return done


#: what a fresh worker imports before its first task
_PRELOAD = ("verification.study",)


def _task(name: str, piece: str | None, cfg: StudyConfig, address: str | None
          ) -> tuple[object, float]:
    """A part (``piece`` None, in the cache's JSON form) or a piece's result, in a worker
    process, with its wall time [s]; its sweeps run on the scheduler at ``address`` if
    given."""
    from contextlib import nullcontext

    from reach.executor import Executor

    t0 = time.perf_counter()
    with Executor(scheduler=address) if address else nullcontext() as ex:
        res = (_run_part(name, cfg, ex).to_json() if piece is None
               else SPLIT_PARTS[name][1](cfg, piece, executor=ex))
    return res, time.perf_counter() - t0


def _run_part(name: str, cfg: StudyConfig, executor=None) -> PartResult:
    """Part ``name``'s result, its title heading the report blocks."""
    _, fn, _ = (PARTS | LOG_PARTS)[name]
    takes = "executor" in inspect.signature(fn).parameters
    return _titled(name, fn(cfg, executor=executor) if takes else fn(cfg))


def _titled(name: str, res: PartResult) -> PartResult:
    """``res`` with part ``name``'s title heading its report blocks."""
    res.report.blocks.insert(0, ("h", 2, (PARTS | LOG_PARTS)[name][0]))
    return res


def _part_key(name: str, cfg: StudyConfig, keys: tuple[str, ...], code: str,
              digest: Callable[[str], str | None]) -> str:
    """The cache key of a part: its name, its settings, the content (``digest``) of the logs
    and model files it reads, and the code hash."""
    settings = {k: getattr(cfg, k) for k in keys}
    if "logs" in keys:
        settings["log_sha256"] = [digest(p) for p in cfg.logs]
    if "models" in keys:                                  # an edited model file re-runs
        settings["model_sha256"] = [digest(m) for m in cfg.models]
    return hashlib.sha256(json.dumps([name, settings, code], sort_keys=True,
                                     default=str).encode()).hexdigest()[:16]


def _digests() -> Callable[[str], str | None]:
    """:func:`_file_sha256` for one run: each log and model file is read once."""
    memo: dict[str, str | None] = {}

    def digest(spec: str) -> str | None:
        if spec not in memo:
            memo[spec] = _file_sha256(spec)
        return memo[spec]

    return digest


def _file_sha256(spec: str) -> str | None:
    """SHA-256 of an input file's content; None for a built-in model name."""
    if spec in CONFIG_NAMES:
        return None
    return file_sha256(spec)


def _identified(res: PartResult, directory: Path) -> dict[str, str]:
    """Write the identification part's models as files named by their content; name -> path.

    The content hash in the name makes the parts that use a model re-run when it changes
    (their cache key holds the path).
    """
    paths = {}
    for m in res.summary["identified_models"]:
        digest = hashlib.sha256(m["toml"].encode()).hexdigest()[:12]
        path = directory / f"{io.safe_name(m['name'])}-{digest}.toml"
        if not path.exists():
            io.write_text(path, m["toml"])
        paths[m["name"]] = str(path)
    return paths


def _flat(row: dict) -> dict:
    return {k: (" ".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in v)
                if isinstance(v, (list, tuple)) else v) for k, v in row.items()}
