"""Exact minimum-time recovery against the CasADi optimal control problem, with a plot.

From theta = 30 deg, q = 500 deg/s, a = 0 (neutral, default rotor lags, lumped model) the
exact two-switch solver and direct multiple shooting (IPOPT) both steer back to hover. Both
results have the same fields (time, switch times, arcs, status, target angle) and both give
``trajectory(t)`` -> (times, states, inputs).

Run:  python examples/exact_vs_ocp.py [OUTDIR]
Figures go to OUTDIR, else $SFE_EXAMPLE_OUT, else a new temporary directory.
"""

import os
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import ocp  # noqa: E402
from sysid import load_model, state_from_deg  # noqa: E402

out = Path(sys.argv[1] if len(sys.argv) > 1 else
           os.environ.get("SFE_EXAMPLE_OUT") or tempfile.mkdtemp(prefix="sfe-example-"))
out.mkdir(parents=True, exist_ok=True)

model = load_model("neutral")              # a PitchModel; the solvers use its lumped model
theta, q, a = state_from_deg(30.0, 500.0)[0]   # SI: rad, rad/s, rad/s^2
N = 60                                      # shooting intervals

exact = ocp.min_time(model, theta, q, a)[0]             # one state of a vectorized call
shoot = ocp.solve_recovery(model, theta, q, a, N=N)     # warm start from the exact solution
for name, sol in (("exact", exact), ("ocp", shoot)):
    print(f"{name}: time_s = {sol.time:.6f}, switch_times_s = "
          f"{[round(t, 5) for t in sol.switch_times]}, status = {sol.status}, "
          f"target_theta_deg = {np.degrees(sol.target_theta):.1f}")
# The OCP optimizes over inputs that are constant on N intervals, a subset of all inputs, so it
# cannot beat the exact minimum; it can lose at most a fraction of one interval (t_f / N).
gap = (shoot.time - exact.time) / exact.time
print(f"relative gap (ocp - exact) / exact = {gap:.2e} (one interval: {1 / N:.2e})")

fig, axes = plt.subplots(3, 1, sharex=True, figsize=(6, 6))
for name, sol, style in (("exact", exact, "-"), (f"OCP, N = {N}", shoot, "--")):
    t, x, u = sol.trajectory(np.linspace(0.0, sol.time, 400))
    axes[0].plot(t, np.degrees(x[:, 0]), style, label=name)
    axes[1].plot(t, np.degrees(x[:, 1]), style)
    axes[2].step(t, u[:, 0], style, where="post")
axes[0].set_ylabel("theta [deg]")
axes[1].set_ylabel("q [deg/s]")
axes[2].set(ylabel="u [rad/s^2]", xlabel="t [s]")
axes[0].legend()
fig.savefig(out / "exact_vs_ocp.png", dpi=120)
print(f"figure: {out / 'exact_vs_ocp.png'}")
