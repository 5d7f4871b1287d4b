"""N-dimensional Cartesian grids with optional periodic dimensions.

A non-periodic dimension with ``n`` nodes spans ``[lo, hi]`` including both ends, spacing
``(hi - lo) / (n - 1)``. A periodic dimension of period ``hi - lo`` has ``n`` nodes
``lo + k h``, ``k = 0 .. n - 1``, ``h = (hi - lo) / n`` (``hi`` is the same point as ``lo``).
Arrays on the grid are indexed ``values[i0, i1, ...]`` with axis ``k`` along dimension ``k``
(``indexing="ij"``): for the pitch axis axis 0 = theta [rad], axis 1 = q [rad/s].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sysid.errors import InputError

#: smallest number of nodes per dimension accepted by the solvers
MIN_NODES = 5


@dataclass(frozen=True)
class Grid:
    """A Cartesian grid.

    Parameters
    ----------
    lo, hi : tuple of float, shape (d,)
        Lower and upper domain bounds per dimension (state units).
    n : tuple of int, shape (d,)
        Number of nodes per dimension, each ``>= 5``.
    periodic : tuple of bool, shape (d,)
        Which dimensions wrap around (period ``hi - lo``).

    Raises
    ------
    InputError
        For mismatched lengths, a domain that is not finite with ``lo < hi``, or fewer than
        5 nodes.

    Examples
    --------
    >>> g = Grid.from_bounds(-3.0, 3.0, 801, ndim=2)
    >>> g.shape, round(g.spacing[0], 6)
    ((801, 801), 0.0075)
    """

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    n: tuple[int, ...]
    periodic: tuple[bool, ...]

    def __post_init__(self) -> None:
        d = len(self.lo)
        if not (len(self.hi) == len(self.n) == len(self.periodic) == d) or d == 0:
            raise InputError("grid: lo, hi, n and periodic need one entry per dimension")
        for k in range(d):
            lo, hi, n = self.lo[k], self.hi[k], self.n[k]
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise InputError(f"grid: domain [{lo}, {hi}] of dimension {k} is invalid: "
                                 "need finite lo < hi")
            if int(n) != n or n < MIN_NODES:
                raise InputError(f"grid: n = {n} nodes in dimension {k} is invalid: "
                                 f"need an integer >= {MIN_NODES}")

    @classmethod
    def from_bounds(cls, lo: float | Sequence[float], hi: float | Sequence[float],
                    n: int | Sequence[int], ndim: int | None = None,
                    periodic: bool | Sequence[bool] = False) -> Grid:
        """Build a grid; scalars are repeated over ``ndim`` dimensions."""
        seqs = [v for v in (lo, hi, n, periodic) if isinstance(v, Sequence | np.ndarray)]
        d = ndim if ndim is not None else (len(seqs[0]) if seqs else 1)

        def rep(v, typ):
            if isinstance(v, Sequence | np.ndarray):
                if len(v) != d:
                    raise InputError(f"grid: expected {d} values, got {len(v)}")
                return tuple(typ(x) for x in v)
            return (typ(v),) * d

        return cls(rep(lo, float), rep(hi, float), rep(n, int), rep(periodic, bool))

    # --- geometry ------------------------------------------------------------------------
    @property
    def ndim(self) -> int:
        """Number of dimensions ``d``."""
        return len(self.n)

    @property
    def shape(self) -> tuple[int, ...]:
        """Array shape of grid functions, ``n`` (axis ``k`` along dimension ``k``)."""
        return tuple(self.n)

    @property
    def size(self) -> int:
        """Number of nodes."""
        return int(np.prod(self.n))

    @property
    def spacing(self) -> tuple[float, ...]:
        """Node spacing ``h`` per dimension (state units)."""
        return tuple((hi - lo) / (n if p else n - 1)
                     for lo, hi, n, p in zip(self.lo, self.hi, self.n, self.periodic))

    @property
    def axes(self) -> tuple[np.ndarray, ...]:
        """1-D node coordinates per dimension, shapes ``(n_k,)``."""
        return tuple(lo + h * np.arange(n) for lo, h, n in zip(self.lo, self.spacing, self.n))

    @property
    def coords(self) -> tuple[np.ndarray, ...]:
        """Broadcastable node coordinates: dimension ``k`` has shape ``(1, .., n_k, .., 1)``.

        Dynamics and targets are evaluated on these without materialising full meshes.
        """
        return tuple(np.meshgrid(*self.axes, indexing="ij", sparse=True))

    def wrap(self, x: Sequence[np.ndarray]) -> tuple[np.ndarray, ...]:
        """Map points into the periodic dimensions' base interval (others unchanged)."""
        out = []
        for k, xk in enumerate(x):
            if self.periodic[k]:
                period = self.hi[k] - self.lo[k]
                xk = self.lo[k] + np.mod(np.asarray(xk) - self.lo[k], period)
            out.append(xk)
        return tuple(out)

    def fractional_index(self, x: Sequence[np.ndarray]) -> tuple[np.ndarray, ...]:
        """Fractional node index of points ``x`` (tuple of d arrays), periodic dims wrapped."""
        x = self.wrap(x)
        return tuple((np.asarray(xk) - lo) / h for xk, lo, h in zip(x, self.lo, self.spacing))
