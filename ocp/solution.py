"""The one result type of a recovery question, shared by the exact solver and the OCP.

A recovery solution (exact: :class:`ocp.lumped.ExactRecovery`; direct multiple shooting:
:class:`ocp.shooting.OcpSolution`) answers "how fast can this one state reach hover?" with
the same fields, in SI units:

``time`` [s], ``arcs`` (bang command, duration [s]) pairs, ``switch_times`` [s] from the start,
``status`` (str), ``success`` (bool), ``target_theta`` [rad] (the attitude ``2 pi k`` reached),
``state_names`` and ``trajectory(t) -> (times (m,), states (m, nx), inputs (m, nu))``.

:func:`box_entry_time` gives the first time any such trajectory is inside the safe box.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from ocp.target import SAFE_BOX
from sysid.errors import InputError

__all__ = ["RecoverySolution", "box_entry_time", "finite_or_none", "merge_arcs", "wrap_angle",
           "solution_summary"]


@runtime_checkable
class RecoverySolution(Protocol):
    """What every recovery solution offers (exact or OCP); all quantities SI.

    Attributes
    ----------
    time : float
        Minimum time to the target [s]; NaN when no solution was found.
    arcs : tuple of (float, float)
        ``(command, duration [s])`` of each bang arc, zero-length arcs dropped and equal
        neighbours merged (command in rad/s^2; ``Uq`` in eRPM for the per-motor OCP).
    switch_times : tuple of float
        Times [s] from the start at which the command changes (the inner arc ends).
    status : str
        How the solution was obtained (``"exact"``, or IPOPT's return status).
    success : bool
        The solution is valid (``time`` finite).
    target_theta : float
        Attitude reached [rad]: ``2 pi k`` for the chosen angle wrap ``k``.
    state_names : tuple of str
        Names of the state columns returned by :meth:`trajectory`.
    """

    time: float
    status: str
    success: bool
    target_theta: float

    @property
    def arcs(self) -> tuple[tuple[float, float], ...]: ...  # noqa: D102

    @property
    def switch_times(self) -> tuple[float, ...]: ...  # noqa: D102

    @property
    def state_names(self) -> tuple[str, ...]: ...  # noqa: D102

    def trajectory(self, t=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Times (m,) [s], states (m, nx) and inputs (m, nu) along the solution."""


def merge_arcs(commands, durations, min_arc: float = 0.0) -> tuple[tuple[float, float], ...]:
    """Arcs ``(command, duration)`` with arcs of ``duration <= min_arc`` [s] dropped and
    neighbours of equal command merged.

    Examples
    --------
    >>> merge_arcs([1.0, -1.0, -1.0, 1.0], [0.2, 0.1, 0.05, 0.0])
    ((1.0, 0.2), (-1.0, 0.15000000000000002))
    """
    merged: list[list[float]] = []
    for u, d in zip(commands, durations):
        if d <= min_arc:
            continue
        if merged and merged[-1][0] == u:
            merged[-1][1] += float(d)
        else:
            merged.append([float(u), float(d)])
    return tuple((u, d) for u, d in merged)


def switch_times_of(arcs: tuple[tuple[float, float], ...]) -> tuple[float, ...]:
    """Times [s] from the start at which consecutive ``arcs`` meet."""
    return tuple(float(e) for e in np.cumsum([d for _, d in arcs])[:-1])


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (np.asarray(theta, float) + np.pi) % (2 * np.pi) - np.pi


def check_times(t, total: float) -> np.ndarray:
    """``t`` as a 1-d float array within ``[0, total]`` [s] (tolerance 1e-9 of ``total``)."""
    t = np.atleast_1d(np.asarray(t, float))
    if t.ndim != 1:
        raise InputError(f"t must be one-dimensional, got shape {t.shape}")
    slack = 1e-9 * max(total, 1e-300)
    if t.size and not (np.all(np.isfinite(t)) and t.min() >= -slack and t.max() <= total + slack):
        raise InputError(f"t must lie in [0, {total:.6g}] s (the recovery), got "
                         f"[{t.min():.6g}, {t.max():.6g}]")
    return np.clip(t, 0.0, total)


def _outside(sol: RecoverySolution, t: np.ndarray, box: tuple[float, float]) -> np.ndarray:
    """``max(|theta - target| / box_theta, |q| / box_q) - 1`` along the trajectory (< 0: in)."""
    _, x, _ = sol.trajectory(t)
    th = wrap_angle(x[:, 0] - sol.target_theta)
    return np.maximum(np.abs(th) / box[0], np.abs(x[:, 1]) / box[1]) - 1.0


def box_entry_time(sol: RecoverySolution, box: tuple[float, float] = SAFE_BOX,
                   samples: int = 2000) -> float | None:
    """First time [s] the solution's trajectory is strictly inside the safe box.

    The box is ``|theta - 2 pi k| < box[0]`` [rad] (angle wrapped), ``|q| < box[1]`` [rad/s]
    (default :data:`ocp.target.SAFE_BOX`: 5 deg, 1 deg/s). The trajectory is sampled at
    ``samples`` uniform times to find the first entry, which is then refined by bisection on
    the trajectory itself to 1e-12 s. None if the trajectory never enters (or the solution
    failed).

    Examples
    --------
    >>> from sysid import load_model
    >>> from ocp.lumped import min_time
    >>> sol = min_time(load_model("neutral"), 0.5, 0.0)[0]
    >>> bool(0 < box_entry_time(sol) < sol.time)
    True
    """
    if not (sol.success and math.isfinite(sol.time)):
        return None
    if sol.time == 0.0:
        return 0.0 if _outside(sol, np.zeros(1), box)[0] < 0 else None
    ts = np.linspace(0.0, sol.time, int(samples))
    g = _outside(sol, ts, box)
    inside = np.nonzero(g < 0)[0]
    if inside.size == 0:
        return None
    j = int(inside[0])
    if j == 0:
        return 0.0
    lo, hi = float(ts[j - 1]), float(ts[j])        # g(lo) >= 0 > g(hi)
    while hi - lo > 1e-12:
        mid = 0.5 * (lo + hi)
        if _outside(sol, np.array([mid]), box)[0] < 0:
            hi = mid
        else:
            lo = mid
    return hi


def finite_or_none(v) -> float | None:
    """``float(v)``, or None where it is not finite (JSON has no NaN)."""
    v = float(v)
    return v if math.isfinite(v) else None


def solution_summary(sol: RecoverySolution, arc_unit: str = "rad/s^2") -> dict:
    """The shared JSON-ready fields of a recovery solution (NaN -> None); ``arc_unit`` names
    the unit of the arc commands."""
    return {"time_s": finite_or_none(sol.time),
            "switch_times_s": [float(s) for s in sol.switch_times],
            "arcs": [{"u": float(u), "duration_s": float(d)} for u, d in sol.arcs],
            "arc_unit": arc_unit,
            "status": sol.status, "success": bool(sol.success),
            "target_theta_rad": float(sol.target_theta),
            "target_theta_deg": float(np.degrees(sol.target_theta))}
