"""`sfe study`: the thesis' analysis end to end, with our exact methods beside the thesis'.

A study is a list of parts (:mod:`verification.study_parts`). Each part's result is cached in
``DIR/.cache`` under a key made of the part name, its settings and a hash of the workbench's
source and data files, so a re-run reuses finished parts and an interrupted run resumes where
it stopped; every file is written atomically. The report (``report.md``, self-contained
``report.html``), the tables (``tables/*.csv``) and ``summary.json`` are assembled from the
parts at the end.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from ocp.feedback import LAWS
from sysid.models import ACTUATOR_SETS, CONFIG_NAMES, load_model
from verification import io
from verification.report import Report

PACKAGES = ("sysid", "ocp", "reach", "verification")

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@dataclass(frozen=True)
class StudyConfig:
    """Settings of a study (``--quick`` sizes by default; :meth:`full` gives the thesis')."""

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
        for m in self.models:
            load_model(m, "none")                       # raises "unknown model ..."
        for a in self.actuators:
            if a not in ACTUATOR_SETS:
                raise ValueError(f"actuators: {a!r} is invalid: choose from "
                                 f"{', '.join(ACTUATOR_SETS)}")
        for w in (self.T, *self.windows):
            if not (isinstance(w, (int, float)) and w > 0):
                raise ValueError(f"windows: {w!r} is invalid: every window must be > 0 s")
        for law in self.laws:
            if law not in LAWS:
                raise ValueError(f"laws: method {law!r} is unknown: choose from "
                                 f"{', '.join(LAWS)}")
        for name in ("n_traj", "tune_n_traj", "brs_n_traj", "ocp_n"):
            if getattr(self, name) < 3:
                raise ValueError(f"{name} = {getattr(self, name)!r} is invalid: must be >= 3")
        if not self.dt > 0:
            raise ValueError(f"dt = {self.dt!r} is invalid: must be > 0 s")
        if not self.models:
            raise ValueError("models: the list is empty")
        return self


def load_config(path: str | Path | None, full: bool = False) -> StudyConfig:
    """Study settings from a TOML file (top-level keys or a ``[study]`` table).

    Keys are the fields of :class:`StudyConfig`; ``laws`` may also be spelled ``methods``.
    """
    cfg = StudyConfig.full() if full else StudyConfig()
    if path is None:
        return cfg.validate()
    try:
        data = tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise ValueError(f"cannot read study file {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"study file {path} is not valid TOML ({exc})") from None
    data = data.get("study", data)
    if "methods" in data:
        data["laws"] = data.pop("methods")
    known = {f.name: f for f in fields(StudyConfig)}
    kw = {}
    for key, value in data.items():
        if key not in known or key == "mode":
            raise ValueError(f"study file {path}: unknown key {key!r} (allowed: "
                             f"{', '.join(k for k in known if k != 'mode')}, methods)")
        kw[key] = _typed(path, key, value, getattr(cfg, key))
    return replace(cfg, **kw).validate()


def _typed(path, key: str, value, default):
    """``value`` checked against the type of the field's default (lists become tuples)."""
    def bad(what: str):
        return ValueError(f"study file {path}: {key} = {value!r} is invalid: must be {what}")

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


def code_hash() -> str:
    """Hash of the workbench's Python sources and data files (invalidates the cache)."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parents[1]
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*")):
            if f.suffix in (".py", ".toml") and "__pycache__" not in f.parts:
                h.update(str(f.relative_to(root)).encode())
                h.update(f.read_bytes())
    return h.hexdigest()[:16]


@dataclass
class PartResult:
    """What a part contributes: summary entries, tables and report blocks."""

    summary: dict = field(default_factory=dict)
    tables: dict[str, list[dict]] = field(default_factory=dict)
    report: Report = field(default_factory=lambda: Report(""))

    def to_json(self) -> dict:
        import base64

        blocks = [list(b[:2]) + [base64.b64encode(b[2]).decode(), b[3]] if b[0] == "fig"
                  else list(b) for b in self.report.blocks]
        return {"summary": self.summary, "tables": self.tables, "blocks": blocks}

    @classmethod
    def from_json(cls, d: dict) -> PartResult:
        import base64

        rep = Report("")
        rep.blocks = [("fig", b[1], base64.b64decode(b[2]), b[3]) if b[0] == "fig"
                      else tuple(b) for b in d["blocks"]]
        return cls(d["summary"], d["tables"], rep)


def run_study(out: Path, cfg: StudyConfig, progress=lambda it, **kw: it,
              log=lambda msg: None) -> dict:
    """Run (or resume) the study into ``out``; returns ``summary.json``'s content."""
    from verification.study_parts import PARTS

    out = Path(out)
    code = code_hash()
    results: dict[str, PartResult] = {}
    reused = []
    for name, (title, fn, keys) in progress(list(PARTS.items()), desc="study"):
        settings = {k: getattr(cfg, k) for k in keys}
        key = hashlib.sha256(json.dumps([name, settings, code], sort_keys=True,
                                        default=str).encode()).hexdigest()[:16]
        cache = out / ".cache" / f"{name}-{key}.json"
        if cache.exists():
            results[name] = PartResult.from_json(json.loads(cache.read_text()))
            reused.append(name)
            log(f"{name}: reused from cache")
            continue
        log(f"{name}: running")
        res = fn(cfg)
        res.report.blocks.insert(0, ("h", 2, title))
        io.write_json(cache, res.to_json())
        results[name] = res
    report = Report("Safe flight envelope study: quadcopter pitch axis")
    report.text(f"Generated by `sfe study --{cfg.mode}` (sfe-workbench, code {code}). "
                "Settings: " + ", ".join(f"{k}={v}" for k, v in asdict(cfg).items()) + ". "
                "Thesis numbers are from SPEC.md (TU Delft MSc thesis, 2023); 'ours' are "
                "computed here. Areas in rad*rad/s unless labelled deg*deg/s.")
    summary: dict = {"config": asdict(cfg), "code": code, "reused_parts": reused}
    for res in results.values():
        report.blocks += res.report.blocks
        summary.update(res.summary)
        for tname, rows in res.tables.items():
            io.write_csv(out / "tables" / f"{tname}.csv", [_flat(r) for r in rows])
    report.write(out)
    io.write_json(out / "summary.json", summary)
    return summary


def _flat(row: dict) -> dict:
    return {k: (" ".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in v)
                if isinstance(v, (list, tuple)) else v) for k, v in row.items()}
