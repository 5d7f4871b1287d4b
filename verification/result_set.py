"""A result directory replaced as a whole: a reader (or a killed run) sees the old set or the
new one, never a mix.

:func:`replaced` yields an empty directory beside ``out``. When the body has written the new
set there, the entries of ``out`` that the set does not own (``.cache``, a user's own files)
are carried over as hard links, the manifest is written, and the two directories are
exchanged with one atomic ``renameat2(RENAME_EXCHANGE)`` (Linux). Where that call is missing,
``out`` is renamed aside and the new set renamed in; a run killed between the two renames is
finished by the next one (:func:`recover`). Ctrl-C is deferred over the swap, so it ends the
command with status 130 once the set is whole.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import glob
import os
import shutil
import signal
import stat
import sys
import threading
from collections.abc import Collection, Iterator
from pathlib import Path

from sysid.files import pid_alive
from verification import io

_NEW, _OLD = "sfe-new", "sfe-old"
_AT_FDCWD, _RENAME_EXCHANGE = -100, 2


def _sibling(out: Path, kind: str, pid: int) -> Path:
    return out.parent / f".{out.name}.{kind}-{pid}"


def _leftovers(out: Path) -> list[tuple[str, Path]]:
    """``(kind, path)`` of the swap directories of runs that are no longer alive."""
    found = []
    for p in out.parent.glob(f".{glob.escape(out.name)}.sfe-*-*"):
        kind, _, pid = p.name[len(out.name) + 2:].rpartition("-")
        if kind in (_NEW, _OLD) and pid.isdigit() and not pid_alive(int(pid)):
            found.append((kind, p))
    return found


def recover(out: Path) -> None:
    """Finish or undo the swap of a killed run: if ``out`` is missing, a complete new set (it
    has its manifest) or else the old set becomes ``out``; the other leftovers are removed."""
    out = Path(os.path.realpath(out))
    left = _leftovers(out)
    if not out.exists():
        for kind, p in sorted(left, key=lambda kp: kp[0] != _NEW):
            if kind == _OLD or (p / io.MANIFEST).is_file():
                os.rename(p, out)
                break
    for _, p in left:
        shutil.rmtree(p, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Swap ``a`` and ``b`` atomically; False if this system cannot."""
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """Hold Ctrl-C until the block is done, then raise it as KeyboardInterrupt.

    A Python-level handler, not a signal mask: the signal may be delivered to any of the
    libraries' threads, and the main thread then acts on it.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    before = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)
    if caught:
        raise KeyboardInterrupt


def _link(src: str, dst: str) -> None:
    try:
        os.link(src, dst, follow_symlinks=False)
    except OSError:                                   # another file system, or no hard links
        shutil.copy2(src, dst, follow_symlinks=False)


def _carry_over(out: Path, new: Path, owned: Collection[str]) -> None:
    """Hard-link the entries of ``out`` that are not the set's own into ``new``."""
    os.chmod(new, stat.S_IMODE(out.stat().st_mode))
    for entry in out.iterdir():
        name = entry.name
        if name in owned or name == io.MANIFEST or (new / name).exists() \
                or name.startswith(io.STAGING_PREFIX):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.copytree(entry, new / name, symlinks=True, copy_function=_link)
        else:
            _link(str(entry), str(new / name))


@contextlib.contextmanager
def replaced(out: str | Path, owned: Collection[str]) -> Iterator[Path]:
    """Write a new result set and make it ``out`` in one step.

    Parameters
    ----------
    out : path
        The result directory (created if missing; a symlink is followed).
    owned : names
        Top-level names of the set (files and directories). The new set drops the old set's
        owned entries; every other entry of ``out`` is kept.

    Yields the directory to write the new set into (under the names it has in ``out``). On
    any exception before the swap, ``out`` keeps the old set.
    """
    out = Path(os.path.realpath(out))
    recover(out)
    new = _sibling(out, _NEW, os.getpid())
    shutil.rmtree(new, ignore_errors=True)
    os.mkdir(new)
    try:
        yield new
        files = sorted(str(p.relative_to(new)) for p in new.rglob("*") if p.is_file())
        if out.exists():
            _carry_over(out, new, owned)
        io.write_json(new / io.MANIFEST, {"complete": True, "command": sys.argv,
                                          "files": files})
        with _sigint_deferred():
            if not out.exists():
                os.rename(new, out)
            elif not _exchange(new, out):
                old = _sibling(out, _OLD, os.getpid())
                os.rename(out, old)
                os.rename(new, out)
                shutil.rmtree(old, ignore_errors=True)
            shutil.rmtree(new, ignore_errors=True)     # after the exchange: the old set
    finally:
        shutil.rmtree(new, ignore_errors=True)
