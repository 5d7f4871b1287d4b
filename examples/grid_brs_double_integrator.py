"""Grid backward reachable set (BRS) of the double integrator against its closed form.

x1' = x2, x2' = u, |u| <= 1, target: the origin. The exact solver gives the minimum time t(x)
on every node of a grid; BRS(T) = {t <= T}. Two independent references:
  * membership: the Athans-Falb minimum time, written out below from the textbook formula;
  * area: BRS(T) of this system has the area 2 T^3 / 3.
The grid area counts each node with the area of its cell, so it differs from the true area by
at most the cells that straddle the boundary: about h * perimeter (h the spacing).

Run:  python examples/grid_brs_double_integrator.py [OUTDIR]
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

from reach import exact_map  # noqa: E402
from sysid import DoubleIntegrator  # noqa: E402

out = Path(sys.argv[1] if len(sys.argv) > 1 else
           os.environ.get("SFE_EXAMPLE_OUT") or tempfile.mkdtemp(prefix="sfe-example-"))
out.mkdir(parents=True, exist_ok=True)

h = 0.025                                   # grid spacing
x1 = np.arange(-2.5, 2.5 + h / 2, h)
x2 = np.arange(-2.5, 2.5 + h / 2, h)
# x1 is a position here, not an angle: no 2 pi wraps
tmap = exact_map(DoubleIntegrator(u_lo=-1.0, u_hi=1.0), x1, x2, wraps=0)
print(f"grid: {tmap.time.shape[0]} x {tmap.time.shape[1]} nodes, spacing {h}")

# Textbook minimum time to the origin (|u| <= 1), with the switching function
# s = x1 + x2 |x2| / 2 (the thesis misprints this condition as x1 > x2 |x2| / 2).
X1, X2 = np.meshgrid(x1, x2, indexing="ij")   # axis 0 = x1, as every grid result
s = X1 + X2 * np.abs(X2) / 2
t_ref = np.where(s > 0, X2 + np.sqrt(np.maximum(4 * X1 + 2 * X2**2, 0)),
                 np.where(s < 0, -X2 + np.sqrt(np.maximum(-4 * X1 + 2 * X2**2, 0)), np.abs(X2)))

for T in (1.0, 1.5, 2.0):
    wrong = int(np.count_nonzero(tmap.brs(T) != (t_ref <= T)))
    area, exact = tmap.brs_area(T), 2 * T**3 / 3
    print(f"T = {T}: nodes misclassified = {wrong}, area = {area:.4f}, "
          f"closed form = {exact:.4f}, error = {100 * (area - exact) / exact:+.2f} %")

fig, ax = plt.subplots(figsize=(5.5, 4.5))
c = ax.pcolormesh(x1, x2, tmap.time.T, shading="nearest", cmap="viridis", vmax=3.0)
ax.contour(x1, x2, t_ref.T, levels=[1.0, 1.5, 2.0], colors="white", linewidths=0.8)
fig.colorbar(c, label="minimum time to the origin [s]")
ax.set(xlabel="x1", ylabel="x2", title="exact grid BRS; white: closed-form BRS(T) boundaries")
fig.savefig(out / "grid_brs_double_integrator.png", dpi=120)
print(f"figure: {out / 'grid_brs_double_integrator.png'}")
