"""Decoded blackbox logs kept on disk, keyed by the file's content and the reader's code.

Decoding a Betaflight log is pure Python (orangebox) and takes about 25 us per frame: 3.7 s for
the 3.4 MB, 149,000-frame LOG00016, and every command that reads the log pays it again. The
decoded :class:`~sysid.flight_log.FlightLog` is therefore stored under a key made of

* the SHA-256 of the file's bytes (a copy or a renamed file hits; an edited one misses),
* the reader's options (``input``, ``log_index``),
* a hash of the ``sysid`` package's sources and data files and the version of ``orangebox``
  (a changed reader never serves an old decoding),

and the warnings the decoding gave are stored with it and given again on a hit. The directory is
``$SFE_CACHE_DIR`` if set (``off`` disables the cache), else ``$XDG_CACHE_HOME/sfe-workbench``
(``~/.cache/sfe-workbench``). Entries are written atomically (a temporary file renamed into
place: concurrent readers and writers see a whole entry or none), the :data:`KEEP` most recently
used are kept, and a cache that cannot be read or written is skipped without an error: it only
saves time.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import pickle
import warnings
from collections.abc import Callable
from pathlib import Path

from sysid.errors import InputError
from sysid.files import file_sha256, sources_sha256, write_atomic

__all__ = ["CACHE_ENV", "KEEP", "cache_dir", "cached_decode"]

#: environment variable naming the cache directory (``off``: no cache)
CACHE_ENV = "SFE_CACHE_DIR"
#: decoded logs kept (about 115 bytes per frame: 17 MB for LOG00016)
KEEP = 8
_SUFFIX = ".log.pickle"


def cache_dir() -> Path | None:
    """The cache directory, or None when ``$SFE_CACHE_DIR`` is ``off``."""
    env = os.environ.get(CACHE_ENV)
    if env is not None and env.strip().lower() == "off":
        return None
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "sfe-workbench"


_CODE: list[str] = []


def _code_hash() -> str:
    """Hash of the ``sysid`` package's sources and the decoder's version (computed once per
    process)."""
    if not _CODE:
        from importlib.metadata import PackageNotFoundError, version

        try:
            decoder = version("orangebox")
        except PackageNotFoundError:            # the reader then fails with its own error
            decoder = None
        _CODE.append(f"{sources_sha256(Path(__file__).parents[1], ('sysid',))} {decoder}")
    return _CODE[0]


def _key(path: str, options: tuple) -> str:
    content = file_sha256(path)
    return hashlib.sha256(repr((content, options, _code_hash())).encode()).hexdigest()[:32]


def cached_decode(path: str, options: tuple, decode: Callable[[], object]):
    """``decode()`` (a FlightLog of the file ``path`` read with ``options``), from the cache
    when it holds this content; the result's ``source`` is ``path``. Warnings of the decoding
    are given on every call, with ``path`` in them."""
    where = cache_dir()
    if where is None:
        return decode()
    try:
        entry = where / f"{_key(path, options)}{_SUFFIX}"
    except OSError:
        return decode()
    hit = _load(entry)
    if hit is not None:
        log, said = hit
        for category, text in said:
            warnings.warn(text.replace("{source}", path), category, stacklevel=3)
        return dataclasses.replace(log, source=path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = decode()
    said = [(w.category, str(w.message).replace(path, "{source}")) for w in caught]
    for category, text in said:                 # to the caller's filters, as if not caught
        warnings.warn(text.replace("{source}", path), category, stacklevel=3)
    _store(entry, (dataclasses.replace(log, source="{source}"), said))
    return log


def _load(entry: Path):
    try:
        with open(entry, "rb") as f:
            value = pickle.load(f)
        os.utime(entry)                         # recently used: kept longer
        return value
    except Exception:                           # absent, partial or from another version
        return None


def _store(entry: Path, value) -> None:
    try:
        write_atomic(entry, pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        _prune(entry.parent)
    except (OSError, InputError):               # read-only, full, or not a directory
        return


def _prune(where: Path) -> None:
    entries = sorted(where.glob(f"*{_SUFFIX}"), key=lambda p: p.stat().st_mtime, reverse=True)
    for old in entries[KEEP:]:
        with contextlib.suppress(OSError):
            old.unlink()
