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
import sys
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from ocp.feedback import LAWS
from sysid.errors import InputError
from sysid.files import check_output_target, regular_input
from sysid.models import ACTUATOR_SETS, CONFIG_NAMES, load_model
from verification import io, result_set
from verification.report import Report

__all__ = ["PART_NAMES", "LOG_PART_NAMES", "StudyConfig", "PartResult", "load_study_config",
           "run_study", "study_work", "code_hash"]

PACKAGES = ("sysid", "ocp", "reach", "verification")
#: the study's parts, in the order they run and report (see :mod:`verification.study_parts`)
PART_NAMES = ("frs", "windows", "tuning", "brs", "brs_maps", "envelope", "uncertain", "ocp",
              "ocp_compare", "verification")
#: the parts of a study of flight logs (``logs`` set), in order: the envelope parts run on
#: the models identified from the logs (:mod:`verification.study_log`)
LOG_PART_NAMES = ("identification", "frs", "windows", "brs", "brs_maps", "envelope",
                  "uncertain", "validation")
#: actuator sets of a study: the tau sets, and ``own`` (a model file's own lags)
STUDY_ACTUATORS = (*ACTUATOR_SETS, "own")
#: files of the final set that are known before the run (checked up front)
FINAL_FILES = ("report.md", "report.html", "summary.json", io.MANIFEST)
FINAL_DIRS = ("tables", "figures", "models")

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@dataclass(frozen=True)
class StudyConfig:
    """Settings of a study (``--quick`` sizes by default; :meth:`full` gives the thesis').

    Times in [s]; ``models`` are built-in names or model files; ``parts`` selects which of
    :data:`PART_NAMES` run (empty: all). With ``logs`` (flight log paths) the study is of the
    logs' drones instead: :data:`LOG_PART_NAMES`, on the models identified from the logs with
    their own lags (``models`` and ``actuators`` are then set from the identification). Every
    field but ``mode`` can be set in a study TOML file (:func:`load_study_config`).
    """

    models: tuple[str, ...] = CONFIG_NAMES
    actuators: tuple[str, ...] = ACTUATOR_SETS
    T: float = 0.1
    windows: tuple[float, ...] = (0.05, 0.1, 0.15, 0.2)
    laws: tuple[str, ...] = LAWS
    n_traj: int = 1000
    dt: float = 0.001
    seed: int = 0
    tune_pc: tuple[float, ...] = (0.01, 0.1, 0.3, 0.5, 0.9)
    tune_nswitch: tuple[float, ...] = (50.0, 90.0, 100.0)
    tune_realizations: int = 3
    tune_n_traj: int = 500
    brs_n_traj: int = 300
    ocp_n: int = 8
    verify_quick: bool = True
    parts: tuple[str, ...] = ()
    logs: tuple[str, ...] = ()
    mode: str = "quick"

    @classmethod
    def full(cls, **kw) -> StudyConfig:
        """The thesis' sizes: full tuning grid, 10 realizations, 1000 trajectories."""
        from reach.frs_tuning import NSWITCH_GRID, PC_GRID

        base = dict(tune_pc=PC_GRID, tune_nswitch=tuple(float(x) for x in NSWITCH_GRID),
                    tune_realizations=10, tune_n_traj=1000, brs_n_traj=1000, ocp_n=50,
                    verify_quick=False, mode="full")
        return cls(**(base | kw))

    def validate(self) -> StudyConfig:
        """``self`` if every setting is valid.

        Raises
        ------
        InputError
            Naming the first invalid setting (ModelError for an unknown or bad model).
        """
        if not self.models:
            raise InputError("models: the list is empty")
        for log in self.logs:
            regular_input(log, "flight log")           # missing, a FIFO, a directory
        for m in () if self.logs else self.models:
            load_model(m, "none")                       # raises "unknown model ..."
        for a in self.actuators:
            if a not in STUDY_ACTUATORS:
                raise InputError(f"actuators: {a!r} is invalid: choose from "
                                 f"{', '.join(STUDY_ACTUATORS)}")
        for name in ("actuators", "windows", "laws", "tune_pc", "tune_nswitch"):
            if not getattr(self, name):
                raise InputError(f"{name}: the list is empty")
        for w in (self.T, *self.windows):
            if not (isinstance(w, (int, float)) and 0 < w < 1e3):
                raise InputError(f"windows: {w!r} is invalid: every window must be in "
                                 "(0, 1000) s")
        for law in self.laws:
            if law not in LAWS:
                raise InputError(f"laws: method {law!r} is unknown: choose from "
                                 f"{', '.join(LAWS)}")
        for name in ("n_traj", "tune_n_traj", "brs_n_traj", "ocp_n"):
            if getattr(self, name) < 3:
                raise InputError(f"{name} = {getattr(self, name)!r} is invalid: must be >= 3")
        if self.tune_realizations < 1:
            raise InputError(f"tune_realizations = {self.tune_realizations!r} is invalid: "
                             "must be >= 1")
        if not 0 < self.dt <= min(self.T, *self.windows):
            raise InputError(f"dt = {self.dt!r} is invalid: must be > 0 s and at most the "
                             "shortest window")
        names = self.part_names
        for part in self.parts:
            if part not in names:
                where = " in a log study" if self.logs else ""
                raise InputError(f"parts: {part!r} is unknown{where}: choose from "
                                 f"{', '.join(names)}")
        return self

    @property
    def part_names(self) -> tuple[str, ...]:
        """The parts this study can run: :data:`LOG_PART_NAMES` with logs, else
        :data:`PART_NAMES`."""
        return LOG_PART_NAMES if self.logs else PART_NAMES

    @property
    def selected(self) -> tuple[str, ...]:
        """The parts that run, in order (``parts``, or all of :attr:`part_names`); a log study
        always identifies first (the other parts need its models)."""
        return tuple(p for p in self.part_names if not self.parts or p in self.parts
                     or p == "identification")


def load_study_config(path: str | Path | None, full: bool = False,
                      logs: list[str] | None = None) -> StudyConfig:
    """Study settings from a TOML file (top-level keys or a ``[study]`` table).

    Keys are the fields of :class:`StudyConfig`; ``laws`` may also be spelled ``methods``.
    ``logs``, when given, replaces the file's ``logs``.

    Raises
    ------
    InputError
        If the file is missing or not a regular file (a FIFO is refused, never read), is not
        valid TOML, has an unknown key or a value of the wrong type or range.
    """
    cfg = StudyConfig.full() if full else StudyConfig()
    if logs:
        cfg = replace(cfg, logs=tuple(map(str, logs)))
    if path is None:
        return cfg.validate()
    path = regular_input(path, "study file")            # a FIFO would block the read
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise InputError(f"cannot read study file {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise InputError(f"study file {path} is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"study file {path} is not valid TOML ({exc})") from None
    except RecursionError:
        raise InputError(f"study file {path} is nested too deeply") from None
    data = data.get("study", data)
    if not isinstance(data, dict):
        raise InputError(f"study file {path}: study = {data!r} is invalid: must be a table "
                         "[study] of settings")
    if "methods" in data:
        data["laws"] = data.pop("methods")
    known = {f.name: f for f in fields(StudyConfig)}
    kw = {}
    for key, value in data.items():
        if key not in known or key == "mode":
            raise InputError(f"study file {path}: unknown key {key!r} (allowed: "
                             f"{', '.join(k for k in known if k != 'mode')}, methods)")
        kw[key] = _typed(path, key, value, getattr(cfg, key))
        if key == "parts" and not kw[key]:                # leave the key out to run all
            raise InputError(f"study file {path}: parts: the list is empty")
    if logs:
        kw["logs"] = tuple(map(str, logs))
    return replace(cfg, **kw).validate()


def _typed(path, key: str, value, default):
    """``value`` checked against the type of the field's default (lists become tuples)."""
    def bad(what: str):
        return InputError(f"study file {path}: {key} = {value!r} is invalid: must be {what}")

    if isinstance(default, tuple):
        if not isinstance(value, list):
            raise bad("a list")
        item = type(default[0]) if default else str
        if item is float and not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                     for v in value):
            raise bad("a list of numbers")
        if item is str and not all(isinstance(v, str) for v in value):
            raise bad("a list of strings")
        return tuple(float(v) if item is float else v for v in value)
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if isinstance(default, int):
        if not isinstance(value, int) or isinstance(value, bool):
            raise bad("an integer")
        return value
    if isinstance(default, float):
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise bad("a number")
        return float(value)
    return value


def code_hash(root: str | Path | None = None) -> str:
    """Hash of the workbench's Python sources and data files (it keys the part cache).

    Parameters
    ----------
    root : path, optional
        Directory holding the packages (default: this installation's).
    """
    h = hashlib.sha256()
    root = Path(root) if root is not None else Path(__file__).resolve().parents[1]
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*")):
            if f.suffix in (".py", ".toml") and "__pycache__" not in f.parts:
                h.update(str(f.relative_to(root)).encode())
                h.update(f.read_bytes())
    return h.hexdigest()[:16]


def study_work(cfg: StudyConfig) -> tuple[float, float]:
    """Size of the study's sampling work: ``(peak memory [bytes], trajectory-steps)``.

    Counts the Monte Carlo parts that will run (``cfg.selected``): the FRS, windows, tuning,
    return-time samples, safe envelopes and probabilistic envelopes; the maps, the OCP and the
    verification are of fixed, small size.
    """
    from reach.frs import sample_work
    from reach.frs_sweep import sweep_work
    from reach.frs_tuning import tune_work
    from verification.uncertainty import study_uncertain_work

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
    return (max((m for m, _ in run), default=0.0), sum(s for _, s in run))


@dataclass
class PartResult:
    """What a part contributes: summary entries, tables (rows of dicts) and report blocks."""

    summary: dict = field(default_factory=dict)
    tables: dict[str, list[dict]] = field(default_factory=dict)
    report: Report = field(default_factory=lambda: Report(""))

    def to_json(self) -> dict:
        """JSON-ready form (figures as base64) for the part cache."""
        import base64

        blocks = [list(b[:2]) + [base64.b64encode(b[2]).decode(), b[3]] if b[0] == "fig"
                  else list(b) for b in self.report.blocks]
        return {"summary": self.summary, "tables": self.tables, "blocks": blocks}

    @classmethod
    def from_json(cls, d: dict) -> PartResult:
        """Inverse of :meth:`to_json`."""
        import base64

        rep = Report("")
        rep.blocks = [("fig", b[1], base64.b64decode(b[2]), b[3]) if b[0] == "fig"
                      else tuple(b) for b in d["blocks"]]
        return cls(d["summary"], d["tables"], rep)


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
              log=lambda msg: None, executor=None) -> dict:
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

    Raises
    ------
    InputError
        If ``out`` is empty, not a directory, or an output name exists as something other than
        a regular file; checked before any part runs.
    """
    from verification.study_log import LOG_PARTS
    from verification.study_parts import PARTS

    out = _check_out(out)
    result_set.recover(out)                               # a swap a killed run left
    cache_dir = out / ".cache"
    for stale in cache_dir.rglob(".*.tmp"):               # left by a killed run's write
        stale.unlink(missing_ok=True)
    code = code_hash()
    # a log's content, not its path, keys the parts that read it
    log_hashes = [_file_sha256(p) for p in cfg.logs]
    results: dict[str, PartResult] = {}
    reused = []
    models: dict[str, str] = {}
    asked = cfg                                           # as given (models set below)
    for name in progress(list(cfg.selected), desc="study"):
        title, fn, keys = (PARTS | LOG_PARTS)[name]
        cache = cache_dir / f"{name}-{_part_key(name, cfg, keys, code, log_hashes)}.json"
        if cache.exists():
            results[name] = PartResult.from_json(json.loads(cache.read_text()))
            reused.append(name)
            log(f"{name}: reused from cache")
        else:
            log(f"{name}: running")
            takes = "executor" in inspect.signature(fn).parameters
            res = fn(cfg, executor=executor) if takes else fn(cfg)
            res.report.blocks.insert(0, ("h", 2, title))
            io.write_json(cache, res.to_json())
            results[name] = res
        if name == "identification":
            models = _identified(results[name], cache_dir / "models")
            cfg = replace(cfg, models=tuple(models.values()), actuators=("own", "none"))
    report = Report("Safe flight envelope study: quadcopter pitch axis")
    command = "sfe study " + " ".join(f"--log {p}" for p in cfg.logs) + f" --{cfg.mode}"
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
        report.write(stage)
        io.write_json(stage / "summary.json", summary)
    return summary


def _part_key(name: str, cfg: StudyConfig, keys: tuple[str, ...], code: str,
              log_hashes: list[str | None]) -> str:
    """The cache key of a part: its name, its settings, the content of the logs and model
    files it reads, and the code hash."""
    settings = {k: getattr(cfg, k) for k in keys}
    if "logs" in keys:
        settings["log_sha256"] = log_hashes
    if "models" in keys:                                  # an edited model file re-runs
        settings["model_sha256"] = [_file_sha256(m) for m in cfg.models]
    return hashlib.sha256(json.dumps([name, settings, code], sort_keys=True,
                                     default=str).encode()).hexdigest()[:16]


def _file_sha256(spec: str) -> str | None:
    """SHA-256 of an input file's content; None for a built-in model name."""
    if spec in CONFIG_NAMES:
        return None
    return hashlib.sha256(Path(spec).read_bytes()).hexdigest()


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
