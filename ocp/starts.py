"""Start strategies of the shooting solve: the analytic warm start, the naive start and its
feasibility phase.

* analytic: the exact arcs (:func:`ocp.lumped.min_time`, target ``theta = 0``) sampled onto the
  grid of the exact time: interval means of the control, exact states at the nodes. For the
  per-motor model the lumped arcs of the same ``(theta, q, a = M(w) / I_yy)`` become bang rotor
  commands and the states are the per-motor rollout (``t_f`` guess: the lumped time).
* naive: ``t_f = naive_tf``, states linear from ``x0`` to the target, controls at trim / 0; then
  (unless direct) a feasibility phase with ``t_f`` fixed before the free-time solve.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from ocp.lumped import arc_flow, min_time
from ocp.per_motor import bang_rotor_commands
from ocp.settings import CONVERGED
from sysid.models import as_lumped


class ShootingProblem(Protocol):
    """What a start reads of a shooting problem (:class:`ocp.shooting.ShootingProblem` is one):
    the model and its formulation, the grid, the NLP, the time limits, and two calls."""

    model: Any
    form: Any
    N: int
    grid: str
    nlp: Any
    t_max: float
    naive_tf: float

    def rollout(self, x0: np.ndarray, U: np.ndarray, tf: float) -> np.ndarray: ...

    def run(self, warm: bool, z0: np.ndarray, x0: np.ndarray, bounds): ...

__all__ = ["analytic_guess", "feasibility_phase", "naive_guess"]

#: (t_f [s], X (N + 1, nx), U (N, nu)[, interval fractions (N,) of t_f])
Guess = tuple


def interval_means(arc_u: np.ndarray, arc_t: np.ndarray, t_nodes: np.ndarray) -> np.ndarray:
    """Interval means (N,) of the piecewise-constant arcs on the grid ``t_nodes`` (N + 1,) [s]."""
    starts = np.concatenate([[0.0], np.cumsum(arc_t)[:-1]])
    dur = np.clip(t_nodes[:, None] - starts[None, :], 0.0, arc_t[None, :])   # (N+1, 3)
    return np.diff(dur @ arc_u) / np.diff(t_nodes)


def analytic_guess(prob: ShootingProblem, x0: np.ndarray) -> Guess | None:
    """Initial guess ``(t_f [s], X (N + 1, nx), U (N, nu), fractions (N,))`` from the exact
    solution, or None when the exact solver gives no positive time (``x0`` targets
    ``theta = 0``). On the free grid (lumped and no-lag) the nodes sit on the exact switches
    (:func:`aligned_nodes`)."""
    f, N = prob.form, prob.N
    lm = as_lumped(prob.model)
    if f.per_motor:
        m = prob.model
        a0 = float(m.moment(x0[2:])) / m.inertia if f.name == "per-motor" else 0.0
    else:
        a0 = float(x0[2]) if f.nx == 3 else 0.0
    sol = min_time(lm, x0[0], x0[1], a0, wraps=0)
    T = float(sol.time[0])
    if not (math.isfinite(T) and T > 0):
        return None
    arc_u, arc_t = sol.arc_u[0], sol.arc_t[0]
    free = prob.grid == "free" and not f.per_motor
    t_nodes = aligned_nodes(arc_t, N) if free else np.linspace(0.0, T, N + 1)
    u_mean = interval_means(arc_u, arc_t, t_nodes)
    if f.per_motor:
        U = bang_rotor_commands(prob.model, (u_mean - lm.u_lo) / (lm.u_hi - lm.u_lo))
        return T, prob.rollout(x0, U, T), U
    th, q, a, _ = arc_flow(lm, x0[0], x0[1], a0, arc_u, arc_t, t_nodes)
    X = np.column_stack([th, q, a][:f.nx])
    return T, X, u_mean[:, None], np.diff(t_nodes) / T


def aligned_nodes(arc_t: np.ndarray, N: int) -> np.ndarray:
    """Grid times (N + 1,) [s] with a node at every arc end: each arc of positive length gets
    intervals in proportion to its duration (at least one), uniform within the arc."""
    arc_t = np.asarray(arc_t, float)
    pos = np.nonzero(arc_t > 1e-12 * arc_t.sum())[0]
    counts = np.zeros(arc_t.size, int)
    counts[pos] = np.maximum(1, np.floor(N * arc_t[pos] / arc_t.sum())).astype(int)
    counts[pos[np.argmax(arc_t[pos])]] += N - counts.sum()    # the remainder to the longest
    starts = np.concatenate([[0.0], np.cumsum(arc_t)])
    pieces = [starts[i] + arc_t[i] * np.arange(counts[i]) / counts[i]
              for i in range(arc_t.size) if counts[i] > 0]
    return np.concatenate(pieces + [[starts[-1]]])


def naive_guess(prob: ShootingProblem, x0: np.ndarray) -> Guess:
    """``t_f = naive_tf``, states linear from ``x0`` to the target, controls at trim / 0."""
    f, N = prob.form, prob.N
    s = np.linspace(0.0, 1.0, N + 1)[:, None]
    X = (1 - s) * x0[None, :] + s * f.target[None, :]
    U = np.tile(prob.model.hover, (N, 1)) if f.per_motor else np.zeros((N, f.nu))
    return prob.naive_tf, X, U


def feasibility_phase(prob: ShootingProblem, x0: np.ndarray, guess: Guess, bounds,
                      attempts: int = 4) -> tuple[Guess | None, int, float]:
    """Naive start, phase 1: find a feasible trajectory with ``t_f`` fixed.

    ``t_f`` is fixed at the naive guess (doubled after each failure, ``attempts`` tries);
    with ``t_f`` fixed the lumped and no-lag problems are linear feasibility problems.
    Returns the feasible guess (or None), the iterations and the solver time [s].
    """
    lbz, ubz, lbg, ubg = bounds
    tf, X, U = guess
    iters, spent = 0, 0.0
    for _ in range(attempts):
        lb, ub = lbz.copy(), ubz.copy()
        lb[0] = ub[0] = min(tf, prob.t_max) / prob.form.t_char
        z0 = np.clip(prob.nlp.pack(tf, X, U), lb, ub)
        z, _, stats, s = prob.run(False, z0, x0, (lb, ub, lbg, ubg))
        iters += int(stats.get("iter_count", 0))
        spent += s
        if stats.get("return_status") in CONVERGED:
            return prob.nlp.unpack(z, x0) + (prob.nlp.fractions(z),), iters, spent
        tf *= 2.0
        if tf > prob.t_max:
            break
    return None, iters, spent
