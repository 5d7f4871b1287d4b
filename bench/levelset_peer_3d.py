"""3-D peer race (``python -m bench.levelset_peer --lumped``): the BRS of the lumped lag model
by ``reach.levelset`` (both solvers) and by hj_reachability, on the same problem.

The problem is :mod:`verification.levelset_lumped`'s BRS of neutral with the default lags:
the scaled ``(theta, q, a)`` grid of ``N^3`` nodes on ``[-1, 1]^3`` (each axis over its
half-width), the scaled linear dynamics ``z' = D^-1 A D z + D^-1 B u`` with ``u`` in the input
bounds, the target ``{t* <= eps}`` (the convex hull of the extremal states at ``eps``, the same
level function on the same nodes for every solver) and the horizon ``T - eps``. Every solver's
set ``{V <= 0}`` is compared on every node with the exact ``{t* <= T}`` of the exact solver
(:func:`ocp.lumped.min_time`): missed plus extra nodes as a share of the exact set's.

hj_reachability runs with its ``very_high`` accuracy (WENO5, TVD-RK3), local Lax-Friedrichs
dissipation and the backward reachable tube, in float64; its ``jit`` is compiled before the
clock starts. Ours: the time-dependent solver with its defaults (the same numerics, compiled
kernels loaded by a tiny solve first) and the minimum-time solver (``MinTimeSettings(margin =
1)``, as the verification uses). Each solve runs in a fresh process.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

GRIDS = (41, 61, 81)
#: the set time [s] (the verification's longest)
T = 0.1
METHODS = ("hj_reachability", "time-dependent", "min-time")


def _problem():
    from sysid.models import load_model
    from verification.levelset_lumped import lumped_model, problems

    return problems(lumped_model(load_model("neutral", "default")), (T,))["brs"]


def exact_inside(n: int) -> np.ndarray:
    """The exact ``{t* <= T}`` on the ``n^3`` nodes (bool, axis order theta, q, a)."""
    from ocp.lumped import min_time

    p = _problem()
    grid = p.grid(n)
    x = p.dynamics().to_state(np.meshgrid(*grid.axes, indexing="ij"))
    return min_time(p.model, *x, wraps=0).time <= T


def ours(method: str, n: int) -> tuple[np.ndarray, float]:
    """Values at the horizon and wall time [s] of one of our solvers."""
    from reach.levelset import MinTimeSettings, solve, solve_min_time

    p = _problem()
    dyn, seed, horizon = p.dynamics(), p.seed(), T - p.eps
    small = p.grid(11)
    solve(small, dyn, seed, 0.002, mode="brs", tube=True)           # load the kernels
    solve_min_time(small, dyn, seed, 0.002, mode="brs")
    grid = p.grid(n)
    t0 = time.perf_counter()
    if method == "time-dependent":
        values = solve(grid, dyn, seed, horizon, mode="brs", tube=True).values
    else:
        values = solve_min_time(grid, dyn, seed, horizon, mode="brs",
                                settings=MinTimeSettings(margin=1.0)).value(horizon)
    return np.asarray(values), time.perf_counter() - t0


def peer(n: int) -> tuple[np.ndarray, float]:
    """hj_reachability on the same grid, dynamics, target and horizon."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import hj_reachability as hj
    import jax.numpy as jnp

    p = _problem()
    m = p.model
    half = np.asarray(p.half)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0 / m.tau]])
    M = jnp.asarray(A * half[None, :] / half[:, None])                  # D^-1 A D
    b = jnp.asarray(np.array([0.0, 0.0, 1.0 / m.tau]) / half)[:, None]  # D^-1 B

    class ScaledLumped(hj.ControlAndDisturbanceAffineDynamics):
        def __init__(self):
            super().__init__("min", "max", hj.sets.Box(jnp.array([m.u_lo]), jnp.array([m.u_hi])),
                             hj.sets.Box(jnp.array([0.0]), jnp.array([0.0])))

        def open_loop_dynamics(self, state, time):
            return M @ state

        def control_jacobian(self, state, time):
            return b

        def disturbance_jacobian(self, state, time):
            return jnp.zeros((3, 1))

    grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(
        hj.sets.Box(jnp.array([-1.0] * 3), jnp.array([1.0] * 3)), (n, n, n))
    ours_grid = p.grid(n)
    for k in range(3):                 # the same nodes as ours, or the race is not fair
        assert np.allclose(np.asarray(grid.coordinate_vectors[k]), ours_grid.axes[k])
    values = jnp.asarray(p.seed().on_grid(ours_grid))
    settings = hj.SolverSettings.with_accuracy(
        "very_high", artificial_dissipation_scheme=hj.artificial_dissipation.local_lax_friedrichs,
        hamiltonian_postprocessor=hj.solver.backwards_reachable_tube)
    horizon = T - p.eps
    dyn = ScaledLumped()
    step = hj.step.lower(settings, dyn, grid, 0.0, values, -horizon,
                         progress_bar=False).compile()
    t0 = time.perf_counter()
    out = np.asarray(step(settings, grid, 0.0, values, -horizon))
    return out, time.perf_counter() - t0


def misclassified(values: np.ndarray, inside: np.ndarray) -> float:
    """Missed plus extra nodes of ``{values <= 0}`` [% of the exact set's nodes]."""
    est = values <= 0
    return 100.0 * float(np.sum(est != inside)) / float(inside.sum())


def one(method: str, n: int, path: str) -> None:
    """One solve in this process, saved to ``path`` (npz: values, wall)."""
    values, wall = peer(n) if method == "hj_reachability" else ours(method, n)
    np.savez(path, values=values, wall=wall)


def isolated(method: str, n: int) -> tuple[np.ndarray, float]:
    """:func:`one` in a fresh process: values and wall time [s]."""
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "out.npz")
        subprocess.run([sys.executable, "-m", "bench.levelset_peer", "--one-lumped", method,
                        str(n), path], check=True)
        with np.load(path) as z:
            return z["values"], float(z["wall"])


def race(grids=GRIDS, load=lambda: "") -> list[str]:
    """The table rows (Markdown) for each N, printed as they finish."""
    rows = []
    for n in grids:
        inside = exact_inside(n)
        res = {m: isolated(m, n) for m in METHODS}
        t_hj = res["hj_reachability"][1]
        cells = [f"{misclassified(v, inside):.2f} % in {w:.1f} s" for v, w in res.values()]
        ratios = [f"{res[m][1] / t_hj:.3f}" for m in METHODS[1:]]
        rows.append(f"| {n} | {int(inside.sum())} | " + " | ".join(cells) + " | "
                    + " | ".join(ratios) + " |")
        print(rows[-1], f"(load {load()})", flush=True)
    return rows


HEADER = ("| N | exact nodes | hj_reachability | sfe time-dependent | sfe min-time | "
          "time ratio time-dependent / hj | min-time / hj |\n|---|---|---|---|---|---|---|")
