"""`sfe verify NAME`: verification experiments against closed forms.

With ``--out`` (``sfe verify all`` always has one) the experiment writes into a staging
directory whose files move into ``--out`` together, the manifest last
(:func:`verification.io.staged`): a failed or interrupted run leaves ``--out`` as it was.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import replace

import verification.experiments as experiments_pkg
from verification import io
from verification.cli_common import Parser, add_output_args, emit, int_at_least
from verification.experiment_config import config_from_args


def experiments() -> dict:
    """Experiment modules by CLI name."""
    mods = {}
    for info in pkgutil.iter_modules(experiments_pkg.__path__):
        mod = importlib.import_module(f"verification.experiments.{info.name}")
        if hasattr(mod, "NAME"):            # an experiment; other modules are its pieces
            mods[mod.NAME] = mod
    return dict(sorted(mods.items()))


def register(sub) -> None:
    p = sub.add_parser("verify", help="verification experiments against closed forms",
                       description="Run a verification experiment (science §6).")
    names = p.add_subparsers(dest="experiment", metavar="NAME", parser_class=Parser)
    names.required = True
    for name, mod in experiments().items():
        q = names.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(q)
        q.add_argument("--quick", action="store_true", help="CI-sized run (<= 30 s)")
        q.add_argument("--seed", type=int_at_least(0), default=0, help="random seed (default 0)")
        add_output_args(q)
        q.set_defaults(func=lambda args, mod=mod: emit(args, run_staged(mod, args)))


def run_staged(mod, args) -> dict:
    """Run experiment ``mod`` on the config of the parsed options ``args``, with its outputs
    staged into ``--out`` (if any).

    The experiment sees the staging directory as ``config.out`` and the final directory as
    ``config.final_out``; paths in its result are given under the final directory.
    """
    config = config_from_args(mod.Config, args)
    if hasattr(mod, "check"):               # refuse oversized work before touching --out
        mod.check(config)
    out = config.out if config.out is not None else getattr(args, "all_default_out", None)
    if out is None:
        return mod.run(config).to_json()
    with io.staged(out) as stage:
        result = mod.run(replace(config, out=str(stage), final_out=str(out))).to_json()
    return _moved(result, str(stage), str(out))


def _moved(obj, stage: str, out: str):
    """``obj`` with every string path under ``stage`` re-rooted under ``out``."""
    if isinstance(obj, dict):
        return {k: _moved(v, stage, out) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_moved(v, stage, out) for v in obj]
    if isinstance(obj, str):
        return obj.replace(stage, out)
    return obj
