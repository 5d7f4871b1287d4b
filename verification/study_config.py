"""The study's shared types: its settings (:class:`StudyConfig`, read from a study TOML by
:func:`load_study_config`), the part names, what a part returns (:class:`PartResult`) and the
lag-set rule of the lagged parts. A leaf of the study: the parts and the runner import it, it
imports neither."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from ocp.feedback import LAWS
from sysid.axes import AXES
from sysid.errors import InputError
from sysid.files import regular_input
from sysid.models import ACTUATOR_SETS, CONFIG_NAMES, load_model
from verification.report import Report

__all__ = ["PART_NAMES", "LOG_PART_NAMES", "STUDY_ACTUATORS", "StudyConfig", "PartResult",
           "load_study_config", "lag_set", "model_names"]

#: the study's parts, in the order they run and report (see :mod:`verification.study_parts`)
PART_NAMES = ("frs", "windows", "tuning", "brs", "brs_maps", "envelope", "uncertain", "ocp",
              "ocp_compare", "verification")
#: the parts of a study of flight logs (``logs`` set), in order: the envelope parts run on
#: the models identified from the logs (:mod:`verification.study_log`)
LOG_PART_NAMES = ("identification", "frs", "windows", "brs", "brs_maps", "envelope",
                  "uncertain", "validation", "monitor", "protection", "roll")
#: actuator sets of a study: the tau sets, and ``own`` (a model file's own lags)
STUDY_ACTUATORS = (*ACTUATOR_SETS, "own")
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
    their own lags (``models`` and ``actuators`` are then set from the identification), on
    ``axis`` (pitch, or roll: the logs' roll axis through the same parts). The protection part
    replays each log with and without the safety filter at ``protect_T_back`` [s], nominal
    and with the rotor of ``protect_degrade`` (``MOTOR:FRACTION@T_S``) cut. Every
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
    axis: str = "pitch"
    protect_T_back: float = 0.2
    protect_degrade: str = "2:0.6@30"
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
        if self.axis not in AXES:
            raise InputError(f"axis: {self.axis!r} is invalid: choose one of {', '.join(AXES)}")
        if self.axis != "pitch" and not self.logs:
            raise InputError(f"axis: {self.axis!r} needs --log: the built-in thesis "
                             "configurations have no roll data")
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
        if not (isinstance(self.protect_T_back, (int, float)) and 0 < self.protect_T_back < 1e3):
            raise InputError(f"protect_T_back = {self.protect_T_back!r} is invalid: must be in "
                             "(0, 1000) s")
        from verification.replay_config import parse_degrade

        parse_degrade(self.protect_degrade)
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
                      logs: list[str] | None = None, axis: str | None = None) -> StudyConfig:
    """Study settings from a TOML file (top-level keys or a ``[study]`` table).

    Keys are the fields of :class:`StudyConfig`; ``laws`` may also be spelled ``methods``.
    ``logs`` and ``axis``, when given, replace the file's.

    Raises
    ------
    InputError
        If the file is missing or not a regular file (a FIFO is refused, never read), is not
        valid TOML, has an unknown key or a value of the wrong type or range.
    """
    cfg = StudyConfig.full() if full else StudyConfig()
    given = ({"logs": tuple(map(str, logs))} if logs else {}) | ({"axis": axis} if axis else {})
    cfg = replace(cfg, **given)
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
    return replace(cfg, **(kw | given)).validate()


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


def lag_set(cfg: StudyConfig) -> str:
    """The actuator set of the lagged parts (tuning, returns, maps): ``default`` if studied,
    else the first studied set other than ``none`` (``own`` in a log study: the identified
    lags), else ``none``."""
    if "default" in cfg.actuators:
        return "default"
    return next((a for a in cfg.actuators if a != "none"), "none")


def model_names(cfg: StudyConfig) -> dict[str, str]:
    """Model spec (name or file) -> the model's name, as results label it."""
    return {m: load_model(m, "none").name for m in cfg.models}
