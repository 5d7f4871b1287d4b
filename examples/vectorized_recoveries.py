"""10,000 minimum-time recoveries in one vectorized call of the exact solver.

Random states of the lumped neutral model (default rotor lags) within +-60 deg, +-1000 deg/s
and +-200 rad/s^2 are solved at once. Twenty of the solutions are then checked independently:
their bang-bang inputs are integrated with scipy's adaptive Runge-Kutta solver, which must end
at hover (the target attitude theta = 2 pi k, q = 0, a = 0).

Run:  python examples/vectorized_recoveries.py
"""

import time

import numpy as np
from scipy.integrate import solve_ivp

import ocp
from sysid import load_model

model = load_model("neutral").lumped()   # theta' = q, q' = a, a' = (u - a) / tau
rng = np.random.default_rng(0)           # seeded: the same states every run
n = 10_000
theta = np.radians(rng.uniform(-60.0, 60.0, n))
q = np.radians(rng.uniform(-1000.0, 1000.0, n))
a = rng.uniform(-200.0, 200.0, n)

start = time.perf_counter()
sol = ocp.min_time(model, theta, q, a)   # one call, arrays of shape (n,)
wall = time.perf_counter() - start
print(f"states: {n}, solved: {int(np.isfinite(sol.time).sum())}, wall_s = {wall:.3f} "
      f"({n / wall:,.0f} states/s)")
print(f"time_s: median = {np.median(sol.time):.4f}, max = {np.max(sol.time):.4f}")
print(f"flips through 360 deg: {int(np.count_nonzero(sol.target_theta))}")


def lumped(t, x, u):
    """Right-hand side of the lumped model for a constant command u [rad/s^2]."""
    return [x[1], x[2], (u - x[2]) / model.tau]


worst = 0.0
for i in rng.choice(n, 20, replace=False):
    one = sol[i]
    x = np.array(one.x0)
    for u, duration in one.arcs:   # (command [rad/s^2], duration [s]) of each bang arc
        x = solve_ivp(lumped, (0.0, duration), x, args=(u,), rtol=1e-10, atol=1e-12).y[:, -1]
    # scale the rate and acceleration errors by the time they act over (rad, like theta)
    error = np.abs(x - [one.target_theta, 0.0, 0.0]) * [1.0, one.time, one.time**2]
    worst = max(worst, float(error.max()))
print(f"independent check, 20 states: worst end-state error = {worst:.2e} rad")
