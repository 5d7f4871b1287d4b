"""One solve of a shooting problem towards one target attitude: the start (analytic, naive with
a feasibility phase, or given), the solver call, and its :class:`~ocp.ocp_solution.OcpSolution`."""

from __future__ import annotations

import math

import numpy as np

from ocp.ocp_solution import OcpSolution
from ocp.settings import CONVERGED
from ocp.starts import ShootingProblem, analytic_guess, feasibility_phase, naive_guess
from ocp.switches import bang_arcs

__all__ = ["solve_target"]


def solve_target(prob: ShootingProblem, x0, warm, guess, terminal, box, direct, k,
                 used: str = "given") -> OcpSolution:
    """Solve ``prob`` from ``x0`` (already shifted) to ``theta = 0``; report towards ``2 pi k``.

    ``prob`` is a :class:`ocp.shooting.ShootingProblem`; the other arguments are those of its
    ``solve``.
    """
    phase_iters, phase_s = 0, 0.0
    bounds = prob.nlp.bounds(terminal, box, prob.t_max, prob.rotor_terminal)
    if guess is None:
        guess = analytic_guess(prob, x0) if warm == "analytic" else None
        used = "analytic" if guess is not None else "naive"
        if guess is None:
            guess = naive_guess(prob, x0)
            used = "naive-direct"
            if not direct:
                found, phase_iters, phase_s = feasibility_phase(prob, x0, guess, bounds)
                if found is not None:
                    guess, used = found, "naive"
    lbz, ubz, _, _ = bounds
    tf0, X0, U0 = guess[:3]
    frac0 = guess[3] if len(guess) > 3 else None
    z0 = np.clip(prob.nlp.pack(float(tf0), np.asarray(X0, float), np.asarray(U0, float),
                               frac0), lbz, ubz)
    z, g, stats, solve_s = prob.run(used not in ("naive", "naive-direct"), z0, x0, bounds)
    return _solution(prob, x0, z, g, bounds, stats, k, terminal, used, solve_s + phase_s,
                     phase_iters)


def _solution(prob: ShootingProblem, x0, z, g, bounds, stats: dict, k: int, terminal: str,
              used: str, solve_s: float, phase_iters: int) -> OcpSolution:
    """The :class:`OcpSolution` of the solver's result ``z`` (constraints ``g``)."""
    f = prob.form
    lbz, ubz, lbg, ubg = bounds
    viol = float(max(np.max(np.maximum(lbg - g, 0.0), initial=0.0),
                     np.max(np.maximum(g - ubg, 0.0), initial=0.0),
                     np.max(np.maximum(lbz - z, 0.0), initial=0.0),
                     np.max(np.maximum(z - ubz, 0.0), initial=0.0)))
    status = str(stats.get("return_status", "unknown"))
    ok = bool(stats.get("success", False)) and status in CONVERGED and \
        viol <= prob.settings.constr_check and math.isfinite(float(z[0]))
    tf, X, U = prob.nlp.unpack(z, x0)
    h = tf * prob.nlp.fractions(z)
    U = np.clip(U, f.u_lo, f.u_hi)      # IPOPT relaxes bounds by ~1e-8 (scaled)
    X[:, 0] += 2 * np.pi * k
    sig = f.bang_signal(U)
    rng = f.bang_hi - f.bang_lo
    at_bound = float(np.mean((sig - f.bang_lo <= 1e-3 * rng) | (f.bang_hi - sig <= 1e-3 * rng)))
    # no arcs to report for a failed solve or a state already at the target (t_f ~ 0)
    arcs = bang_arcs(sig, h, f.bang_lo, f.bang_hi) if ok and tf > 1e-9 else ()
    return OcpSolution(
        time=tf if ok else math.nan, t_f=tf, success=ok, status=status,
        iterations=int(stats.get("iter_count", -1)) + phase_iters,
        solve_s=solve_s, arcs=arcs,
        t=np.concatenate([[0.0], np.cumsum(h)]), x=X, u=U, at_bound_fraction=at_bound,
        constraint_violation=viol, warm=used, formulation=f.name, terminal=terminal,
        target_theta=2 * np.pi * k, method=prob.method, state_names=f.state_names,
        interval_flow=prob.interval_flow)
