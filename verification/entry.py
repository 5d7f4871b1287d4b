"""Entry point of the ``sfe`` console script.

It installs a Ctrl-C handler *before* the workbench and its libraries are imported, so an
interrupt during start-up exits with status 130 and one line instead of a traceback from inside
some import; :func:`verification.cli.main` then restores normal ``KeyboardInterrupt`` handling,
and once it has returned (the command is done) Ctrl-C is ignored while the interpreter shuts
down, so the status is the command's.
Only the console script imports this module, so importing the library has no such side effect.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys


def _interrupted_at_start(signum, frame, message="sfe: interrupted\n") -> None:  # pragma: no cover
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    sys.stderr.write(message)
    sys.stderr.flush()
    os._exit(130)


def run() -> int:
    """Run ``sfe`` as the console script does; returns the exit status."""
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # respect a parent's choice
        signal.signal(signal.SIGINT, _interrupted_at_start)
    from verification.cli import main

    status = main()
    # the command is done (its outputs complete); a Ctrl-C while the interpreter shuts down
    # would kill the process by the signal (finalisation restores SIGINT's default)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if status == 130:
        # an interrupt inside an extension's start-up code leaves CPython (3.11) set to end
        # the process by SIGINT even though main() handled it: exit here with the status
        _interrupted_at_start(signal.SIGINT, None, message="")
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run())
