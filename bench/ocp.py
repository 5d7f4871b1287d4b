"""Multiple-shooting benchmark: build once, solve many (lumped N = 80, warm start).

Run: ``python -m bench.ocp``

Reports the NLP build time (CasADi graph + both IPOPT instances) separately from the solve times;
solve times are wall times of the IPOPT calls per state (median over T = 0.1 s FRS states of the
neutral configuration, default actuator set), with the default angle wraps: the lumped problem
solves only the candidate targets its exact lower bound cannot rule out, the per-motor problem
all three. Target: median warm-start solve <= 0.1 s. Then every default method of
``sfe compare-ocp`` (lumped N = 80): build time and median warm solve.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from ocp import ShootingProblem, parse_method, solve_recovery
from reach.frs import sample
from reach.simulate import constant_input
from sysid.models import CONFIG_NAMES, load_model


def _solves(prob: ShootingProblem, states: np.ndarray, warm: str) -> tuple[float, float, float]:
    sols = [prob.solve(x, warm=warm) for x in states]
    ok = float(np.mean([s.success for s in sols]))
    return (statistics.median(s.solve_s for s in sols),
            statistics.median(s.iterations for s in sols), ok)


def main(n: int = 50, N: int = 80) -> None:
    pm = load_model("neutral", "default")
    lm = pm.lumped()
    frs = sample(pm, 0.1, n, sampler="switch", seed=0)
    X = np.column_stack([frs.theta, frs.q, frs.a])
    t0 = time.perf_counter()
    prob = ShootingProblem(lm, N=N)
    wall_build = time.perf_counter() - t0
    print(f"lumped N={N}: build {prob.build_s * 1e3:.1f} ms (wall {wall_build * 1e3:.1f} ms)")
    prob.solve(X[0])                                       # warm-up
    for warm in ("analytic", "naive"):
        med, it, ok = _solves(prob, X, warm)
        print(f"lumped N={N}, {warm:8s} start, {n} FRS states: median solve "
              f"{med * 1e3:6.2f} ms, median iterations {it:.0f}, success {ok:.0%}")
    t0 = time.perf_counter()
    for x in X:
        solve_recovery(lm, *x, N=N)
    per_call = (time.perf_counter() - t0) / n
    print(f"solve_recovery (cached NLP, analytic guess + solve + result): {per_call * 1e3:.2f} "
          "ms per call")
    no_lag = load_model("neutral", "none").lumped()
    p2 = ShootingProblem(no_lag, N=N)
    med, it, ok = _solves(p2, X[:, :2], "analytic")
    print(f"no-lag N={N}: build {p2.build_s * 1e3:.1f} ms, warm median solve {med * 1e3:.2f} ms, "
          f"success {ok:.0%}")
    builds, times = [], []
    for name in CONFIG_NAMES:
        m = load_model(name, "default")
        p6 = ShootingProblem(m, N=N)
        builds.append(p6.build_s)
        for sign in (+1, -1):
            r = constant_input(m, sign, 0.1, 0.001)
            times.append(p6.solve(np.concatenate([[r.theta[0], r.q[0]], r.w[0]])).solve_s)
    from verification.ocp_compare import DEFAULT_METHODS

    for name in DEFAULT_METHODS:
        pr = ShootingProblem(lm, N=N, **parse_method(name).problem_options())
        med, it, ok = _solves(pr, X, "analytic")
        print(f"{name:>14} N={N}: build {pr.build_s * 1e3:6.1f} ms, warm median solve "
              f"{med * 1e3:6.2f} ms, iterations {it:.0f}, success {ok:.0%}")
    print(f"per-motor N={N}: median build {statistics.median(builds) * 1e3:.0f} ms, median warm "
          f"solve at the 10 FRS corners {statistics.median(times) * 1e3:.1f} ms "
          "(all 3 candidate targets)")


if __name__ == "__main__":
    main()
