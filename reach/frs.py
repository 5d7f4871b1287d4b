"""Forward reachable sets by Monte Carlo (science §2).

Samplers produce bang-bang sign sequences, shape (n_steps, n_traj):

``thesis``
    The thesis sampler as science §2 reads it: stride ``s = round(100 / N_switch)`` steps,
    occasions at steps 0, s, 2s, ... (``N`` occasions); the first input is +-1 with equal
    probability and at every later occasion the input flips with probability ``p_s``, where
    ``p_c = (1 - p_s)^N``.
``switch`` (default)
    Pontryagin's boundary structure: bang-bang with one switch (optionally two) at a switch
    step drawn uniformly (stratified over the window, so the boundary is covered evenly), half
    of the trajectories starting with each sign. Trajectories 0 and 1 are the constant
    pitch-up and pitch-down inputs (the set's corners).

End states are (theta, q) at ``T``; the set is their hull or alpha shape (:mod:`reach.geometry`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reach.geometry import THESIS_ALPHA, boundary, metrics
from reach.plant import DEFAULT_SCHEME
from reach.simulate import (
    BYTES_PER_TRAJECTORY,
    DEFAULT_DT,
    STEP_OVERHEAD,
    n_steps,
    simulate,
    simulate_double_integrator,
    step_count,
)
from sysid import checks
from sysid.aliases import renamed_keywords
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, PitchModel

__all__ = ["DEFAULT_N_TRAJ", "FrsSample", "SAMPLERS", "SWITCHES", "check_thesis_settings",
           "end_states", "estimate", "make_signs", "sample", "sample_work", "switch_signs",
           "thesis_signs"]

SAMPLERS: tuple[str, ...] = ("switch", "thesis")
#: trajectories per FRS by default (the thesis')
DEFAULT_N_TRAJ = 1000
#: switches per trajectory of the switch sampler
SWITCHES: tuple[int, ...] = (1, 2)
#: bytes per trajectory-step of a sign array with its temporaries, at most: signs are int8; the
#: thesis sampler draws a float64 per trajectory and occasion; the double integrator's end
#: states index a float64 input per step
BYTES_PER_SIGN = 24


def check_thesis_settings(p_c: float, n_switch: float) -> None:
    """Raise InputError unless ``p_c`` is in (0, 1] and ``n_switch`` in (0, 100] [%]."""
    if not 0 < p_c <= 1:
        raise InputError(f"p_c = {p_c!r} is invalid: must be in (0, 1]")
    if not 0 < n_switch <= 100:
        raise InputError(f"n_switch = {n_switch!r} is invalid: must be in (0, 100] percent")


def _check_model(model, where: str) -> None:
    if not isinstance(model, (PitchModel, DoubleIntegrator)):
        raise TypeError(f"{where} expects a PitchModel or a DoubleIntegrator, got "
                        f"{type(model).__name__} (the FRS is sampled on the per-motor model)")


def sample_work(n_traj: int, T: float, dt: float, realizations: int = 1) -> tuple[float, float]:
    """Size of :func:`sample` runs: ``(memory [bytes], steps)``, without running them.

    Parameters
    ----------
    n_traj : int
        Trajectories per set.
    T, dt : float
        Window and step [s].
    realizations : int
        Independent sets run one after the other (memory of one, steps of all).

    Returns
    -------
    memory_bytes, steps : float
        Peak memory of one set's sign array and loop, and the trajectory-steps of all sets
        (with the loop's fixed cost per step); floats, so huge sizes do not overflow.
    """
    k = step_count(T, dt)
    mem = float(n_traj) * (k * BYTES_PER_SIGN + BYTES_PER_TRAJECTORY)
    return mem, float(realizations) * k * (float(n_traj) + STEP_OVERHEAD)


def thesis_signs(n_traj: int, k: int, p_c: float, n_switch: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Thesis sampler signs, shape (k, n_traj), int8 in {-1, +1}.

    Parameters
    ----------
    n_traj : int
    k : int
        Steps in the window.
    p_c : float
        Probability in (0, 1] that a trajectory never flips.
    n_switch : float
        Sampling percentage in (0, 100]: stride ``round(100 / n_switch)`` steps.
    rng : numpy Generator
    """
    check_thesis_settings(p_c, n_switch)
    stride = max(1, int(round(100.0 / n_switch)))
    occasions = np.arange(0, k, stride)
    p_s = 1.0 - p_c ** (1.0 / occasions.size)
    first = rng.choice(np.array([-1, 1], dtype=np.int8), size=n_traj)
    flips = rng.random((occasions.size, n_traj)) < p_s
    flips[0] = False
    parity = np.logical_xor.accumulate(flips, axis=0)
    at_occasion = np.where(parity, -first, first).astype(np.int8)
    # each occasion's signs hold until the next occasion (the last: to step k)
    return np.repeat(at_occasion, np.diff(occasions, append=k), axis=0)


def switch_signs(n_traj: int, k: int, rng: np.random.Generator, switches: int = 1
                 ) -> np.ndarray:
    """Boundary sampler signs, shape (k, n_traj), int8; columns 0 and 1 are constant up and down.

    Switch steps are stratified-uniform over ``0..k`` (a switch at step ``k`` means none).

    Parameters
    ----------
    n_traj : int
        Trajectories (>= 3).
    k : int
        Steps in the window.
    rng : numpy Generator
    switches : {1, 2}
        Switches per trajectory (with two, the sign is flipped between two uniform times).
    """
    if switches not in SWITCHES:
        raise InputError(f"switches = {switches!r} is invalid: choose 1 or 2")
    checks.integer("n_traj", n_traj, lo=3)
    m = n_traj - 2
    start = np.where(np.arange(m) % 2 == 0, 1, -1).astype(np.int8)
    # stratified: trajectory j of each sign gets a switch time in its own slice of [0, 1)
    rank = np.arange(m) // 2
    per_sign = np.array([np.sum(start > 0), np.sum(start < 0)])
    strata = np.where(start > 0, per_sign[0], per_sign[1])
    frac = (rank + rng.random(m)) / strata
    steps = np.arange(k)[:, None]
    if switches == 1:
        sw = np.floor(frac * (k + 1)).astype(int)
        sign = np.where(steps < sw[None, :], start, -start)
    else:
        second = rng.random(m)
        t_a, t_b = np.minimum(frac, second), np.maximum(frac, second)
        sa, sb = np.floor(t_a * (k + 1)).astype(int), np.floor(t_b * (k + 1)).astype(int)
        inside = (steps >= sa[None, :]) & (steps < sb[None, :])
        sign = np.where(inside, -start, start)
    const = np.column_stack([np.ones(k, np.int8), -np.ones(k, np.int8)])
    return np.hstack([const, sign.astype(np.int8, copy=False)])


@dataclass(frozen=True)
class FrsSample:
    """End states of a Monte Carlo FRS run.

    Attributes
    ----------
    theta, q : (n,) end angle [rad] and rate [rad/s] (``x1, x2`` for a double integrator)
    a : (n,) end angular acceleration [rad/s^2] (the input for a double integrator)
    w : (n, 4) end rotor speeds [eRPM] (None for a double integrator)
    params : run parameters (model, T, dt, sampler, seed, ...)
    """

    theta: np.ndarray
    q: np.ndarray
    a: np.ndarray
    w: np.ndarray | None = None
    params: dict = field(default_factory=dict)

    @property
    def points(self) -> np.ndarray:
        """End states (n, 2) in (theta, q)."""
        return np.column_stack([self.theta, self.q])


def make_signs(sampler: str, n_traj: int, k: int, rng: np.random.Generator, *,
               p_c: float = 0.1, n_switch: float = 100.0, switches: int = 1) -> np.ndarray:
    """Signs (k, n_traj), int8, of the named sampler (:data:`SAMPLERS`; settings as
    :func:`thesis_signs` and :func:`switch_signs`)."""
    checks.integer("n_traj", n_traj, lo=3)
    if sampler == "thesis":
        return thesis_signs(n_traj, k, p_c, n_switch, rng)
    if sampler == "switch":
        return switch_signs(n_traj, k, rng, switches)
    raise InputError(f"sampler = {sampler!r} is invalid: choose one of {', '.join(SAMPLERS)}")


def end_states(model: PitchModel | DoubleIntegrator, signs: np.ndarray, dt: float,
               scheme: str = DEFAULT_SCHEME, *, theta0: float = 0.0, q0: float = 0.0,
               w0: np.ndarray | None = None, coeffs: np.ndarray | None = None,
               tau: np.ndarray | None = None):
    """End states of bang-bang runs from hover (or from a given initial state).

    Parameters
    ----------
    model : PitchModel or DoubleIntegrator
    signs : array (k, n)
        Bang signs per step.
    dt : float
        Step [s].
    scheme : {"exact", "euler"}, default "exact" (:data:`reach.plant.DEFAULT_SCHEME`)
    theta0, q0 : float
        Initial angle [rad] and rate [rad/s] of every run (default hover: 0, 0; ``x1, x2`` of a
        double integrator).
    w0 : array (4,), optional
        Initial rotor speeds [eRPM] (default hover trim; a double integrator has none).
    coeffs, tau : arrays (n, 3) and (n, 4), optional
        Per-run moment coefficients ``(M0, M1, M2)`` and rotor lags [s] of a pitch model
        (parameter draws; see :func:`reach.simulate.simulate`).

    Returns
    -------
    theta, q, a : arrays (n,)
        Angle [rad], rate [rad/s], angular acceleration [rad/s^2] (``x1, x2, u`` for a
        double integrator).
    w : array (n, 4) or None
        Rotor speeds [eRPM]; None for a double integrator.
    """
    _check_model(model, "end_states")
    if isinstance(model, DoubleIntegrator):
        if w0 is not None or coeffs is not None or tau is not None:
            raise InputError("a double integrator has no rotors: w0, coeffs and tau must be "
                             "None")
        x1, x2 = simulate_double_integrator(model, signs, dt, scheme=scheme, theta0=theta0, q0=q0)
        last = signs[-1]
        return x1, x2, np.where(last > 0, model.u_hi, np.where(last < 0, model.u_lo, 0.0)), None
    r = simulate(model, signs, dt, scheme=scheme, theta0=theta0, q0=q0, w0=w0, coeffs=coeffs,
                 tau=tau)
    return r.theta, r.q, r.moment / model.inertia, r.w


@renamed_keywords(T="T_forward")
def sample(model: PitchModel | DoubleIntegrator, T_forward: float,
           n_traj: int = DEFAULT_N_TRAJ, *,
           sampler: str = "switch", dt: float = DEFAULT_DT, scheme: str = DEFAULT_SCHEME,
           seed: int = 0, p_c: float = 0.1, n_switch: float = 100.0, switches: int = 1,
           theta0: float = 0.0, q0: float = 0.0, w0: np.ndarray | None = None) -> FrsSample:
    """Monte Carlo end states of the FRS from hover (or from a given initial state).

    Parameters
    ----------
    model : PitchModel or DoubleIntegrator
        TypeError for anything else (a LumpedModel has no rotors to sample).
    T_forward : float
        Window [s] (``T=`` is its deprecated name).
    n_traj : int
        Trajectories (>= 3).
    sampler : {"switch", "thesis"}
    dt : float
        Step [s].
    scheme : {"exact", "euler"}, default "exact" (:data:`reach.plant.DEFAULT_SCHEME`)
    seed : int
        Seed (>= 0) of the numpy Generator.
    p_c, n_switch : float
        Thesis sampler settings (science §2).
    switches : {1, 2}
        Switch sampler: switches per trajectory.
    theta0, q0 : float
        Initial angle [rad] and rate [rad/s] (default hover: 0, 0).
    w0 : array (4,), optional
        Initial rotor speeds [eRPM] (default hover trim). A non-default initial state is
        recorded in ``params["initial_state"]``.

    Examples
    --------
    >>> from sysid import load_model
    >>> s = sample(load_model("neutral", "none"), 0.1, 200)
    >>> s.points.shape
    (200, 2)
    """
    _check_model(model, "sample")
    checks.integer("seed", seed, lo=0)
    k = n_steps(T_forward, dt)
    rng = np.random.default_rng(seed)
    signs = make_signs(sampler, n_traj, k, rng, p_c=p_c, n_switch=n_switch, switches=switches)
    theta, q, a, w = end_states(model, signs, dt, scheme, theta0=theta0, q0=q0, w0=w0)
    name = getattr(model, "name", "double-integrator")
    params = {"model": name, "actuator": getattr(model, "actuator", "none"), "T_s": k * dt,
              "dt_s": dt, "n_traj": n_traj, "sampler": sampler, "scheme": scheme, "seed": seed}
    if sampler == "thesis":
        params.update(p_c=p_c, n_switch_pct=n_switch)
    else:
        params.update(switches=switches)
    if theta0 != 0.0 or q0 != 0.0 or w0 is not None:
        params["initial_state"] = {"theta0_rad": float(theta0), "q0_rad_s": float(q0),
                                   "w0_eRPM": None if w0 is None else
                                   np.asarray(w0, float).tolist()}
    return FrsSample(theta, q, a, w, params)


def estimate(s: FrsSample, method: str = "hull", alpha: float = THESIS_ALPHA):
    """Boundary region and :class:`~reach.geometry.SetMetrics` of a sample.

    Parameters
    ----------
    s : FrsSample
    method : {"hull", "alpha"}
    alpha : float
        Alpha-shape parameter (see :func:`reach.geometry.boundary`).

    Returns
    -------
    region : shapely Polygon or MultiPolygon
    metrics : SetMetrics
        Extremes from the end states; ``n_parts`` and ``n_outside`` say whether the region
        is one piece that holds every end state (an alpha shape may split the set or leave
        end states out: its area is then not the set's).
    """
    region = boundary(s.points, method, alpha)
    return region, metrics(region, s.points)
