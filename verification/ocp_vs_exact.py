"""What the OCP-versus-exact experiments share (`sfe verify ocp`, `sfe compare-ocp` and the
study's parts): the FRS window whose end states are recovered, the acceptance of an OCP time
against the exact one, and the JSON form of a number."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.lumped import MinTimeSolution, min_time
from ocp.solution import finite_or_none
from reach.frs import FrsSample, sample
from sysid.models import DoubleIntegrator, PitchModel

__all__ = ["T_FRS", "ACCEPT_REL", "FrsStates", "finite_or_none", "frs_states", "switch_error_s"]

#: FRS window whose end states are recovered [s]
T_FRS = 0.1
#: an OCP time within this relative distance above the exact one is accepted (science §4);
#: a converged solve further above is a local minimum, not the optimum (the grid error at
#: N >= 20 is below 1e-2 of it, see compare-ocp's convergence table)
ACCEPT_REL = 5e-3


@dataclass(frozen=True)
class FrsStates:
    """End states of the T_FRS forward set and their exact minimum-time solutions.

    ``states`` (n, nx) in the order of the lumped OCP (theta [rad], q [rad/s][, a
    [rad/s^2]]; no ``a`` for the no-lag model); ``exact`` from :func:`ocp.min_time`.
    """

    sample: FrsSample
    states: np.ndarray
    exact: MinTimeSolution
    no_lag: bool


def frs_states(model: PitchModel, n: int, *, seed: int, dt: float, wraps: int) -> FrsStates:
    """``n`` end states of ``model``'s FRS at :data:`T_FRS` (switch sampler, step ``dt`` [s];
    the two constant-input corners first) and their exact solutions within ``wraps``."""
    lm = model.lumped()
    no_lag = isinstance(lm, DoubleIntegrator)
    s = sample(model, T_FRS, n, sampler="switch", dt=dt, seed=seed)
    th, q, a = np.asarray(s.theta), np.asarray(s.q), np.asarray(s.a)
    states = np.column_stack([th, q]) if no_lag else np.column_stack([th, q, a])
    return FrsStates(s, states, min_time(lm, th, q, a, wraps=wraps), no_lag)


def switch_error_s(sol, ref_switches: list[float]) -> float | None:
    """Largest |OCP - exact| switch time [s]; None if the solve failed or the switch counts
    differ (``sol`` is any recovery solution with ``success`` and ``switch_times``)."""
    if not sol.success or len(sol.switch_times) != len(ref_switches):
        return None
    if not ref_switches:
        return 0.0
    return float(np.max(np.abs(np.asarray(sol.switch_times) - ref_switches)))
