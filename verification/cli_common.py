"""Shared pieces of the `sfe` subcommands: argument types, model options, work limits, output,
progress."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Iterable

from sysid.axes import AXES
from sysid.errors import InputError, WorkSizeError
from sysid.models import ACTUATOR_SETS, PitchModel, load_model
from verification.io import dumps

__all__ = ["InputError", "WorkSizeError", "Parser", "add_executor_args", "add_limit_args",
           "check_work", "executor_from_args"]

#: default work limits; ``--max-memory-gb`` and ``--max-steps`` raise them
MAX_MEMORY_GB = 4.0
MAX_STEPS = 5e9
class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr and status 2."""

    def error(self, message: str):  # noqa: D102
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


def finite_float(text: str) -> float:
    """A finite float (argparse type)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return v


def positive_float(text: str) -> float:
    v = finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text} must be > 0")
    return v


def nonneg_float(text: str) -> float:
    v = finite_float(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text} must be >= 0")
    return v


def unit_fraction(text: str) -> float:
    """argparse type: a number in [0, 1)."""
    v = nonneg_float(text)
    if not v < 1:
        raise argparse.ArgumentTypeError(f"{text} must be < 1")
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
    add_axis_arg(p)


def add_axis_arg(p: argparse.ArgumentParser,
                 help: str = "the model's axis (pitch; roll reads the model file's [roll] "
                             "table)") -> None:
    """``--axis pitch|roll`` (default pitch)."""
    p.add_argument("--axis", choices=AXES, default="pitch", help=help)


def model_from_args(args) -> PitchModel:
    """The model of ``--model``, ``--actuator`` and ``--axis``."""
    return load_model(args.model, args.actuator, getattr(args, "axis", "pitch"))


def add_limit_args(p: argparse.ArgumentParser) -> None:
    """``--max-memory-gb`` and ``--max-steps``: the limits :func:`check_work` enforces."""
    g = p.add_argument_group("work limits")
    g.add_argument("--max-memory-gb", type=positive_float, default=MAX_MEMORY_GB,
                   help=f"refuse work whose arrays need more memory [GB] ({MAX_MEMORY_GB:g})")
    g.add_argument("--max-steps", type=positive_float, default=MAX_STEPS,
                   help="refuse work of more elementary steps (state updates, grid-node "
                   f"updates, solver evaluations) than this ({MAX_STEPS:.0e})")


def check_work(args, what: str, *, memory_bytes: float = 0.0, steps: float = 0.0) -> None:
    """Refuse work beyond the limits of ``args`` before any of it is allocated or run.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments carrying ``max_memory_gb`` and ``max_steps`` (see
        :func:`add_limit_args`; every ``sfe`` command has them).
    what : str
        What the work is, for the message, e.g. ``"1000 trajectories x 1e7 steps"``.
    memory_bytes : float
        Peak memory the work's arrays need [bytes].
    steps : float
        Elementary steps it runs (trajectory-steps, grid-node updates, ...).

    Raises
    ------
    WorkSizeError
        With one line giving the size, the limit and the option that raises it.
    """
    mem_gb = float(memory_bytes) / 1e9
    limit_gb = getattr(args, "max_memory_gb", MAX_MEMORY_GB)
    if not math.isfinite(mem_gb) or mem_gb > limit_gb:
        raise WorkSizeError(f"{what} needs about {mem_gb:.3g} GB of memory, above the limit "
                            f"{limit_gb:g} GB (raise it with --max-memory-gb)")
    limit_steps = getattr(args, "max_steps", MAX_STEPS)
    if not math.isfinite(float(steps)) or steps > limit_steps:
        raise WorkSizeError(f"{what} is {float(steps):.3g} steps, above the limit "
                            f"{limit_steps:.3g} (raise it with --max-steps)")


def out_dir(text: str) -> str:
    """A non-empty output directory name (argparse type), checked before any work starts."""
    if not text.strip():
        raise argparse.ArgumentTypeError("--out is empty: give a directory")
    return text


def add_output_args(p: argparse.ArgumentParser, out: bool = True) -> None:
    """``--json``, ``--quiet`` and (if ``out``) ``--out DIR``."""
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout only")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    if out:
        p.add_argument("--out", type=out_dir, default=None,
                       help="directory for arrays, tables and figures")


def _address(text: str) -> str:
    from reach.scheduler_address import parse_address
    from sysid.errors import InputError

    try:
        return parse_address(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _worker_count(text: str) -> int:
    from reach.executor import MAX_LOCAL_WORKERS

    v = int_at_least(1)(text)
    if v > MAX_LOCAL_WORKERS:
        raise argparse.ArgumentTypeError(f"{text} is more than {MAX_LOCAL_WORKERS} (4 per core "
                                         "of this machine); use --scheduler for a cluster")
    return v


def add_executor_args(p: argparse.ArgumentParser, checkpoint: bool = False) -> None:
    """``--workers N`` or ``--scheduler ADDR`` (where the tasks run, :mod:`reach.executor`)
    and, if ``checkpoint``, ``--checkpoint FILE`` (finished tasks kept for a rerun)."""
    from reach.executor import SCHEDULER_ENV

    g = p.add_argument_group("execution (docs/executor.md)")
    where = g.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_worker_count, default=None,
                       help="run the tasks on a local Dask cluster of N worker processes "
                       "(default: in this process)")
    where.add_argument("--scheduler", type=_address, default=None, metavar="ADDR",
                       help="run the tasks on the Dask scheduler at ADDR (tcp://HOST:PORT; "
                       f"default: ${SCHEDULER_ENV} if set)")
    if checkpoint:
        g.add_argument("--checkpoint", default=None, metavar="FILE",
                       help="keep finished tasks in FILE (JSON, rewritten atomically as tasks "
                       "complete); a rerun with the same FILE computes only the missing ones")


def executor_from_args(args):
    """The :class:`reach.executor.Executor` of ``--workers``/``--scheduler`` (else
    ``$SFE_SCHEDULER``, else serial), with a progress bar unless ``--quiet``/``--json`` or
    stderr is not a terminal. Use it as a context manager: the local cluster stops at exit."""
    from reach.executor import Executor

    quiet = getattr(args, "quiet", False) or getattr(args, "json", False)
    return Executor.from_env(getattr(args, "workers", None), getattr(args, "scheduler", None),
                             progress=not quiet and sys.stderr.isatty())


def store_from_args(args):
    """The results file of ``--checkpoint`` (checked before any work), or None."""
    from reach.executor import ResultStore

    path = getattr(args, "checkpoint", None)
    return None if path is None else ResultStore(path)


def models_from_args(args) -> list[PitchModel]:
    names = args.model if isinstance(args.model, list) else [args.model]
    return [load_model(n, args.actuator, getattr(args, "axis", "pitch")) for n in names]


def emit(args, result: dict, text: str | None = None) -> None:
    """Print ``result`` as JSON (``--json``) or a short human summary."""
    if getattr(args, "json", False):
        sys.stdout.write(dumps(result) + "\n")
    else:
        sys.stdout.write((text if text is not None else dumps(result)) + "\n")


#: the SIGINTs received while a command runs (:func:`on_sigint`)
_SIGINTS: list[int] = []


def on_sigint(signum, frame) -> None:
    """The command's Ctrl-C handler: remember it, then raise KeyboardInterrupt.

    CPython ignores an exception raised inside some callbacks (an import lock's, during a lazy
    import), so an interrupt can be swallowed; the record lets :func:`progress` and the CLI
    end the command anyway (:func:`interrupted`)."""
    _SIGINTS.append(signum)
    raise KeyboardInterrupt


def quiet_interrupts(unraisable) -> None:
    """``sys.unraisablehook`` of a command: a KeyboardInterrupt that CPython could not raise
    (inside an import lock's callback) is already recorded by :func:`on_sigint`, so it prints
    nothing; anything else goes to the default hook."""
    if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
        return
    sys.__unraisablehook__(unraisable)


def reset_interrupts() -> None:
    """Forget the Ctrl-Cs of an earlier command (:func:`verification.cli.main` calls it)."""
    _SIGINTS.clear()


def interrupted() -> bool:
    """Whether a Ctrl-C reached :func:`on_sigint` during this command."""
    return bool(_SIGINTS)


def _checked(bar):
    for item in bar:
        if _SIGINTS:                     # an interrupt that an import swallowed
            raise KeyboardInterrupt
        yield item


def progress(iterable: Iterable, args=None, **kw):
    """A tqdm bar on a terminal; silent with --quiet/--json or when stderr is not a TTY. It
    stops with KeyboardInterrupt at the next item after a swallowed Ctrl-C."""
    from tqdm import tqdm

    quiet = args is not None and (getattr(args, "quiet", False) or getattr(args, "json", False))
    return _checked(tqdm(iterable, disable=quiet or not sys.stderr.isatty(), file=sys.stderr,
                         leave=False, **kw))
