"""Optimal control of the pitch axis: exact minimum-time recovery, feedback laws, switching
curves and direct multiple shooting (science §3-4). SI units throughout (rad, rad/s, rad/s^2, s;
rotor speeds in eRPM).

Every recovery solver answers with a :class:`RecoverySolution` (time, arcs, switch times,
status, target attitude, ``trajectory(t)``):

>>> import numpy as np, ocp
>>> from sysid import load_model
>>> sol = ocp.min_time(load_model("neutral"), np.radians(47.19), np.radians(1231.0), 331.78)
>>> round(float(sol.time[0]), 3), float(np.degrees(sol.target_theta[0]))   # flips via 360 deg
(0.231, 360.0)
>>> t, x, u = sol[0].trajectory()

The OCP methods -- single or multiple shooting with RK4 or the exact flow, Legendre or Radau
collocation, a uniform or free grid, IPOPT or CasADi's SQP method -- are settings of the one
builder :class:`ShootingProblem`, named by short strings (:func:`parse_method`):

>>> ocp.parse_method("col-radau3@sqp").problem_options()["collocation"]
'radau'

The CasADi-based names (:class:`ShootingProblem`, :func:`solve_recovery`, ...) are imported on
first use, so ``import ocp`` stays fast.
"""

from __future__ import annotations

import importlib

from ocp.double_integrator import (
    switching_curve,
    switching_function,
    time_from_origin,
    time_to_origin,
)
from ocp.feedback import (
    LAWS,
    ExactLaw,
    ThesisLaw,
    make_law,
    thesis_surface_points,
    thesis_surface_q,
)
from ocp.lumped import (
    ExactRecovery,
    MinTimeSolution,
    arc_flow,
    extremal_states,
    follow_arcs,
    min_time,
    model_flow,
)
from ocp.methods import ALLOWED_METHODS, OcpMethod, parse_method, parse_methods
from ocp.settings import (
    COLLOCATION_SCHEMES,
    INTEGRATORS,
    SOLVERS,
    TERMINALS,
    TRANSCRIPTIONS,
    WARM_STARTS,
    IpoptSettings,
    SqpSettings,
)
from ocp.solution import RecoverySolution, box_entry_time, wrap_angle
from ocp.switches import bang_arcs, switch_times
from ocp.target import DEFAULT_WRAPS, SAFE_BOX, SAFE_Q, SAFE_THETA

#: names whose modules import CasADi, loaded by :func:`__getattr__` on first use
_LAZY = {
    "OcpSolution": "ocp.ocp_solution",
    "ShootingProblem": "ocp.shooting",
    "shooting_problem": "ocp.shooting",
    "solve_recovery": "ocp.shooting",
    "KINK_WIDTH_ERPM": "ocp.per_motor",
    "smooth_moment": "ocp.per_motor",
}

__all__ = [
    "ALLOWED_METHODS", "COLLOCATION_SCHEMES", "OcpMethod", "SOLVERS", "SqpSettings",
    "TRANSCRIPTIONS", "parse_method", "parse_methods",
    "DEFAULT_WRAPS", "ExactLaw", "ExactRecovery", "INTEGRATORS", "IpoptSettings",
    "KINK_WIDTH_ERPM", "LAWS", "MinTimeSolution", "OcpSolution", "RecoverySolution",
    "SAFE_BOX", "SAFE_Q", "SAFE_THETA", "ShootingProblem", "TERMINALS", "ThesisLaw",
    "WARM_STARTS", "arc_flow", "bang_arcs", "box_entry_time", "extremal_states",
    "follow_arcs", "make_law",
    "min_time", "model_flow", "shooting_problem", "smooth_moment", "solve_recovery",
    "switch_times", "switching_curve", "switching_function", "thesis_surface_points",
    "thesis_surface_q", "time_from_origin", "time_to_origin", "wrap_angle",
]


def __getattr__(name: str):
    """Load the CasADi-based exports on first access."""
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ocp' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
