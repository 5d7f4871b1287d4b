"""Compiled (numba) implicit function of :class:`reach.levelset.sets.ConvexHullSet`: the largest
facet-plane value per point, over the facets incident to nearby vertices or over all facets,
and whether it is <= 0."""

from __future__ import annotations

import numba
import numpy as np

from reach.levelset.kernels import JIT_OPTIONS as _JIT

__all__ = ["incident_planes_max", "planes_max", "planes_nonpositive"]


@numba.njit(inline="always", **_JIT)
def _plane(eq, f, pts, i):  # pragma: no cover - compiled
    """``n_f . x_i + c_f`` of facet ``f`` and point ``i``."""
    d = pts.shape[1]
    s = eq[f, d]
    for k in range(d):
        s += eq[f, k] * pts[i, k]
    return s


@numba.njit(**_JIT)
def _incident_planes_max(pts, near, indptr, facets, eq, out):  # pragma: no cover - compiled
    for i in range(pts.shape[0]):
        best = -np.inf
        for j in range(near.shape[1]):
            v = near[i, j]
            for m in range(indptr[v], indptr[v + 1]):
                s = _plane(eq, facets[m], pts, i)
                if s > best:
                    best = s
        out[i] = best


def incident_planes_max(pts: np.ndarray, near: np.ndarray, indptr: np.ndarray,
                        facets: np.ndarray, eq: np.ndarray) -> np.ndarray:
    """``max (n_f . x + c_f)`` per point over the facets incident to its listed vertices.

    Parameters
    ----------
    pts : array (n, d)
    near : int array (n, k)
        Hull vertex numbers per point.
    indptr, facets : int arrays (V + 1,), (nnz,)
        Incident facets of vertex ``v``: ``facets[indptr[v]:indptr[v + 1]]``.
    eq : array (F, d + 1)
        Facet planes ``[n_f, c_f]`` (outward unit normals; ``<= 0`` inside).
    """
    out = np.empty(pts.shape[0])
    _incident_planes_max(np.ascontiguousarray(pts, float), np.ascontiguousarray(near, np.int64),
                         indptr.astype(np.int64), facets.astype(np.int64),
                         np.ascontiguousarray(eq, float), out)
    return out


@numba.njit(**_JIT)
def _planes_max(pts, eq, out):  # pragma: no cover - compiled
    for i in range(pts.shape[0]):
        best = -np.inf
        for f in range(eq.shape[0]):
            s = _plane(eq, f, pts, i)
            if s > best:
                best = s
        out[i] = best


def planes_max(pts: np.ndarray, eq: np.ndarray) -> np.ndarray:
    """``max (n_f . x + c_f)`` per point over all facets: the exact signed distance of a convex
    polytope inside, a lower bound of the distance outside. Shapes as
    :func:`incident_planes_max`."""
    out = np.empty(pts.shape[0])
    _planes_max(np.ascontiguousarray(pts, float), np.ascontiguousarray(eq, float), out)
    return out


@numba.njit(**_JIT)
def _planes_nonpositive(pts, eq, out):  # pragma: no cover - compiled
    for i in range(pts.shape[0]):
        out[i] = True
        for f in range(eq.shape[0]):
            if _plane(eq, f, pts, i) > 0:
                out[i] = False
                break


def planes_nonpositive(pts: np.ndarray, eq: np.ndarray) -> np.ndarray:
    """``planes_max(pts, eq) <= 0`` per point (bool), stopping at the first positive plane
    (the same plane values, so the same answer). Shapes as :func:`incident_planes_max`."""
    out = np.empty(pts.shape[0], np.bool_)
    _planes_nonpositive(np.ascontiguousarray(pts, float), np.ascontiguousarray(eq, float), out)
    return out
