"""Direct multiple shooting for minimum-time pitch recovery (SPEC §4), with CasADi and IPOPT.

The problem, for any of the three formulations below::

    minimize    t_f
    subject to  x_0 = x0                                   (x0 is an NLP *parameter*)
                x_{k+1} = F(x_k, u_k, t_f / N),  k = 0..N-1 (RK4, or a CasADi integrator)
                u_lo <= u_k <= u_hi,  x_lo <= x_k <= x_hi
                x_N in the target (the origin / hover trim, or the safe box)

with piecewise-constant controls on ``N`` intervals of equal length ``t_f / N``. The NLP is built
once per (model, N, integrator) and solved for any number of initial states; the terminal
condition is imposed through variable bounds, so ``"origin"`` and ``"box"`` share one NLP.

Formulations
------------
``"no-lag"`` (:class:`~sysid.models.DoubleIntegrator`)
    ``x = (theta, q)``, ``u`` [rad/s^2] in ``[u_lo, u_hi]``: SPEC 1.1 / 3.1.
``"lumped"`` (:class:`~sysid.models.LumpedModel`)
    ``x = (theta, q, a)``, ``a' = (u - a) / tau``: SPEC 1.3 / 3.3.
``"per-motor"`` (:class:`~sysid.models.PitchModel` with ``tau_s``)
    ``x = (theta, q, w1, w2, w3, w4)`` [rad, rad/s, eRPM], four rotor commands ``c_i`` in
    ``[rotor_min, rotor_max]`` [eRPM], ``tau_i w_i' = c_i - w_i``, rotor speeds bounded by the same
    limits, and ``q' = M(Uq) / I_yy``. Without ``tau_s`` the rotors follow the commands instantly
    and ``x = (theta, q)`` (``"per-motor-nolag"``).

The kink of the moment
----------------------
``M0 + M1 max(Uq, 0) + M2 min(Uq, 0) = M0 + M2 Uq + (M1 - M2) max(Uq, 0)``, so only one ``max``
is needed. It is replaced by the smooth ``(Uq + sqrt(Uq^2 + eps^2)) / 2`` with the width ``eps``
[eRPM] (default :data:`KINK_WIDTH_ERPM`). The smoothed moment exceeds the exact one by at most
``|M1 - M2| eps / 2`` (at ``Uq = 0``; about 1e-4 N m for the thesis models at ``eps = 20``, i.e.
0.1 rad/s^2 against bang accelerations of 200-460 rad/s^2), and by ``|M1 - M2| eps^2 / (4 |Uq|)``
away from the kink. The effect on ``t_f`` is measured by re-solving with a smaller width (see
``docs/ocp.md`` and ``tests/test_ocp_per_motor.py``).

Scaling
-------
IPOPT sees scaled variables of order one: with ``U = max(|u_lo|, u_hi)`` and the time scale
``T_c = 1 / sqrt(U)`` (the time to turn 1 rad at full acceleration; 0.05 s for the thesis models,
1 s for the unit double integrator): ``theta`` [rad] as is, ``q T_c``, ``a / U``, ``u / U``,
``t_f / T_c``, and rotor speeds mapped from the limits onto ``[-1, 1]``; the shooting residuals
are scaled the same way.

Examples
--------
>>> from sysid import load_model
>>> sol = solve_recovery(load_model("neutral").lumped(), np.radians(30.0), np.radians(-200.0))
>>> sol.success, sol.status, round(sol.time, 3)
(True, 'Solve_Succeeded', 0.115)
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from ocp.lumped import follow_arcs, min_time
from sysid.models import UQ_SIGNS, DoubleIntegrator, LumpedModel, PitchModel

#: default width of the smoothed max(Uq, 0) [eRPM]
KINK_WIDTH_ERPM = 20.0
#: safe box of SPEC §3: |theta| <= 5 deg, |q| <= 1 deg/s
SAFE_BOX = (math.radians(5.0), math.radians(1.0))
#: integrators accepted by :class:`ShootingProblem`
INTEGRATORS = ("rk4", "cvodes", "rk", "collocation")
WARM_STARTS = ("analytic", "naive")
TERMINALS = ("origin", "box")
#: IPOPT statuses that count as converged (the constraint check must also pass)
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class IpoptSettings:
    """IPOPT options used by :class:`ShootingProblem` (quiet by construction).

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
        """Options dict for ``casadi.nlpsol``."""
        ip = {"print_level": 0, "sb": "yes", "max_iter": int(self.max_iter), "tol": self.tol,
              "mu_strategy": "adaptive"}
        if warm:
            ip.update({"warm_start_init_point": "yes", "bound_push": self.warm_bound_push,
                       "bound_frac": self.warm_bound_push, "mu_init": 1e-3})
        ip.update(dict(self.extra))
        return {"ipopt": ip, "print_time": False, "error_on_fail": False}


# --------------------------------------------------------------------------------------------
# formulations
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Formulation:
    """Everything the shooting builder needs about one model (physical units)."""

    name: str
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    rhs: Callable[[ca.SX, ca.SX], ca.SX]
    x_scale: np.ndarray
    x_offset: np.ndarray
    u_scale: np.ndarray
    u_offset: np.ndarray
    u_lo: np.ndarray
    u_hi: np.ndarray
    x_lo: np.ndarray
    x_hi: np.ndarray
    target: np.ndarray                 # terminal state for "origin"
    bang_lo: float                     # bounds of the scalar bang signal (see bang_signal)
    bang_hi: float
    bang_signal: Callable[[np.ndarray], np.ndarray]   # (N, nu) controls -> (N,) scalar
    t_char: float                      # time scale [s]
    terminal_g: Callable[[ca.SX], ca.SX] | None = None  # extra terminal function (scaled)
    terminal_g_name: str = ""

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.control_names)


def _accel_scale(u_lo: float, u_hi: float) -> tuple[float, float]:
    """Acceleration scale ``U = max(|u_lo|, u_hi)`` and time scale ``1 / sqrt(U)``."""
    s = max(abs(u_lo), abs(u_hi))
    return s, 1.0 / math.sqrt(s)


def _no_lag(model: DoubleIntegrator) -> _Formulation:
    s, tc = _accel_scale(model.u_lo, model.u_hi)
    inf = np.inf
    return _Formulation(
        name="no-lag", state_names=("theta", "q"), control_names=("u",),
        rhs=lambda x, u: ca.vertcat(x[1], u[0]),
        x_scale=np.array([s * tc**2, s * tc]), x_offset=np.zeros(2),
        u_scale=np.array([s]), u_offset=np.zeros(1),
        u_lo=np.array([model.u_lo]), u_hi=np.array([model.u_hi]),
        x_lo=np.array([-inf, -inf]), x_hi=np.array([inf, inf]),
        target=np.zeros(2),
        bang_lo=model.u_lo, bang_hi=model.u_hi, bang_signal=lambda u: u[:, 0], t_char=tc)


def _lumped(model: LumpedModel) -> _Formulation:
    s, tc = _accel_scale(model.u_lo, model.u_hi)
    tau = model.tau
    inf = np.inf
    return _Formulation(
        name="lumped", state_names=("theta", "q", "a"), control_names=("u",),
        rhs=lambda x, u: ca.vertcat(x[1], x[2], (u[0] - x[2]) / tau),
        x_scale=np.array([s * tc**2, s * tc, s]), x_offset=np.zeros(3),
        u_scale=np.array([s]), u_offset=np.zeros(1),
        u_lo=np.array([model.u_lo]), u_hi=np.array([model.u_hi]),
        x_lo=np.full(3, -inf), x_hi=np.full(3, inf),
        target=np.zeros(3),
        bang_lo=model.u_lo, bang_hi=model.u_hi, bang_signal=lambda u: u[:, 0], t_char=tc)


def smooth_moment(model: PitchModel, uq, width: float):
    """Smoothed moment ``M0 + M2 Uq + (M1 - M2) (Uq + sqrt(Uq^2 + width^2)) / 2`` [N m].

    Works on numbers, numpy arrays and CasADi expressions; ``width`` [eRPM] > 0.
    """
    sqrt = ca.sqrt if isinstance(uq, (ca.SX, ca.MX, ca.DM)) else np.sqrt
    smax = 0.5 * (uq + sqrt(uq * uq + width * width))
    return model.M0 + model.M2 * uq + (model.M1 - model.M2) * smax


def _per_motor(model: PitchModel, kink_width: float) -> _Formulation:
    if not kink_width > 0:
        raise ValueError(f"kink_width = {kink_width!r} is invalid: must be > 0 eRPM")
    s, tc = _accel_scale(model.u_lo, model.u_hi)
    lo, hi = model.rotor_min_eRPM, model.rotor_max_eRPM
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    signs = [float(v) for v in UQ_SIGNS]
    inertia = model.I_yy
    motors = ("1", "2", "3", "4")

    def uq_of(w):
        return sum(signs[i] * w[i] for i in range(4))

    def bang(u: np.ndarray) -> np.ndarray:
        return np.asarray(u) @ UQ_SIGNS

    if model.tau_s is None:
        def rhs(x, u):
            return ca.vertcat(x[1], smooth_moment(model, uq_of(u), kink_width) / inertia)
        return _Formulation(
            name="per-motor-nolag", state_names=("theta", "q"),
            control_names=tuple(f"c{i}" for i in motors), rhs=rhs,
            x_scale=np.array([s * tc**2, s * tc]), x_offset=np.zeros(2),
            u_scale=np.full(4, half), u_offset=np.full(4, mid),
            u_lo=np.full(4, lo), u_hi=np.full(4, hi),
            x_lo=np.full(2, -np.inf), x_hi=np.full(2, np.inf),
            target=np.zeros(2),
            bang_lo=-model.uq_max, bang_hi=model.uq_max, bang_signal=bang, t_char=tc)
    tau = [float(t) for t in model.tau_s]

    def rhs(x, u):  # noqa: F811 - the lagged variant
        w = [x[2 + i] for i in range(4)]
        dw = [(u[i] - w[i]) / tau[i] for i in range(4)]
        return ca.vertcat(x[1], smooth_moment(model, uq_of(w), kink_width) / inertia, *dw)

    return _Formulation(
        name="per-motor", state_names=("theta", "q") + tuple(f"w{i}" for i in motors),
        control_names=tuple(f"c{i}" for i in motors), rhs=rhs,
        x_scale=np.array([s * tc**2, s * tc, half, half, half, half]),
        x_offset=np.array([0.0, 0.0, mid, mid, mid, mid]),
        u_scale=np.full(4, half), u_offset=np.full(4, mid),
        u_lo=np.full(4, lo), u_hi=np.full(4, hi),
        x_lo=np.array([-np.inf, -np.inf, lo, lo, lo, lo]),
        x_hi=np.array([np.inf, np.inf, hi, hi, hi, hi]),
        target=np.concatenate([[0.0, 0.0], model.hover]),
        bang_lo=-model.uq_max, bang_hi=model.uq_max, bang_signal=bang, t_char=tc,
        terminal_g=lambda x: smooth_moment(model, uq_of([x[2 + i] for i in range(4)]),
                                           kink_width) / inertia / s,
        terminal_g_name="terminal angular acceleration / U")


# --------------------------------------------------------------------------------------------
# solutions
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OcpSolution:
    """One solve of a :class:`ShootingProblem`.

    Attributes
    ----------
    time : float
        Minimum time ``t_f`` [s] if the solve succeeded, else NaN.
    t_f : float
        ``t_f`` of IPOPT's last iterate [s] (a result only when ``success``).
    success : bool
        IPOPT converged (:data:`CONVERGED`) *and* the scaled constraint residual is below
        :attr:`IpoptSettings.constr_check`.
    status : str
        IPOPT's return status (e.g. ``"Solve_Succeeded"``, ``"Maximum_Iterations_Exceeded"``,
        ``"Infeasible_Problem_Detected"``).
    iterations : int
        IPOPT iterations.
    solve_s : float
        Wall time of the solver call [s] (excluding the build and the initial guess).
    switch_times : list of float
        Times [s] where the control changes bound (bang-equivalent, see :func:`switch_times`);
        empty when the solve failed.
    t : ndarray, shape (N + 1,)
        Grid times [s] of the last iterate.
    x : ndarray, shape (N + 1, nx)
        States at the grid nodes (physical units) of the last iterate.
    u : ndarray, shape (N, nu)
        Piecewise-constant controls of the last iterate (rad/s^2 or eRPM).
    at_bound_fraction : float
        Fraction of intervals whose (scalar bang) control is within 0.1% of a bound.
    constraint_violation : float
        Largest scaled constraint residual of the last iterate.
    warm : str
        The initial guess used: ``"analytic"``, ``"naive"`` or ``"given"``.
    formulation : str
    terminal : str
    """

    time: float
    t_f: float
    success: bool
    status: str
    iterations: int
    solve_s: float
    switch_times: list[float]
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    at_bound_fraction: float
    constraint_violation: float
    warm: str
    formulation: str
    terminal: str
    state_names: tuple[str, ...] = field(default=(), repr=False)

    @property
    def N(self) -> int:
        return int(self.u.shape[0])

    def summary(self) -> dict:
        """JSON-ready summary (no arrays; NaN becomes None)."""
        def num(v):
            return None if not math.isfinite(v) else float(v)
        return {"time_s": num(self.time), "t_f_last_s": num(self.t_f), "success": self.success,
                "status": self.status, "iterations": self.iterations, "solve_s": self.solve_s,
                "switch_times_s": [float(s) for s in self.switch_times],
                "at_bound_fraction": self.at_bound_fraction,
                "constraint_violation": self.constraint_violation, "warm": self.warm,
                "formulation": self.formulation, "terminal": self.terminal, "N": self.N}


def switch_times(signal: np.ndarray, h: float, lo: float, hi: float,
                 tol: float = 1e-3) -> list[float]:
    """Bang-equivalent switch times [s] of a piecewise-constant control.

    Every interval is replaced by bang pieces with the same integral: an interval at a bound
    (within ``tol`` of the range) is one piece; a run of intermediate intervals becomes the
    previous bound for its share of the run, then the other bound (split around the other bound
    when the run is followed by the previous bound again). Pieces of one bound are merged and the
    switch times are the boundaries between pieces.

    Parameters
    ----------
    signal : array, shape (N,)
        Control values on the intervals.
    h : float
        Interval length [s].
    lo, hi : float
        Bounds of the control.
    tol : float
        Relative distance to a bound that counts as "at the bound".

    Returns
    -------
    list of float
        Switch times from the start [s].
    """
    s = np.clip((np.asarray(signal, float) - lo) / (hi - lo), 0.0, 1.0)
    n = s.size
    label = np.where(s >= 1 - tol, 1, np.where(s <= tol, 0, -1))
    pieces: list[tuple[int, float]] = []
    k = 0
    while k < n:
        if label[k] >= 0:
            pieces.append((int(label[k]), h))
            k += 1
            continue
        j = k
        while j < n and label[j] < 0:
            j += 1
        t_hi, t_lo = h * float(np.sum(s[k:j])), h * float(np.sum(1 - s[k:j]))
        nxt = int(label[j]) if j < n else None
        if pieces:
            prev = pieces[-1][0]
        elif nxt is not None:
            prev = 1 - nxt
        else:
            prev = 1 if t_hi >= t_lo else 0
        t_prev, t_other = (t_hi, t_lo) if prev == 1 else (t_lo, t_hi)
        if nxt is not None and nxt == prev:
            pieces += [(prev, 0.5 * t_prev), (1 - prev, t_other), (prev, 0.5 * t_prev)]
        else:
            pieces += [(prev, t_prev), (1 - prev, t_other)]
        k = j
    merged: list[list] = []
    for b, d in pieces:
        if d <= 1e-12 * h:
            continue
        if merged and merged[-1][0] == b:
            merged[-1][1] += d
        else:
            merged.append([b, d])
    ends = np.cumsum([d for _, d in merged])
    return [float(e) for e in ends[:-1]]


# --------------------------------------------------------------------------------------------
# the shooting problem
# --------------------------------------------------------------------------------------------
def _sample_arcs(arc_u: np.ndarray, arc_t: np.ndarray, t_nodes: np.ndarray) -> np.ndarray:
    """Interval means (N,) of the piecewise-constant arcs on the grid ``t_nodes`` (N + 1,)."""
    starts = np.concatenate([[0.0], np.cumsum(arc_t)[:-1]])
    dur = np.clip(t_nodes[:, None] - starts[None, :], 0.0, arc_t[None, :])   # (N+1, 3)
    integral = dur @ arc_u
    return np.diff(integral) / np.diff(t_nodes)


def _clipped_durations(arc_t: np.ndarray, t_nodes: np.ndarray) -> np.ndarray:
    starts = np.concatenate([[0.0], np.cumsum(arc_t)[:-1]])
    return np.clip(t_nodes[:, None] - starts[None, :], 0.0, arc_t[None, :])


class ShootingProblem:
    """Minimum-time direct multiple shooting NLP, built once, solved for many initial states.

    Parameters
    ----------
    model : DoubleIntegrator, LumpedModel or PitchModel
        Selects the formulation: no-lag 2-state, lumped lag 3-state, or per-motor
        (6-state with rotor lags; 2-state when the pitch model has no ``tau_s``).
    N : int
        Number of shooting intervals (>= 2), each ``t_f / N`` long.
    integrator : {"rk4", "cvodes", "rk", "collocation"}
        ``"rk4"``: ``steps`` classic Runge-Kutta steps per interval (expanded to SX; fastest).
        Otherwise a CasADi ``integrator`` plugin per interval (slower; for cross-checks).
    steps : int
        RK4 steps per interval (``"rk4"`` only).
    terminal : {"origin", "box"}
        Default terminal condition of :meth:`solve`: exactly the target (origin; hover trim for
        the per-motor model), or the safe box ``|theta| <= 5 deg, |q| <= 1 deg/s`` with the
        remaining states at the target (``a = 0``; rotors at trim).
    rotor_terminal : {"trim", "moment"}
        Per-motor only: rotors end at their hover trim speeds, or anywhere with zero (smoothed)
        pitching moment.
    kink_width : float
        Width of the smoothed ``max(Uq, 0)`` [eRPM] (per-motor only).
    settings : IpoptSettings
    t_max : float, optional
        Upper bound of ``t_f`` [s]; default ``100 T_c`` (5 s for the thesis models).
    naive_tf : float, optional
        ``t_f`` guess of the naive start [s]; default ``4 T_c`` (0.2 s for the thesis models).

    Examples
    --------
    >>> from sysid import DoubleIntegrator
    >>> prob = ShootingProblem(DoubleIntegrator(), N=60)
    >>> sol = prob.solve([0.0, 1.0])
    >>> bool(sol.success and abs(sol.time - (1 + 2 ** 0.5)) < 5e-3)
    True
    """

    def __init__(self, model: DoubleIntegrator | LumpedModel | PitchModel, N: int = 80, *,
                 integrator: str = "rk4", steps: int = 1, terminal: str = "origin",
                 rotor_terminal: str = "trim", kink_width: float = KINK_WIDTH_ERPM,
                 settings: IpoptSettings | None = None, t_max: float | None = None,
                 naive_tf: float | None = None) -> None:
        if int(N) != N or N < 2:
            raise ValueError(f"N = {N!r} is invalid: need an integer >= 2 intervals")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator = {integrator!r} is invalid: choose one of "
                             f"{', '.join(INTEGRATORS)}")
        if int(steps) != steps or steps < 1:
            raise ValueError(f"steps = {steps!r} is invalid: need an integer >= 1")
        if terminal not in TERMINALS:
            raise ValueError(f"terminal = {terminal!r} is invalid: choose one of "
                             f"{', '.join(TERMINALS)}")
        if rotor_terminal not in ("trim", "moment"):
            raise ValueError(f"rotor_terminal = {rotor_terminal!r} is invalid: trim or moment")
        if isinstance(model, DoubleIntegrator):
            form = _no_lag(model)
        elif isinstance(model, LumpedModel):
            form = _lumped(model)
        elif isinstance(model, PitchModel):
            form = _per_motor(model, kink_width)
        else:
            raise TypeError(f"model of type {type(model).__name__} is not supported: pass a "
                            "DoubleIntegrator, LumpedModel or PitchModel")
        self.model, self.form, self.N = model, form, int(N)
        self.integrator, self.steps = integrator, int(steps)
        self.terminal, self.rotor_terminal = terminal, rotor_terminal
        self.kink_width = float(kink_width)
        self.settings = settings or IpoptSettings()
        self.t_max = 100.0 * form.t_char if t_max is None else float(t_max)
        self.naive_tf = 4.0 * form.t_char if naive_tf is None else float(naive_tf)
        if not (self.t_max > 0 and self.naive_tf > 0):
            raise ValueError("t_max and naive_tf must be > 0 s")
        t0 = _time.perf_counter()
        self._solvers: dict[bool, ca.Function] = {}
        self._build()
        for warm_opts in (True, False):           # IPOPT instances: warm / naive options
            self._solver(warm_opts)
        #: wall time of building the NLP and both solver instances [s]
        self.build_s = _time.perf_counter() - t0

    # --- construction ---------------------------------------------------------------------
    def _interval_function(self) -> ca.Function:
        f, nx, nu = self.form, self.form.nx, self.form.nu
        x, u, h = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("h")
        if self.integrator == "rk4":
            xk, dt = x, h / self.steps
            for _ in range(self.steps):
                k1 = f.rhs(xk, u)
                k2 = f.rhs(xk + 0.5 * dt * k1, u)
                k3 = f.rhs(xk + 0.5 * dt * k2, u)
                k4 = f.rhs(xk + dt * k3, u)
                xk = xk + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            return ca.Function("F", [x, u, h], [xk], ["x", "u", "h"], ["xf"])
        p = ca.vertcat(u, h)
        dae = {"x": x, "p": p, "ode": h * f.rhs(x, u)}   # time normalized to [0, 1]
        opts = {"abstol": 1e-12, "reltol": 1e-10} if self.integrator == "cvodes" else {}
        if self.integrator == "collocation":
            opts = {"number_of_finite_elements": 4, "interpolation_order": 4}
        if self.integrator == "rk":
            opts = {"number_of_finite_elements": 4}
        integ = ca.integrator("I", self.integrator, dae, 0.0, 1.0, opts)
        xs, us, hs = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("h")
        return ca.Function("F", [xs, us, hs], [integ(x0=xs, p=ca.vertcat(us, hs))["xf"]],
                           ["x", "u", "h"], ["xf"])

    def _build(self) -> None:
        f, N, nx, nu = self.form, self.N, self.form.nx, self.form.nu
        F = self._interval_function()
        self._F = F
        self._roll = F.mapaccum("roll", N)
        nz = 1 + nx * (N + 1) + nu * N
        z = ca.MX.sym("z", nz)
        p = ca.MX.sym("x0", nx)
        tf = z[0] * f.t_char
        xs = ca.reshape(z[1:1 + nx * (N + 1)], nx, N + 1)
        us = ca.reshape(z[1 + nx * (N + 1):], nu, N)
        xsc, xoff = ca.DM(f.x_scale), ca.DM(f.x_offset)
        usc, uoff = ca.DM(f.u_scale), ca.DM(f.u_offset)
        X = xs * ca.repmat(xsc, 1, N + 1) + ca.repmat(xoff, 1, N + 1)
        U = us * ca.repmat(usc, 1, N) + ca.repmat(uoff, 1, N)
        Xn = F.map(N)(X[:, :N], U, ca.repmat(tf / N, 1, N))
        gaps = (X[:, 1:] - Xn) / ca.repmat(xsc, 1, N)
        g = [(X[:, 0] - p) / xsc, ca.vec(gaps)]
        if f.terminal_g is not None:
            g.append(f.terminal_g(X[:, N]))
        nlp = {"x": z, "p": p, "f": z[0], "g": ca.vertcat(*g)}
        self._nlp = nlp
        self._ng = nlp["g"].shape[0]
        self._expand = self.integrator == "rk4"

    def _solver(self, warm: bool) -> ca.Function:
        if warm not in self._solvers:
            opts = self.settings.options(warm)
            opts["expand"] = self._expand
            self._solvers[warm] = ca.nlpsol("ocp", "ipopt", self._nlp, opts)
        return self._solvers[warm]

    # --- packing -----------------------------------------------------------------------------
    def _pack(self, tf: float, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        f = self.form
        xs = (X - f.x_offset) / f.x_scale
        us = (U - f.u_offset) / f.u_scale
        return np.concatenate([[tf / f.t_char], xs.ravel(), us.ravel()])   # column-major = rows

    def _unpack(self, z: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        f, N, nx, nu = self.form, self.N, self.form.nx, self.form.nu
        tf = float(z[0]) * f.t_char
        X = z[1:1 + nx * (N + 1)].reshape(N + 1, nx) * f.x_scale + f.x_offset
        U = z[1 + nx * (N + 1):].reshape(N, nu) * f.u_scale + f.u_offset
        return tf, X, U

    def _bounds(self, terminal: str, box: tuple[float, float]):
        f, N = self.form, self.N
        xl = np.tile(f.x_lo, (N + 1, 1))
        xh = np.tile(f.x_hi, (N + 1, 1))
        end_lo, end_hi = f.target.copy(), f.target.copy()
        if terminal == "box":
            end_lo[:2] -= np.asarray(box)
            end_hi[:2] += np.asarray(box)
        moment_free = f.name == "per-motor" and self.rotor_terminal == "moment"
        if moment_free:
            end_lo[2:], end_hi[2:] = f.x_lo[2:], f.x_hi[2:]
        xl[N], xh[N] = end_lo, end_hi
        ul, uh = np.tile(f.u_lo, (N, 1)), np.tile(f.u_hi, (N, 1))
        lbz = np.concatenate([[0.0], ((xl - f.x_offset) / f.x_scale).ravel(),
                              ((ul - f.u_offset) / f.u_scale).ravel()])
        ubz = np.concatenate([[self.t_max / f.t_char], ((xh - f.x_offset) / f.x_scale).ravel(),
                              ((uh - f.u_offset) / f.u_scale).ravel()])
        lbg, ubg = np.zeros(self._ng), np.zeros(self._ng)
        if f.terminal_g is not None and not moment_free:
            lbg[-1], ubg[-1] = -np.inf, np.inf
        return lbz, ubz, lbg, ubg

    # --- initial guesses -------------------------------------------------------------------
    def rollout(self, x0: np.ndarray, U: np.ndarray, tf: float) -> np.ndarray:
        """States (N + 1, nx) of the discrete dynamics from ``x0`` under controls ``U`` (N, nu)."""
        X = np.asarray(self._roll(x0, U.T, np.full((1, self.N), tf / self.N)))
        return np.vstack([x0[None, :], X.T])

    def _lumped_of(self):
        m = self.model
        if isinstance(m, PitchModel):
            return m.lumped()
        return m

    def analytic_guess(self, x0: np.ndarray) -> tuple[float, np.ndarray, np.ndarray] | None:
        """Initial guess from the exact lumped / double-integrator solution, or None.

        The exact arcs (:func:`ocp.lumped.min_time`) are sampled onto the grid of the exact time:
        interval means of the control, exact states at the nodes. For the per-motor model the
        lumped arcs of the same ``(theta, q, a = M(w) / I_yy)`` become bang rotor commands and
        the states are the rollout of the per-motor dynamics (``t_f`` guess: the lumped time).
        """
        f, N = self.form, self.N
        lm = self._lumped_of()
        if f.name.startswith("per-motor"):
            m: PitchModel = self.model
            w0 = x0[2:] if f.name == "per-motor" else None
            a0 = 0.0 if w0 is None else float(m.moment(w0)) / m.I_yy
            sol = min_time(lm, x0[0], x0[1], a0)
        elif f.name == "lumped":
            sol = min_time(lm, x0[0], x0[1], x0[2])
        else:
            sol = min_time(lm, x0[0], x0[1])
        T = float(sol.time[0])
        if not (math.isfinite(T) and T > 0):
            return None
        t_nodes = np.linspace(0.0, T, N + 1)
        arc_u, arc_t = sol.arc_u[0], sol.arc_t[0]
        u_mean = _sample_arcs(arc_u, arc_t, t_nodes)
        if f.name.startswith("per-motor"):
            m = self.model
            frac = (u_mean - lm.u_lo) / (lm.u_hi - lm.u_lo)
            U = (frac[:, None] * m.bang_commands(+1)[None, :]
                 + (1 - frac[:, None]) * m.bang_commands(-1)[None, :])
            return T, self.rollout(x0, U, T), U
        dur = _clipped_durations(arc_t, t_nodes)
        if f.name == "lumped":
            th, q, a = follow_arcs(np.full(N + 1, x0[0]), np.full(N + 1, x0[1]),
                                   np.full(N + 1, x0[2]), np.broadcast_to(arc_u, dur.shape),
                                   dur, lm.tau)
            X = np.column_stack([th, q, a])
        else:
            th, q = np.full(N + 1, x0[0]), np.full(N + 1, x0[1])
            for j in range(3):
                d = dur[:, j]
                th, q = th + q * d + 0.5 * arc_u[j] * d * d, q + arc_u[j] * d
            X = np.column_stack([th, q])
        return T, X, u_mean[:, None]

    def naive_guess(self, x0: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """``t_f = naive_tf``, states linear from ``x0`` to the target, controls at trim / 0."""
        f, N = self.form, self.N
        s = np.linspace(0.0, 1.0, N + 1)[:, None]
        X = (1 - s) * x0[None, :] + s * f.target[None, :]
        if f.name.startswith("per-motor"):
            U = np.tile(self.model.hover, (N, 1))
        else:
            U = np.zeros((N, f.nu))
        return self.naive_tf, X, U

    # --- solving ---------------------------------------------------------------------------
    def solve(self, x0: Sequence[float], *, warm: str = "analytic",
              guess: tuple[float, np.ndarray, np.ndarray] | None = None,
              terminal: str | None = None, box: tuple[float, float] = SAFE_BOX,
              direct: bool = False) -> OcpSolution:
        """Solve from one initial state.

        Parameters
        ----------
        x0 : array, shape (nx,)
            Initial state in physical units (rad, rad/s, rad/s^2, eRPM), order
            :attr:`state_names`.
        warm : {"analytic", "naive"}
            Initial guess. ``"analytic"``: the exact solution sampled on the grid
            (:meth:`analytic_guess`); it falls back to the naive start (recorded in ``warm``) if
            the exact solver gives no time. ``"naive"``: :meth:`naive_guess` (no knowledge of the
            solution), then -- unless ``direct`` -- a feasibility phase at fixed ``t_f``
            (:meth:`_feasibility_phase`) before the free-time solve; iterations and time of both
            phases are summed in the result.
        direct : bool
            Naive start only: skip the feasibility phase (``warm`` is then ``"naive-direct"``).
        guess : (t_f, X (N + 1, nx), U (N, nu)), optional
            Explicit initial guess (overrides ``warm``; IPOPT warm-start options are used).
        terminal : {"origin", "box"}, optional
            Overrides the problem's default terminal condition.
        box : (theta_max [rad], q_max [rad/s])
            Half-widths of the safe box.

        Returns
        -------
        OcpSolution
        """
        f = self.form
        x0 = np.asarray(x0, float).reshape(-1)
        if x0.shape != (f.nx,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0 = {x0!r} is invalid: need {f.nx} finite values "
                             f"({', '.join(f.state_names)})")
        if warm not in WARM_STARTS:
            raise ValueError(f"warm = {warm!r} is invalid: choose one of {', '.join(WARM_STARTS)}")
        terminal = terminal or self.terminal
        if terminal not in TERMINALS:
            raise ValueError(f"terminal = {terminal!r} is invalid: choose one of "
                             f"{', '.join(TERMINALS)}")
        used = "given"
        phase_iters, phase_s = 0, 0.0
        lbz, ubz, lbg, ubg = self._bounds(terminal, box)
        if guess is None:
            guess = self.analytic_guess(x0) if warm == "analytic" else None
            used = "analytic" if guess is not None else "naive"
            if guess is None:
                guess = self.naive_guess(x0)
                if not direct:
                    guess, phase_iters, phase_s = self._feasibility_phase(x0, guess, lbz, ubz,
                                                                          lbg, ubg)
                    used = "naive" if guess[0] is not None else "naive-direct"
                    if guess[0] is None:
                        guess = self.naive_guess(x0)
                else:
                    used = "naive-direct"
        tf0, X0, U0 = guess
        z0 = np.clip(self._pack(float(tf0), np.asarray(X0, float), np.asarray(U0, float)),
                     lbz, ubz)
        z, g, stats, solve_s = self._run(used not in ("naive", "naive-direct"), z0, x0,
                                         lbz, ubz, lbg, ubg)
        viol = float(max(np.max(np.maximum(lbg - g, 0.0), initial=0.0),
                         np.max(np.maximum(g - ubg, 0.0), initial=0.0),
                         np.max(np.maximum(lbz - z, 0.0), initial=0.0),
                         np.max(np.maximum(z - ubz, 0.0), initial=0.0)))
        status = str(stats.get("return_status", "unknown"))
        ok = bool(stats.get("success", False)) and status in CONVERGED and \
            viol <= self.settings.constr_check and math.isfinite(float(z[0]))
        tf, X, U = self._unpack(z)
        U = np.clip(U, f.u_lo, f.u_hi)      # IPOPT relaxes bounds by ~1e-8 (scaled)
        h = tf / self.N
        sig = f.bang_signal(U)
        rng = f.bang_hi - f.bang_lo
        at_bound = float(np.mean((sig - f.bang_lo <= 1e-3 * rng) | (f.bang_hi - sig <= 1e-3 * rng)))
        # no switches to report for a failed solve or a state already at the target (t_f ~ 0)
        sw = switch_times(sig, h, f.bang_lo, f.bang_hi) if ok and tf > 1e-9 else []
        return OcpSolution(
            time=tf if ok else math.nan, t_f=tf, success=ok, status=status,
            iterations=int(stats.get("iter_count", -1)) + phase_iters,
            solve_s=solve_s + phase_s, switch_times=sw,
            t=np.linspace(0.0, tf, self.N + 1), x=X, u=U, at_bound_fraction=at_bound,
            constraint_violation=viol, warm=used, formulation=f.name, terminal=terminal,
            state_names=f.state_names)

    def _run(self, warm: bool, z0, x0, lbz, ubz, lbg, ubg):
        solver = self._solver(warm)
        t0 = _time.perf_counter()
        res = solver(x0=z0, p=x0, lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg)
        solve_s = _time.perf_counter() - t0
        return (np.asarray(res["x"]).ravel(), np.asarray(res["g"]).ravel(), solver.stats(),
                solve_s)

    def _feasibility_phase(self, x0, guess, lbz, ubz, lbg, ubg, attempts: int = 4):
        """Naive start, phase 1: find a feasible trajectory with ``t_f`` fixed.

        ``t_f`` is fixed at the naive guess (doubled after each failure, ``attempts`` tries);
        with ``t_f`` fixed the lumped and no-lag problems are linear feasibility problems.
        Returns the feasible guess (or ``(None, None, None)``), the iterations and the time [s].
        """
        tf, X, U = guess
        iters, spent = 0, 0.0
        for _ in range(attempts):
            lb, ub = lbz.copy(), ubz.copy()
            lb[0] = ub[0] = min(tf, self.t_max) / self.form.t_char
            z0 = np.clip(self._pack(tf, X, U), lb, ub)
            z, _, stats, s = self._run(False, z0, x0, lb, ub, lbg, ubg)
            iters += int(stats.get("iter_count", 0))
            spent += s
            if stats.get("return_status") in CONVERGED:
                return self._unpack(z), iters, spent
            tf *= 2.0
            if tf > self.t_max:
                break
        return (None, None, None), iters, spent

    def solve_many(self, states: np.ndarray, *, warm: str = "analytic",
                   terminal: str | None = None, progress: Callable[[Iterable], Iterable] | None
                   = None) -> list[OcpSolution]:
        """Solve from many initial states (rows of ``states``, shape (n, nx)), one NLP.

        ``progress`` optionally wraps the row iterator (e.g. a tqdm bar).
        """
        states = np.atleast_2d(np.asarray(states, float))
        rows: Iterable = range(states.shape[0])
        if progress is not None:
            rows = progress(rows)
        return [self.solve(states[i], warm=warm, terminal=terminal) for i in rows]

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.form.state_names

    @property
    def control_names(self) -> tuple[str, ...]:
        return self.form.control_names


# --------------------------------------------------------------------------------------------
# the CLI entry point
# --------------------------------------------------------------------------------------------
@lru_cache(maxsize=16)
def shooting_problem(model: DoubleIntegrator | LumpedModel | PitchModel, N: int = 80
                     ) -> ShootingProblem:
    """A cached :class:`ShootingProblem` with default options for ``(model, N)``."""
    return ShootingProblem(model, N)


def solve_recovery(model: LumpedModel | DoubleIntegrator | PitchModel, theta: float, q: float,
                   a: float = 0.0, *, N: int = 80, warm: str = "analytic") -> OcpSolution:
    """Minimum-time recovery to hover of the lumped (or no-lag) model by multiple shooting.

    Parameters
    ----------
    model : LumpedModel or DoubleIntegrator
        E.g. ``PitchModel.lumped()``. A :class:`~sysid.models.PitchModel` is converted with
        ``.lumped()`` (use :class:`ShootingProblem` directly for the per-motor formulation).
    theta : float
        Pitch angle [rad] (target 0, no wrapping).
    q : float
        Pitch rate [rad/s].
    a : float
        Angular acceleration [rad/s^2]; ignored by the no-lag model.
    N : int
        Shooting intervals.
    warm : {"analytic", "naive"}
        Initial guess.

    Returns
    -------
    OcpSolution
        ``time`` [s] (NaN if failed), ``switch_times`` [s], ``status``, ``success``,
        ``iterations``, ``solve_s`` and the trajectories. The NLP is built once per
        ``(model, N)`` and cached; the build time is ``shooting_problem(model, N).build_s``.
    """
    if isinstance(model, PitchModel):
        model = model.lumped()
    prob = shooting_problem(model, int(N))
    x0 = [theta, q] if isinstance(model, DoubleIntegrator) else [theta, q, a]
    return prob.solve(x0, warm=warm)
