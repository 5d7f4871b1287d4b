"""Forward reachable sets of parameter draws: every draw's end states from the same bang-bang
inputs (common random numbers), by one matrix product when only the moment coefficients are
drawn, else simulated draw by draw in chunks (:mod:`reach.probabilistic`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from reach.frs import BYTES_PER_SIGN, FrsSample, end_states, make_signs, sample
from reach.plant import DEFAULT_SCHEME
from reach.simulate import BYTES_PER_TRAJECTORY, DEFAULT_DT, STEP_OVERHEAD, n_steps, step_count
from reach.uncertain import ParameterDraws
from sysid.aliases import renamed_keywords

__all__ = ["UncertainFrs", "sample_uncertain", "uncertain_work"]

#: trajectories simulated at once when every draw is simulated (drawn lags)
CHUNK_TRAJECTORIES = 1 << 15
#: bytes per draw x trajectory of the end states (theta, q, a) and their hull coordinates
BYTES_PER_END_STATE = 48
#: elementary steps per end state of a hull and per node of a containment test (measured:
#: about 1 us per end state of a 1000-point hull and 2 ns per node test, against 90 ns per
#: state update)
HULL_COST, CONTAINS_COST = 10, 0.05


@dataclass(frozen=True)
class UncertainFrs:
    """End states of every draw's Monte Carlo FRS.

    Attributes
    ----------
    draws : ParameterDraws
    theta, q, a : arrays (n_draws, n_traj)
        End angle [rad], rate [rad/s] and angular acceleration [rad/s^2] of draw ``i``'s
        trajectory ``j`` (trajectory ``j`` has the same inputs in every draw).
    nominal : FrsSample
        The nominal model's sample with the same inputs.
    params : dict
        Run parameters (as :attr:`reach.frs.FrsSample.params`, with the draws' summary).
    """

    draws: ParameterDraws
    theta: np.ndarray
    q: np.ndarray
    a: np.ndarray
    nominal: FrsSample
    params: dict

    def points(self, i: int) -> np.ndarray:
        """End states (n_traj, 2) in (theta, q) of draw ``i``."""
        return np.column_stack([self.theta[i], self.q[i]])


def _steps_of_draws(n_draws: int, n_traj: int, k: float, lags_drawn: bool) -> float:
    if lags_drawn:
        chunks = np.ceil(float(n_draws) * n_traj / CHUNK_TRAJECTORIES)
        return k * (float(n_draws) * n_traj + chunks * STEP_OVERHEAD)
    return k * (3.0 * n_traj + STEP_OVERHEAD) + 3.0 * n_draws * n_traj


def uncertain_work(n_draws: int, n_traj: int, T: float, dt: float, nodes: float = 0.0, *,
                   lags_drawn: bool = False) -> tuple[float, float]:
    """Size of :func:`sample_uncertain`, the hulls and a membership map of ``nodes`` nodes.

    Returns
    -------
    memory_bytes, steps : float
        Peak memory (end states and hull coordinates of every draw, the simulated chunk, the
        membership array of bools) and elementary steps (state updates; a hull point counts
        :data:`HULL_COST`, a node test :data:`CONTAINS_COST`); floats, so huge sizes do not
        overflow.
    """
    k = step_count(T, dt)
    sim_n = min(float(n_draws) * n_traj, CHUNK_TRAJECTORIES) if lags_drawn else 3.0 * n_traj
    mem = (float(n_draws) * n_traj * BYTES_PER_END_STATE
           + sim_n * (k * BYTES_PER_SIGN + BYTES_PER_TRAJECTORY) + float(n_draws) * nodes)
    steps = (_steps_of_draws(n_draws, n_traj, k, lags_drawn)
             + float(n_draws) * (n_traj * HULL_COST + nodes * CONTAINS_COST))
    return mem, steps


@renamed_keywords(T="T_forward")
def sample_uncertain(draws: ParameterDraws, T_forward: float, n_traj: int = 1000, *,
                     sampler: str = "switch", dt: float = DEFAULT_DT, scheme: str = DEFAULT_SCHEME,
                     seed: int = 0, p_c: float = 0.1, n_switch: float = 100.0,
                     switches: int = 1, progress: Callable = lambda it: it) -> UncertainFrs:
    """Every draw's Monte Carlo FRS end states from hover, with the same inputs.

    Parameters
    ----------
    draws : ParameterDraws
    T_forward, dt : float
        Window and step [s].
    n_traj : int
        Trajectories per draw (>= 3).
    sampler, scheme, seed, p_c, n_switch, switches
        As :func:`reach.frs.sample` (the inputs are the ones it draws with ``seed``, so the
        nominal sample is ``sample(model, T_forward, n_traj, seed=seed, ...)``).
    progress : callable
        Wraps the iterator over chunks of draws (a progress bar; drawn lags only).

    Returns
    -------
    UncertainFrs

    Examples
    --------
    >>> from sysid import load_model
    >>> from reach.uncertain import draw_parameters
    >>> u = sample_uncertain(draw_parameters(load_model("neutral"), 20), 0.1, 200)
    >>> u.theta.shape
    (20, 200)
    """
    model = draws.model
    settings = dict(sampler=sampler, dt=dt, scheme=scheme, seed=seed, p_c=p_c,
                    n_switch=n_switch, switches=switches)
    nominal = sample(model, T_forward, n_traj, **settings)          # validates every setting
    signs = make_signs(sampler, n_traj, n_steps(T_forward, dt), np.random.default_rng(seed),
                       p_c=p_c, n_switch=n_switch, switches=switches)
    if draws.tau is None:
        # end states are linear in (M0, M1, M2): simulate the unit coefficient vectors
        unit = np.repeat(np.eye(3), n_traj, axis=0)
        th, q, a, _ = end_states(model, np.tile(signs, (1, 3)), dt, scheme, coeffs=unit)
        theta, rate, acc = (draws.coeffs @ v.reshape(3, n_traj) for v in (th, q, a))
    else:
        per = max(1, CHUNK_TRAJECTORIES // n_traj)
        theta, rate, acc = (np.empty((draws.n, n_traj)) for _ in range(3))
        for i0 in progress(range(0, draws.n, per)):
            i1 = min(draws.n, i0 + per)
            th, q, a, _ = end_states(model, np.tile(signs, (1, i1 - i0)), dt, scheme,
                                     coeffs=np.repeat(draws.coeffs[i0:i1], n_traj, axis=0),
                                     tau=np.repeat(draws.tau[i0:i1], n_traj, axis=0))
            theta[i0:i1], rate[i0:i1], acc[i0:i1] = (v.reshape(i1 - i0, n_traj)
                                                     for v in (th, q, a))
    return UncertainFrs(draws, theta, rate, acc, nominal,
                        nominal.params | {"draws": draws.summary()})
