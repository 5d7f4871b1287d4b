"""The `sfe` command: assembles every subcommand module in :mod:`verification.commands`.

Each command module defines ``register(subparsers)`` which adds its parser and sets
``func`` to a callable ``func(args) -> None``. Command modules import their heavy dependencies
inside ``run`` so that building the parser stays fast.

Exit status: 0 on success; 2 and one line on stderr for a
:class:`~sysid.errors.WorkbenchError` (bad input), an unreadable input or unwritable output;
130 on Ctrl-C; any other exception is a bug and keeps its traceback (status 1). The console
script enters through :mod:`verification.entry`, which covers Ctrl-C during start-up.
"""

from __future__ import annotations

import importlib
import pkgutil
import signal
import sys
import threading
import warnings

import verification.commands as commands_pkg
from sysid import __version__
from sysid.errors import WorkbenchError, WorkbenchWarning
from verification.cli_common import (
    Parser,
    add_limit_args,
    interrupted,
    on_sigint,
    quiet_interrupts,
    reset_interrupts,
)
from verification.plots import use_agg


def build_parser() -> Parser:
    """The ``sfe`` parser with every subcommand (each with the work-limit options)."""
    parser = Parser(prog="sfe", description="Safe flight envelope workbench (quadcopter pitch "
                    "axis): reachable sets, minimum-time recovery, optimal control, sysid.")
    parser.add_argument("--version", action="version", version=f"sfe {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for info in sorted(pkgutil.iter_modules(commands_pkg.__path__), key=lambda i: i.name):
        module = importlib.import_module(f"verification.commands.{info.name}")
        if hasattr(module, "register"):    # a command; other modules are its pieces
            module.register(sub)
    _add_limits(sub)
    return parser


def _add_limits(sub) -> None:
    """Give every (nested) subcommand the work-limit options unless it defines them itself."""
    for p in sub.choices.values():
        nested = [a for a in p._actions if isinstance(a, type(sub))]
        for action in nested:  # sfe sysid fit, ...
            _add_limits(action)
        if not nested and not any(a.dest == "max_steps" for a in p._actions):
            add_limit_args(p)


def main(argv: list[str] | None = None) -> int:
    """Run ``sfe`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status.

    Warnings raised while the command runs are held: after a successful run each is printed
    as one line; after a refusal (status 2) only the error line is printed.
    """
    use_agg()  # figures are written to files; never open a window
    reset_interrupts()
    if (threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is not signal.SIG_IGN):  # undo entry's handler
        signal.signal(signal.SIGINT, on_sigint)
        sys.unraisablehook = quiet_interrupts
    command = ["sfe"]
    if sys.stdout is None or sys.stderr is None:        # closed by the caller (>&-)
        if sys.stderr is not None:
            sys.stderr.write("sfe: error: standard output is closed: nothing could be "
                             "printed (redirect it to a file or /dev/null)\n")
        return 2
    with warnings.catch_warnings(record=True) as held:
        warnings.simplefilter("default")
        status = _dispatch(argv, command)
    if status == 0:
        for line in dict.fromkeys(_warning_line(w) for w in held):
            sys.stderr.write(f"{command[0]}: warning: {line}\n")
    return status


def _warning_line(w: warnings.WarningMessage) -> str:
    msg = str(w.message).splitlines()[0] if str(w.message) else ""
    own = issubclass(w.category, WorkbenchWarning)
    return msg if own else f"{w.category.__name__}: {msg}"


def _dispatch(argv: list[str] | None, command: list[str]) -> int:
    """Parse and run; ``command[0]`` becomes ``"sfe NAME"`` once the command is known."""
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # usage errors (status 2), --help and --version (0)
            return exc.code if isinstance(exc.code, int) else 0
        command[0] = f"sfe {args.command}"
        args.func(args)
        if interrupted():                    # a Ctrl-C that a lazy import swallowed
            raise KeyboardInterrupt
    except WorkbenchError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        sys.stderr.write(f"{command[0]}: error: {msg}\n")
        return 2
    except OSError as exc:  # unreadable input, unwritable --out, full disk
        where = f": {exc.filename}" if exc.filename else ""
        sys.stderr.write(f"{command[0]}: error: {exc.strerror or exc}{where}\n")
        return 2
    except (KeyboardInterrupt, RuntimeError) as exc:
        # Python 3.11 wraps an interrupt inside a class body's set-up in a RuntimeError
        if isinstance(exc, RuntimeError) and not isinstance(exc.__cause__, KeyboardInterrupt):
            raise
        sys.stderr.write(f"{command[0]}: interrupted\n")
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
