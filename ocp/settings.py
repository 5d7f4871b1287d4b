"""Options of the shooting problems: IPOPT settings, accepted choices, work size (no CasADi)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["COLLOCATION_SCHEMES", "CONVERGED", "FREE_GRID_BOUNDS", "GRIDS", "INTEGRATORS",
           "IpoptSettings", "QP_SOLVERS", "SOLVERS", "SqpSettings", "TERMINALS", "TRANSCRIPTIONS",
           "WARM_STARTS",
           "shooting_work"]

#: transcriptions of :class:`ocp.shooting.ShootingProblem`
TRANSCRIPTIONS = ("multiple-shooting", "single-shooting", "collocation")
#: interval integrators of the shooting transcriptions: RK4 with sub-steps, the closed-form
#: flow (no-lag and lumped models), or a CasADi ``integrator`` plugin
INTEGRATORS = ("rk4", "exact", "cvodes", "rk", "collocation")
#: grids: uniform intervals ``t_f / N``, or free interval lengths ``t_f s_k`` (``sum s_k = 1``,
#: ``s_k`` within :data:`FREE_GRID_BOUNDS` of ``1 / N``) that let nodes move onto the switches
GRIDS = ("uniform", "free")
#: bounds of a free interval's length, in units of the uniform length ``t_f / N``
FREE_GRID_BOUNDS = (0.5, 2.0)
#: collocation point families of the direct collocation transcription (``casadi``'s names)
COLLOCATION_SCHEMES = ("legendre", "radau")
#: NLP solvers (CasADi plugins)
SOLVERS = ("ipopt", "sqpmethod")
#: QP solvers of the SQP method that ship with the casadi wheel (daqp: dense active set, the
#: fastest here; qrqp: CasADi's own sparse active set, slow at N = 80; osqp: ADMM)
QP_SOLVERS = ("daqp", "qrqp", "osqp")
#: initial guesses accepted by :meth:`ocp.shooting.ShootingProblem.solve`
WARM_STARTS = ("analytic", "naive", "previous")
#: terminal conditions: hover exactly, or the safe box around it
TERMINALS = ("origin", "box")
#: solver statuses that count as converged (the constraint check must also pass); IPOPT's
#: and the SQP method's share these names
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
        # NaN evaluations (a far iterate) are the solver's to handle; its status records them
        return {"ipopt": ip, "print_time": False, "error_on_fail": False,
                "show_eval_warnings": False}


@dataclass(frozen=True)
class SqpSettings:
    """Options of CasADi's SQP method (``sqpmethod``) with a QP solver from the casadi wheel.

    Parameters
    ----------
    max_iter : int
        SQP iteration limit.
    tol_pr, tol_du : float
        Primal (constraint) and dual (optimality) tolerances of the scaled NLP.
    qpsol : {"daqp", "qrqp", "osqp"}
        QP solver of each SQP step (:data:`QP_SOLVERS`).
    hessian : {"exact", "limited-memory"}
        Exact Lagrangian Hessian (regularized to be convex) or BFGS.
    constr_check : float
        Largest scaled constraint residual accepted after the solve (as
        :attr:`IpoptSettings.constr_check`).
    extra : tuple of (name, value)
        More ``sqpmethod`` options, passed unchanged.
    """

    max_iter: int = 100
    tol_pr: float = 1e-9
    tol_du: float = 1e-9
    qpsol: str = "daqp"
    hessian: str = "exact"
    constr_check: float = 1e-6
    extra: tuple[tuple[str, object], ...] = ()

    def options(self, warm: bool) -> dict:
        """Options dict for ``casadi.nlpsol(..., "sqpmethod", ...)`` (quiet; ``warm`` unused:
        the SQP method has no barrier to warm-start)."""
        qp_opts = {"error_on_fail": False, "print_time": False}
        if self.qpsol == "qrqp":
            qp_opts.update({"print_iter": False, "print_header": False, "print_info": False})
        if self.qpsol == "daqp":
            qp_opts.update({"daqp": {"primal_tol": 1e-10, "dual_tol": 1e-12}})
        if self.qpsol == "osqp":
            qp_opts.update({"osqp": {"verbose": False, "eps_abs": 1e-10, "eps_rel": 1e-10,
                                     "max_iter": 20000, "polish": True}})
        opts = {"qpsol": self.qpsol, "qpsol_options": qp_opts, "max_iter": int(self.max_iter),
                "tol_pr": self.tol_pr, "tol_du": self.tol_du,
                "hessian_approximation": self.hessian, "print_header": False,
                "print_iteration": False, "print_status": False, "print_time": False,
                "error_on_fail": False, "show_eval_warnings": False}
        if self.hessian == "exact":
            opts["convexify_strategy"] = "regularize"
        opts.update(dict(self.extra))
        return opts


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
