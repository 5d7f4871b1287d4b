"""The `sfe` command: assembles every subcommand module in :mod:`verification.commands`.

Each command module defines ``register(subparsers)`` which adds its parser and sets
``func`` to a callable ``func(args) -> None``.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys

import verification.commands as commands_pkg
from sysid.models import ModelError
from verification.cli_common import Parser, UserError

try:
    from importlib.metadata import version as _dist_version

    __version__ = _dist_version("sfe-workbench")
except Exception:  # pragma: no cover - running from a source tree without install
    __version__ = "0+unknown"


def build_parser() -> Parser:
    parser = Parser(prog="sfe", description="Safe flight envelope workbench (quadcopter pitch "
                    "axis): reachable sets, minimum-time recovery, optimal control, sysid.")
    parser.add_argument("--version", action="version", version=f"sfe {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for info in sorted(pkgutil.iter_modules(commands_pkg.__path__), key=lambda i: i.name):
        importlib.import_module(f"verification.commands.{info.name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except (UserError, ModelError, ValueError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        sys.stderr.write(f"sfe {args.command}: error: {msg}\n")
        return 2
    except OSError as exc:  # unreadable input, unwritable --out
        where = f": {exc.filename}" if exc.filename else ""
        sys.stderr.write(f"sfe {args.command}: error: {exc.strerror or exc}{where}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"sfe {args.command}: interrupted\n")
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
