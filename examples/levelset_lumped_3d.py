"""3-D level-set BRS of the lumped lag model (theta, q, a) against the exact solver.

The lumped model of `neutral` with its default lags: theta' = q, q' = a, a' = (u - a) / tau.
A point target (hover) has no extent on a grid, so the solvers start from the seed set
{t* <= eps} (t* the exact minimum time to hover), given as the convex hull of the states that
reach hover in exactly eps by bang-bang arcs, and run to T - eps: by dynamic programming the
result is {t* <= T}, which the exact two-switch solver gives on every node. The grid is in
scaled states x / half-width (ScaledDynamics), so that distances weigh the axes alike.

Run:  python examples/levelset_lumped_3d.py [OUTDIR]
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

from ocp import extremal_states, min_time  # noqa: E402
from reach.levelset import (  # noqa: E402
    ConvexHullSet,
    Grid,
    LumpedLagDynamics,
    MinTimeSettings,
    ScaledDynamics,
    solve,
    solve_min_time,
    sublevel_polygon,
)
from sysid import load_model  # noqa: E402

out = Path(sys.argv[1] if len(sys.argv) > 1 else
           os.environ.get("SFE_EXAMPLE_OUT") or tempfile.mkdtemp(prefix="sfe-example-"))
out.mkdir(parents=True, exist_ok=True)

model = load_model("neutral").lumped()              # default lags: their mean tau
T, eps, n = 0.08, 0.065, 41                          # set time, seed time [s]; nodes per axis
half = np.array([1.6, 40.0, 500.0])                  # theta [rad], q [rad/s], a [rad/s^2]
dyn = ScaledDynamics(LumpedLagDynamics(model), half)
grid = Grid.from_bounds(-1.0, 1.0, n, ndim=3)        # axis 2 = a; node n // 2 is a = 0
seed = ConvexHullSet(extremal_states(model, eps, 60) / half)

td = solve(grid, dyn, seed, T - eps, mode="brs")     # reachable tube
# a clip margin of one horizon: values near the clip are biased low on these thin sets
mt = solve_min_time(grid, dyn, seed, T - eps, mode="brs", settings=MinTimeSettings(margin=1.0))
x = dyn.to_state(np.meshgrid(*grid.axes, indexing="ij"))
exact = min_time(model, *x, wraps=0).time <= T
print(f"{model.name}: u in [{model.u_lo:.1f}, {model.u_hi:.1f}] rad/s^2, tau = "
      f"{model.tau:.4f} s; {n}^3 nodes, exact nodes = {int(exact.sum())}")
estimates = {"time-dependent": td.values, "min-time": mt.value(T - eps)}
for name, values in estimates.items():
    est = values <= 0
    missed = 100 * np.sum(exact & ~est) / exact.sum()
    extra = 100 * np.sum(est & ~exact) / exact.sum()
    print(f"{name}: nodes = {int(est.sum())}, missed_pct = {missed:.2f}, "
          f"extra_pct = {extra:.2f}")

# the a = 0 slice: the solvers' zero levels and the exact set on a finer (theta, q) grid
g2 = Grid.from_bounds(-half[:2], half[:2], [n, n])
fine = Grid.from_bounds(-half[:2], half[:2], [201, 201])
th, q = (np.asarray(c) for c in fine.coords)
t_fine = min_time(model, *np.broadcast_arrays(th, q, 0.0), wraps=0).time
fig, ax = plt.subplots(figsize=(5.5, 4.5))
regions = {"exact t* <= T": sublevel_polygon(fine, t_fine - T)}
regions.update({name: sublevel_polygon(g2, values[:, :, n // 2])
                for name, values in estimates.items()})
for (name, region), style in zip(regions.items(), ("k-", "--", ":")):
    for i, part in enumerate(getattr(region, "geoms", [region])):
        ax.plot(*part.exterior.xy, style, label=name if i == 0 else None)
ax.set(xlabel="theta [rad]", ylabel="q [rad/s]", xlim=(-0.6, 0.6), ylim=(-13, 13),
       title=f"BRS of hover, T = {T} s, a = 0 ({model.name})")
ax.legend()
fig.savefig(out / "levelset_lumped_3d.png", dpi=120)
print(f"figure: {out / 'levelset_lumped_3d.png'}")
