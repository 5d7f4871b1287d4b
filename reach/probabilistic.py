"""Probabilistic sets: how many parameter draws (:mod:`reach.uncertain`) put a state in a set.

For ``N`` draws of a pitch model's parameters:

* **FRS.** Each draw's FRS at ``T`` is sampled with the same bang-bang inputs (common random
  numbers: the draws differ only by their parameters) and bounded by its convex hull, as
  :func:`reach.frs.estimate` does; ``P_FRS(x)`` is the fraction of draws whose hull holds ``x``.
* **Return times.** Each draw's exact time to hover (:func:`reach.grid_brs.exact_map` on its
  lumped model) on a ``(theta, q)`` grid at one acceleration; per node the quantiles over draws,
  and ``P_BRS(x) = P(t(x) <= T_B)``.
* **SFE, on a slice.** ``P_SFE(x)`` is the fraction of draws for which ``x`` is both in the
  FRS(T_F) hull and returns to hover within ``T_B`` from ``(theta, q, a)`` at the map's slice
  acceleration (science §9 with the BRS restricted to that slice; the FRS's end states carry
  their own accelerations, which the slice does not).

The region of level ``p`` holds the states held by at least a fraction ``p`` of the draws'
sets, so the 5 % region is the widest (a state few draws reach) and the 95 % region the
narrowest. For the FRS it is computed from the hulls themselves, exactly along q at
:data:`LEVEL_COLUMNS` angles (:meth:`Hulls.level_region`). Grid maps are
:class:`ProbabilityMap` (axis 0 = theta, as every grid result); their regions (BRS, SFE) are
the contours of the bilinearly interpolated node fractions, located to about one grid cell:
with no spread at all, a 0/1 map's 5 % and 95 % contours lie 0.9 cell apart.

Vectorization: with the lags not drawn, the rotor speeds do not depend on ``(M0, M1, M2)`` and
every end state is linear in them (the moment is ``M0 + M1 Uq+ + M2 Uq-``, integrated twice),
so three simulations of the inputs with unit coefficients give every draw's end states as one
matrix product, exactly up to round-off. With drawn lags every draw x trajectory is simulated
with its own parameters, in chunks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from reach.draw_hulls import LEVEL_COLUMNS, LEVELS, Hulls, frs_hulls
from reach.uncertain import ParameterDraws
from reach.uncertain_frs import UncertainFrs, sample_uncertain, uncertain_work
from sysid.errors import InputError

if TYPE_CHECKING:  # shapely is imported where it is used
    from shapely.geometry.base import BaseGeometry

__all__ = ["Hulls", "LEVELS", "LEVEL_COLUMNS", "ProbabilityMap", "UncertainFrs",
           "brs_probability", "frs_grid", "frs_hulls", "frs_probability", "probability_at",
           "region_summary",
           "return_time_draws", "sample_uncertain", "sfe_probability", "time_quantiles",
           "uncertain_work"]

@dataclass(frozen=True)
class ProbabilityMap:
    """Fraction of the draws for which each grid node is in a set.

    Attributes
    ----------
    x1, x2 : arrays (n1,), (n2,)
        Increasing axes: theta [rad] and q [rad/s].
    p : array (n1, n2)
        Fraction in [0, 1]; axis 0 is theta.
    n_draws : int
    what : str
        The set, for labels (e.g. ``"FRS(0.1 s)"``).
    """

    x1: np.ndarray
    x2: np.ndarray
    p: np.ndarray
    n_draws: int
    what: str

    def region(self, level: float) -> BaseGeometry:
        """Region where the interpolated fraction exceeds ``level`` (shapely; empty if none).

        The boundary is the contour of ``level`` of the bilinear interpolation of :attr:`p`
        (contourpy, as matplotlib draws it), in (theta [rad], q [rad/s]).
        """
        import contourpy
        import shapely
        from shapely.geometry import Polygon

        if not 0 < level < 1:
            raise InputError(f"level = {level!r} is invalid: must be in (0, 1)")
        gen = contourpy.contour_generator(self.x1, self.x2, self.p.T, fill_type="OuterOffset")
        polys = []
        for pts, offsets in zip(*gen.filled(float(level), 2.0)):
            rings = [pts[a:b] for a, b in zip(offsets[:-1], offsets[1:])]
            polys.append(Polygon(rings[0], rings[1:]))
        return shapely.union_all(polys) if polys else Polygon()

    def region_summary(self, level: float, nominal: BaseGeometry | None = None) -> dict:
        """:func:`region_summary` of :meth:`region`."""
        return region_summary(self.region(level), level, nominal)


def region_summary(region: BaseGeometry, level: float, nominal: BaseGeometry | None = None
                   ) -> dict:
    """Area [rad^2/s] and extremes [deg, deg/s] of a level's region and, given the nominal
    set, its Hausdorff distance to it (:func:`reach.geometry.hausdorff`, (rad, rad/s) units)
    and the area ratio."""
    from reach.geometry import hausdorff

    out = {"level": float(level), "area_rad2_s": float(region.area)}
    if region.is_empty:
        return out | {"theta_deg": None, "q_deg_s": None}
    x0, y0, x1, y1 = region.bounds
    out |= {"theta_deg": [float(np.degrees(x0)), float(np.degrees(x1))],
            "q_deg_s": [float(np.degrees(y0)), float(np.degrees(y1))]}
    if nominal is not None:
        out["hausdorff_to_nominal"] = hausdorff(region, nominal)
        out["area_vs_nominal"] = float(region.area / nominal.area)
    return out


def frs_grid(u: UncertainFrs, nodes: int = 101, pad: float = 0.05
             ) -> tuple[np.ndarray, np.ndarray]:
    """Axes (theta [rad], q [rad/s]) of ``nodes`` nodes each over every draw's end states,
    widened by ``pad`` of the range on each side (so no set reaches the grid's edge)."""
    if nodes < 3:
        raise InputError(f"nodes = {nodes!r} is invalid: need at least 3 per axis")
    axes = []
    for v in (u.theta, u.q):
        lo, hi = float(v.min()), float(v.max())
        w = pad * (hi - lo) or 1.0
        axes.append(np.linspace(lo - w, hi + w, int(nodes)))
    return axes[0], axes[1]


def probability_at(hulls: Hulls, theta: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Fraction of the hulls that hold each point (theta [rad], q [rad/s]), in the shape of
    ``theta`` (points on a hull's boundary count as inside it)."""
    return hulls.count(theta, q) / len(hulls)


def frs_probability(u: UncertainFrs, x1: np.ndarray, x2: np.ndarray,
                    member: np.ndarray | None = None) -> ProbabilityMap:
    """``P_FRS`` on the grid ``x1`` x ``x2`` (theta [rad], q [rad/s]); ``member`` is
    :meth:`Hulls.contains_grid` of ``frs_hulls(u)`` on that grid, if already computed."""
    member = frs_hulls(u).contains_grid(x1, x2) if member is None else member
    return ProbabilityMap(x1, x2, member.mean(axis=0), u.draws.n,
                          f"FRS({u.params['T_s']:g} s)")


def return_time_draws(draws: ParameterDraws, x1: np.ndarray, x2: np.ndarray, a: float = 0.0,
                      wraps: int | None = None, progress: Callable = lambda it: it
                      ) -> np.ndarray:
    """Each draw's exact time to hover on the grid: array (n_draws, n1, n2) [s], NaN where
    the solver's end state missed hover (see :func:`reach.grid_brs.exact_map`).

    ``a`` is the slice acceleration [rad/s^2]; ``wraps`` defaults to
    :data:`ocp.target.DEFAULT_WRAPS`.
    """
    from ocp.target import DEFAULT_WRAPS
    from reach.grid_brs import exact_map

    wraps = DEFAULT_WRAPS if wraps is None else wraps
    out = np.empty((draws.n, len(x1), len(x2)))
    for i in progress(range(draws.n)):
        out[i] = exact_map(draws.lumped(i), x1, x2, a, wraps).time
    return out


def time_quantiles(times: np.ndarray, levels=LEVELS) -> np.ndarray:
    """Quantiles over draws (axis 0) of return times: array (len(levels), ...) [s].

    A draw that does not return (NaN) counts as slower than any that does; a quantile that
    falls on such draws is ``inf``. Order statistics (``inverted_cdf``), no interpolation.
    """
    t = np.where(np.isnan(times), np.inf, times)
    return np.quantile(t, np.asarray(levels, float), axis=0, method="inverted_cdf")


def brs_probability(times: np.ndarray, x1: np.ndarray, x2: np.ndarray, T_back: float
                    ) -> ProbabilityMap:
    """``P_BRS = P(t <= T_back)`` per node from :func:`return_time_draws` (``T_back`` [s])."""
    back = np.nan_to_num(times, nan=np.inf) <= T_back
    return ProbabilityMap(x1, x2, back.mean(axis=0), times.shape[0], f"BRS({T_back:g} s)")


def sfe_probability(member: np.ndarray, times: np.ndarray, x1: np.ndarray, x2: np.ndarray,
                    T_back: float, T: float) -> ProbabilityMap:
    """``P_SFE`` per node: the fraction of draws whose FRS(T) hull holds the node and whose
    return time from it is at most ``T_back`` [s] (the same draw for both; on the slice of
    ``times``, see the module docstring).

    ``member`` is :meth:`Hulls.contains_grid` and ``times`` :func:`return_time_draws` of the same
    draws on the same grid.
    """
    if member.shape != times.shape:
        raise InputError(f"membership {member.shape} and return times {times.shape} must be of "
                         "the same draws on the same grid")
    both = member & (np.nan_to_num(times, nan=np.inf) <= T_back)
    return ProbabilityMap(x1, x2, both.mean(axis=0), times.shape[0],
                          f"SFE(T_F = {T:g} s, T_B = {T_back:g} s)")
