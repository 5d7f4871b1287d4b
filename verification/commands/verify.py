"""`sfe verify NAME`: verification experiments against closed forms (SPEC §6)."""

from __future__ import annotations

import importlib
import pkgutil

import verification.experiments as experiments_pkg
from verification.cli_common import Parser, add_output_args, emit


def experiments() -> dict:
    """Experiment modules by CLI name."""
    mods = {}
    for info in pkgutil.iter_modules(experiments_pkg.__path__):
        mod = importlib.import_module(f"verification.experiments.{info.name}")
        mods[mod.NAME] = mod
    return dict(sorted(mods.items()))


def register(sub) -> None:
    p = sub.add_parser("verify", help="verification experiments against closed forms",
                       description="Run a verification experiment (SPEC §6).")
    names = p.add_subparsers(dest="experiment", metavar="NAME", parser_class=Parser)
    names.required = True
    for name, mod in experiments().items():
        q = names.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(q)
        q.add_argument("--quick", action="store_true", help="CI-sized run (<= 30 s)")
        q.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
        add_output_args(q)
        q.set_defaults(func=lambda args, mod=mod: emit(args, mod.run(args)))
