"""Shared pieces of the `sfe` subcommands: argument types, model options, output, progress."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Iterable

from sysid.models import ACTUATOR_SETS, PitchModel, load_model
from verification.io import dumps


class UserError(ValueError):
    """A mistake in the user's input; the CLI prints it as one line and exits with status 2."""


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr and status 2."""

    def error(self, message: str):  # noqa: D102
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return v


def finite_float(text: str) -> float:
    return _number(text)


def positive_float(text: str) -> float:
    v = _number(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text} must be > 0")
    return v


def nonneg_float(text: str) -> float:
    v = _number(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text} must be >= 0")
    return v


def int_at_least(lo: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"{text} must be >= {lo}")
        return v
    return parse


def add_model_args(p: argparse.ArgumentParser, multiple: bool = False) -> None:
    """``--model`` (name or TOML path; several if ``multiple``) and ``--actuator``."""
    p.add_argument("--model", required=True, nargs="+" if multiple else None,
                   help="aft, half-aft, neutral, half-forward, forward, or a model .toml path"
                   + (" (several to overlay)" if multiple else ""))
    p.add_argument("--actuator", choices=ACTUATOR_SETS, default=None,
                   help="rotor lag set; none = no actuator dynamics (default: the model file's "
                   "own tau_s, else default)")


def add_output_args(p: argparse.ArgumentParser, out: bool = True) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout only")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    if out:
        p.add_argument("--out", default=None, help="directory for arrays, tables and figures")


def models_from_args(args) -> list[PitchModel]:
    names = args.model if isinstance(args.model, list) else [args.model]
    return [load_model(n, args.actuator) for n in names]


def emit(args, result: dict, text: str | None = None) -> None:
    """Print ``result`` as JSON (``--json``) or a short human summary."""
    if getattr(args, "json", False):
        sys.stdout.write(dumps(result) + "\n")
    else:
        sys.stdout.write((text if text is not None else dumps(result)) + "\n")


def progress(iterable: Iterable, args=None, **kw):
    """A tqdm bar on a terminal; silent with --quiet/--json or when stderr is not a TTY."""
    from tqdm.auto import tqdm

    quiet = args is not None and (getattr(args, "quiet", False) or getattr(args, "json", False))
    return tqdm(iterable, disable=quiet or not sys.stderr.isatty(), file=sys.stderr,
                leave=False, **kw)
