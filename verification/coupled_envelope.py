"""The coupled pitch-roll envelope of one model file, as `sfe frs --axes pitch,roll` and the
log study report it: the 4-D FRS and its two projections, the pitch FRS under a held roll
demand, and the pitch authority left at each roll acceleration (SPEC §11).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from reach.coupled import authority_left
from reach.coupled_frs import (
    ROLL_DEMANDS,
    CoupledSample,
    sample_coupled,
    sample_pitch_under_roll,
)
from reach.frs import FrsSample
from reach.geometry import boundary, metrics
from sysid.errors import InputError, ModelError
from sysid.models import PitchModel

__all__ = ["CoupledEnvelope", "authority_rows", "coupled_envelope"]

#: points of the authority curve over the roll authority
AUTHORITY_POINTS = 41


@dataclass(frozen=True)
class CoupledEnvelope:
    """What :func:`coupled_envelope` computed.

    Attributes
    ----------
    coupled : the 4-D Monte Carlo sample (vertex sampler)
    under_roll : ``{rho: FrsSample}``, the pitch set with the roll input held at ``rho``
    authority : rows ``{a_roll_rad_s2, a_pitch_lo_rad_s2, a_pitch_hi_rad_s2}``, or None
    summary : JSON-ready numbers (degrees at the edge)
    """

    coupled: CoupledSample
    under_roll: dict[float, FrsSample]
    authority: list[dict] | None
    summary: dict


def authority_rows(pitch: PitchModel, roll: PitchModel, n: int = AUTHORITY_POINTS
                   ) -> list[dict]:
    """The pitch authority left over the roll accelerations from full left to full right
    (:func:`reach.coupled.authority_left`), ``n`` rows [rad/s^2]."""
    a_roll = np.linspace(roll.u_lo, roll.u_hi, n)
    lo, hi = authority_left(pitch, roll, a_roll)
    return [{"a_roll_rad_s2": float(a), "a_pitch_lo_rad_s2": float(x),
             "a_pitch_hi_rad_s2": float(y)} for a, x, y in zip(a_roll, lo, hi, strict=True)]


def _set_summary(points: np.ndarray) -> dict:
    """`sfe frs`'s metrics of a set; a set without area (the pitch set under full roll, where
    no pitch differential is left) gets its extremes and area 0."""
    try:
        return metrics(boundary(points), points).to_dict()
    except InputError:
        th, q = np.degrees(points[:, 0]), np.degrees(points[:, 1])
        return {"area_rad2_s": 0.0, "area_deg2_s": 0.0, "theta_min_deg": float(th.min()),
                "theta_max_deg": float(th.max()), "q_min_deg_s": float(q.min()),
                "q_max_deg_s": float(q.max()), "degenerate": True}


def coupled_envelope(pitch: PitchModel, roll: PitchModel, T_forward: float, n_traj: int, *,
                     dt: float, scheme: str, seed: int = 0, switches: int = 1
                     ) -> CoupledEnvelope:
    """The coupled FRS, the pitch sets under roll and the authority curve (module docstring).

    The projections' metrics are those of `sfe frs` (hull area, extremes), with the roll
    projection's angle and rate under the pitch names (``theta`` is ``phi``, ``q`` is ``p``).
    """
    from scipy.spatial import ConvexHull

    t0 = time.perf_counter()
    s = sample_coupled(pitch, roll, T_forward, n_traj, dt=dt, scheme=scheme, seed=seed,
                       switches=switches)
    wall = time.perf_counter() - t0
    under = sample_pitch_under_roll(pitch, roll, T_forward, ROLL_DEMANDS, n_traj, dt=dt,
                                    scheme=scheme, seed=seed, switches=switches)
    try:
        authority, why = authority_rows(pitch, roll), None
    except ModelError as exc:
        authority, why = None, str(exc)
    summary = {
        "axes": ["pitch", "roll"], "params": s.params, "wall_s": wall,
        "hull_volume_4d": float(ConvexHull(s.points).volume),
        "pitch_projection": _set_summary(s.pitch_points),
        "roll_projection": _set_summary(s.roll_points),
        "pitch_under_roll": [{"roll_demand": rho, **_set_summary(u.points)}
                             for rho, u in under.items()],
        "authority": authority if authority is not None else {"error": why},
        "collective": "free (the vertex commands set it); yaw free",
    }
    return CoupledEnvelope(s, under, authority, summary)
