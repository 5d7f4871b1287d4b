"""Trajectory simulator of the pitch model (science §1.2), vectorized over trajectories.

State of ``n`` trajectories: pitch angle ``theta`` (n,) [rad, unwrapped], pitch rate ``q`` (n,)
[rad/s] and rotor speeds ``w`` (n, 4) [eRPM]. Inputs per step are bang-bang signs (+1 pitch up,
-1 pitch down, 0 hover trim) or explicit rotor commands [eRPM]. The step itself and its
schemes (``"euler"``, ``"exact"``) are :class:`reach.plant.Plant`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reach.plant import (
    DEFAULT_DT,
    DEFAULT_SCHEME,
    INTEGRATION_SCHEMES,
    Plant,
    check_scheme,
    lag_discretization,
)
from sysid import checks
from sysid.aliases import renamed_keywords
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, PitchModel, require_pitch_model
from sysid.units import warn_if_not_si

__all__ = ["DEFAULT_DT", "INTEGRATION_SCHEMES", "Plant", "SimResult", "constant_input",
           "lag_discretization", "n_steps", "simulate", "simulate_double_integrator",
           "simulation_work", "step_count"]

#: fixed cost of one time step of the vectorized loop, in state updates (measured on 2 cores:
#: about 60 us per step for one trajectory against about 90 ns per trajectory-step for 10,000)
STEP_OVERHEAD = 500
#: bytes per trajectory of the loop's state and temporaries (theta, q, 4 rotor speeds, ~20
#: temporaries of the exact scheme)
BYTES_PER_TRAJECTORY = 400


@dataclass(frozen=True)
class SimResult:
    """Result of :func:`simulate`.

    Attributes
    ----------
    theta, q : arrays
        Pitch angle [rad] and rate [rad/s].
    w : array
        Rotor speeds [eRPM], trailing axis of 4 (motors 1-4).
    moment : array
        Pitching moment ``M_y`` [N m].
    t : array
        Times [s] of the rows (end states: the one end time).

    End states have shape (n,) (``w``: (n, 4)); histories have a leading time axis of
    length ``n_steps + 1`` (``t`` has shape (n_steps + 1,)).
    """

    theta: np.ndarray
    q: np.ndarray
    w: np.ndarray
    moment: np.ndarray
    t: np.ndarray


def step_count(T: float, dt: float) -> float:
    """``T / dt`` rounded, as a float: the step count of a window, without integer overflow.

    Raises
    ------
    InputError
        If ``T`` or ``dt`` is not a finite number > 0 [s], or the window is shorter than a step.
    """
    T = checks.real("T", T, lo=0.0, lo_open=True, unit="s")
    dt = checks.real("dt", dt, lo=0.0, lo_open=True, unit="s")
    k = round(T / dt) if math.isfinite(T / dt) else math.inf
    if k < 1:
        raise InputError(f"T = {T!r} s is shorter than one step dt = {dt!r} s")
    return float(k)


def n_steps(T: float, dt: float) -> int:
    """Number of steps of a window ``T`` [s] at step ``dt`` [s] (``round(T / dt)``, >= 1).

    Raises
    ------
    InputError
        As :func:`step_count`, and for a step count that is not finite (``T / dt`` overflows).
    """
    k = step_count(T, dt)
    if not math.isfinite(k):
        raise InputError(f"T / dt = {T!r} / {dt!r} s overflows: too many steps")
    return int(k)


def simulation_work(n: int, k: float, history: bool = False) -> tuple[float, float]:
    """Size of a :func:`simulate` run: ``(memory [bytes], steps)``.

    Parameters
    ----------
    n : int
        Trajectories.
    k : float
        Time steps (a float, so that huge counts do not overflow).
    history : bool
        Whether the histories are kept (``(k + 1) x n x 6`` floats).

    Returns
    -------
    memory_bytes, steps : float
        Peak memory of the loop's arrays (the inputs not included) and its elementary steps,
        ``k (n + STEP_OVERHEAD)`` state updates.
    """
    mem = float(n) * BYTES_PER_TRAJECTORY + (48.0 * (k + 1) * n if history else 0.0)
    return mem, float(k) * (float(n) + STEP_OVERHEAD)


def simulate(model: PitchModel, inputs: np.ndarray, dt: float, *, scheme: str = DEFAULT_SCHEME,
             history: bool = False, theta0: np.ndarray | float = 0.0,
             q0: np.ndarray | float = 0.0, w0: np.ndarray | None = None,
             coeffs: np.ndarray | None = None, tau: np.ndarray | None = None) -> SimResult:
    """Simulate ``n`` open-loop trajectories from hover trim (or a given state).

    Parameters
    ----------
    model : PitchModel
        The per-motor model (TypeError for anything else: a lumped model or double
        integrator has no rotors).
    inputs : array, shape (n_steps, n) or (n_steps, n, 4)
        Bang signs (+1 up, -1 down, 0 trim) per step (any numeric dtype, int8 saves memory), or
        rotor commands [eRPM] per step.
    dt : float
        Step [s].
    scheme : {"exact", "euler"}, default "exact" (:data:`reach.plant.DEFAULT_SCHEME`)
    history : bool
        Return the full histories instead of the end states.
    theta0, q0 : float or array (n,)
        Initial angle [rad] and rate [rad/s]; default hover (0, 0).
    w0 : array (4,) or (n, 4), optional
        Initial rotor speeds [eRPM]; default hover trim.
    coeffs, tau : arrays (n, 3) and (n, 4), optional
        Per-trajectory moment coefficients ``(M0, M1, M2)`` and rotor lags [s] instead of the
        model's (see :class:`Plant`): each trajectory is then flown with its own parameters.

    Returns
    -------
    SimResult
        ``theta``, ``q`` [rad, rad/s], ``w`` [eRPM] and ``moment`` [N m], end states or histories.

    Examples
    --------
    >>> from sysid import load_model
    >>> m = load_model("neutral", "none")
    >>> r = simulate(m, np.ones((100, 1)), 0.001)
    >>> round(float(np.degrees(r.theta[0])), 1)      # exact: u_hi t^2 / 2 at t = 0.1 s
    117.0
    """
    require_pitch_model(model, "simulate")
    inputs = np.asarray(inputs)
    if inputs.dtype.kind not in "biuf":
        raise InputError(f"inputs have dtype {inputs.dtype}: need numbers")
    if inputs.ndim not in (2, 3) or (inputs.ndim == 3 and inputs.shape[2] != 4):
        raise InputError(f"inputs have shape {inputs.shape}: need (n_steps, n) signs or "
                         "(n_steps, n, 4) rotor commands")
    if inputs.dtype.kind == "f" and not np.all(np.isfinite(inputs)):
        raise InputError("inputs must be finite")
    plant = Plant(model, dt, scheme, coeffs=coeffs, tau=tau)
    k, n = inputs.shape[:2]
    for name, per in (("coeffs", coeffs), ("tau", tau)):
        if per is not None and np.shape(per)[0] != n:
            raise InputError(f"{name} has {np.shape(per)[0]} rows for {n} trajectories")
    warn_if_not_si("simulate", theta=theta0, q=q0)
    try:
        theta = np.broadcast_to(np.asarray(theta0, dtype=float), (n,)).copy()
        q = np.broadcast_to(np.asarray(q0, dtype=float), (n,)).copy()
        w = np.broadcast_to(model.hover if w0 is None else np.asarray(w0, float), (n, 4)).copy()
    except ValueError:
        raise InputError(f"initial states of shapes {np.shape(theta0)}, {np.shape(q0)}, "
                         f"{np.shape(w0)} do not fit {n} trajectories: need scalars or (n,), "
                         "and (4,) or (n, 4) rotor speeds") from None
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(q)) and np.all(np.isfinite(w))):
        raise InputError("initial states must be finite (theta0, q0, w0)")
    if history:
        th_h, q_h = np.empty((k + 1, n)), np.empty((k + 1, n))
        w_h = np.empty((k + 1, n, 4))
        th_h[0], q_h[0], w_h[0] = theta, q, w
    for i in range(k):
        cmd = plant.commands(inputs[i]) if inputs.ndim == 2 else inputs[i].astype(float)
        theta, q, w = plant.step(theta, q, w, cmd)
        if history:
            th_h[i + 1], q_h[i + 1], w_h[i + 1] = theta, q, w
    if history:
        return SimResult(th_h, q_h, w_h, plant.moment(w_h), dt * np.arange(k + 1))
    return SimResult(theta, q, w, plant.moment(w), np.array([k * dt]))


def constant_input(model: PitchModel, sign: int, T: float, dt: float = DEFAULT_DT,
                   scheme: str = DEFAULT_SCHEME) -> SimResult:
    """End state of one trajectory from hover under a constant bang input.

    Parameters
    ----------
    model : PitchModel
    sign : {+1, -1}
        +1 pitch up, -1 pitch down.
    T, dt : float
        Window and step [s].
    scheme : {"exact", "euler"}, default "exact" (:data:`reach.plant.DEFAULT_SCHEME`)

    Returns
    -------
    SimResult
        End state (shape (1,)); ``t`` holds the simulated window ``round(T / dt) dt`` [s].
    """
    if sign not in (1, -1):
        raise InputError(f"sign = {sign!r} is invalid: choose +1 (up) or -1 (down)")
    return simulate(model, np.full((n_steps(T, dt), 1), sign, dtype=np.int8), dt, scheme=scheme)


@renamed_keywords(x1="theta0", x2="q0")
def simulate_double_integrator(model: DoubleIntegrator, signs: np.ndarray, dt: float, *,
                               scheme: str = DEFAULT_SCHEME, theta0: np.ndarray | float = 0.0,
                               q0: np.ndarray | float = 0.0
                               ) -> tuple[np.ndarray, np.ndarray]:
    """End states of ``n`` double-integrator trajectories under bang signs.

    Parameters
    ----------
    model : DoubleIntegrator
        (TypeError for anything else; a pitch model without lag is ``model.lumped()``.)
    signs : array, shape (n_steps, n)
        +1 applies ``u_hi``, -1 ``u_lo``, 0 no input.
    dt : float
        Step [s].
    scheme : {"exact", "euler"}, default "exact" (:data:`reach.plant.DEFAULT_SCHEME`)
        Semi-implicit Euler as the thesis (``x2 += dt u; x1 += dt x2``), or the exact flow.
    theta0, q0 : float or array (n,)
        Initial state ``(x1, x2)`` (default the origin; ``x1=``, ``x2=`` are deprecated).

    Returns
    -------
    x1, x2 : arrays (n,)
    """
    if not isinstance(model, DoubleIntegrator):
        raise TypeError(f"simulate_double_integrator expects a DoubleIntegrator, got "
                        f"{type(model).__name__}")
    check_scheme(scheme)
    signs = np.asarray(signs)
    if signs.ndim != 2:
        raise InputError(f"signs have shape {signs.shape}: need (n_steps, n)")
    k, n = signs.shape
    u = np.array([model.u_lo, 0.0, model.u_hi])[np.sign(signs).astype(np.intp) + 1]
    # both schemes are linear recursions: the end state is a weighted sum of the inputs
    # (no loop over steps); step j's input acts for the remaining (k - j) steps
    remaining = (k - np.arange(k)).astype(float)
    w1 = dt * dt * (remaining if scheme == "euler" else remaining - 0.5)
    x1 = np.asarray(theta0, float) + np.asarray(q0, float) * k * dt + w1 @ u
    x2 = np.asarray(q0, float) + dt * u.sum(axis=0)
    return np.broadcast_to(x1, (n,)).copy(), np.broadcast_to(x2, (n,)).copy()
