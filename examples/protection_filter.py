"""The safety filter keeps a double integrator inside its backward reachable set, whatever
the pilot commands.

x1' = x2, x2' = u, |u| <= 1. Fifty random pilots hold random commands over the whole input
range for 4 s; the filter (reach.protection) passes each command through while the next state
can still return to the origin within T_back = 0.6 s, and flies the time-optimal recovery
otherwise. The check is independent of the solver the filter uses: the Athans-Falb minimum
time, written out below from the textbook formula, of every state of every flight.

Run:  python examples/protection_filter.py [OUTDIR]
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

from reach.protection import ProtectionFilter  # noqa: E402
from sysid import DoubleIntegrator  # noqa: E402

out = Path(sys.argv[1] if len(sys.argv) > 1 else
           os.environ.get("SFE_EXAMPLE_OUT") or tempfile.mkdtemp(prefix="sfe-example-"))
out.mkdir(parents=True, exist_ok=True)
T_BACK, DT = 0.6, 0.01


def athans_falb(x1, x2):
    """Minimum time to the origin of x'' = u, |u| <= 1 (switching curve x1 = -x2 |x2| / 2)."""
    s = x1 + 0.5 * x2 * np.abs(x2)
    return np.where(s > 0, x2 + 2 * np.sqrt(np.maximum(x1 + 0.5 * x2**2, 0.0)),
                    np.where(s < 0, -x2 + 2 * np.sqrt(np.maximum(-x1 + 0.5 * x2**2, 0.0)),
                             np.abs(x2)))


rng = np.random.default_rng(0)
steps, pilots = int(4.0 / DT), 50
u_pilot = np.repeat(rng.uniform(-1.0, 1.0, (steps // 25 + 1, pilots)), 25, axis=0)[:steps]
f = ProtectionFilter(DoubleIntegrator(-1.0, 1.0), T_back=T_BACK, dt=DT)
run = f.run(0.0, 0.0, 0.0, u_pilot)
v = np.cumsum(u_pilot, axis=0) * DT                       # the same pilots unprotected (ZOH)
x = np.cumsum((v - u_pilot * DT) * DT + 0.5 * u_pilot * DT**2, axis=0)
free = athans_falb(x, v)
print(f"pilots: {pilots}, steps: {steps}, interventions: {100 * run.intervention_fraction:.1f} %")
print(f"largest t* with the filter (Athans-Falb) = {athans_falb(run.theta, run.q).max():.6f} s "
      f"(T_back = {T_BACK:g} s)")
print(f"largest t* without it = {free.max():.3f} s")

fig, ax = plt.subplots(figsize=(7, 3.5))
ax.plot(run.t, athans_falb(run.theta, run.q)[:, :10], lw=0.8)
ax.axhline(T_BACK, color="k", lw=1, ls="--", label="T_back")
ax.set(xlabel="time [s]", ylabel="minimum return time t* [s]",
       title="ten protected pilots: t* never crosses T_back")
ax.legend()
fig.tight_layout()
path = out / "protection_filter.png"
fig.savefig(path, dpi=110)
print(f"figure: {path}")
