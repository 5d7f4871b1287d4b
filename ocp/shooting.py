"""Direct transcriptions of minimum-time pitch recovery (science §4), with CasADi.

The problem, for any formulation (:mod:`ocp.formulations`, :mod:`ocp.per_motor`)::

    minimize    t_f
    subject to  x_0 = x0                                   (x0 is an NLP *parameter*)
                x_{k+1} = F(x_k, u_k, t_f / N),  k = 0..N-1 (RK4, the exact flow, or a
                                                            CasADi integrator)
                u_lo <= u_k <= u_hi,  x_lo <= x_k <= x_hi
                x_N in the target (hover at theta = 2 pi k, or the safe box around it)

with piecewise-constant controls on ``N`` intervals of equal length ``t_f / N``. The methods
are settings of the one builder :class:`ShootingProblem`: the transcription (multiple
shooting as above, single shooting, direct collocation with Legendre or Radau points), the
interval integrator of shooting, the NLP solver (IPOPT, or CasADi's SQP method with a QP
solver from the casadi wheel) and, per solve, the start. The NLP (:mod:`ocp.nlp`) is built once
per problem and solved for any number of initial states; :mod:`ocp.starts` gives the initial
guesses. Angle wraps: the problem is solved towards
each candidate attitude ``2 pi k`` and the fastest success is kept (:meth:`ShootingProblem.solve`).
All quantities are SI (rotor speeds and commands in eRPM).

Examples
--------
>>> from sysid import load_model
>>> sol = solve_recovery(load_model("neutral"), np.radians(30.0), np.radians(-200.0))
>>> sol.success, sol.status, round(sol.time, 3), sol.target_theta
(True, 'Solve_Succeeded', 0.115, 0.0)
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from functools import lru_cache

import casadi as ca
import numpy as np

from ocp.formulations import formulation_of
from ocp.lumped import min_time
from ocp.nlp import build_nlp, interval_function
from ocp.ocp_solution import COLLOCATION_REPLAY_STEPS, OcpSolution
from ocp.per_motor import KINK_WIDTH_ERPM
from ocp.settings import IpoptSettings, SqpSettings
from ocp.shooting_checks import check_method, check_problem, check_solve
from ocp.starts import analytic_guess, naive_guess
from ocp.target import DEFAULT_WRAPS, SAFE_BOX
from ocp.target_solve import solve_target
from sysid.aliases import renamed_keywords
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, LumpedModel, PitchModel, as_lumped
from sysid.units import warn_if_not_si

__all__ = ["IpoptSettings", "OcpSolution", "ShootingProblem", "SqpSettings", "shooting_problem",
           "solve_recovery"]

#: status recorded when the solver returns no statistics (CasADi's SQP method after some QP
#: failures)
NO_STATUS = "No_Status_Returned"


class ShootingProblem:
    """Minimum-time direct transcription NLP, built once, solved for many initial states.

    Parameters
    ----------
    model : DoubleIntegrator, LumpedModel or PitchModel
        Selects the formulation: no-lag 2-state, lumped lag 3-state, or per-motor
        (6-state with rotor lags; 2-state when the pitch model has no ``tau_s``). Use
        :func:`solve_recovery` (or ``as_lumped(model)``) for the lumped problem of a pitch model.
    N : int
        Number of intervals (>= 2), each ``t_f / N`` long on the uniform grid.
    grid : {"uniform", "free"}
        Uniform intervals, or free interval lengths ``t_f s_k`` (``sum s_k = 1``, each within
        :data:`ocp.settings.FREE_GRID_BOUNDS` of ``t_f / N``): the nodes can move onto the
        switches, so a bang-bang control is represented exactly.
    transcription : {"multiple-shooting", "single-shooting", "collocation"}
        Multiple shooting (states at the nodes are variables), single shooting (controls only;
        the states are the rollout) or direct collocation (``degree`` polynomial states per
        interval).
    integrator : {"rk4", "exact", "cvodes", "rk", "collocation"}, optional
        Shooting only (default ``"rk4"``). ``"rk4"``: ``steps`` classic Runge-Kutta steps per
        interval (expanded to SX; fastest). ``"exact"``: the closed-form flow under a held
        control (no-lag and lumped models; :func:`ocp.lumped.model_flow`). Otherwise a CasADi
        ``integrator`` plugin per interval (slower; for cross-checks).
    steps : int, optional
        RK4 steps per interval (``"rk4"`` only; default 1).
    collocation : {"legendre", "radau"}, optional
        Collocation points (collocation only; default ``"legendre"``).
    degree : int, optional
        Collocation points per interval, 1..9 (collocation only; default 3).
    solver : {"ipopt", "sqpmethod"}
        IPOPT, or CasADi's SQP method with the QP solver of its :class:`SqpSettings`.
    terminal : {"origin", "box"}
        Default terminal condition of :meth:`solve`: exactly the target (hover; rotors at trim
        for the per-motor model), or the safe box :data:`ocp.target.SAFE_BOX` around it with the
        remaining states at the target (``a = 0``; rotors at trim).
    rotor_terminal : {"trim", "moment"}
        Per-motor only: rotors end at their hover trim speeds, or anywhere with zero (smoothed)
        pitching moment.
    kink_width : float
        Width of the smoothed ``max(Uq, 0)`` [eRPM] (per-motor only).
    settings : IpoptSettings or SqpSettings, optional
        Options of ``solver`` (default: its defaults).
    t_max : float, optional
        Upper bound of ``t_f`` [s]; default ``100 T_c`` (5 s for the thesis models).
    naive_tf : float, optional
        ``t_f`` guess of the naive start [s]; default ``4 T_c`` (0.2 s for the thesis models).

    Raises
    ------
    InputError
        For an unknown option, or an invalid combination (an integrator or steps with
        collocation, collocation points with shooting, ``"exact"`` for the per-motor model,
        settings of the other solver).

    Examples
    --------
    >>> from sysid import DoubleIntegrator
    >>> prob = ShootingProblem(DoubleIntegrator(), N=60)
    >>> sol = prob.solve([0.0, 1.0])
    >>> bool(sol.success and abs(sol.time - (1 + 2 ** 0.5)) < 5e-3)
    True
    >>> col = ShootingProblem(DoubleIntegrator(), N=60, transcription="collocation",
    ...                       collocation="radau", degree=2)
    >>> col.method, bool(abs(col.solve([0.0, 1.0]).time - (1 + 2 ** 0.5)) < 5e-3)
    ('col-radau2', True)
    """

    def __init__(self, model: DoubleIntegrator | LumpedModel | PitchModel, N: int = 80, *,
                 transcription: str = "multiple-shooting", integrator: str | None = None,
                 steps: int | None = None, collocation: str | None = None,
                 degree: int | None = None, solver: str = "ipopt", grid: str = "uniform",
                 terminal: str = "origin",
                 rotor_terminal: str = "trim", kink_width: float = KINK_WIDTH_ERPM,
                 settings: IpoptSettings | SqpSettings | None = None,
                 t_max: float | None = None, naive_tf: float | None = None) -> None:
        check_problem(N, grid, terminal, rotor_terminal)
        check_method(transcription, integrator, steps, collocation, degree, solver, settings)
        form = formulation_of(model, kink_width)
        self.model, self.form, self.N = model, form, int(N)
        self.transcription = transcription
        col = transcription == "collocation"
        self.integrator = None if col else (integrator or "rk4")
        self.steps = None if col else int(steps or 1)
        self.collocation = (collocation or "legendre") if col else None
        self.degree = int(degree or 3) if col else None
        self.solver, self.grid = solver, grid
        self.terminal, self.rotor_terminal = terminal, rotor_terminal
        self.kink_width = float(kink_width)
        self.settings = settings or (IpoptSettings() if solver == "ipopt" else SqpSettings())
        self.t_max = 100.0 * form.t_char if t_max is None else float(t_max)
        self.naive_tf = 4.0 * form.t_char if naive_tf is None else float(naive_tf)
        if not (self.t_max > 0 and self.naive_tf > 0):
            raise InputError("t_max and naive_tf must be > 0 s")
        t0 = _time.perf_counter()
        # collocation has no interval map of its own: RK4 serves its guesses and trajectory()
        self._F = (interval_function(form, "rk4", COLLOCATION_REPLAY_STEPS) if col
                   else interval_function(form, self.integrator, self.steps))
        #: the interval map ``(x, u, h) -> x`` of the trajectories (:class:`OcpSolution`)
        self.interval_flow = self._F
        self._roll = self._F.mapaccum("roll", self.N)
        self.nlp = build_nlp(form, self.N, self._F, transcription, self.degree or 0,
                             self.collocation or "legendre", grid)
        self._solvers: dict[bool, ca.Function] = {}
        for warm_opts in (True, False):           # solver instances: warm / naive options
            self._solver(warm_opts)
        #: wall time of building the NLP and the solver instances [s]
        self.build_s = _time.perf_counter() - t0

    @property
    def method(self) -> str:
        """The canonical method name (:mod:`ocp.methods`), e.g. ``"ms-rk4"``,
        ``"col-radau3@sqp"``."""
        from ocp.methods import OcpMethod

        qp = getattr(self.settings, "qpsol", None)
        return OcpMethod(self.transcription, self.integrator, self.steps, self.collocation,
                         self.degree, self.solver, qp, self.grid).name

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the states, in the order of ``x0`` and of the solution's ``x``."""
        return self.form.state_names

    @property
    def control_names(self) -> tuple[str, ...]:
        """Names of the controls, in the order of the solution's ``u``."""
        return self.form.control_names

    def _solver(self, warm: bool) -> ca.Function:
        if warm not in self._solvers:
            if self.solver == "sqpmethod" and self._solvers:    # one instance serves both
                self._solvers[warm] = next(iter(self._solvers.values()))
                return self._solvers[warm]
            opts = self.settings.options(warm)
            opts["expand"] = self.integrator in (None, "rk4", "exact")    # SX expressions
            self._solvers[warm] = ca.nlpsol("ocp", self.solver, self.nlp.problem, opts)
        return self._solvers[warm]

    def run(self, warm: bool, z0: np.ndarray, x0: np.ndarray, bounds):
        """One solver call from ``z0``: returns ``z``, ``g``, the solver's stats and the
        time [s]."""
        lbz, ubz, lbg, ubg = bounds
        solver = self._solver(warm)
        t0 = _time.perf_counter()
        res = solver(x0=z0, p=x0, lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg)
        solve_s = _time.perf_counter() - t0
        try:
            stats = solver.stats()
        except RuntimeError:    # the SQP method can stop (QP failure) without a status string
            stats = {"return_status": NO_STATUS, "success": False, "iter_count": 0}
        return np.asarray(res["x"]).ravel(), np.asarray(res["g"]).ravel(), stats, solve_s

    def rollout(self, x0: np.ndarray, U: np.ndarray, tf: float) -> np.ndarray:
        """States (N + 1, nx) of the discrete dynamics from ``x0`` under controls ``U`` (N, nu)
        over ``t_f`` [s]."""
        X = np.asarray(self._roll(x0, U.T, np.full((1, self.N), tf / self.N)))
        return np.vstack([x0[None, :], X.T])

    def analytic_guess(self, x0: np.ndarray):
        """The analytic warm start of ``x0`` (see :func:`ocp.starts.analytic_guess`)."""
        return analytic_guess(self, np.asarray(x0, float))

    def naive_guess(self, x0: np.ndarray):
        """The naive start of ``x0`` (see :func:`ocp.starts.naive_guess`)."""
        return naive_guess(self, np.asarray(x0, float))

    def _check_x0(self, x0: Sequence[float]) -> np.ndarray:
        f = self.form
        x0 = np.asarray(x0, float).reshape(-1)
        if x0.shape != (f.nx,) or not np.all(np.isfinite(x0)):
            raise InputError(f"x0 = {x0!r} is invalid: need {f.nx} finite values "
                             f"({', '.join(f.state_names)})")
        warn_if_not_si("ShootingProblem.solve", theta=x0[0], q=x0[1],
                       a=x0[2] if f.name == "lumped" else None)
        return x0

    def _candidates(self, x0: np.ndarray, wraps: int) -> list[tuple[int, float]]:
        """Targets ``k`` (attitude ``2 pi k``) with a lower bound or estimate of their time [s],
        fastest first; the bound is exact (a lower bound of the OCP time) unless per-motor."""
        k0 = int(np.round(x0[0] / (2 * np.pi))) if wraps > 0 else 0
        ks = [k0 + j for j in range(-wraps, wraps + 1)]
        th = np.array([x0[0] - 2 * np.pi * k for k in ks])
        if self.form.per_motor:
            m = self.model
            a0 = float(m.moment(x0[2:])) / m.inertia if self.form.name == "per-motor" else 0.0
        else:
            a0 = float(x0[2]) if self.form.nx == 3 else 0.0
        est = min_time(as_lumped(self.model), th, x0[1], a0, wraps=0).time
        order = sorted(range(len(ks)), key=lambda i: (not np.isfinite(est[i]), est[i]))
        return [(ks[i], float(est[i])) for i in order]

    def solve(self, x0: Sequence[float], *, warm: str = "analytic",
              guess: tuple[float, np.ndarray, np.ndarray] | None = None,
              terminal: str | None = None, box: tuple[float, float] = SAFE_BOX,
              direct: bool = False, wraps: int = DEFAULT_WRAPS,
              previous: OcpSolution | None = None) -> OcpSolution:
        """Solve from one initial state, towards each candidate attitude; keep the fastest.

        Parameters
        ----------
        x0 : array, shape (nx,)
            Initial state in physical units (rad, rad/s, rad/s^2, eRPM), order
            :attr:`state_names`.
        warm : {"analytic", "naive", "previous"}
            Initial guess. ``"analytic"``: the exact solution sampled on the grid
            (:func:`ocp.starts.analytic_guess`); it falls back to the naive start (recorded in
            ``warm``) if the exact solver gives no time. ``"naive"``: the naive guess (no
            knowledge of the solution), then -- unless ``direct`` -- a feasibility phase at
            fixed ``t_f`` before the free-time solve; iterations and time of both phases are
            summed in the result. ``"previous"``: the solution ``previous`` of another
            state (its ``t_f``, states relative to its target and controls; a continuation
            start); the naive start when ``previous`` is None or failed.
        direct : bool
            Naive start only: skip the feasibility phase (``warm`` is then ``"naive-direct"``).
        previous : OcpSolution, optional
            The solution of this problem that ``warm="previous"`` starts from.
        guess : (t_f, X (N + 1, nx), U (N, nu)[, fractions (N,)]), optional
            Explicit initial guess towards ``theta = 0`` (overrides ``warm``; needs
            ``wraps=0``); the interval fractions of ``t_f`` are used on the free grid.
        terminal : {"origin", "box"}, optional
            Overrides the problem's default terminal condition.
        box : (theta_max [rad], q_max [rad/s])
            Half-widths of the safe box.
        wraps : int
            Candidate attitudes ``2 pi (k0 + k)``, ``|k| <= wraps`` (``2 pi k0`` nearest to
            ``theta``; default :data:`ocp.target.DEFAULT_WRAPS`). For the lumped and no-lag
            models a candidate is skipped when its exact minimum time (a lower bound of its OCP
            time) is not below the best OCP time found; per-motor, every candidate is solved.

        Returns
        -------
        OcpSolution
            The fastest successful candidate (else the failure of the most promising one);
            ``iterations`` and ``solve_s`` are summed over the candidates solved.
        """
        x0 = self._check_x0(x0)
        terminal = terminal or self.terminal
        check_solve(warm, terminal, wraps, guess)
        used_guess = "given"
        if warm == "previous" and guess is None and previous is not None and previous.success:
            guess, used_guess = self._previous_guess(previous), "previous"
        best: OcpSolution | None = None
        iters, spent = 0, 0.0
        for k, bound in self._candidates(x0, int(wraps)):
            if (best is not None and best.success and not self.form.per_motor
                    and np.isfinite(bound) and bound >= best.time):
                continue                     # its OCP time cannot beat the best one
            shift = np.zeros(self.form.nx)
            shift[0] = 2 * np.pi * k
            sol = solve_target(self, x0 - shift, warm, guess, terminal, box, direct, k,
                               used_guess)
            iters, spent = iters + sol.iterations, spent + sol.solve_s
            if best is None or (sol.success and not (best.success and best.time <= sol.time)):
                best = sol
        return replace(best, iterations=iters, solve_s=spent)

    def _previous_guess(self, previous: OcpSolution) -> tuple:
        """The guess of a continuation start from another state's solution (towards 0)."""
        if previous.N != self.N or previous.x.shape[1] != self.form.nx:
            raise InputError(f"previous solution has N = {previous.N} and "
                             f"{previous.x.shape[1]} states; this problem N = {self.N} "
                             f"and {self.form.nx}")
        X = previous.x.copy()
        X[:, 0] -= previous.target_theta           # relative to its target, as a guess is
        frac = np.diff(previous.t) / previous.t[-1] if previous.t[-1] > 0 else None
        return previous.time, X, previous.u.copy(), frac

    def solve_many(self, states: np.ndarray, *, warm: str = "analytic",
                   terminal: str | None = None, wraps: int = DEFAULT_WRAPS,
                   progress: Callable[[Iterable], Iterable] | None = None
                   ) -> list[OcpSolution]:
        """Solve from many initial states (rows of ``states``, shape (n, nx), SI), one NLP.

        ``warm="previous"`` starts each state from the last successful solution before it
        (the first state, and any before a first success, from the naive start).
        ``progress`` optionally wraps the row iterator (e.g. a tqdm bar).
        """
        states = np.atleast_2d(np.asarray(states, float))
        rows: Iterable = range(states.shape[0])
        if progress is not None:
            rows = progress(rows)
        out: list[OcpSolution] = []
        last: OcpSolution | None = None
        for i in rows:
            sol = self.solve(states[i], warm=warm, terminal=terminal, wraps=wraps,
                             previous=last)
            last = sol if sol.success else last
            out.append(sol)
        return out


@lru_cache(maxsize=16)
def shooting_problem(model: DoubleIntegrator | LumpedModel | PitchModel, N: int = 80
                     ) -> ShootingProblem:
    """A cached :class:`ShootingProblem` with default options for ``(model, N)``."""
    return ShootingProblem(model, N)


@renamed_keywords(theta="theta0", q="q0", a="a0")
def solve_recovery(model: LumpedModel | DoubleIntegrator | PitchModel, theta0: float,
                   q0: float, a0: float = 0.0, *, wraps: int = DEFAULT_WRAPS, N: int = 80,
                   warm: str = "analytic") -> OcpSolution:
    """Minimum-time recovery to hover of the lumped (or no-lag) model by multiple shooting.

    Parameters
    ----------
    model : LumpedModel, DoubleIntegrator or PitchModel
        A :class:`~sysid.models.PitchModel` is solved as its lumped model with its lag
        (:func:`sysid.models.as_lumped`); use :class:`ShootingProblem` directly for the
        per-motor formulation.
    theta0, q0, a0 : float
        Initial pitch angle [rad], rate [rad/s] and angular acceleration [rad/s^2] (``a0`` is
        ignored by the no-lag model; ``theta=``, ``q=``, ``a=`` are deprecated names).
    wraps : int
        Candidate attitudes ``2 pi k`` around ``theta0`` (default
        :data:`ocp.target.DEFAULT_WRAPS`); the fastest is kept and reported in
        ``target_theta``.
    N : int
        Shooting intervals.
    warm : {"analytic", "naive"}
        Initial guess.

    Returns
    -------
    OcpSolution
        ``time`` [s] (NaN if failed), ``switch_times`` [s], ``arcs``, ``status``,
        ``success``, ``target_theta``, ``iterations``, ``solve_s`` and ``trajectory()``. The
        NLP is built once per ``(model, N)`` and cached; the build time is
        ``shooting_problem(model, N).build_s``.
    """
    model = as_lumped(model)
    prob = shooting_problem(model, int(N))
    x0 = [theta0, q0] if isinstance(model, DoubleIntegrator) else [theta0, q0, a0]
    return prob.solve(x0, warm=warm, wraps=wraps)
