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

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from reach.frs import BYTES_PER_SIGN, FrsSample, end_states, make_signs, sample
from reach.simulate import BYTES_PER_TRAJECTORY, DEFAULT_DT, STEP_OVERHEAD, n_steps, step_count
from reach.uncertain import ParameterDraws
from sysid.errors import InputError

if TYPE_CHECKING:  # shapely is imported where it is used
    from shapely.geometry.base import BaseGeometry

__all__ = ["Hulls", "LEVELS", "LEVEL_COLUMNS", "ProbabilityMap", "UncertainFrs",
           "brs_probability", "frs_grid", "frs_hulls", "frs_probability", "probability_at",
           "region_summary",
           "return_time_draws", "sample_uncertain", "sfe_probability", "time_quantiles",
           "uncertain_work"]

#: probability levels of the contours (fractions of the draws)
LEVELS: tuple[float, ...] = (0.05, 0.5, 0.95)
#: angles (columns) across the draws' sets at which :meth:`Hulls.level_region` is exact
LEVEL_COLUMNS = 2001
#: trajectories simulated at once when every draw is simulated (drawn lags)
CHUNK_TRAJECTORIES = 1 << 15
#: bytes per draw x trajectory of the end states (theta, q, a) and their hull coordinates
BYTES_PER_END_STATE = 48
#: elementary steps per end state of a hull and per node of a containment test (measured:
#: about 1 us per end state of a 1000-point hull and 2 ns per node test, against 90 ns per
#: state update)
HULL_COST, CONTAINS_COST = 10, 0.05


@dataclass(frozen=True)
class UncertainFrs:
    """End states of every draw's Monte Carlo FRS.

    Attributes
    ----------
    draws : ParameterDraws
    theta, q, a : arrays (n_draws, n_traj)
        End angle [rad], rate [rad/s] and angular acceleration [rad/s^2] of draw ``i``'s
        trajectory ``j`` (trajectory ``j`` has the same inputs in every draw).
    nominal : FrsSample
        The nominal model's sample with the same inputs.
    params : dict
        Run parameters (as :attr:`reach.frs.FrsSample.params`, with the draws' summary).
    """

    draws: ParameterDraws
    theta: np.ndarray
    q: np.ndarray
    a: np.ndarray
    nominal: FrsSample
    params: dict

    def points(self, i: int) -> np.ndarray:
        """End states (n_traj, 2) in (theta, q) of draw ``i``."""
        return np.column_stack([self.theta[i], self.q[i]])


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


def _steps_of_draws(n_draws: int, n_traj: int, k: float, lags_drawn: bool) -> float:
    if lags_drawn:
        chunks = np.ceil(float(n_draws) * n_traj / CHUNK_TRAJECTORIES)
        return k * (float(n_draws) * n_traj + chunks * STEP_OVERHEAD)
    return k * (3.0 * n_traj + STEP_OVERHEAD) + 3.0 * n_draws * n_traj


def uncertain_work(n_draws: int, n_traj: int, T: float, dt: float, nodes: float = 0.0, *,
                   lags_drawn: bool = False) -> tuple[float, float]:
    """Size of :func:`sample_uncertain`, the hulls and a membership map of ``nodes`` nodes.

    Returns
    -------
    memory_bytes, steps : float
        Peak memory (end states and hull coordinates of every draw, the simulated chunk, the
        membership array of bools) and elementary steps (state updates; a hull point counts
        :data:`HULL_COST`, a node test :data:`CONTAINS_COST`); floats, so huge sizes do not
        overflow.
    """
    k = step_count(T, dt)
    sim_n = min(float(n_draws) * n_traj, CHUNK_TRAJECTORIES) if lags_drawn else 3.0 * n_traj
    mem = (float(n_draws) * n_traj * BYTES_PER_END_STATE
           + sim_n * (k * BYTES_PER_SIGN + BYTES_PER_TRAJECTORY) + float(n_draws) * nodes)
    steps = (_steps_of_draws(n_draws, n_traj, k, lags_drawn)
             + float(n_draws) * (n_traj * HULL_COST + nodes * CONTAINS_COST))
    return mem, steps


def sample_uncertain(draws: ParameterDraws, T: float, n_traj: int = 1000, *,
                     sampler: str = "switch", dt: float = DEFAULT_DT, scheme: str = "euler",
                     seed: int = 0, p_c: float = 0.1, n_switch: float = 100.0,
                     switches: int = 1, progress: Callable = lambda it: it) -> UncertainFrs:
    """Every draw's Monte Carlo FRS end states from hover, with the same inputs.

    Parameters
    ----------
    draws : ParameterDraws
    T, dt : float
        Window and step [s].
    n_traj : int
        Trajectories per draw (>= 3).
    sampler, scheme, seed, p_c, n_switch, switches
        As :func:`reach.frs.sample` (the inputs are the ones it draws with ``seed``, so the
        nominal sample is ``sample(model, T, n_traj, seed=seed, ...)``).
    progress : callable
        Wraps the iterator over chunks of draws (a progress bar; drawn lags only).

    Returns
    -------
    UncertainFrs

    Examples
    --------
    >>> from sysid import load_model
    >>> from reach.uncertain import draw_parameters
    >>> u = sample_uncertain(draw_parameters(load_model("neutral"), 20), 0.1, 200)
    >>> u.theta.shape
    (20, 200)
    """
    model = draws.model
    settings = dict(sampler=sampler, dt=dt, scheme=scheme, seed=seed, p_c=p_c,
                    n_switch=n_switch, switches=switches)
    nominal = sample(model, T, n_traj, **settings)          # validates every setting
    signs = make_signs(sampler, n_traj, n_steps(T, dt), np.random.default_rng(seed),
                       p_c=p_c, n_switch=n_switch, switches=switches)
    if draws.tau is None:
        # end states are linear in (M0, M1, M2): simulate the unit coefficient vectors
        unit = np.repeat(np.eye(3), n_traj, axis=0)
        th, q, a, _ = end_states(model, np.tile(signs, (1, 3)), dt, scheme, coeffs=unit)
        theta, rate, acc = (draws.coeffs @ v.reshape(3, n_traj) for v in (th, q, a))
    else:
        per = max(1, CHUNK_TRAJECTORIES // n_traj)
        theta, rate, acc = (np.empty((draws.n, n_traj)) for _ in range(3))
        for i0 in progress(range(0, draws.n, per)):
            i1 = min(draws.n, i0 + per)
            th, q, a, _ = end_states(model, np.tile(signs, (1, i1 - i0)), dt, scheme,
                                     coeffs=np.repeat(draws.coeffs[i0:i1], n_traj, axis=0),
                                     tau=np.repeat(draws.tau[i0:i1], n_traj, axis=0))
            theta[i0:i1], rate[i0:i1], acc[i0:i1] = (v.reshape(i1 - i0, n_traj)
                                                     for v in (th, q, a))
    return UncertainFrs(draws, theta, rate, acc, nominal,
                        nominal.params | {"draws": draws.summary()})


@dataclass(frozen=True)
class Hulls:
    """Convex hulls of the draws' end states.

    Attributes
    ----------
    rings : list of arrays (m_i, 2)
        Vertices of hull ``i``, counter-clockwise, in (theta [rad], q [rad/s]).

    A hull holds a point when the point lies between the hull's lower and upper boundary at
    the point's angle (a convex polygon meets a vertical line in one interval); points on the
    boundary count as inside.
    """

    rings: list

    def __len__(self) -> int:
        return len(self.rings)

    def polygons(self) -> np.ndarray:
        """The hulls as an array (n_draws,) of shapely Polygons."""
        import shapely

        sizes = [len(r) for r in self.rings]
        return shapely.polygons(shapely.linearrings(
            np.concatenate(self.rings), indices=np.repeat(np.arange(len(sizes)), sizes)))

    def areas(self) -> np.ndarray:
        """Areas (n_draws,) [rad^2/s]."""
        import shapely

        return shapely.area(self.polygons())

    @cached_property
    def chains(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Lower and upper chain of each hull, both by increasing angle (see :func:`_chains`)."""
        return [_chains(r) for r in self.rings]

    def _bounds(self, i: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lower, upper = self.chains[i]
        lo, hi = np.full(x.shape, np.nan), np.full(x.shape, np.nan)
        cover = (x >= lower[0, 0]) & (x <= lower[-1, 0])
        lo[cover] = np.interp(x[cover], lower[:, 0], lower[:, 1])
        hi[cover] = np.interp(x[cover], upper[:, 0], upper[:, 1])
        return lo, hi

    def bounds(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper boundary (n_draws, m) [rad/s] of every hull at the angles ``x``
        (m,) [rad]; NaN where ``x`` is outside a hull's angle range."""
        x = np.asarray(x, float).ravel()
        pairs = [self._bounds(i, x) for i in range(len(self))]
        return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])

    def count(self, theta: np.ndarray, q: np.ndarray) -> np.ndarray:
        """How many hulls hold each point (theta [rad], q [rad/s]), in the points' shape
        (memory of the points only)."""
        theta, q = np.broadcast_arrays(np.asarray(theta, float), np.asarray(q, float))
        x, y = theta.ravel(), q.ravel()
        n = np.zeros(x.size, dtype=np.int64)
        for i in range(len(self)):
            lo, hi = self._bounds(i, x)
            n += (lo <= y) & (y <= hi)                # NaN compares False: outside
        return n.reshape(theta.shape)

    def level_region(self, level: float, columns: int = LEVEL_COLUMNS
                     ) -> tuple[BaseGeometry, int]:
        """Region of the states held by at least a fraction ``level`` of the hulls.

        Exact along q: at each of ``columns`` angles across the hulls, the states held by at
        least ``k = ceil(level n)`` hulls run from the k-th lowest lower boundary to the k-th
        highest upper boundary, whenever the intervals of the hulls there share a point (true
        while the draws' sets overlap, as they do around hover); the region joins these
        intervals from column to column.

        Returns
        -------
        region : shapely Polygon or MultiPolygon (empty when no state is held that often)
        n_superset : int
            Columns whose intervals share no point: there the interval is the smallest one
            holding the region's states, a superset of them.
        """
        import shapely
        from shapely.geometry import Polygon

        if not 0 < level <= 1:
            raise InputError(f"level = {level!r} is invalid: must be in (0, 1]")
        k = max(1, math.ceil(level * len(self) - 1e-9))
        x_lo = min(float(r[:, 0].min()) for r in self.rings)
        x_hi = max(float(r[:, 0].max()) for r in self.rings)
        x = np.linspace(x_lo, x_hi, columns)
        lo, hi = self.bounds(x)
        low = np.sort(np.where(np.isnan(lo), np.inf, lo), axis=0)[k - 1]
        high = -np.sort(np.where(np.isnan(hi), np.inf, -hi), axis=0)[k - 1]
        ok = low <= high
        n_superset = int(np.sum(ok & (np.nanmax(lo, axis=0) > np.nanmin(hi, axis=0))))
        polys = []
        for run in np.split(np.flatnonzero(ok), np.flatnonzero(np.diff(np.flatnonzero(ok)) > 1)
                            + 1):
            if run.size >= 2:
                ring = np.concatenate([np.column_stack([x[run], low[run]]),
                                       np.column_stack([x[run], high[run]])[::-1]])
                polys.append(Polygon(ring).buffer(0))       # a pinched run: valid parts
        return (shapely.union_all(polys) if polys else Polygon()), n_superset

    def contains_grid(self, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        """Whether each hull holds each grid node: bools (n_draws, n1, n2), axis 1 = theta."""
        lo, hi = self.bounds(x1)
        x2 = np.asarray(x2, float)[None, None, :]
        return (lo[:, :, None] <= x2) & (x2 <= hi[:, :, None])


def _chains(ring: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper chains of a counter-clockwise convex ring, both by increasing angle.

    The lower chain runs from the leftmost-lowest to the rightmost-lowest vertex, the upper
    from the leftmost-highest to the rightmost-highest one (a vertical edge at either end is
    then the interval between the chains there).
    """
    x, y = ring[:, 0], ring[:, 1]
    start = np.lexsort((y, x))[0]                     # leftmost, then lowest
    end = np.lexsort((y, -x))[0]                      # rightmost, then lowest
    top_left = np.lexsort((-y, x))[0]                 # leftmost, then highest
    top_right = np.lexsort((-y, -x))[0]               # rightmost, then highest
    m = len(ring)
    lower = ring[[(start + k) % m for k in range((end - start) % m + 1)]]
    upper = ring[[(top_right + k) % m for k in range((top_left - top_right) % m + 1)]][::-1]
    return lower, upper


def frs_hulls(u: UncertainFrs) -> Hulls:
    """Convex hull of each draw's end states.

    Each hull is first taken over the end states that span the nominal hull (the draws differ
    little); the draw's other end states outside it, if any, are added and the hull retaken,
    so the result is the hull of all of them.

    Raises
    ------
    InputError
        If a draw's end states span no area (on a line), as :func:`reach.geometry.boundary`.
    """
    pts = np.stack([u.theta, u.q], axis=-1)                    # (n_draws, n_traj, 2)
    cand = _hull_vertices(u.nominal.points, "the nominal sample")
    rings = [p[cand][_hull_vertices(p[cand], f"draw {i}")] for i, p in enumerate(pts)]
    rest = np.setdiff1d(np.arange(pts.shape[1]), cand)
    for i in range(len(rings)):
        if rest.size:
            out = rest[Hulls([rings[i]]).count(pts[i, rest, 0], pts[i, rest, 1]) == 0]
            if out.size:
                p = pts[i, np.concatenate([cand, out])]
                rings[i] = p[_hull_vertices(p, f"draw {i}")]
    return Hulls(rings)


def _hull_vertices(points: np.ndarray, what) -> np.ndarray:
    """Indices of the hull's vertices, counter-clockwise (InputError for points on a line)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(points).vertices
    except QhullError:
        raise InputError(f"{what}: the {points.shape[0]} end states span no area (they lie on "
                         "a line): sample more trajectories or steps") from None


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


def frs_probability(u: UncertainFrs, x1: np.ndarray, x2: np.ndarray) -> ProbabilityMap:
    """``P_FRS`` on the grid ``x1`` x ``x2`` (theta [rad], q [rad/s])."""
    member = frs_hulls(u).contains_grid(x1, x2)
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
