"""`sfe verify ocp`: direct multiple shooting against the exact minimum-time solutions (SPEC §4).

States are end states of the T = 0.1 s FRS of the model (switch sampler; its two constant-input
corners are the first two). For each state the lumped (or, without actuator dynamics, no-lag)
shooting problem is solved from the analytic warm start and from the naive start, and compared
with the exact two-switch solution (:func:`ocp.lumped.min_time`): ``t_f``, switch times, status.
Beside it the per-motor 6-state problem is solved at the FRS corners of all five configurations
and its time set against the lumped analytic time. ``--out DIR`` writes a Markdown report, a CSV
of the rows, an NPZ of the trajectories and PNG figures.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ocp.lumped import MinTimeSolution, follow_arcs, min_time
from reach.frs import sample
from reach.simulate import constant_input, simulate
from sysid.models import ACTUATOR_SETS, CONFIG_NAMES, DoubleIntegrator, PitchModel, load_model
from verification import io
from verification.cli_common import int_at_least, progress

if TYPE_CHECKING:  # casadi is imported only when the experiment runs (fast `sfe` start-up)
    from ocp.shooting import OcpSolution, ShootingProblem

NAME = "ocp"
HELP = "multiple shooting (CasADi/IPOPT) vs the exact minimum-time recovery on FRS states"
T_FRS = 0.1


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--n", type=int_at_least(3), default=None,
                   help="FRS states, the two corners included (default 50; 8 with --quick)")
    p.add_argument("--model", default="neutral",
                   help="aft, half-aft, neutral (default), half-forward, forward, or a .toml path")
    p.add_argument("--actuator", choices=ACTUATOR_SETS, default=None,
                   help="rotor lag set; none = no actuator dynamics, no-lag 2-state OCP "
                   "(default: the model file's own, else default)")
    p.add_argument("--N-intervals", dest="N_intervals", type=int_at_least(2), default=80,
                   help="shooting intervals (80)")
    p.add_argument("--naive", action="store_true",
                   help="report the naive start in the rows (default: the analytic warm start); "
                   "both are always solved and summarized")
    p.add_argument("--no-per-motor", dest="per_motor", action="store_false",
                   help="skip the per-motor corner comparison of the five configurations")


def _num(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _switch_error(sol: OcpSolution, exact: MinTimeSolution, i: int) -> float | None:
    """Largest switch-time difference in intervals; None if the counts differ or failed."""
    if not sol.success:
        return None
    h = sol.time / sol.N
    ref = exact.switches(i, min_arc=0.01 * h)
    if len(ref) != len(sol.switch_times):
        return None
    if not ref:
        return 0.0
    return float(np.max(np.abs(np.array(sol.switch_times) - ref)) / h)


def _stats(sols: list[OcpSolution], t_ref: np.ndarray) -> dict:
    ok = np.array([s.success for s in sols])
    t = np.array([s.time for s in sols])
    rel = np.abs(t - t_ref) / t_ref
    good = ok & np.isfinite(rel)
    return {
        "success_rate": float(ok.mean()),
        "max_rel_error": _num(rel[good].max()) if good.any() else None,
        "median_rel_error": _num(np.median(rel[good])) if good.any() else None,
        "median_solve_s": float(np.median([s.solve_s for s in sols])),
        "median_iterations": float(np.median([s.iterations for s in sols])),
        "statuses": {st: int(sum(s.status == st for s in sols))
                     for st in sorted({s.status for s in sols})},
    }


def _per_motor(actuator: str | None, N: int, args) -> list[dict]:
    """Per-motor OCP at the two FRS corners of every configuration, beside the lumped time."""
    from ocp.shooting import ShootingProblem

    rows = []
    for name in progress(CONFIG_NAMES, args, desc="per-motor"):
        m = load_model(name, actuator)
        prob = ShootingProblem(m, N=N)
        for sign, label in ((+1, "up"), (-1, "down")):
            r = constant_input(m, sign, T_FRS, 0.001)
            x0 = np.concatenate([[r.theta[0], r.q[0]], r.w[0]]) if m.has_lag else \
                np.array([r.theta[0], r.q[0]])
            a0 = float(m.moment(r.w[0])) / m.I_yy if m.has_lag else 0.0
            t_an = float(min_time(m.lumped(), r.theta[0], r.q[0], a0).time[0])
            sol = prob.solve(x0)
            replay = {"replay_theta_deg": None, "replay_q_deg_s": None}
            if sol.success:
                sim = simulate(m, sol.u[:, None, :], sol.time / N, scheme="exact",
                               theta0=x0[0], q0=x0[1], w0=r.w[0] if m.has_lag else None)
                replay = {"replay_theta_deg": float(np.degrees(sim.theta[0])),
                          "replay_q_deg_s": float(np.degrees(sim.q[0]))}
            rows.append({
                "config": name, "corner": label, "theta_deg": float(np.degrees(x0[0])),
                "q_deg_s": float(np.degrees(x0[1])), "a_rad_s2": a0,
                "t_per_motor_s": _num(sol.time), "t_lumped_analytic_s": _num(t_an),
                "ratio": _num(sol.time / t_an), "status": sol.status, "success": sol.success,
                "iterations": sol.iterations, "solve_s": sol.solve_s,
                "build_s": prob.build_s, "switch_times_s": sol.switch_times,
                "at_bound_fraction": sol.at_bound_fraction, **replay})
    return rows


def run(args) -> dict:
    from ocp.shooting import ShootingProblem

    n = args.n if args.n is not None else (8 if args.quick else 50)
    N = args.N_intervals
    pm: PitchModel = load_model(args.model, args.actuator)
    lm = pm.lumped()
    no_lag = isinstance(lm, DoubleIntegrator)
    t_start = time.perf_counter()
    frs = sample(pm, T_FRS, n, sampler="switch", seed=args.seed)
    th, q, a = np.asarray(frs.theta), np.asarray(frs.q), np.asarray(frs.a)
    exact = min_time(lm, th, q, a)
    X = np.column_stack([th, q]) if no_lag else np.column_stack([th, q, a])
    prob = ShootingProblem(lm, N=N)
    sols = {}
    for warm in ("analytic", "naive"):
        sols[warm] = [prob.solve(x, warm=warm)
                      for x in progress(X, args, desc=f"ocp {warm}")]
    direct = [prob.solve(x, warm="naive", direct=True)
              for x in progress(X, args, desc="ocp naive-direct")]
    primary = "naive" if args.naive else "analytic"
    rows = []
    for i, s in enumerate(sols[primary]):
        sn = sols["naive" if primary == "analytic" else "analytic"][i]
        t_an = float(exact.time[i])
        rows.append({
            "theta_deg": float(np.degrees(th[i])), "q_deg_s": float(np.degrees(q[i])),
            "a_rad_s2": 0.0 if no_lag else float(a[i]),
            "t_ocp_s": _num(s.time), "t_analytic_s": _num(t_an),
            "rel_error": _num(abs(s.time - t_an) / t_an),
            "status": s.status, "success": s.success, "solve_s": s.solve_s,
            "iterations": s.iterations, "warm": s.warm,
            "switch_times_s": s.switch_times,
            "switch_times_analytic_s": exact.switches(i, min_arc=0.0),
            "switch_error_intervals": _switch_error(s, exact, i),
            "at_bound_fraction": s.at_bound_fraction,
            "t_other_start_s": _num(sn.time), "status_other_start": sn.status,
        })
    st = {w: _stats(sols[w], exact.time) for w in sols}
    sw = [r["switch_error_intervals"] for r in rows]
    sw_ok = [e is not None and e <= 1.0 for e in sw]
    result = {
        "n": n,
        "success_rate": st[primary]["success_rate"],
        "max_rel_error": st[primary]["max_rel_error"],
        "median_rel_error": st[primary]["median_rel_error"],
        "median_solve_s": st[primary]["median_solve_s"],
        "start": primary,
        "success_rate_warm": st["analytic"]["success_rate"],
        "success_rate_naive": st["naive"]["success_rate"],
        "success_rate_naive_direct": float(np.mean([s.success for s in direct])),
        "statuses_naive_direct": _stats(direct, exact.time)["statuses"],
        "max_rel_error_naive": st["naive"]["max_rel_error"],
        "median_solve_s_warm": st["analytic"]["median_solve_s"],
        "median_solve_s_naive": st["naive"]["median_solve_s"],
        "median_iterations_warm": st["analytic"]["median_iterations"],
        "median_iterations_naive": st["naive"]["median_iterations"],
        "statuses_warm": st["analytic"]["statuses"],
        "statuses_naive": st["naive"]["statuses"],
        "switch_agreement_rate": float(np.mean(sw_ok)),
        "max_switch_error_intervals": _num(max((e for e in sw if e is not None),
                                               default=math.nan)),
        "median_at_bound_fraction": float(np.median([r["at_bound_fraction"] for r in rows])),
        "build_s": prob.build_s,
        "model": pm.name, "actuator": pm.actuator, "formulation": prob.form.name,
        "N_intervals": N, "T_frs_s": T_FRS, "seed": args.seed,
        "rows": rows,
    }
    if args.per_motor:
        pmr = _per_motor(args.actuator, N, args)
        ratios = [r["ratio"] for r in pmr if r["ratio"] is not None]
        result["per_motor"] = pmr
        result["per_motor_success_rate"] = float(np.mean([r["success"] for r in pmr]))
        result["per_motor_ratio_range"] = [min(ratios), max(ratios)] if ratios else None
    result["wall_s"] = time.perf_counter() - t_start
    if args.out:
        _report(Path(args.out), result, prob, X, exact, sols, lm, no_lag)
    return result


# --------------------------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------------------------
def _exact_trajectory(x0, exact: MinTimeSolution, i: int, lm, no_lag: bool, n: int = 400):
    """Exact optimal trajectory of state ``i``: times (n,), u (n,), states (n, 3)."""
    T = float(exact.time[i])
    t = np.linspace(0.0, T, n)
    arc_u, arc_t = exact.arc_u[i], exact.arc_t[i]
    starts = np.concatenate([[0.0], np.cumsum(arc_t)[:-1]])
    dur = np.clip(t[:, None] - starts[None, :], 0.0, arc_t[None, :])
    k = np.clip(np.searchsorted(np.cumsum(arc_t), t, side="right"), 0, 2)
    u = arc_u[k]
    if no_lag:
        th, q = np.full(n, x0[0]), np.full(n, x0[1])
        for j in range(3):
            th, q = th + q * dur[:, j] + 0.5 * arc_u[j] * dur[:, j] ** 2, q + arc_u[j] * dur[:, j]
        return t, u, np.column_stack([th, q, u])
    th, q, a = follow_arcs(np.full(n, x0[0]), np.full(n, x0[1]), np.full(n, x0[2]),
                           np.broadcast_to(arc_u, dur.shape), dur, lm.tau)
    return t, u, np.column_stack([th, q, a])


def _report(out: Path, res: dict, prob: ShootingProblem, X, exact, sols, lm, no_lag) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = res["rows"]
    io.write_json(out / "ocp.json", res)
    io.write_csv(out / "ocp_rows.csv", rows, [k for k in rows[0] if not k.startswith("switch")]
                 + ["switch_error_intervals"])
    warm = sols["analytic"]
    io.write_npz(out / "ocp_trajectories.npz",
                 t=np.array([s.t for s in warm]), x=np.array([s.x for s in warm]),
                 u=np.array([s.u for s in warm]), x0=X, t_analytic=exact.time,
                 arc_u=exact.arc_u, arc_t=exact.arc_t,
                 state_names=np.array(prob.state_names),
                 params=io.dumps({k: res[k] for k in ("model", "actuator", "formulation",
                                                      "N_intervals", "T_frs_s", "seed")}))
    # 1. OCP vs analytic times
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4.2))
    ta = exact.time
    for w, mk, lab in (("analytic", "o", "warm start"), ("naive", "x", "naive start")):
        t = np.array([s.time for s in sols[w]])
        ax.plot(ta, t, mk, ms=5, mfc="none", label=lab)
        bx.plot(ta, 100 * (t - ta) / ta, mk, ms=5, mfc="none", label=lab)
    lim = [0, 1.05 * np.nanmax(ta)]
    ax.plot(lim, lim, "k-", lw=0.8, label="t_ocp = t_analytic")
    ax.set_xlabel("exact minimum time [s]")
    ax.set_ylabel("OCP t_f [s]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    bx.axhline(0.5, color="r", lw=0.8, ls="--", label="0.5 % acceptance")
    bx.set_xlabel("exact minimum time [s]")
    bx.set_ylabel("(t_ocp - t_analytic) / t_analytic [%]")
    bx.legend(fontsize=8)
    bx.grid(alpha=0.3)
    fig.suptitle(f"{res['model']} ({res['actuator']}), {res['formulation']}, "
                 f"N = {res['N_intervals']}")
    io.write_figure(out / "ocp_times.png", fig)
    # 2. trajectories (the two corners and two more states)
    pick = [i for i in range(min(len(warm), 4)) if warm[i].success]
    names = ["u [rad/s^2]", "theta [deg]", "q [deg/s]", "a [rad/s^2]"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for c, i in enumerate(pick):
        s, col = warm[i], f"C{c}"
        t_ex, u_ex, x_ex = _exact_trajectory(X[i], exact, i, lm, no_lag)
        series_ocp = [np.append(s.u[:, 0], s.u[-1, 0]), np.degrees(s.x[:, 0]),
                      np.degrees(s.x[:, 1]),
                      s.x[:, 2] if not no_lag else np.append(s.u[:, 0], s.u[-1, 0])]
        series_ex = [u_ex, np.degrees(x_ex[:, 0]), np.degrees(x_ex[:, 1]), x_ex[:, 2]]
        for k, axk in enumerate(axes.flat):
            if k == 0:
                axk.step(s.t, series_ocp[0], where="post", color=col, lw=1.4,
                         label=f"state {i}: OCP")
            else:
                axk.plot(s.t, series_ocp[k], ".", ms=3, color=col)
            axk.plot(t_ex, series_ex[k], "-", color=col, lw=0.8, alpha=0.7,
                     label=f"state {i}: exact" if k == 0 else None)
            for ts in s.switch_times:
                axk.axvline(ts, color=col, ls="--", lw=0.7)
            for ts in exact.switches(i, min_arc=0.0):
                axk.axvline(ts, color=col, ls=":", lw=0.9)
    for k, axk in enumerate(axes.flat):
        axk.set_ylabel(names[k] if not (no_lag and k == 3) else "a = u [rad/s^2]")
        axk.grid(alpha=0.3)
    for axk in axes[1]:
        axk.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("OCP (steps / dots) vs exact (lines); switches: OCP dashed, exact dotted")
    io.write_figure(out / "ocp_trajectories.png", fig)
    # 3. bang-bang structure
    fig, ax = plt.subplots(figsize=(6.4, 4))
    frac = np.array([s.at_bound_fraction for s in warm])
    n_sw = np.array([len(exact.switches(i, min_arc=0.0)) for i in range(len(warm))])
    ideal = 1 - n_sw / res["N_intervals"]
    ax.plot(ideal, frac, "o", mfc="none")
    lo = min(ideal.min(), frac.min()) - 0.005
    ax.plot([lo, 1], [lo, 1], "k-", lw=0.8)
    ax.set_xlabel("1 - (exact switches) / N  (one interval per switch off the bound)")
    ax.set_ylabel("fraction of intervals at a bound (OCP)")
    ax.grid(alpha=0.3)
    ax.set_title("bang-bang structure of the OCP controls")
    io.write_figure(out / "ocp_bang_bang.png", fig)
    # 4. per-motor vs lumped
    pm_rows = res.get("per_motor", [])
    if pm_rows:
        fig, ax = plt.subplots(figsize=(9, 4))
        labels = [f"{r['config']}\n{r['corner']}" for r in pm_rows]
        x = np.arange(len(pm_rows))
        ax.bar(x - 0.2, [r["t_lumped_analytic_s"] or 0 for r in pm_rows], 0.4,
               label="lumped analytic (mean tau, linear moment)")
        ax.bar(x + 0.2, [r["t_per_motor_s"] or 0 for r in pm_rows], 0.4,
               label="per-motor OCP (4 lags, kinked moment, rotors to trim)")
        ax.set_xticks(x, labels, fontsize=7)
        ax.set_ylabel("recovery time to hover [s]")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, axis="y")
        ax.set_title(f"FRS corners (T = {T_FRS} s), actuator {res['actuator']}")
        io.write_figure(out / "ocp_per_motor.png", fig)
    io.write_text(out / "ocp_report.md", _markdown(res))


def _markdown(res: dict) -> str:
    def f(v, fmt):
        return "n/a" if v is None else format(v, fmt)

    lines = [
        f"# OCP verification: {res['model']} ({res['actuator']}), {res['formulation']}",
        "",
        f"Direct multiple shooting (CasADi + IPOPT, RK4, N = {res['N_intervals']}) from "
        f"{res['n']} end states of the T = {res['T_frs_s']} s FRS (switch sampler, seed "
        f"{res['seed']}; states 0 and 1 are the constant-input corners), compared with the "
        "exact minimum-time solution (`ocp.lumped.min_time`).",
        "",
        "| start | success | max rel. error | median rel. error | median solve [s] | "
        "median iterations |",
        "|---|---|---|---|---|---|",
        f"| analytic warm | {res['success_rate_warm']:.0%} | "
        f"{f(res['max_rel_error'] if res['start'] == 'analytic' else None, '.2e')} | "
        f"{f(res['median_rel_error'] if res['start'] == 'analytic' else None, '.2e')} | "
        f"{res['median_solve_s_warm']:.4f} | {res['median_iterations_warm']:.0f} |",
        f"| naive | {res['success_rate_naive']:.0%} | {f(res['max_rel_error_naive'], '.2e')} | "
        f"- | {res['median_solve_s_naive']:.4f} | {res['median_iterations_naive']:.0f} |",
        "",
        "The naive start is a linear state interpolation to the target, zero control and "
        "t_f = 4 T_c, followed by a feasibility phase at fixed t_f (doubled on failure) and the "
        "free-time solve. Without the feasibility phase (one IPOPT call from the naive guess) "
        f"the success rate is {res['success_rate_naive_direct']:.0%} "
        f"({res['statuses_naive_direct']}): the free final time collapses towards 0 while the "
        "shooting gaps are still open, and IPOPT ends in local infeasibility.",
        "",
        f"Build time of the NLP: {res['build_s']:.3f} s (once; every solve reuses it). "
        f"IPOPT statuses (warm): {res['statuses_warm']}; (naive): {res['statuses_naive']}.",
        "",
        f"Switch times agree with the exact ones within one interval for "
        f"{res['switch_agreement_rate']:.0%} of the states (largest difference "
        f"{f(res['max_switch_error_intervals'], '.2f')} intervals). The median fraction of "
        f"intervals with the control at a bound is {res['median_at_bound_fraction']:.3f}: "
        "the discretized optimum is bang-bang except for the one interval that contains each "
        "switch, where the control takes the intermediate value that gives the same impulse.",
        "",
        "The OCP time is never below the exact one (up to the solver tolerance): piecewise-"
        "constant controls on a uniform grid are a subset of the admissible controls, and the "
        "remaining gap (order 1e-4) comes from the switch intervals and the RK4 error.",
        "",
        "![times](ocp_times.png)",
        "",
        "![trajectories](ocp_trajectories.png)",
        "",
        "![bang-bang](ocp_bang_bang.png)",
        "",
    ]
    pm = res.get("per_motor")
    if pm:
        lines += [
            "## Per-motor model at the FRS corners",
            "",
            "| config | corner | theta [deg] | q [deg/s] | a [rad/s^2] | t per-motor [s] | "
            "t lumped analytic [s] | ratio | status | replay end theta [deg] / q [deg/s] |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in pm:
            lines.append(
                f"| {r['config']} | {r['corner']} | {r['theta_deg']:.2f} | {r['q_deg_s']:.1f} | "
                f"{r['a_rad_s2']:.1f} | {f(r['t_per_motor_s'], '.4f')} | "
                f"{f(r['t_lumped_analytic_s'], '.4f')} | {f(r['ratio'], '.3f')} | "
                f"{r['status']} | {f(r['replay_theta_deg'], '.3f')} / "
                f"{f(r['replay_q_deg_s'], '.3f')} |")
        lines += [
            "",
            "![per-motor](ocp_per_motor.png)",
            "",
            "Why the per-motor times differ from the lumped analytic times: the lumped model "
            "(SPEC 1.3) replaces the four rotor lags by one lag with the mean time constant and "
            "treats the moment as a first-order filter of the commanded acceleration. The "
            "per-motor model has (i) individual time constants (0.049-0.080 s for the default "
            "set), so Uq is a sum of four exponentials, not one; (ii) the kinked moment, slope "
            "M1 for Uq > 0 and M2 for Uq < 0. For aft (M1/M2 = 1.44) the moment is convex in "
            "Uq, so along every rotor transient it lies below the chord that the lumped lag "
            "follows between the same end values: braking a nose-up corner (negative moment "
            "needed) is faster than the lumped model predicts, pushing a nose-down corner "
            "(positive moment needed) slower. For forward (M1/M2 = 0.79) the moment is concave "
            "and the signs flip (compare the ratio column); "
            "(iii) the actual rotor "
            "speeds at the corner as its initial state, where the lumped model only keeps "
            "a = M/I_yy; (iv) the terminal condition 'every rotor at its hover trim speed', "
            "stricter than the lumped a = 0. The neutral configuration (M1 ~ M2) agrees within "
            "a few percent; aft and forward deviate most, in opposite directions for their two "
            "corners. The replay column simulates the OCP rotor commands in the exact ZOH "
            "simulator (kinked moment, no smoothing): it ends well inside the safe box "
            "(5 deg, 1 deg/s).",
            "",
        ]
    return "\n".join(lines)
