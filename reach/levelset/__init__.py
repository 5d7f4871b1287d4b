"""Level-set (Hamilton-Jacobi) reachability: time-dependent and minimum-time solvers.

Modules, one per concept: :mod:`~reach.levelset.grid`, :mod:`~reach.levelset.dynamics`,
:mod:`~reach.levelset.sets`, :mod:`~reach.levelset.derivatives`,
:mod:`~reach.levelset.hamiltonian`, :mod:`~reach.levelset.integration`,
:mod:`~reach.levelset.solver`, :mod:`~reach.levelset.mintime`, :mod:`~reach.levelset.extract`.
"""

from reach.levelset.derivatives import SCHEMES, one_sided, pad
from reach.levelset.dynamics import (
    ControlAffineDynamics,
    DoubleIntegratorDynamics,
    Dynamics,
    IsotropicSpeed,
    LumpedLagDynamics,
    dynamics_for_model,
)
from reach.levelset.extract import sublevel_polygon
from reach.levelset.grid import Grid
from reach.levelset.sets import Ball, Box, Intersection, Target, Union
from reach.levelset.solver import PRESETS, LevelSetResult, SolverSettings, solve

__all__ = [
    "SCHEMES", "PRESETS", "Grid", "Dynamics", "ControlAffineDynamics", "DoubleIntegratorDynamics",
    "LumpedLagDynamics", "IsotropicSpeed", "dynamics_for_model", "Target", "Ball", "Box",
    "Union", "Intersection", "one_sided", "pad", "SolverSettings", "LevelSetResult", "solve",
    "sublevel_polygon",
]
