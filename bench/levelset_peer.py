"""Peer benchmark: ``reach.levelset.solve`` against hj_reachability on the same problem.

Both solve the BRS tube of the disk ``|x| <= 0.01`` for the double integrator
``x1' = x2, x2' = u``, ``|u| <= 1``, on the same ``N x N`` grid of ``[-3, 3]^2`` with the same
numerics: WENO5, TVD-RK3, local Lax-Friedrichs dissipation, CFL 0.75, float64, the whole grid,
linear extrapolation away from zero at the boundary (hj_reachability's default, and ours).
Both zero levels are compared with the same exact set
(:func:`verification.references.disk_reachable_set`, clipped to the domain) by
:func:`reach.geometry.compare_sets`. Times exclude compilation: JAX's ``jit`` of
``hj_reachability.step`` is lowered and compiled before the clock starts, and numba's kernels
are loaded by a tiny solve first.

Install the peer with ``pip install '.[peers]'`` (hj_reachability and ``jax[cpu]``). Run
sequentially on a quiet machine: ``python -m bench.levelset_peer`` (all six cases; ``--cases
401:1 801:2.5`` for a subset). It prints the load average before and after, and a Markdown
table with the area errors, the times and the ratios ours / peer: of ``solve`` in a process,
and of the ``sfe levelset`` command as a user runs it (a fresh interpreter: imports, kernels
loaded from numba's cache, the comparison with the exact set, the JSON), against the peer's
solve and against the peer's script as a user runs it (a fresh interpreter: JAX's import and
compilation, the solve, saving the values). ``--lumped`` runs the
3-D race of :mod:`bench.levelset_peer_3d` instead.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

RADIUS = 0.01
DOMAIN = (-3.0, 3.0)
CASES = ((201, 1.0), (201, 2.5), (401, 1.0), (401, 2.5), (801, 1.0), (801, 2.5))


def _reference(T: float):
    """The exact BRS tube of the disk at horizon ``T`` [s], clipped to the domain."""
    from shapely.geometry import box

    from verification.references import disk_reachable_set

    lo, hi = DOMAIN
    return disk_reachable_set("brs", T, RADIUS).intersection(box(lo, lo, hi, hi))


def _area_error(n: int, values: np.ndarray, T: float) -> float:
    """Area error [%] of ``{values <= 0}`` on the ``n x n`` grid against the exact set."""
    from reach.geometry import compare_sets
    from reach.levelset import Grid, sublevel_polygon

    g = Grid.from_bounds(DOMAIN[0], DOMAIN[1], n, ndim=2)
    return compare_sets(sublevel_polygon(g, values), _reference(T))["area_error_pct"]


def ours(n: int, T: float) -> tuple[np.ndarray, float]:
    """``reach.levelset.solve`` with its defaults (WENO5, RK3, local LF, float64, full grid):
    the values at ``T`` (axis 0 = x1) and the wall time [s]."""
    from reach.levelset import Ball, DoubleIntegratorDynamics, Grid, solve

    g = Grid.from_bounds(DOMAIN[0], DOMAIN[1], n, ndim=2)
    solve(Grid.from_bounds(DOMAIN[0], DOMAIN[1], 21, ndim=2), DoubleIntegratorDynamics(),
          Ball((0.0, 0.0), 0.3), 0.01)              # loads the compiled kernels
    t0 = time.perf_counter()
    r = solve(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), RADIUS), T)
    return r.values, time.perf_counter() - t0


def peer(n: int, T: float) -> tuple[np.ndarray, float]:
    """hj_reachability 0.7: the same problem, backward from 0 to ``-T`` with the reachable
    tube post-processor; the values (axis 0 = x1) and the wall time [s] without compiling."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import hj_reachability as hj
    import jax.numpy as jnp

    class DoubleIntegrator(hj.ControlAndDisturbanceAffineDynamics):
        """``x1' = x2, x2' = u``, ``|u| <= 1``, the controller reaching the target."""

        def __init__(self):
            super().__init__("min", "max", hj.sets.Box(jnp.array([-1.0]), jnp.array([1.0])),
                             hj.sets.Box(jnp.array([0.0]), jnp.array([0.0])))

        def open_loop_dynamics(self, state, time):
            return jnp.array([state[1], 0.0])

        def control_jacobian(self, state, time):
            return jnp.array([[0.0], [1.0]])

        def disturbance_jacobian(self, state, time):
            return jnp.array([[0.0], [0.0]])

    lo, hi = DOMAIN
    grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(
        hj.sets.Box(jnp.array([lo, lo]), jnp.array([hi, hi])), (n, n))
    values = jnp.linalg.norm(grid.states, axis=-1) - RADIUS
    settings = hj.SolverSettings.with_accuracy(
        "very_high", artificial_dissipation_scheme=hj.artificial_dissipation.local_lax_friedrichs,
        hamiltonian_postprocessor=hj.solver.backwards_reachable_tube)
    dyn = DoubleIntegrator()
    step = hj.step.lower(settings, dyn, grid, 0.0, values, -T, progress_bar=False).compile()
    t0 = time.perf_counter()
    out = np.asarray(step(settings, grid, 0.0, values, -T))
    return out, time.perf_counter() - t0


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _run_isolated(which: str, n: int, T: float) -> tuple[np.ndarray, float, float]:
    """``ours`` or ``peer`` in a fresh process (JAX's threads and our forked workers do not
    mix in one process; each gets its own memory): the values, the solve's wall time and the
    whole process's (interpreter, imports, compiling, the solve, saving) [s]."""
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "out.npz")
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "bench.levelset_peer", "--one", which, str(n),
                        str(T), path], check=True)
        process = time.perf_counter() - t0
        with np.load(path) as z:
            return z["values"], float(z["wall"]), process


def command(n: int, T: float) -> tuple[float, float]:
    """``sfe levelset`` on the same problem as a user runs it (a fresh interpreter, imports,
    compiled kernels loaded from the cache, the solve, the comparison with the exact set and
    the JSON): its area error [%] and the command's wall time [s]."""
    argv = [sys.executable, "-m", "verification.cli", "levelset", "--system",
            "double-integrator", "--set", "brs", "--grid", str(n), "--T", f"{T:g}", "--json",
            "--quiet"]
    t0 = time.perf_counter()
    out = subprocess.run(argv, check=True, capture_output=True, text=True).stdout
    wall = time.perf_counter() - t0
    return json.loads(out)["area_error_pct"], wall


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", nargs="*", default=[f"{n}:{T:g}" for n, T in CASES],
                   help="N:T pairs (default: 201, 401 and 801, T = 1 and 2.5)")
    p.add_argument("--lumped", action="store_true",
                   help="the 3-D race instead: the lumped lag model's BRS, N = 41, 61, 81 "
                   "(bench.levelset_peer_3d)")
    p.add_argument("--grids", nargs="*", type=int, default=None,
                   help="with --lumped: grid sizes N (default 41 61 81)")
    p.add_argument("--one", nargs=4, metavar=("WHICH", "N", "T", "NPZ"),
                   help=argparse.SUPPRESS)               # one solve in this process
    p.add_argument("--one-lumped", nargs=3, metavar=("METHOD", "N", "NPZ"),
                   help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.one_lumped or a.lumped:
        from bench import levelset_peer_3d as race3d

        if a.one_lumped:
            race3d.one(a.one_lumped[0], int(a.one_lumped[1]), a.one_lumped[2])
            return
        print(f"load average (1, 5, 15 min) before: {_load()}", flush=True)
        rows = race3d.race(tuple(a.grids or race3d.GRIDS), _load)
        print(f"load average (1, 5, 15 min) after: {_load()}")
        print(race3d.HEADER)
        print("\n".join(rows))
        return
    if a.one:
        which, n, T, path = a.one
        values, wall = (ours if which == "ours" else peer)(int(n), float(T))
        np.savez(path, values=values, wall=wall)
        return
    cases = [(int(c.split(":")[0]), float(c.split(":")[1])) for c in a.cases]
    print(f"load average (1, 5, 15 min) before: {_load()}", flush=True)
    rows = []
    for n, T in cases:
        v_peer, t_peer, t_script = _run_isolated("peer", n, T)
        e_peer = _area_error(n, v_peer, T)
        v_ours, t_ours, _ = _run_isolated("ours", n, T)
        e_ours = _area_error(n, v_ours, T)
        e_cmd, t_cmd = command(n, T)
        rows.append(f"| N = {n}, T = {T:g} | {e_peer:.2f} % in {t_peer:.1f} s | "
                    f"{t_script:.1f} s | {e_ours:.2f} % in {t_ours:.1f} s | "
                    f"{e_cmd:.2f} % in {t_cmd:.1f} s | {t_ours / t_peer:.2f} | "
                    f"{t_cmd / t_peer:.2f} | {t_cmd / t_script:.2f} |")
        print(rows[-1], f"(load {_load()})", flush=True)
    print(f"load average (1, 5, 15 min) after: {_load()}")
    print("| case | hj_reachability solve | hj_reachability script | sfe `solve` | `sfe levelset` "
          "command | solve / hj solve | command / hj solve | command / hj script |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(r)


if __name__ == "__main__":
    main()
