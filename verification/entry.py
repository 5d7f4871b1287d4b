"""Entry point of the ``sfe`` console script.

It installs a Ctrl-C handler *before* the workbench and its libraries are imported, so an
interrupt during start-up exits with status 130 and one line instead of a traceback from inside
some import; :func:`verification.cli.main` then restores normal ``KeyboardInterrupt`` handling.
Only the console script imports this module, so importing the library has no such side effect.
"""

from __future__ import annotations

import os
import signal
import sys


def _interrupted_at_start(signum, frame) -> None:  # pragma: no cover - subprocess-tested
    sys.stderr.write("sfe: interrupted\n")
    sys.stderr.flush()
    os._exit(130)


def run() -> int:
    """Run ``sfe`` as the console script does; returns the exit status."""
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # respect a parent's choice
        signal.signal(signal.SIGINT, _interrupted_at_start)
    from verification.cli import main

    return main()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run())
