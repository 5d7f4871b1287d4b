"""Level-set (Hamilton-Jacobi) reachability: time-dependent and minimum-time solvers.

Modules, one per concept: :mod:`~reach.levelset.grid`, :mod:`~reach.levelset.dynamics`,
:mod:`~reach.levelset.sets`, :mod:`~reach.levelset.derivatives`,
:mod:`~reach.levelset.hamiltonian`, :mod:`~reach.levelset.integration`,
:mod:`~reach.levelset.solver` (with :mod:`~reach.levelset.stages` and
:mod:`~reach.levelset.workers`), :mod:`~reach.levelset.mintime`, :mod:`~reach.levelset.extract`.

States are SI (for the pitch axis theta [rad], q [rad/s], a [rad/s^2]); every array on a grid
is indexed ``[i0, i1, ...]`` with axis ``k`` along state ``k`` (axis 0 = theta / ``x1``).

Examples
--------
>>> from reach.levelset import Ball, DoubleIntegratorDynamics, Grid, solve_min_time
>>> g = Grid.from_bounds(-1.0, 1.0, 41, ndim=2)
>>> r = solve_min_time(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.1), 1.0)
>>> r.times.shape, bool(r.converged)
((41, 41), True)
"""

from reach.levelset.derivatives import FD_SCHEMES, one_sided, pad
from reach.levelset.dynamics import (
    ControlAffineDynamics,
    DoubleIntegratorDynamics,
    Dynamics,
    IsotropicSpeed,
    LumpedLagDynamics,
    ScaledDynamics,
    dynamics_for_model,
)
from reach.levelset.extract import sublevel_polygon
from reach.levelset.grid import Grid
from reach.levelset.mintime import (
    MinTimeResult,
    MinTimeSettings,
    estimate_min_time_work,
    solve_min_time,
)
from reach.levelset.sets import Ball, Box, ConvexHullSet, Intersection, Target, Union
from reach.levelset.settings import PRESETS, SolverSettings
from reach.levelset.solver import LevelSetResult, estimate_work, solve

__all__ = [
    "FD_SCHEMES", "PRESETS", "Grid", "Dynamics", "ControlAffineDynamics",
    "DoubleIntegratorDynamics", "LumpedLagDynamics", "ScaledDynamics", "IsotropicSpeed",
    "dynamics_for_model", "Target", "Ball", "Box", "ConvexHullSet", "Union", "Intersection",
    "one_sided", "pad", "SolverSettings", "LevelSetResult", "solve", "estimate_work",
    "MinTimeSettings", "MinTimeResult", "solve_min_time", "estimate_min_time_work",
    "sublevel_polygon",
]
