"""How an experiment runs, apart from what it computes: the base of every experiment's settings.

An experiment module (:mod:`verification.experiments`) defines ``Config``, a frozen dataclass
derived from :class:`RunOptions` with the experiment's own fields, and ``run(config) -> dict``.
`sfe verify NAME` builds the config from its options (:func:`config_from_args`); the study and
`sfe verify all` build it directly, without a command line.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, fields
from typing import TypeVar

from verification.cli_common import MAX_MEMORY_GB, MAX_STEPS

__all__ = ["RunOptions", "ExperimentResult", "config_from_args", "cli_flags"]


@dataclass(frozen=True)
class RunOptions:
    """Options every experiment takes.

    Attributes
    ----------
    seed : base seed of every random draw
    quick : CI-sized run (each experiment says what it shrinks)
    out : directory of the report files (None: none written); final_out is where they end up
        when ``out`` is a staging directory
    quiet : no progress bars (``json`` too, as on the command line)
    workers, scheduler, checkpoint : executor of the experiment's tasks
        (:func:`verification.cli_common.executor_from_args`) and its results file
    max_memory_gb, max_steps : work limits (:func:`verification.cli_common.check_work`)
    """

    seed: int = 0
    quick: bool = False
    out: str | None = None
    final_out: str | None = None
    quiet: bool = True
    json: bool = False
    workers: int | None = None
    scheduler: str | None = None
    checkpoint: str | None = None
    max_memory_gb: float = MAX_MEMORY_GB
    max_steps: float = MAX_STEPS


@dataclass(frozen=True)
class ExperimentResult:
    """What an experiment's ``run`` returns to its callers (the CLI, the study, `verify all`).

    Attributes
    ----------
    rows : list of dict
        One row per case (the rows of its CSV and report table).
    checks : list of dict
        Its checked claims ``{"claim", "held", "detail"}`` (:func:`verification.report.verdict`).
    fields : dict
        Everything else, JSON-ready: settings, headline numbers, file paths.
    """

    rows: list[dict] = field(default_factory=list)
    checks: list[dict] = field(default_factory=list)
    fields: dict = field(default_factory=dict)

    @classmethod
    def of(cls, result: dict) -> ExperimentResult:
        """The result of an experiment's JSON dict (its ``rows`` and ``checks`` split off)."""
        rest = {k: v for k, v in result.items() if k not in ("rows", "checks")}
        return cls(list(result.get("rows", [])), list(result.get("checks", [])), rest)

    def to_json(self) -> dict:
        """The JSON `sfe verify NAME --json` prints: the fields, ``rows`` and ``checks``."""
        out = {"rows": self.rows, **self.fields}
        if self.checks:
            out["checks"] = self.checks
        return out


C = TypeVar("C", bound=RunOptions)


def config_from_args(cls: type[C], args: argparse.Namespace) -> C:
    """The config of class ``cls`` from parsed options: every field the namespace has."""
    return cls(**{f.name: getattr(args, f.name) for f in fields(cls) if hasattr(args, f.name)})


def cli_flags(changes: dict) -> list[str]:
    """The `sfe verify` options that set ``changes`` (field -> value), for a rerun line."""
    out: list[str] = []
    for k, v in changes.items():
        flag = "--" + k.replace("_", "-")
        if v is True:
            out.append(flag)
        elif v not in (False, None):
            out += [flag, *(map(str, v) if isinstance(v, (list, tuple)) else [str(v)])]
    return out
