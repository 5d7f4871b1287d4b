"""The envelope database's store on disk: opening, checksums per cell, the swap-in write and
the build lock.

Every ``(x_c, s)`` cell carries the SHA-256 of its values (``cell_sha256``, written with the
cell). Reading verifies them: a chunk that is missing (zarr then fills it in silently),
truncated or bit-flipped makes its cell *damaged*; queries refuse a store with damaged cells and
name them, ``sfe envelope info`` lists them, and a rebuild recomputes them. A lock file beside
the store (``.NAME.lock``, holding the builder's pid) keeps a second build out while one runs.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from sysid.errors import InputError
from sysid.files import pid_alive

__all__ = ["CELL_VARIABLES", "COORDINATES", "open_store", "load_verified", "cell_digests",
           "write_store", "build_lock"]

#: identifies a store written by this module (format version in the suffix)
DATABASE_SCHEMA = "sfe-envelope-database/2"
#: the per-cell variables (their first two dimensions are ``x_c, s``), in checksum order
CELL_VARIABLES = ("support", "area", "extremes", "return_time", "sfe", "params", "computed")
COORDINATES = ("x_c", "s", "T_F", "T_B", "direction", "theta", "q")


def _store_errors() -> tuple[type, ...]:
    """What zarr and xarray raise on a damaged or foreign store (a bug elsewhere keeps its
    traceback)."""
    import zarr.errors

    return (zarr.errors.BaseZarrError, ValueError, KeyError, IndexError, RuntimeError,
            TypeError, json.JSONDecodeError)


def open_store(path: Path):
    """The lazy dataset of a store, or InputError naming what is wrong with it."""
    import xarray as xr

    if not path.exists():
        raise InputError(f"{path}: no such envelope database")
    try:
        ds = xr.open_zarr(path, consolidated=False, chunks=None)    # lazy, without dask
    except _store_errors() as exc:
        raise InputError(f"{path} is not a readable zarr store ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    if ds.attrs.get("schema") != DATABASE_SCHEMA:
        raise InputError(f"{path} is not an envelope database of this workbench version "
                         f"(schema {ds.attrs.get('schema')!r}, expected {DATABASE_SCHEMA!r}); "
                         "rebuild it")
    missing = [v for v in (*CELL_VARIABLES, "cell_sha256") if v not in ds.data_vars]
    missing += [c for c in COORDINATES if c not in ds.coords]
    if "settings" not in ds.attrs:
        missing.append("the settings attribute")
    if missing:
        raise InputError(f"{path}: damaged envelope database, missing {', '.join(missing)}")
    return ds


def cell_digests(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """SHA-256 (nx, ns, 32) uint8 of every cell's values over :data:`CELL_VARIABLES`."""
    nx, ns = arrays["computed"].shape[:2]
    out = np.zeros((nx, ns, 32), np.uint8)
    for i in range(nx):
        for j in range(ns):
            h = hashlib.sha256()
            for name in CELL_VARIABLES:
                h.update(np.ascontiguousarray(arrays[name][i, j]).tobytes())
            out[i, j] = np.frombuffer(h.digest(), np.uint8)
    return out


def _read(var, i: int | None = None, j: int | None = None) -> np.ndarray | None:
    """The values of ``var`` (or of its cell ``i, j``); None if its chunk cannot be decoded."""
    try:
        return np.asarray(var.values if i is None else var.isel(x_c=i, s=j).values)
    except _store_errors():
        return None


def load_verified(path: Path, ds=None) -> tuple[dict[str, np.ndarray], list[tuple[float, float]]]:
    """Every per-cell variable of the store as numpy arrays, and the damaged cells.

    A cell is damaged if a chunk of it cannot be decoded or its values do not match its
    checksum; a damaged cell is marked not computed in the arrays returned.

    Returns ``(arrays, damaged)`` with ``damaged`` a list of ``(x_c, s)``.
    """
    ds = open_store(path) if ds is None else ds
    x_c, s = ds["x_c"].values.astype(float), ds["s"].values.astype(float)
    bad = np.zeros((x_c.size, s.size), bool)
    arrays = {}
    for name in (*CELL_VARIABLES, "cell_sha256"):
        var = ds[name]
        values = _read(var)
        if values is None:                               # find the cells that do not decode
            values = np.zeros(var.shape, var.dtype)
            for i in range(x_c.size):
                for j in range(s.size):
                    cell = _read(var, i, j)
                    if cell is None or cell.shape != values.shape[2:]:
                        bad[i, j] = True
                    else:
                        values[i, j] = cell
        arrays[name] = values
    stored = arrays.pop("cell_sha256")
    bad |= ~np.all(cell_digests(arrays) == stored, axis=-1)
    arrays["computed"] = arrays["computed"].astype(bool) & ~bad
    return arrays, [(float(x_c[i]), float(s[j])) for i, j in zip(*np.nonzero(bad))]


def write_store(path: Path, ds) -> None:
    """Write ``ds`` (with its cells' checksums) beside ``path`` and swap it in: the old store
    stays until the new one is complete, and an interrupted write leaves no partial store."""
    ds = ds.copy()
    ds["cell_sha256"] = (("x_c", "s", "sha256"),
                         cell_digests({k: ds[k].values for k in CELL_VARIABLES}))
    ds.attrs["schema"] = DATABASE_SCHEMA
    tmp = path.with_name(f".{path.name}.tmp")
    old = path.with_name(f".{path.name}.old")
    for p in (tmp, old):
        if p.exists():
            shutil.rmtree(p)
    try:
        # chunked per cell by the encoding, from numpy arrays: no dask computation, so the
        # write does not depend on dask's global scheduler (a closed client's, say)
        cell = {"x_c": 1, "s": 1}
        enc = {k: {"chunks": tuple(cell.get(d, ds.sizes[d]) for d in v.dims)}
               for k, v in ds.data_vars.items()}
        ds.to_zarr(tmp, mode="w", consolidated=False, encoding=enc)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if path.exists():
        path.rename(old)
    tmp.rename(path)
    shutil.rmtree(old, ignore_errors=True)


def _holder(lock: Path) -> int | None:
    with contextlib.suppress(OSError, ValueError, IndexError):
        return int(lock.read_text().split()[0])
    return None


@contextlib.contextmanager
def build_lock(path: Path) -> Iterator[None]:
    """Hold ``.NAME.lock`` beside the store while building it.

    The lock appears with its holder's pid already in it (a hard link to a file written
    first), so a build that finds it never reads it half-written.

    Raises
    ------
    InputError
        If a live process holds the lock (a lock left by a dead one is taken over).
    """
    lock = path.with_name(f".{path.name}.lock")
    path.parent.mkdir(parents=True, exist_ok=True)
    mine = lock.with_name(f"{lock.name}.{os.getpid()}")
    mine.write_text(f"{os.getpid()}\n")
    try:
        for _ in range(2):
            try:
                os.link(mine, lock)
                break
            except FileExistsError:
                pid = _holder(lock)
                if pid is not None and pid != os.getpid() and pid_alive(pid):
                    raise InputError(f"{path} is being built by process {pid} (lock {lock}); "
                                     "wait for it to finish") from None
                lock.unlink(missing_ok=True)                  # left by a dead build
        else:  # pragma: no cover - lost a race twice
            raise InputError(f"{path}: cannot take the build lock {lock}")
    finally:
        mine.unlink(missing_ok=True)
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)
