"""Files named by the user: inputs must be regular files (never devices or FIFOs), and outputs
are written atomically with the permissions the umask gives."""

from __future__ import annotations

import hashlib
import os
import stat
import tempfile
from collections.abc import Iterable
from pathlib import Path

from sysid.errors import InputError

__all__ = ["regular_input", "check_output_target", "write_atomic", "pid_alive", "file_sha256",
           "sources_sha256"]


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()


def regular_input(path: str | Path, what: str = "file") -> Path:
    """``path`` as a :class:`~pathlib.Path` if it is an existing regular file.

    Uses ``stat`` only (never opens), so a FIFO is refused instead of blocking the reader.

    Raises
    ------
    InputError
        If the path does not exist, cannot be inspected or is not a regular file.
    """
    p = Path(path)
    try:
        mode = os.stat(p).st_mode
    except FileNotFoundError:
        raise InputError(f"{what} {p} does not exist") from None
    except OSError as exc:
        raise InputError(f"cannot read {what} {p}: {exc.strerror}") from None
    if not stat.S_ISREG(mode):
        raise InputError(f"{what} {p} is not a regular file")
    return p


def check_output_target(path: str | Path) -> Path:
    """``path`` as a Path if it may be (re)written: absent, or an existing regular file.

    Raises
    ------
    InputError
        If something that is not a regular file (directory, device, FIFO, socket) is there.
    """
    p = Path(path)
    try:
        mode = os.lstat(p).st_mode
    except FileNotFoundError:
        return p
    if stat.S_ISLNK(mode):
        try:
            mode = os.stat(p).st_mode
        except FileNotFoundError:
            return p
    if not stat.S_ISREG(mode):
        raise InputError(f"output {p} exists and is not a regular file; refusing to replace it")
    return p


def write_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file + rename); returns the path.

    The file gets the mode a plain ``open()`` would give (``0o666`` less the umask); a reader
    sees the old content or the new one, never a part.

    Raises
    ------
    InputError
        If ``path`` exists and is not a regular file.
    """
    path = check_output_target(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, _FILE_MODE)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def sources_sha256(root: str | Path, packages: Iterable[str]) -> str:
    """Hash (16 hex digits) of the Python sources and TOML data files of ``packages`` under
    ``root``: their paths relative to ``root`` and their bytes, in sorted order
    (``__pycache__`` left out). It keys caches on the code that made an entry."""
    h = hashlib.sha256()
    root = Path(root)
    for pkg in packages:
        for f in sorted((root / pkg).rglob("*")):
            if f.suffix in (".py", ".toml") and "__pycache__" not in f.parts:
                h.update(str(f.relative_to(root)).encode())
                h.update(f.read_bytes())
    return h.hexdigest()[:16]


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (signal 0; one of another user counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
