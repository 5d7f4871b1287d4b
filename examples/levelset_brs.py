"""Level-set (Hamilton-Jacobi) backward reachable set of the double integrator.

Target: the disk |x| <= 0.1 around the origin; x1' = x2, x2' = u, |u| <= 1; horizon T = 1 s.
Two level-set solvers on one grid (SI units; arrays indexed [x1, x2], axis 0 = x1):
  * the time-dependent solver (WENO5 in space, TVD Runge-Kutta 3 in time, local
    Lax-Friedrichs dissipation: the workbench's defaults), the set is {V <= 0};
  * the stationary minimum-time solver, the set is {t <= T}.
Both are compared with the exact BRS of the disk (a closed-form construction).

Run:  python examples/levelset_brs.py [OUTDIR]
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

from reach import compare_sets  # noqa: E402
from reach.levelset import (  # noqa: E402
    Ball,
    DoubleIntegratorDynamics,
    Grid,
    solve,
    solve_min_time,
    sublevel_polygon,
)
from verification import disk_reachable_set  # noqa: E402

out = Path(sys.argv[1] if len(sys.argv) > 1 else
           os.environ.get("SFE_EXAMPLE_OUT") or tempfile.mkdtemp(prefix="sfe-example-"))
out.mkdir(parents=True, exist_ok=True)

T, r, n = 1.0, 0.1, 121
grid = Grid.from_bounds(-1.5, 1.5, n, ndim=2)        # spacing 0.025
dynamics = DoubleIntegratorDynamics()                 # u in [-1, 1]
target = Ball((0.0, 0.0), r)
exact = disk_reachable_set("brs", T, r)

td = solve(grid, dynamics, target, T, mode="brs")     # reachable tube at T
mt = solve_min_time(grid, dynamics, target, T, mode="brs")
sets = {"time-dependent": sublevel_polygon(grid, td.values),
        "min-time": sublevel_polygon(grid, np.where(np.isfinite(mt.times), mt.times, 2 * T) - T)}
h = grid.spacing[0]
print(f"grid: {n} x {n}, spacing {h:.4f}; exact area = {exact.area:.4f}, "
      f"perimeter = {exact.length:.3f}")
for name, region in sets.items():
    m = compare_sets(region, exact)
    print(f"{name}: area = {m['area']:.4f}, area_error_pct = {m['area_error_pct']:.2f}, "
          f"underestimate_pct = {m['underestimate_pct']:.2f}")

fig, ax = plt.subplots(figsize=(5.5, 4.5))
ax.plot(*exact.exterior.xy, "k", lw=2, label="exact")
for (name, region), style in zip(sets.items(), ("--", ":")):
    polygons = [g for g in getattr(region, "geoms", [region]) if g.geom_type == "Polygon"]
    for i, part in enumerate(polygons):
        ax.plot(*part.exterior.xy, style, label=name if i == 0 else None)
ax.set(xlabel="x1", ylabel="x2", title=f"BRS of the disk r = {r}, T = {T} s")
ax.legend()
fig.savefig(out / "levelset_brs.png", dpi=120)
print(f"figure: {out / 'levelset_brs.png'}")
