"""The `sfe` command: assembles every subcommand module in :mod:`verification.commands`.

Each command module defines ``register(subparsers)`` which adds its parser and sets
``func`` to a callable ``func(args) -> None``. Command modules import their heavy dependencies
inside ``run`` so that building the parser stays fast.

Exit status: 0 on success; 2 and one line on stderr for a
:class:`~sysid.errors.WorkbenchError` (bad input), an unreadable input or unwritable output;
130 on Ctrl-C; any other exception is a bug and keeps its traceback (status 1).
"""

from __future__ import annotations

import signal
import sys


def _interrupted_at_start(signum, frame):  # pragma: no cover - exercised by a subprocess test
    sys.stderr.write("sfe: interrupted\n")
    sys.stderr.flush()
    import os

    os._exit(130)


# Ctrl-C while the imports below run must not print a traceback from inside a library import.
signal.signal(signal.SIGINT, _interrupted_at_start)

import importlib  # noqa: E402
import pkgutil  # noqa: E402

import verification.commands as commands_pkg  # noqa: E402
from sysid import __version__  # noqa: E402
from sysid.errors import WorkbenchError  # noqa: E402
from verification.cli_common import Parser, add_limit_args  # noqa: E402


def build_parser() -> Parser:
    """The ``sfe`` parser with every subcommand (each with the work-limit options)."""
    parser = Parser(prog="sfe", description="Safe flight envelope workbench (quadcopter pitch "
                    "axis): reachable sets, minimum-time recovery, optimal control, sysid.")
    parser.add_argument("--version", action="version", version=f"sfe {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for info in sorted(pkgutil.iter_modules(commands_pkg.__path__), key=lambda i: i.name):
        importlib.import_module(f"verification.commands.{info.name}").register(sub)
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
    """Run ``sfe`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    command = "sfe"
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        command = f"sfe {args.command}"
        args.func(args)
    except WorkbenchError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        sys.stderr.write(f"{command}: error: {msg}\n")
        return 2
    except OSError as exc:  # unreadable input, unwritable --out, full disk
        where = f": {exc.filename}" if exc.filename else ""
        sys.stderr.write(f"{command}: error: {exc.strerror or exc}{where}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"{command}: interrupted\n")
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
