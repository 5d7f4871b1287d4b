"""The envelope database: reachable sets over CG position, lag scale and windows (science §9).

Axes
----
``x_c`` [cm]
    CG position. The five configurations are the nodes; a model between two nodes has every
    parameter (``I_yy``, ``M0``, ``M1``, ``M2``, hover speeds) interpolated linearly in ``x_c``
    (:func:`model_at`).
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

import math
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ocp.target import DEFAULT_WRAPS
from reach.database_store import DATABASE_SCHEMA, build_lock, load_verified, open_store, write_store
from sysid import checks
from sysid.errors import InputError
from sysid.models import CONFIG_NAMES, PitchModel, UntrimmedHoverWarning, load_model, load_tau_set

__all__ = ["DATABASE_SCHEMA", "DbSettings", "Envelope", "blend_models", "build_database",
           "database_cell", "model_at", "support_excess", "check_support_directions",
           "SUPPORT_EXCESS_TOL", "node_models", "polygon_of", "support_function"]

#: stand-in return time of a node that does not return, and the level above which an
#: interpolated time counts as not returning [s]
NEVER, NEVER_S = 1e6, 1e3
#: size of the work buffer of :meth:`Envelope.margin` [bytes]
MARGIN_BLOCK_BYTES = 1 << 19
#: scale of the coordinates the support function and distances are measured in [rad, rad/s]
THETA_REF, Q_REF = 1.0, 10.0


def node_models() -> dict[float, PitchModel]:
    """The five configurations by CG position ``x_c`` [cm] (their files' ``x_c_cm``), with the
    default lags."""
    from importlib import resources

    from sysid.tau_sets import read_toml

    out = {}
    for n in CONFIG_NAMES:
        text = resources.files("sysid").joinpath(f"data/configs/{n}.toml").read_text()
        out[float(read_toml(text, n)["x_c_cm"])] = load_model(n, "default")
    return dict(sorted(out.items()))


def _bracket(axis: np.ndarray, x: np.ndarray, name: str, unit: str
             ) -> tuple[np.ndarray, np.ndarray]:
    """Lower node index and weight of the upper node for each ``x``, or InputError outside."""
    x = np.asarray(x, float)
    lo, hi = float(axis[0]), float(axis[-1])
    if np.any(~np.isfinite(x)) or np.any((x < lo - 1e-12) | (x > hi + 1e-12)):
        bad = x[~((x >= lo - 1e-12) & (x <= hi + 1e-12))].ravel()[0]
        raise InputError(f"{name} = {bad:g}{unit} is outside the database's {name} axis "
                         f"[{lo:g}, {hi:g}]{unit} (no extrapolation)")
    if axis.size == 1:
        return np.zeros(x.shape, int), np.zeros(x.shape)
    i = np.clip(np.searchsorted(axis, x, side="right") - 1, 0, axis.size - 2)
    w = (x - axis[i]) / (axis[i + 1] - axis[i])
    return i, np.clip(w, 0.0, 1.0)


def model_at(x_c: float, s: float = 1.0) -> PitchModel:
    """The pitch model at CG position ``x_c`` [cm] with lags ``s`` x the default set's.

    Between two configurations every parameter is interpolated linearly in ``x_c``; the
    hover speeds then leave a small moment (the trim is not re-solved), so the untrimmed-hover
    warning is silenced here.

    Raises
    ------
    InputError
        ``x_c`` outside the configurations' range, or ``s`` not > 0.

    Examples
    --------
    >>> model_at(-0.2).M0 == load_model("neutral").M0
    True
    >>> round(model_at(0.25, 0.5).tau_s[0] / load_model("neutral").tau_s[0], 3)
    0.5
    """
    if not (math.isfinite(s) and s > 0):
        raise InputError(f"s = {s!r} is invalid: the lag scale must be a finite number > 0")
    nodes = node_models()
    xs = np.array(list(nodes))
    (i,), (w,) = _bracket(xs, np.array([x_c]), "x_c", " cm")
    a, b = nodes[xs[i]], nodes[xs[min(i + 1, xs.size - 1)]]
    name = a.name if w == 0 else b.name if w == 1 else f"x_c={x_c:g}cm"
    return blend_models(a, b, float(w), s, name)


def blend_models(a: PitchModel, b: PitchModel, w: float, s: float, name: str
                 ) -> PitchModel:
    """``(1 - w) a + w b`` parameter by parameter (``I_yy``, ``M0``, ``M1``, ``M2``, hover
    speeds; ``a``'s rotor limits), with lags ``s`` x the default set's."""
    def mix(u, v):
        return (1 - w) * np.asarray(u, float) + w * np.asarray(v, float)

    tau = tuple(float(s * t) for t in load_tau_set("default"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UntrimmedHoverWarning)
        return replace(a, name=name, I_yy=float(mix(a.I_yy, b.I_yy)),
                       M0=float(mix(a.M0, b.M0)), M1=float(mix(a.M1, b.M1)),
                       M2=float(mix(a.M2, b.M2)), hover_eRPM=tuple(mix(a.hover_eRPM,
                                                                      b.hover_eRPM)),
                       tau_s=tau, actuator="custom", covariance=None)


def directions(K: int) -> np.ndarray:
    """``K`` unit directions (K, 2), angles ``2 pi k / K``, in scaled coordinates."""
    phi = 2 * np.pi * np.arange(K) / K
    return np.column_stack([np.cos(phi), np.sin(phi)])


def support_function(theta: np.ndarray, q: np.ndarray, K: int) -> np.ndarray:
    """Support function (K,) of the points' convex hull in scaled coordinates."""
    x = np.column_stack([np.asarray(theta) / THETA_REF, np.asarray(q) / Q_REF])
    return (x @ directions(K).T).max(axis=0)


def _vertices(h: np.ndarray) -> np.ndarray:
    """Vertices (K, 2) of ``{x : d_k . x <= h_k}`` in scaled coordinates, counter-clockwise:
    the intersections of neighbouring supporting lines (lines that support no edge give
    repeated vertices, which the tests below tolerate)."""
    d = directions(h.size)
    d2, h2 = np.roll(d, -1, axis=0), np.roll(h, -1)
    det = d[:, 0] * d2[:, 1] - d[:, 1] * d2[:, 0]
    return np.column_stack([(h * d2[:, 1] - h2 * d[:, 1]) / det,
                            (d[:, 0] * h2 - d2[:, 0] * h) / det])


def _inside_convex(v: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Whether points lie in the convex polygon of counter-clockwise vertices ``v`` (boundary
    included): the wedge of each point about the centroid by binary search, then one edge
    test, ``O(n log K)``."""
    c = v.mean(axis=0)
    ang = np.arctan2(v[:, 1] - c[1], v[:, 0] - c[0])
    start = int(np.argmin(ang))
    v, ang = np.roll(v, -start, axis=0), np.roll(ang, -start)
    ang = np.maximum.accumulate(ang)                     # repeated vertices: non-decreasing
    x, y = np.broadcast_arrays(x, y)
    px, py = x.ravel() - c[0], y.ravel() - c[1]
    i = np.searchsorted(ang, np.arctan2(py, px), side="right") - 1
    i = np.where(i < 0, v.shape[0] - 1, i)              # before the first vertex: last wedge
    a, b = v[i] - c, v[(i + 1) % v.shape[0]] - c
    cross = (b[:, 0] - a[:, 0]) * (py - a[:, 1]) - (b[:, 1] - a[:, 1]) * (px - a[:, 0])
    scale = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]) * np.hypot(*(v.max(0) - v.min(0)))
    return (cross >= -1e-12 * scale).reshape(x.shape)


def _support_of(v: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Support function at directions ``d`` (K, 2) of the hull of points ``v`` (n, 2)."""
    return (v @ d.T).max(axis=0)


def _frame(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and extent (2,) of a set from its support function at the axis directions
    (``K`` divisible by 4: directions 0, pi/2, pi, 3 pi/2 are among them)."""
    K = h.size
    hi = np.array([h[0], h[K // 4]])
    lo = -np.array([h[K // 2], h[3 * K // 4]])
    return 0.5 * (hi + lo), np.maximum(hi - lo, 1e-12)


def polygon_of(h: np.ndarray):
    """The convex polygon ``{x : d_k . x <= h_k}`` in (theta [rad], q [rad/s]): an outer
    approximation of the set, exact at the ``K`` directions."""
    from shapely.geometry import Polygon

    v = _vertices(h)
    return Polygon(np.column_stack([v[:, 0] * THETA_REF, v[:, 1] * Q_REF])).convex_hull


#: largest accepted excess of the K-direction support polygon over the FRS hull (relative area,
#: at any node and window): at the default K = 180 the thinnest default set (T_F = 0.02 s)
#: is at most +10 %, T_F >= 0.05 s at most +1.5 % (docs/envelope.md)
SUPPORT_EXCESS_TOL = 0.15


def support_excess(support: np.ndarray, area: np.ndarray) -> np.ndarray:
    """Relative area by which the support polygons exceed the hulls they were taken from.

    Parameters
    ----------
    support : (..., K) support functions in scaled coordinates
    area : (...) the hulls' areas [rad^2/s]

    Returns ``polygon_of(h).area / area - 1``, shape ``area.shape`` (NaN where not computed).
    """
    h = np.asarray(support, float).reshape(-1, np.shape(support)[-1])
    a = np.asarray(area, float).ravel()
    out = np.full(a.shape, np.nan)
    for i in np.flatnonzero(np.isfinite(a) & (a > 0) & np.isfinite(h).all(axis=1)):
        out[i] = polygon_of(h[i]).area / a[i] - 1.0
    return out.reshape(np.shape(area))


def check_support_directions(settings: DbSettings, x_c: float, s: float) -> float:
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
        smp = _window_sample(model, T, settings, float(x_c), float(s), float(T))
        _, m = estimate(smp)
        e = float(support_excess(support_function(smp.theta, smp.q, settings.K),
                                 np.array(m.area_rad2_s)))
        worst, at = max((worst, at), (e, T))
    if worst > SUPPORT_EXCESS_TOL:
        raise InputError(f"K = {settings.K} support directions overestimate the FRS at "
                         f"T_F = {at:g} s by {100 * worst:+.0f} % of its hull area (tolerance "
                         f"{100 * SUPPORT_EXCESS_TOL:.0f} %): use a larger K, or longer windows")
    return worst


@dataclass(frozen=True)
class DbSettings:
    """What a database is computed with (stored in the store's attributes).

    Attributes
    ----------
    T_forward, T_back : windows [s]
    n_traj, dt, seed, scheme : the FRS sampler (:func:`reach.frs.sample`; ``dt`` [s])
    K : directions of the support function
    theta_deg, q_deg_s : half-widths of the return-time grid [deg, deg/s]; nodes : per axis
    wraps : angle wraps of the exact law
    """

    T_forward: tuple[float, ...] = (0.02, 0.05, 0.08, 0.1, 0.14, 0.18, 0.22, 0.3)
    T_back: tuple[float, ...] = (0.1, 0.15, 0.2, 0.3)
    n_traj: int = 1000
    dt: float = 0.001
    seed: int = 0
    scheme: str = "euler"
    K: int = 180
    theta_deg: float = 90.0
    q_deg_s: float = 2000.0
    nodes: int = 121
    wraps: int = DEFAULT_WRAPS

    def __post_init__(self) -> None:
        for name in ("T_forward", "T_back"):
            v = tuple(checks.real(name, x) for x in getattr(self, name))
            if not v or not all(math.isfinite(x) and x > 0 for x in v) or \
                    any(b <= a for a, b in zip(v, v[1:])):
                raise InputError(f"{name} = {v!r} is invalid: need increasing windows > 0 s")
            object.__setattr__(self, name, v)
        checks.integer("K", self.K, lo=8)
        checks.require(self.K % 4 == 0, "K", self.K,
                       "must be divisible by 4 (the axis directions)")
        checks.integer("nodes", self.nodes, lo=11)
        checks.integer("n_traj", self.n_traj, lo=3)
        checks.integer("seed", self.seed, lo=0)
        checks.integer("wraps", self.wraps, lo=0)
        checks.real("dt", self.dt, lo=0.0, lo_open=True, unit="s")
        checks.real("theta_deg", self.theta_deg, lo=0.0, lo_open=True, unit="deg")
        checks.real("q_deg_s", self.q_deg_s, lo=0.0, lo_open=True, unit="deg/s")

    @property
    def grid(self) -> tuple[np.ndarray, np.ndarray]:
        """Return-time grid axes (theta [rad], q [rad/s])."""
        return (np.radians(np.linspace(-self.theta_deg, self.theta_deg, self.nodes)),
                np.radians(np.linspace(-self.q_deg_s, self.q_deg_s, self.nodes)))

    @classmethod
    def from_attrs(cls, attrs: dict) -> DbSettings:
        """Inverse of :meth:`to_attrs`; InputError for unknown, missing or invalid fields
        (a store whose settings were edited)."""
        if not isinstance(attrs, dict):
            raise InputError(f"settings = {attrs!r} is invalid: expected a table")
        names = set(cls.__dataclass_fields__)
        unknown = sorted(set(attrs) - names)
        if unknown:
            raise InputError(f"settings: unknown field(s) {', '.join(unknown)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in attrs.items()})

    def to_attrs(self) -> dict:
        """JSON-ready form for the store's attributes."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in self.__dict__.items()}


def _window_sample(model: PitchModel, T: float, settings: DbSettings, *seed_params):
    """The FRS sampler run of one window with the database's settings, seeded from
    ``(settings.seed, *seed_params)`` (:func:`reach.executor.task_seed`)."""
    from reach.executor import task_seed
    from reach.frs import sample

    return sample(model, T, settings.n_traj, dt=settings.dt,
                  seed=task_seed(settings.seed, *seed_params), scheme=settings.scheme)


def database_cell(x_c: float, s: float, settings: DbSettings) -> dict:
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
        smp = _window_sample(model, T, settings, float(x_c), float(s), float(T))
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


def _dataset(x_c: np.ndarray, s: np.ndarray, cells: dict, settings: DbSettings):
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


def _kept_cells(path: Path, settings: DbSettings, xs: np.ndarray, ss: np.ndarray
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
          settings: DbSettings | None = None, executor=None) -> dict:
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
    settings : DbSettings, optional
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
    settings = settings or DbSettings()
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


def _bilinear(x1: np.ndarray, x2: np.ndarray, z: np.ndarray, p1: np.ndarray, p2: np.ndarray
              ) -> np.ndarray:
    """Bilinear interpolation of ``z`` (n1, n2) on the uniform axes ``x1``, ``x2`` at points
    inside them (index arithmetic: no search)."""
    h1, h2 = (x1[-1] - x1[0]) / (x1.size - 1), (x2[-1] - x2[0]) / (x2.size - 1)
    f1 = np.clip((p1 - x1[0]) / h1, 0, x1.size - 1 - 1e-9)
    f2 = np.clip((p2 - x2[0]) / h2, 0, x2.size - 1 - 1e-9)
    i, j = f1.astype(int), f2.astype(int)
    u, v = f1 - i, f2 - j
    return ((1 - u) * (1 - v) * z[i, j] + u * (1 - v) * z[i + 1, j]
            + (1 - u) * v * z[i, j + 1] + u * v * z[i + 1, j + 1])


class Envelope:
    """Queries of a built database: FRS / SFE membership and the signed margin, interpolated
    multilinearly in ``(x_c, s, T_F)`` as support functions (no extrapolation).

    Parameters
    ----------
    path : str or Path
        The zarr store written by :func:`build_database`.
    allow_damaged : bool
        Open a store with damaged or missing cells (for :meth:`info`; queries there are not
        to be trusted). ``damaged`` lists them as ``(x_c, s)``.

    Raises
    ------
    InputError
        A missing, corrupt or foreign store, or one with damaged or uncomputed cells.
    """

    def __init__(self, path: str | Path, allow_damaged: bool = False):
        ds = open_store(Path(path))
        arrays, self.damaged = load_verified(Path(path), ds)
        cells = ", ".join(f"(x_c={a:g}, s={b:g})" for a, b in self.damaged)
        if self.damaged and not allow_damaged:
            raise InputError(f"{path}: damaged cells {cells} (unreadable or not matching their "
                             "checksums); rerun the build to recompute them")
        if not allow_damaged and not bool(arrays["computed"].all()):
            raise InputError(f"{path}: some cells were never computed; rerun the build")
        self.path = str(path)
        self.x_c = ds["x_c"].values.astype(float)
        self.s = ds["s"].values.astype(float)
        self.T_F = ds["T_F"].values.astype(float)
        self.theta = ds["theta"].values.astype(float)
        self.q = ds["q"].values.astype(float)
        self.support = arrays["support"]                     # (nx, ns, nF, K)
        # (nx, ns, n1, n2); nodes that do not return as NEVER, so they blend as slow
        self._time = np.nan_to_num(arrays["return_time"], nan=NEVER)
        self.settings = ds.attrs["settings"]
        self.db_settings = DbSettings.from_attrs(self.settings)
        self.K = self.support.shape[-1]
        self._d = directions(self.K)
        ok = arrays["computed"]
        #: largest relative area of the support polygons over their hulls, at the nodes
        self.support_excess_max = float(np.nanmax(
            support_excess(self.support[ok], arrays["area"][ok]), initial=0.0))

    def info(self) -> dict:
        """Axes, ranges and settings."""
        return {"path": self.path, "x_c_cm": self.x_c.tolist(), "s": self.s.tolist(),
                "T_F_s": self.T_F.tolist(), "K": self.K, "grid_nodes": [self.theta.size,
                                                                        self.q.size],
                "support_excess_max": self.support_excess_max,
                "damaged_cells": [{"x_c_cm": a, "s": b} for a, b in self.damaged],
                "settings": self.settings}

    def support_at(self, x_c: float, s: float, T: float) -> np.ndarray:
        """The support function (K,) of FRS(T) at one parameter point, scaled coordinates.

        In ``x_c`` and ``s``: linear blends of the support functions (Minkowski blends of the
        sets). In ``T``, where the sets grow by powers of ``T``: each neighbouring window's set
        is normalized by its own centre and extent (read off the support function at the axis
        directions), the normalized shapes are blended linearly in ``log T`` and the result is
        scaled back with the extent interpolated as a power law in ``T`` and the centre as a
        fixed fraction of it. At a node this is the node's set exactly.
        """
        (k,), (wk,) = _bracket(self.T_F, np.array([T]), "T_F", " s")
        h0 = self._blend(self.support[:, :, k], x_c, s)
        if wk == 0 or self.T_F.size == 1:
            return h0
        h1 = self._blend(self.support[:, :, k + 1], x_c, s)
        if wk == 1:
            return h1
        w = math.log(T / self.T_F[k]) / math.log(self.T_F[k + 1] / self.T_F[k])
        (c0, e0), (c1, e1) = _frame(h0), _frame(h1)
        shape = (1 - w) * _support_of((_vertices(h0) - c0) / e0, self._d) + \
            w * _support_of((_vertices(h1) - c1) / e1, self._d)
        e = np.exp((1 - w) * np.log(e0) + w * np.log(e1))
        c = e * ((1 - w) * c0 / e0 + w * c1 / e1)
        return _support_of(c + e * _vertices(shape), self._d)

    def _blend(self, cells: np.ndarray, x_c: float, s: float) -> np.ndarray:
        """Bilinear blend in ``(x_c, s)`` of per-cell arrays ``cells`` (nx, ns, ...)."""
        (i,), (wi,) = _bracket(self.x_c, np.array([x_c]), "x_c", " cm")
        (j,), (wj,) = _bracket(self.s, np.array([s]), "s", "")
        out = 0.0
        for di, a in ((0, 1 - wi), (1, wi)):
            for dj, b in ((0, 1 - wj), (1, wj)):
                if a * b > 0:
                    out = out + a * b * cells[min(i + di, self.x_c.size - 1),
                                              min(j + dj, self.s.size - 1)]
        return out

    def polygon(self, x_c: float, s: float, T: float):
        """The (interpolated) FRS(T) as a shapely polygon in (theta [rad], q [rad/s])."""
        return polygon_of(self.support_at(x_c, s, T))

    def margin(self, theta, q, *, x_c: float, s: float, T: float) -> np.ndarray:
        """Signed margin of states to the FRS(T) boundary in scaled units (> 0 inside).

        ``min_k (h_k - d_k . x)`` over the ``K`` supporting lines: inside the set, the distance
        to the nearest supporting line; outside, minus a lower bound of the distance.
        ``theta`` [rad], ``q`` [rad/s], any matching shapes.
        """
        h = self.support_at(x_c, s, T)
        th, qq = np.broadcast_arrays(np.asarray(theta, float), np.asarray(q, float))
        x = np.column_stack([th.ravel() / THETA_REF, qq.ravel() / Q_REF]).astype(np.float32)
        neg_d, h32 = -self._d.T.astype(np.float32), h.astype(np.float32)
        out = np.empty(x.shape[0], np.float32)
        # blocks whose (block, K) buffer stays in the L2 cache: 5-8x faster than large ones
        step = max(1, MARGIN_BLOCK_BYTES // (4 * h.size))
        buf = np.empty((step, h.size), np.float32)
        for a in range(0, x.shape[0], step):
            b = buf[:min(step, x.shape[0] - a)]
            np.dot(x[a:a + step], neg_d, out=b)
            b += h32
            b.min(axis=1, out=out[a:a + step])
        return out.astype(float).reshape(th.shape)

    def contains(self, theta, q, *, x_c: float, s: float, T: float,
                 T_back: float | None = None) -> np.ndarray:
        """Whether states lie in FRS(T) (and, with ``T_back``, in the SFE: the interpolated
        return time ``<= T_back``), vectorized over the states.

        Raises
        ------
        InputError
            A parameter outside the database's axes, or with ``T_back`` a state outside the
            return-time grid.
        """
        inside = _inside_convex(_vertices(self.support_at(x_c, s, T)),
                                np.asarray(theta, float) / THETA_REF,
                                np.asarray(q, float) / Q_REF)
        if T_back is None:
            return inside
        if isinstance(T_back, bool) or not isinstance(T_back, (int, float, np.number)) or not (
                math.isfinite(T_back) and T_back >= 0):
            raise InputError(f"T_back = {T_back!r} is invalid: a window must be a finite number "
                             ">= 0 s")
        return inside & (self.return_time(theta, q, x_c=x_c, s=s) <= T_back)

    def return_time(self, theta, q, *, x_c: float, s: float) -> np.ndarray:
        """Exact return time to hover [s] at ``a = 0``, interpolated in ``(x_c, s)`` and
        bilinearly on the grid (inf where a neighbouring node does not return)."""
        th, qq = np.broadcast_arrays(np.asarray(theta, float), np.asarray(q, float))
        for name, v, axis, unit in (("theta", th, self.theta, "rad"), ("q", qq, self.q,
                                                                        "rad/s")):
            _bracket(axis, v.ravel(), name, f" {unit}")
        t = self._blend(self._time, x_c, s)
        out = _bilinear(self.theta, self.q, t, th.ravel(), qq.ravel()).reshape(th.shape)
        return np.where(out >= NEVER_S, np.inf, out)
