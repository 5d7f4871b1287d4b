"""Result writers: a file appears complete or not at all, and a command's set of files appears
together with its manifest.

* ``write_*`` write one file atomically (temp file + rename), with the permissions the umask
  gives, and refuse to replace anything that is not a regular file (a device, FIFO, directory).
* :func:`staged` collects a command's outputs in a hidden staging directory inside ``--out`` and
  moves them in only when all were written; ``sfe-manifest.json`` is removed first and written
  last, so a reader that finds the manifest finds the complete set it lists.
* :func:`safe_name` turns user data (model names) into file names that stay inside ``--out``.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

import numpy as np

from sysid.errors import InputError
from sysid.files import check_output_target, pid_alive, write_atomic

MANIFEST = "sfe-manifest.json"
STAGING_PREFIX = ".sfe-staging-"


def write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`sysid.files.write_atomic`)."""
    return write_atomic(path, data)


def safe_name(text: str) -> str:
    """``text`` as one file-name component: only letters, digits, ``.``, ``_``, ``-``.

    >>> safe_name("x/../../../escaped")
    'x_.._.._.._escaped'
    """
    name = re.sub(r"[^A-Za-z0-9._-]", "_", str(text)).lstrip(".")
    return name or "_"


@contextlib.contextmanager
def staged(out: str | Path) -> Iterator[Path]:
    """Stage a command's outputs and move them into ``out`` together.

    Yields a staging directory (inside ``out``, so the moves are renames); write every output
    there with the ``write_*`` functions, under the relative names it should have in ``out``.
    On success the old manifest is removed, every staged file is renamed into ``out``, and the
    new manifest is written last. On any exception (Ctrl-C included) the staging directory is
    removed and ``out`` keeps what it had. Staging directories left by killed runs are removed.

    Raises
    ------
    InputError
        If ``out`` is empty, or a target name exists as something other than a regular file
        (checked for every file before any is moved).
    """
    if str(out).strip() == "":
        raise InputError("--out is empty: give a directory")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob(STAGING_PREFIX + "*"):
        pid = old.name[len(STAGING_PREFIX):].split("-")[0]
        if pid.isdigit() and not pid_alive(int(pid)):
            shutil.rmtree(old, ignore_errors=True)
    stage = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}-", dir=out))
    try:
        yield stage
        files = sorted(p.relative_to(stage) for p in stage.rglob("*") if p.is_file())
        check_output_target(out / MANIFEST)              # removed first, so checked too
        for rel in files:
            check_output_target(out / rel)
            if (out / rel).parent.exists() and not (out / rel).parent.is_dir():
                raise InputError(f"output {out / rel.parent} exists and is not a directory")
        with contextlib.suppress(FileNotFoundError):
            os.unlink(out / MANIFEST)
        for rel in files:
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / rel, out / rel)
        write_json(out / MANIFEST, {"complete": True, "command": sys.argv,
                                    "files": [str(r) for r in files]})
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _plain(obj):
    """JSON-ready copy: numpy to Python, non-finite floats to None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return _plain(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps(obj) -> str:
    """Strict JSON text of ``obj``; arrays become lists and NaN/inf become null."""
    return json.dumps(_plain(obj), indent=2, allow_nan=False)


def write_text(path: Path, text: str) -> Path:
    return write_bytes(path, text.encode())


def write_json(path: Path, obj) -> Path:
    return write_text(path, dumps(obj) + "\n")


def write_csv(path: Path, rows: Iterable[Mapping], columns: list[str] | None = None) -> Path:
    """CSV with a header from ``columns`` (default: keys of the first row)."""
    rows = list(rows)
    cols = columns or (list(rows[0]) if rows else [])
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: v.item() if isinstance(v, np.generic) else v for k, v in r.items()})
    return write_text(path, buf.getvalue())


def write_npz(path: Path, **arrays) -> Path:
    """Compressed NPZ; put the run's parameters in as arrays or strings."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return write_bytes(path, buf.getvalue())


def write_figure(path: Path, fig) -> Path:
    """Save a matplotlib figure as PNG and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return write_bytes(path, buf.getvalue())
