"""The result of one solve of a shooting problem (:class:`OcpSolution`, a
:class:`ocp.solution.RecoverySolution`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ocp.solution import check_times, finite_or_none, solution_summary, switch_times_of
from sysid.errors import InputError

__all__ = ["OcpSolution", "COLLOCATION_REPLAY_STEPS"]

#: RK4 steps per interval of the trajectory sampler of a collocation solution
COLLOCATION_REPLAY_STEPS = 4


@dataclass(frozen=True)
class OcpSolution:
    """One solve of a :class:`ocp.shooting.ShootingProblem` (a :class:`ocp.RecoverySolution`).

    Attributes
    ----------
    time : float
        Minimum time ``t_f`` [s] if the solve succeeded, else NaN.
    t_f : float
        ``t_f`` of IPOPT's last iterate [s] (a result only when ``success``).
    success : bool
        The solver converged (:data:`ocp.settings.CONVERGED`) *and* the scaled constraint
        residual is below the settings' ``constr_check``.
    status : str
        The solver's return status (IPOPT: e.g. ``"Solve_Succeeded"``,
        ``"Maximum_Iterations_Exceeded"``, ``"Infeasible_Problem_Detected"``; SQP method:
        e.g. ``"Solve_Succeeded"``, ``"Search_Direction_Becomes_Too_Small"``).
    iterations : int
        Solver iterations, summed over the phases and the targets solved.
    solve_s : float
        Wall time of the solver calls [s] (excluding the build and the initial guesses).
    arcs : tuple of (float, float)
        Bang-equivalent arcs ``(command, duration [s])`` of the scalar bang signal (``u``
        [rad/s^2]; per-motor: ``Uq`` [eRPM]); empty when the solve failed.
    t : ndarray, shape (N + 1,)
        Grid times [s] of the last iterate (uniform, or the free grid's nodes).
    x : ndarray, shape (N + 1, nx)
        States at the grid nodes (physical units) of the last iterate, theta towards
        :attr:`target_theta`.
    u : ndarray, shape (N, nu)
        Piecewise-constant controls of the last iterate (rad/s^2 or eRPM).
    at_bound_fraction : float
        Fraction of intervals whose (scalar bang) control is within 0.1% of a bound.
    constraint_violation : float
        Largest scaled constraint residual of the last iterate.
    warm : str
        The initial guess used: ``"analytic"``, ``"naive"``, ``"naive-direct"``,
        ``"previous"`` or ``"given"``.
    formulation, terminal : str
    target_theta : float
        Attitude ``2 pi k`` [rad] of the kept target.
    method : str
        The problem's method (:attr:`ocp.shooting.ShootingProblem.method`), e.g. ``"ms-rk4"``.
    state_names : tuple of str
    """

    time: float
    t_f: float
    success: bool
    status: str
    iterations: int
    solve_s: float
    arcs: tuple[tuple[float, float], ...]
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    at_bound_fraction: float
    constraint_violation: float
    warm: str
    formulation: str
    terminal: str
    target_theta: float = 0.0
    method: str = "ms-rk4"
    state_names: tuple[str, ...] = field(default=(), repr=False)
    interval_flow: Callable | None = field(default=None, repr=False, compare=False)

    @property
    def N(self) -> int:
        """Number of shooting intervals."""
        return int(self.u.shape[0])

    @property
    def switch_times(self) -> tuple[float, ...]:
        """Times [s] where the control changes bound (bang-equivalent, see :attr:`arcs`)."""
        return switch_times_of(self.arcs)

    def trajectory(self, t=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The OCP trajectory: its piecewise-constant controls through the interval dynamics.

        The interval dynamics are the problem's shooting integrator; for a collocation
        solution, :data:`COLLOCATION_REPLAY_STEPS` RK4 steps per interval.

        Parameters
        ----------
        t : array (m,), optional
            Times [s] within ``[0, time]``; default the ``N + 1`` grid nodes.

        Returns
        -------
        times : (m,) [s]
        states : (m, nx) in the order of :attr:`state_names` (SI; rotor speeds eRPM)
        inputs : (m, nu) control held from each time on (last interval's at the end)
        """
        if not self.success:
            raise InputError(f"no trajectory: the OCP solve failed ({self.status})")
        k_last = self.N - 1
        if t is None:
            return self.t.copy(), self.x.copy(), np.vstack([self.u, self.u[-1:]])
        t = check_times(t, self.time)
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, k_last)
        dt = t - self.t[k]
        x = np.asarray(self.interval_flow(self.x[k].T, self.u[k].T, dt[None, :])).T
        return t, x.reshape(t.size, -1), self.u[k]

    def summary(self) -> dict:
        """JSON-ready summary (no arrays; NaN becomes None); shared keys with
        :meth:`ocp.lumped.ExactRecovery.summary`."""
        out = solution_summary(self, "eRPM (Uq)" if self.formulation.startswith("per-motor")
                               else "rad/s^2")
        out.update({"t_f_last_s": finite_or_none(self.t_f), "iterations": self.iterations,
                    "solve_s": self.solve_s, "at_bound_fraction": self.at_bound_fraction,
                    "constraint_violation": self.constraint_violation, "warm": self.warm,
                    "formulation": self.formulation, "terminal": self.terminal, "N": self.N,
                    "method": self.method})
        return out
