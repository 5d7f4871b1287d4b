"""Options of the shooting problems: IPOPT settings, accepted choices, work size (no CasADi)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["CONVERGED", "INTEGRATORS", "IpoptSettings", "TERMINALS", "WARM_STARTS",
           "shooting_work"]

#: integrators accepted by :class:`ocp.shooting.ShootingProblem`
INTEGRATORS = ("rk4", "cvodes", "rk", "collocation")
#: initial guesses accepted by :meth:`ocp.shooting.ShootingProblem.solve`
WARM_STARTS = ("analytic", "naive")
#: terminal conditions: hover exactly, or the safe box around it
TERMINALS = ("origin", "box")
#: IPOPT statuses that count as converged (the constraint check must also pass)
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class IpoptSettings:
    """IPOPT options used by :class:`ocp.shooting.ShootingProblem` (quiet by construction).

    Parameters
    ----------
    max_iter : int
        Iteration limit.
    tol : float
        IPOPT's overall (scaled) tolerance.
    constr_check : float
        Largest scaled constraint residual (shooting gaps, initial state, terminal) accepted
        after the solve; a converged status with a larger residual is reported as failed.
    warm_bound_push : float
        ``bound_push`` / ``bound_frac`` for warm starts (small: keep bang controls at bounds).
    extra : tuple of (name, value)
        More IPOPT options, passed unchanged.
    """

    max_iter: int = 300
    tol: float = 1e-9
    constr_check: float = 1e-6
    warm_bound_push: float = 1e-6
    extra: tuple[tuple[str, object], ...] = ()

    def options(self, warm: bool) -> dict:
        """Options dict for ``casadi.nlpsol`` (warm-start options if ``warm``)."""
        ip = {"print_level": 0, "sb": "yes", "max_iter": int(self.max_iter), "tol": self.tol,
              "mu_strategy": "adaptive"}
        if warm:
            ip.update({"warm_start_init_point": "yes", "bound_push": self.warm_bound_push,
                       "bound_frac": self.warm_bound_push, "mu_init": 1e-3})
        ip.update(dict(self.extra))
        return {"ipopt": ip, "print_time": False, "error_on_fail": False}


#: memory of the NLP build and IPOPT per interval and per state or control [bytes]
#: (measured: lumped model, nx + nu = 4, about 83 kB per interval at N = 16000)
BYTES_PER_INTERVAL_VARIABLE = 2.1e4


def shooting_work(nx: int, nu: int, N: int, solves: float, max_iter: int = 300
                  ) -> tuple[float, float]:
    """Size of ``solves`` shooting solves on ``N`` intervals, at worst, before any is built.

    Parameters
    ----------
    nx, nu : int
        States and controls of the formulation.
    N : int
        Shooting intervals.
    solves : float
        IPOPT calls (starts x candidate targets x states).
    max_iter : int
        Iteration limit per call.

    Returns
    -------
    memory_bytes, steps : float
        Peak memory of one NLP (:data:`BYTES_PER_INTERVAL_VARIABLE`) and a bound of the
        elementary steps (``N (nx + nu)^2`` per iteration, every call at its limit), as floats.
    """
    width = float(nx + nu)
    memory = float(N) * width * BYTES_PER_INTERVAL_VARIABLE
    steps = float(solves) * float(max_iter) * float(N) * width**2
    return memory, steps
