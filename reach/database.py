"""The envelope database: reachable sets over CG position, lag scale and windows (science §9).

Axes
----
``x_c`` [cm]
    CG position. The five configurations are the nodes; a model between two nodes has every
    parameter (``I_yy``, ``M0``, ``M1``, ``M2``, hover speeds) interpolated linearly in ``x_c``
    (:func:`reach.cg_models.model_at`).
``s``
    Lag scale: every rotor time constant is ``s`` times the default set's.
``T_F`` [s], ``T_B`` [s]
    Forward and backward windows.

Contents
--------
Per ``(x_c, s, T_F)`` cell the FRS from hover (switch sampler, convex hull) as its **support
function** ``h(d_k) = max_{x in FRS} d_k . x`` at ``K`` unit directions in scaled coordinates
``(theta / THETA_REF, q / Q_REF)``, its area and extremes; per ``(x_c, s)`` the exact law's
return times on a fixed ``(theta, q)`` grid at ``a = 0``; per ``(x_c, s, T_F, T_B)`` the SFE mask
on that grid (nodes in the FRS with return time ``<= T_B``, :mod:`reach.envelope`). Convex sets
interpolate as support functions: the linear blend of two support functions is the support
function of the Minkowski blend of the sets, so an interpolated set is again convex.

Storage: xarray in zarr, chunked per ``(x_c, s)`` cell, readable without the workbench
(``xarray.open_zarr``); the model parameters of every ``(x_c, s)`` and the build settings are
stored beside the sets. Building is incremental (:func:`build_database`): cells already in the store
with the same settings are kept, only missing ones are computed (through
:class:`reach.executor.Executor`), and the new store replaces the old one only when complete.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reach.cg_models import blend_models, model_at, node_models
from reach.database_query import Envelope
from reach.database_settings import DatabaseConfig, DbSettings
from reach.database_store import DATABASE_SCHEMA, build_lock, load_verified, open_store, write_store
from reach.support import (
    Q_REF,
    SUPPORT_EXCESS_TOL,
    THETA_REF,
    polygon_of,
    support_excess,
    support_function,
)
from sysid import checks
from sysid.errors import InputError
from sysid.models import PitchModel

__all__ = ["DATABASE_SCHEMA", "DatabaseConfig", "DbSettings", "Envelope", "blend_models",
           "build_database", "database_cell", "model_at", "support_excess",
           "check_support_directions", "SUPPORT_EXCESS_TOL", "node_models", "polygon_of",
           "support_function", "THETA_REF", "Q_REF"]

def check_support_directions(settings: DatabaseConfig, x_c: float, s: float) -> float:
    """The support excess of the cell ``(x_c, s)`` over the settings' windows, before a build.

    Raises
    ------
    InputError
        If it is above :data:`SUPPORT_EXCESS_TOL`: ``K`` is too small for these windows.
    """
    from reach.frs import estimate

    model = model_at(x_c, s)
    worst, at = 0.0, settings.T_forward[0]
    for T in settings.T_forward:
        smp = window_sample(model, T, settings, float(x_c), float(s), float(T))
        _, m = estimate(smp)
        e = float(support_excess(support_function(smp.theta, smp.q, settings.K),
                                 np.array(m.area_rad2_s)))
        worst, at = max((worst, at), (e, T))
    if worst > SUPPORT_EXCESS_TOL:
        raise InputError(f"K = {settings.K} support directions overestimate the FRS at "
                         f"T_F = {at:g} s by {100 * worst:+.0f} % of its hull area (tolerance "
                         f"{100 * SUPPORT_EXCESS_TOL:.0f} %): use a larger K, or longer windows")
    return worst


def window_sample(model: PitchModel, T: float, settings: DatabaseConfig, *seed_params):
    """The FRS sampler run of one window with the database's settings, seeded from
    ``(settings.seed, *seed_params)`` (:func:`reach.executor.task_seed`)."""
    from reach.executor import task_seed
    from reach.frs import sample

    return sample(model, T, settings.n_traj, dt=settings.dt,
                  seed=task_seed(settings.seed, *seed_params), scheme=settings.scheme)


def database_cell(x_c: float, s: float, settings: DatabaseConfig) -> dict:
    """Compute one ``(x_c, s)`` cell: per window the FRS's support function, area and
    extremes, the return-time map, the SFE masks and the model's parameters.

    The sampler's seed derives from ``(settings.seed, x_c, s, T_F)``
    (:func:`reach.executor.task_seed`), so a cell is the same wherever and whenever it runs.
    """
    import shapely

    from reach.frs import estimate
    from reach.grid_brs import exact_map

    model = model_at(x_c, s)
    x1, x2 = settings.grid
    rmap = exact_map(model, x1, x2, wraps=settings.wraps)
    X1, X2 = np.meshgrid(x1, x2, indexing="ij")
    t = np.nan_to_num(rmap.time, nan=np.inf)
    nF = len(settings.T_forward)
    out = {"support": np.empty((nF, settings.K)), "area": np.empty(nF),
           "extremes": np.empty((nF, 4)),
           "sfe": np.zeros((nF, len(settings.T_back), x1.size, x2.size), bool)}
    for i, T in enumerate(settings.T_forward):
        smp = window_sample(model, T, settings, float(x_c), float(s), float(T))
        region, m = estimate(smp)
        out["support"][i] = support_function(smp.theta, smp.q, settings.K)
        out["area"][i] = m.area_rad2_s
        out["extremes"][i] = (m.theta_min, m.theta_max, m.q_min, m.q_max)
        inside = shapely.intersects_xy(region, X1, X2)
        for j, T_B in enumerate(settings.T_back):
            out["sfe"][i, j] = inside & (t <= T_B)
    out["time"] = rmap.time
    out["params"] = np.array([model.I_yy, model.M0, model.M1, model.M2, *model.hover_eRPM,
                              *model.tau_s])
    return out


EXTREMES = ("theta_min", "theta_max", "q_min", "q_max")
PARAM_NAMES = ("I_yy", "M0", "M1", "M2", "hover_1", "hover_2", "hover_3", "hover_4",
               "tau_1", "tau_2", "tau_3", "tau_4")
PARAM_UNITS = ("kg m^2", "N m", "N m/eRPM", "N m/eRPM") + ("eRPM",) * 4 + ("s",) * 4


def _dataset(x_c: np.ndarray, s: np.ndarray, cells: dict, settings: DatabaseConfig):
    """The xarray Dataset of the cells ``{(x_c, s): database_cell(...)}`` on the axes given."""
    import xarray as xr

    x1, x2 = settings.grid
    nF, nB, K = len(settings.T_forward), len(settings.T_back), settings.K
    shape = (x_c.size, s.size)
    arr = {"support": np.full(shape + (nF, K), np.nan), "area": np.full(shape + (nF,), np.nan),
           "extremes": np.full(shape + (nF, 4), np.nan),
           "time": np.full(shape + (x1.size, x2.size), np.nan),
           "sfe": np.zeros(shape + (nF, nB, x1.size, x2.size), bool),
           "params": np.full(shape + (len(PARAM_NAMES),), np.nan),
           "computed": np.zeros(shape, bool)}
    for (a, b), c in cells.items():
        i, j = int(np.flatnonzero(x_c == a)[0]), int(np.flatnonzero(s == b)[0])
        for k in ("support", "area", "extremes", "time", "sfe", "params"):
            arr[k][i, j] = c[k]
        arr["computed"][i, j] = True
    dims = ("x_c", "s")
    ds = xr.Dataset(
        {"support": (dims + ("T_F", "direction"), arr["support"],
                     {"units": "scaled (theta / theta_ref, q / q_ref)"}),
         "area": (dims + ("T_F",), arr["area"], {"units": "rad^2/s"}),
         "extremes": (dims + ("T_F", "extreme"), arr["extremes"], {"units": "rad, rad/s"}),
         "return_time": (dims + ("theta", "q"), arr["time"],
                         {"units": "s", "description": "exact law, a = 0; NaN: not returned"}),
         "sfe": (dims + ("T_F", "T_B", "theta", "q"), arr["sfe"]),
         "params": (dims + ("param",), arr["params"]),
         "computed": (dims, arr["computed"])},
        coords={"x_c": ("x_c", x_c, {"units": "cm"}), "s": ("s", s),
                "T_F": ("T_F", np.array(settings.T_forward), {"units": "s"}),
                "T_B": ("T_B", np.array(settings.T_back), {"units": "s"}),
                "direction": ("direction", 2 * np.pi * np.arange(K) / K, {"units": "rad"}),
                "theta": ("theta", x1, {"units": "rad"}), "q": ("q", x2, {"units": "rad/s"})},
        attrs={"schema": DATABASE_SCHEMA, "settings": settings.to_attrs(), "theta_ref": THETA_REF,
               "q_ref": Q_REF, "extreme_names": list(EXTREMES), "param_names": list(PARAM_NAMES),
               "param_units": list(PARAM_UNITS)})
    return ds


#: axis values closer than this to a stored node are that node [cm; lag-scale units]
SNAP_TOL = 1e-6


def _snap(values: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """``values`` with those within :data:`SNAP_TOL` of a node replaced by the node."""
    out = values.copy()
    for k, v in enumerate(values):
        near = nodes[np.abs(nodes - v) <= SNAP_TOL]
        if near.size:
            out[k] = near[0]
    return np.unique(out)


def _kept_cells(path: Path, settings: DatabaseConfig, xs: np.ndarray, ss: np.ndarray
                ) -> tuple[dict, np.ndarray, np.ndarray]:
    """The verified cells of an existing store (damaged ones are left to recompute) and the
    axes extended by the store's (requested values snapped to its nodes)."""
    if not path.exists():
        return {}, xs, ss
    old = open_store(path)
    if old.attrs["settings"] != settings.to_attrs():
        raise InputError(f"{path} was built with other settings ({old.attrs['settings']}); "
                         "build into a new path")
    arrays, _ = load_verified(path, old)
    ox, os_ = old["x_c"].values.astype(float), old["s"].values.astype(float)
    cells = {}
    for i, a in enumerate(ox):
        for j, b in enumerate(os_):
            if arrays["computed"][i, j]:
                cells[(float(a), float(b))] = {
                    "support": arrays["support"][i, j], "area": arrays["area"][i, j],
                    "extremes": arrays["extremes"][i, j], "time": arrays["return_time"][i, j],
                    "sfe": arrays["sfe"][i, j], "params": arrays["params"][i, j]}
    return cells, np.union1d(_snap(xs, ox), ox), np.union1d(_snap(ss, os_), os_)


def build_database(path: str | Path, x_c: tuple[float, ...] | None = None,
          s: tuple[float, ...] = (0.4, 0.6, 0.8, 1.0, 1.2),
          settings: DatabaseConfig | None = None, executor=None) -> dict:
    """Build (or extend) the database at ``path``; returns what was done.

    Parameters
    ----------
    path : str or Path
        The zarr store (a directory). An existing store must have the same settings; its
        computed cells are kept and only the missing ``(x_c, s)`` cells run.
    x_c : floats [cm], optional
        CG positions (default: the five configurations'); within their range.
    s : floats
        Lag scales, > 0.
    settings : DatabaseConfig, optional
    executor : reach.executor.Executor, optional
        Where the cells run (default: serially in this process).

    Returns
    -------
    dict
        ``{"path", "cells", "computed", "reused", "x_c", "s"}``.

    Raises
    ------
    InputError
        Axes out of range, a store with other settings, a corrupt or foreign store.
    """
    from reach.executor import Executor

    path = Path(path)
    settings = settings or DatabaseConfig()
    if x_c is not None and len(x_c) == 0 or len(s) == 0:
        raise InputError("x_c and s must each hold at least one value (x_c=None: the five "
                         "configurations)")
    xs = np.array(sorted({checks.real("x_c", v) for v in (node_models() if x_c is None
                                                           else x_c)}))
    ss = np.array(sorted({checks.real("s", v, lo=0.0, lo_open=True) for v in s}))
    for v in xs:
        model_at(float(v))                              # range check before any work
    with build_lock(path):
        cells, xs, ss = _kept_cells(path, settings, xs, ss)
        todo = [{"x_c": float(a), "s": float(b)} for a in xs for b in ss
                if (float(a), float(b)) not in cells]
        if todo:
            check_support_directions(settings, todo[0]["x_c"], todo[0]["s"])
        reused = len(cells)
        if todo:
            ex = executor or Executor()
            results = ex.map(database_cell, todo, shared={"settings": settings},
                             desc="database cells")
            for t, r in zip(todo, results):
                cells[(t["x_c"], t["s"])] = r
        ds = _dataset(xs, ss, cells, settings)
        excess = float(np.nanmax(support_excess(ds["support"].values, ds["area"].values)))
        ds.attrs["support_excess_max"] = excess
        write_store(path, ds)
    return {"path": str(path), "cells": int(xs.size * ss.size), "computed": len(todo),
            "reused": reused, "x_c": xs.tolist(), "s": ss.tolist(),
            "support_excess_max": excess}
