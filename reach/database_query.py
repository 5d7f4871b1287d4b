"""Queries of a built envelope database (:class:`Envelope`): FRS and SFE membership, the signed
margin and return times, interpolated in ``(x_c, s, T_F)`` as support functions (science §9)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from reach.cg_models import bracket
from reach.database_settings import DatabaseConfig
from reach.database_store import load_verified, open_store
from reach.support import (
    Q_REF,
    THETA_REF,
    directions,
    frame,
    inside_convex,
    polygon_of,
    support_excess,
    support_of,
    vertices,
)
from sysid.errors import InputError

__all__ = ["Envelope", "NEVER", "NEVER_S", "MARGIN_BLOCK_BYTES"]

#: stand-in return time of a node that does not return, and the level above which an
#: interpolated time counts as not returning [s]
NEVER, NEVER_S = 1e6, 1e3
#: size of the work buffer of :meth:`Envelope.margin` [bytes]
MARGIN_BLOCK_BYTES = 1 << 19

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
        The zarr store written by :func:`reach.database.build_database`.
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
        self.db_settings = DatabaseConfig.from_attrs(self.settings)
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
        (k,), (wk,) = bracket(self.T_F, np.array([T]), "T_F", " s")
        h0 = self._blend(self.support[:, :, k], x_c, s)
        if wk == 0 or self.T_F.size == 1:
            return h0
        h1 = self._blend(self.support[:, :, k + 1], x_c, s)
        if wk == 1:
            return h1
        w = math.log(T / self.T_F[k]) / math.log(self.T_F[k + 1] / self.T_F[k])
        (c0, e0), (c1, e1) = frame(h0), frame(h1)
        shape = (1 - w) * support_of((vertices(h0) - c0) / e0, self._d) + \
            w * support_of((vertices(h1) - c1) / e1, self._d)
        e = np.exp((1 - w) * np.log(e0) + w * np.log(e1))
        c = e * ((1 - w) * c0 / e0 + w * c1 / e1)
        return support_of(c + e * vertices(shape), self._d)

    def _blend(self, cells: np.ndarray, x_c: float, s: float) -> np.ndarray:
        """Bilinear blend in ``(x_c, s)`` of per-cell arrays ``cells`` (nx, ns, ...)."""
        (i,), (wi,) = bracket(self.x_c, np.array([x_c]), "x_c", " cm")
        (j,), (wj,) = bracket(self.s, np.array([s]), "s", "")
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
        inside = inside_convex(vertices(self.support_at(x_c, s, T)),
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
            bracket(axis, v.ravel(), name, f" {unit}")
        t = self._blend(self._time, x_c, s)
        out = _bilinear(self.theta, self.q, t, th.ravel(), qq.ravel()).reshape(th.shape)
        return np.where(out >= NEVER_S, np.inf, out)
