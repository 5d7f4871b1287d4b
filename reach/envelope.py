"""The safe flight envelope: states reachable within ``T_F`` from which hover is reachable
within ``T_B`` (science §9).

``SFE(T_F, T_B) = FRS(T_F) ∩ BRS(T_B)``, with

* ``FRS(T_F)`` the Monte Carlo forward reachable set from hover (:func:`reach.frs.sample`, the
  switch sampler's bang-bang trajectories, convex hull), and
* ``BRS(T_B) = {x : t*(x) <= T_B}`` the states the exact time-optimal law returns to hover
  within ``T_B`` (:func:`reach.grid_brs.exact_map` on a grid covering the FRS, with the angle
  wraps of :data:`ocp.target.DEFAULT_WRAPS`), its boundary the ``T_B`` level line of the
  return-time field (linear interpolation between nodes, :mod:`contourpy`).

With rotor lags the state is 3-D ``(theta, q, a)``: the plane set is the BRS slice at ``a = 0``
(rotors at hover trim, as the grid BRS maps), intersected with the FRS's projection. The end
states of the FRS carry their own ``a``; :attr:`SafeEnvelope.states_returning` is the share of
them the exact law returns within ``T_B`` from their actual state, beside
:attr:`SafeEnvelope.states_inside`, the share inside the plane set: their difference measures
what the ``a = 0`` slice leaves out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ocp.target import DEFAULT_WRAPS
from reach.geometry import SetMetrics, metrics
from reach.grid_brs import ReturnTimeMap
from reach.plant import DEFAULT_SCHEME
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, PitchModel

__all__ = ["SafeEnvelope", "brs_region", "envelope_work", "safe_envelope", "safe_envelopes"]

#: grid nodes per axis of the return-time map (covers the FRS's bounding box)
DEFAULT_NODES = 201
#: margin of the map around the FRS's bounding box (fraction of its extent)
PAD = 0.05


@dataclass(frozen=True)
class SafeEnvelope:
    """``SFE(T_F, T_B)`` of one model.

    Attributes
    ----------
    T_forward, T_back : windows [s]
    region : shapely geometry in (theta [rad], q [rad/s]), possibly empty
    frs : the FRS(T_F) hull; brs_map : the return-time map the BRS(T_B) comes from
    metrics : :class:`reach.geometry.SetMetrics` of ``region`` (None when it is empty)
    frs_metrics : the FRS's metrics
    states_inside : share of the FRS end states inside ``region``
    states_returning : share of the FRS end states whose exact return time from their own
        state (with their rotor state ``a``) is ``<= T_B``
    """

    T_forward: float
    T_back: float
    region: object
    frs: object
    brs_map: ReturnTimeMap
    metrics: SetMetrics | None
    frs_metrics: SetMetrics
    states_inside: float
    states_returning: float
    scheme: str = DEFAULT_SCHEME

    def contains(self, theta, q) -> np.ndarray:
        """Whether states ``(theta [rad], q [rad/s])`` (arrays of one shape) lie in the SFE
        region (its boundary included), elementwise.

        >>> from sysid.models import load_model
        >>> env = safe_envelope(load_model("neutral"), 0.05, 0.3, n_traj=200, nodes=41)
        >>> env.contains(np.array([0.0, 3.0]), np.array([0.0, 0.0])).tolist()
        [True, False]
        """
        import shapely

        th, qq = np.broadcast_arrays(np.asarray(theta, float), np.asarray(q, float))
        return shapely.covers(self.region, shapely.points(th, qq))

    @property
    def area_fraction(self) -> float:
        """Area of the SFE over the area of FRS(T_F)."""
        return float(self.region.area / self.frs.area) if self.frs.area > 0 else math.nan

    def to_dict(self) -> dict:
        """JSON-ready summary (degrees at the edge, as `sfe frs`)."""
        return {"T_forward_s": self.T_forward, "T_back_s": self.T_back,
                "sfe": None if self.metrics is None else self.metrics.to_dict(),
                "frs": self.frs_metrics.to_dict(), "area_fraction": self.area_fraction,
                "states_inside": self.states_inside,
                "states_returning": self.states_returning,
                "map_nodes": [int(self.brs_map.x1.size), int(self.brs_map.x2.size)],
                "wraps": self.brs_map.wraps, "scheme": self.scheme}


def brs_region(rmap: ReturnTimeMap, T_back: float):
    """``{x : t*(x) <= T_back}`` as polygons: the level line of the map's return-time field.

    Nodes the solver did not return count as never returning. The region is the map's
    (clipped to its domain); its boundary lies between nodes by linear interpolation.

    Examples
    --------
    >>> from reach.grid_brs import exact_map
    >>> m = exact_map(DoubleIntegrator(), np.linspace(-1, 1, 201), np.linspace(-1.5, 1.5, 201),
    ...               wraps=0)
    >>> round(brs_region(m, 1.0).area, 2)              # closed form 2 T^3 / 3
    0.67
    """
    import contourpy
    import shapely
    from shapely.geometry import Polygon

    big = 1e6 * max(1.0, float(T_back))
    z = np.nan_to_num(rmap.time, nan=big).T               # (n2, n1): rows are q
    gen = contourpy.contour_generator(rmap.x1, rmap.x2, z, fill_type="OuterOffset")
    points, offsets = gen.filled(-big, float(T_back))
    polys = []
    for pts, off in zip(points, offsets):
        rings = [pts[a:b] for a, b in zip(off[:-1], off[1:])]
        if len(rings[0]) >= 3:
            polys.append(Polygon(rings[0], [r for r in rings[1:] if len(r) >= 3]))
    if not polys:
        return Polygon()
    return shapely.make_valid(shapely.union_all(polys))


def envelope_work(n_traj: int, T_forward: float, dt: float, nodes: int = DEFAULT_NODES,
                  wraps: int = DEFAULT_WRAPS) -> tuple[float, float]:
    """``(memory [bytes], steps)`` of :func:`safe_envelope` (floats: no overflow)."""
    from reach.frs import sample_work
    from reach.grid_brs import map_work
    from reach.recovery import min_time_work

    mem_f, steps_f = sample_work(n_traj, T_forward, dt)
    mem_m, steps_m = map_work(nodes, nodes, wraps=wraps)
    return max(mem_f, mem_m), steps_f + steps_m + min_time_work(float(n_traj), wraps)


def safe_envelope(model: PitchModel | DoubleIntegrator, T_forward: float, T_back: float, *,
                  n_traj: int = 1000, dt: float = 0.001, seed: int = 0,
                  scheme: str = DEFAULT_SCHEME, nodes: int = DEFAULT_NODES,
                  wraps: int | None = None) -> SafeEnvelope:
    """``SFE(T_F, T_B)`` of a model (module docstring).

    Parameters
    ----------
    model : PitchModel or DoubleIntegrator
    T_forward, T_back : float
        Forward and backward windows [s], > 0.
    n_traj, dt, seed, scheme
        The FRS sampler's settings (:func:`reach.frs.sample`; ``dt`` [s]).
    nodes : int
        Nodes per axis of the return-time map (>= 11).
    wraps : int, optional
        Angle wraps of the exact law (default :data:`ocp.target.DEFAULT_WRAPS`; 0 for a
        double integrator, whose ``x1`` is not an angle).

    Raises
    ------
    InputError
        Non-positive windows, too few nodes.

    Examples
    --------
    >>> env = safe_envelope(DoubleIntegrator(), 1.0, 1.0, n_traj=400, nodes=81)
    >>> 0 < env.area_fraction < 1, env.T_back
    (True, 1.0)
    """
    return safe_envelopes(model, T_forward, (T_back,), n_traj=n_traj, dt=dt, seed=seed,
                          scheme=scheme, nodes=nodes, wraps=wraps)[0]


def safe_envelopes(model: PitchModel | DoubleIntegrator, T_forward: float,
                   T_backs: Sequence[float], *, n_traj: int = 1000, dt: float = 0.001,
                   seed: int = 0, scheme: str = DEFAULT_SCHEME, nodes: int = DEFAULT_NODES,
                   wraps: int | None = None) -> list[SafeEnvelope]:
    """``SFE(T_F, T_B)`` for several ``T_B`` from one FRS sample, one return-time map and one
    set of end-state return times (parameters as :func:`safe_envelope`)."""
    import shapely

    from ocp.lumped import min_time
    from reach.frs import estimate, sample
    from reach.grid_brs import exact_map

    for name, v in (("T_forward", T_forward), *(("T_back", T) for T in T_backs)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{name} = {v!r} is invalid: must be a finite number > 0 s")
    if isinstance(nodes, bool) or not isinstance(nodes, (int, np.integer)) or nodes < 11:
        raise InputError(f"nodes = {nodes!r} is invalid: need an integer >= 11")
    di = isinstance(model, DoubleIntegrator)
    wraps = (0 if di else DEFAULT_WRAPS) if wraps is None else wraps
    s = sample(model, T_forward, n_traj, dt=dt, seed=seed, scheme=scheme)
    frs, frs_m = estimate(s)
    x0, y0, x1, y1 = frs.bounds
    px, py = PAD * (x1 - x0), PAD * (y1 - y0)
    rmap = exact_map(model, np.linspace(x0 - px, x1 + px, nodes),
                     np.linspace(y0 - py, y1 + py, nodes), wraps=wraps)
    t = np.nan_to_num(min_time(model, s.theta, s.q, 0.0 if di else s.a, wraps=wraps).time,
                      nan=np.inf)
    out = []
    for T_back in T_backs:
        region = shapely.make_valid(frs.intersection(brs_region(rmap, T_back)))
        inside = shapely.intersects_xy(region, s.theta, s.q) if not region.is_empty else \
            np.zeros(s.theta.size, bool)
        out.append(SafeEnvelope(float(T_forward), float(T_back), region, frs, rmap,
                                None if region.is_empty else metrics(region), frs_m,
                                float(np.mean(inside)), float(np.mean(t <= T_back)), scheme))
    return out
