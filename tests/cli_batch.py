"""Run several ``sfe`` command lines one after the other in this one process.

``python tests/cli_batch.py SPEC OUT``: SPEC is a JSON object ``{name: [arg, ...]}``; OUT
receives ``{name: [exit status, stdout, stderr]}``. Each command's file descriptors 1 and 2
are redirected to its own files, so what a command (or a library it loads first) writes at
the C level is that command's output too. The interpreter starts and imports once, which is
most of a cheap command's time.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile


def _run(argv: list[str]) -> tuple[int, str, str]:
    from verification.cli import main

    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
        os.dup2(out.fileno(), 1)
        os.dup2(err.fileno(), 2)
        try:
            code = main(argv)
        except SystemExit as exc:                 # argparse's errors
            code = exc.code if isinstance(exc.code, int) else 1
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
        out.seek(0)
        err.seek(0)
        return int(code or 0), out.read(), err.read()


def main() -> None:
    spec_path, out_path = sys.argv[1:3]
    with open(spec_path) as f:
        spec = json.load(f)
    results = {name: _run(argv) for name, argv in spec.items()}
    with open(out_path, "w") as f:
        json.dump(results, f)


if __name__ == "__main__":
    main()
