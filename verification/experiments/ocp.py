"""`sfe verify ocp`: direct multiple shooting against the exact minimum-time solutions (science §4).

States are end states of the FRS of the model at ``T_FRS`` (switch sampler, step ``--dt``; its
two constant-input corners are the first two). For each state the lumped (or, without actuator
dynamics, no-lag) shooting problem is solved from the analytic warm start, from the naive start
and from the naive start without its feasibility phase, towards the same candidate attitudes
(``--wraps``) as the exact two-switch solution (:func:`ocp.lumped.min_time`), and compared with
it: ``t_f``, switch times, status. Beside it the per-motor 6-state problem is solved at the FRS
corners of the five built-in configurations and its time set against the lumped exact time.
Every sentence of the report is computed from this run's results; conditional conclusions are
checked and the report says whether they held. ``--out DIR`` writes a Markdown report, the JSON,
a CSV of the rows, an NPZ of the trajectories and PNG figures.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ocp.lumped import MinTimeSolution, min_time
from ocp.settings import shooting_work
from ocp.target import DEFAULT_WRAPS, SAFE_BOX
from reach.frs import sample, sample_work
from reach.simulate import constant_input, simulate
from sysid.models import ACTUATOR_SETS, CONFIG_NAMES, DoubleIntegrator, PitchModel, load_model
from verification import io
from verification.cli_common import check_work, int_at_least, positive_float, progress
from verification.experiment_config import RunOptions
from verification.ocp_vs_exact import ACCEPT_REL, T_FRS, finite_or_none

if TYPE_CHECKING:  # casadi is imported only when the experiment runs (fast `sfe` start-up)
    from ocp.shooting import OcpSolution, ShootingProblem

NAME = "ocp"
HELP = "multiple shooting (CasADi/IPOPT) vs the exact minimum-time recovery on FRS states"
#: relative tolerance of "the OCP time is not below the exact time": IPOPT's tolerance (1e-9,
#: scaled) and the RK4 defect (below 1e-6 of the state scale at these steps) are far below it
NOT_BELOW_TOL = 1e-6
#: memory of one result row (a dict of numbers) beside the trajectories [bytes]
ROW_BYTES = 4096


@dataclass(frozen=True)
class Config(RunOptions):
    """Settings of `sfe verify ocp` (the command's options of the same names).

    n : FRS states, the two corners included (None: 50; 8 with ``quick``)
    model, actuator : the pitch model and its lag set (None: the model file's own)
    N_intervals : shooting intervals; dt : step of the FRS sampler [s]; wraps : angle wraps
    naive : the rows report the naive start; per_motor : run the per-motor corner comparison
    """

    n: int | None = None
    model: str = "neutral"
    actuator: str | None = None
    N_intervals: int = 80
    dt: float = 0.001
    wraps: int = DEFAULT_WRAPS
    naive: bool = False
    per_motor: bool = True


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
    p.add_argument("--dt", type=positive_float, default=0.001,
                   help="step of the FRS sampler and the corner simulation [s] (0.001)")
    p.add_argument("--wraps", type=int_at_least(0), default=DEFAULT_WRAPS,
                   help=f"angle wraps searched by the OCP and the exact solver ({DEFAULT_WRAPS})")
    p.add_argument("--naive", action="store_true",
                   help="report the naive start in the rows (default: the analytic warm start); "
                   "both are always solved and summarized")
    p.add_argument("--no-per-motor", dest="per_motor", action="store_false",
                   help="skip the per-motor corner comparison of the five configurations")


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
        "max_rel_error": finite_or_none(rel[good].max()) if good.any() else None,
        "median_rel_error": finite_or_none(np.median(rel[good])) if good.any() else None,
        "median_solve_s": float(np.median([s.solve_s for s in sols])),
        "median_iterations": float(np.median([s.iterations for s in sols])),
        "statuses": {st: int(sum(s.status == st for s in sols))
                     for st in sorted({s.status for s in sols})},
    }


def _not_below(sols: dict[str, list[OcpSolution]], t_ref: np.ndarray) -> dict:
    """Check "the OCP time is never below the exact one" over every successful solve."""
    diffs = np.array([(s.time - t_ref[i]) / t_ref[i] for ss in sols.values()
                      for i, s in enumerate(ss) if s.success and np.isfinite(t_ref[i])])
    if diffs.size == 0:
        return {"held": None, "n_checked": 0, "n_below": 0, "min_rel_diff": None,
                "tolerance": NOT_BELOW_TOL}
    below = int(np.sum(diffs < -NOT_BELOW_TOL))
    return {"held": below == 0, "n_checked": int(diffs.size), "n_below": below,
            "min_rel_diff": float(diffs.min()), "max_rel_diff": float(diffs.max()),
            "tolerance": NOT_BELOW_TOL}


def _naive_direct_failures(direct: list[OcpSolution], t_ref: np.ndarray) -> dict:
    """Where the naive start without a feasibility phase failed: its last iterates."""
    failed = [i for i, s in enumerate(direct) if not s.success and np.isfinite(t_ref[i])]
    if not failed:
        return {"n_failed": 0}
    ratio = np.array([direct[i].t_f / t_ref[i] for i in failed])
    viol = np.array([direct[i].constraint_violation for i in failed])
    return {"n_failed": len(failed), "median_tf_over_exact": float(np.median(ratio)),
            "n_tf_below_half_exact": int(np.sum(ratio < 0.5)),
            "median_constraint_violation": float(np.median(viol))}


def _bang_bang(sols: list[OcpSolution], exact: MinTimeSolution) -> dict:
    """States whose controls are off a bound on at most one interval per exact switch."""
    held = 0
    ok = 0
    for i, s in enumerate(sols):
        if not s.success:
            continue
        ok += 1
        n_sw = len(exact.switches(i, min_arc=0.0))
        held += int(s.at_bound_fraction * s.N >= s.N - n_sw - 1e-9)
    return {"held_states": held, "n_checked": ok}


def _per_motor(opts, N: int, wraps: int) -> list[dict]:
    """Per-motor OCP at the two FRS corners of every configuration, beside the lumped time."""
    from ocp.shooting import ShootingProblem

    rows = []
    for name in progress(CONFIG_NAMES, opts, desc="per-motor"):
        m = load_model(name, opts.actuator)
        prob = ShootingProblem(m, N=N)
        for sign, label in ((+1, "up"), (-1, "down")):
            r = constant_input(m, sign, T_FRS, opts.dt)
            x0 = np.concatenate([[r.theta[0], r.q[0]], r.w[0]]) if m.has_lag else \
                np.array([r.theta[0], r.q[0]])
            a0 = float(m.moment(r.w[0])) / m.I_yy if m.has_lag else 0.0
            lumped = min_time(m.lumped(), r.theta[0], r.q[0], a0, wraps=wraps)[0]
            sol = prob.solve(x0, wraps=wraps)
            replay = {"replay_theta_deg": None, "replay_q_deg_s": None}
            if sol.success:
                sim = simulate(m, sol.u[:, None, :], sol.time / N, scheme="exact",
                               theta0=x0[0], q0=x0[1], w0=r.w[0] if m.has_lag else None)
                replay = {"replay_theta_deg": float(np.degrees(sim.theta[0] - sol.target_theta)),
                          "replay_q_deg_s": float(np.degrees(sim.q[0]))}
            rows.append({
                "config": name, "corner": label, "theta_deg": float(np.degrees(x0[0])),
                "q_deg_s": float(np.degrees(x0[1])), "a_rad_s2": a0,
                "M1_over_M2": m.M1 / m.M2,
                "tau_min_s": min(m.tau_s) if m.has_lag else None,
                "tau_max_s": max(m.tau_s) if m.has_lag else None,
                "t_per_motor_s": finite_or_none(sol.time),
                "t_lumped_analytic_s": finite_or_none(lumped.time),
                "target_theta_deg": float(np.degrees(sol.target_theta)),
                "lumped_target_theta_deg": float(np.degrees(lumped.target_theta)),
                "ratio": finite_or_none(sol.time / lumped.time), "status": sol.status,
                "success": sol.success, "iterations": sol.iterations, "solve_s": sol.solve_s,
                "build_s": prob.build_s, "switch_times_s": list(sol.switch_times),
                "at_bound_fraction": sol.at_bound_fraction, **replay})
    return rows


def _kink_pattern(rows: list[dict]) -> list[dict]:
    """Per configuration: the sign pattern the kink predicts against the ratios found.

    With ``M1 > M2`` the moment is convex in ``Uq`` and lies below the chord the lumped lag
    follows during a rotor transient: braking the nose-up corner (negative moment) should beat
    the lumped time (ratio < 1) and the nose-down corner lose (ratio > 1); ``M1 < M2`` the
    reverse. Checked only where both recoveries target theta = 0 (no flip).
    """
    out = []
    for name in dict.fromkeys(r["config"] for r in rows):
        rr = {r["corner"]: r for r in rows if r["config"] == name}
        up, down = rr.get("up"), rr.get("down")
        m12 = up["M1_over_M2"]
        pred_up_faster = m12 > 1.0
        ok = all(r is not None and r["ratio"] is not None and r["target_theta_deg"] == 0.0
                 and r["lumped_target_theta_deg"] == 0.0 for r in (up, down))
        held = None
        if ok and m12 != 1.0:
            held = bool((up["ratio"] < 1 < down["ratio"]) if pred_up_faster
                        else (down["ratio"] < 1 < up["ratio"]))
        out.append({"config": name, "M1_over_M2": m12,
                    "predicted": "up < 1 < down" if pred_up_faster else "down < 1 < up",
                    "ratio_up": up["ratio"], "ratio_down": down["ratio"], "held": held})
    return out


def _replay_check(rows: list[dict]) -> dict:
    th = [abs(r["replay_theta_deg"]) for r in rows if r["replay_theta_deg"] is not None]
    q = [abs(r["replay_q_deg_s"]) for r in rows if r["replay_q_deg_s"] is not None]
    if not th:
        return {"n": 0}
    box_th, box_q = np.degrees(SAFE_BOX[0]), np.degrees(SAFE_BOX[1])
    inside = sum(a < box_th and b < box_q for a, b in zip(th, q))
    return {"n": len(th), "inside_box": int(inside), "max_abs_theta_deg": float(max(th)),
            "max_abs_q_deg_s": float(max(q)), "box_theta_deg": float(box_th),
            "box_q_deg_s": float(box_q)}


def _check_size(opts, n: int, N: int, nx: int, wraps: int) -> None:
    """Refuse runs beyond the work limits before sampling or building anything."""
    cands = 2 * wraps + 1
    sol_bytes = 8.0 * ((N + 1) * (1 + nx) + N)
    memory = float(n) * (3 * sol_bytes + ROW_BYTES)
    # analytic: 1 call; naive: feasibility phase (<= 4) + 1; naive-direct: 1; per candidate
    mem_nlp, steps = shooting_work(nx, 1, N, float(n) * cands * 7)
    mem_frs, steps_frs = sample_work(n, T_FRS, opts.dt)
    memory += mem_nlp + mem_frs
    steps += steps_frs
    if opts.per_motor:
        mem_pm, steps_pm = shooting_work(6, 4, N, 2 * len(CONFIG_NAMES) * cands)
        memory, steps = max(memory, mem_pm), steps + steps_pm
    check_work(opts, f"verify ocp with {n} states x {N} intervals x {cands} targets",
               memory_bytes=memory, steps=steps)


def run(opts: Config) -> dict:
    n = opts.n if opts.n is not None else (8 if opts.quick else 50)
    N, wraps = opts.N_intervals, opts.wraps
    pm: PitchModel = load_model(opts.model, opts.actuator)
    lm = pm.lumped()
    no_lag = isinstance(lm, DoubleIntegrator)
    _check_size(opts, n, N, 2 if no_lag else 3, wraps)
    from ocp.shooting import ShootingProblem

    t_start = time.perf_counter()
    frs = sample(pm, T_FRS, n, sampler="switch", dt=opts.dt, seed=opts.seed)
    th, q, a = np.asarray(frs.theta), np.asarray(frs.q), np.asarray(frs.a)
    exact = min_time(lm, th, q, a, wraps=wraps)
    X = np.column_stack([th, q]) if no_lag else np.column_stack([th, q, a])
    prob = ShootingProblem(lm, N=N)
    sols = {}
    for warm in ("analytic", "naive"):
        sols[warm] = [prob.solve(x, warm=warm, wraps=wraps)
                      for x in progress(X, opts, desc=f"ocp {warm}")]
    direct = [prob.solve(x, warm="naive", direct=True, wraps=wraps)
              for x in progress(X, opts, desc="ocp naive-direct")]
    primary = "naive" if opts.naive else "analytic"
    other = "analytic" if primary == "naive" else "naive"
    rows = []
    for i, s in enumerate(sols[primary]):
        sn = sols[other][i]
        t_an = float(exact.time[i])
        rows.append({
            "theta_deg": float(np.degrees(th[i])), "q_deg_s": float(np.degrees(q[i])),
            "a_rad_s2": 0.0 if no_lag else float(a[i]),
            "t_ocp_s": finite_or_none(s.time), "t_analytic_s": finite_or_none(t_an),
            "rel_error": finite_or_none(abs(s.time - t_an) / t_an),
            "target_theta_deg": float(np.degrees(s.target_theta)),
            "target_theta_analytic_deg": float(np.degrees(exact.target_theta[i])),
            "status": s.status, "success": s.success, "solve_s": s.solve_s,
            "iterations": s.iterations, "warm": s.warm,
            "switch_times_s": list(s.switch_times),
            "switch_times_analytic_s": exact.switches(i, min_arc=0.0),
            "switch_error_intervals": _switch_error(s, exact, i),
            "at_bound_fraction": s.at_bound_fraction,
            "t_other_start_s": finite_or_none(sn.time), "status_other_start": sn.status,
        })
    st = {w: _stats(sols[w], exact.time) for w in sols}
    sw = [r["switch_error_intervals"] for r in rows]
    sw_ok = [e is not None and e <= 1.0 for e in sw]
    same_target = [r["target_theta_deg"] == r["target_theta_analytic_deg"]
                   for r in rows if r["success"]]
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
        "max_rel_error_warm": st["analytic"]["max_rel_error"],
        "median_rel_error_warm": st["analytic"]["median_rel_error"],
        "max_rel_error_naive": st["naive"]["max_rel_error"],
        "median_rel_error_naive": st["naive"]["median_rel_error"],
        "median_solve_s_warm": st["analytic"]["median_solve_s"],
        "median_solve_s_naive": st["naive"]["median_solve_s"],
        "median_iterations_warm": st["analytic"]["median_iterations"],
        "median_iterations_naive": st["naive"]["median_iterations"],
        "statuses_warm": st["analytic"]["statuses"],
        "statuses_naive": st["naive"]["statuses"],
        "switch_agreement_rate": float(np.mean(sw_ok)),
        "max_switch_error_intervals": finite_or_none(max((e for e in sw if e is not None),
                                               default=math.nan)),
        "median_at_bound_fraction": float(np.median([r["at_bound_fraction"] for r in rows])),
        "same_target_rate": float(np.mean(same_target)) if same_target else None,
        "n_flipped": int(np.sum(exact.wrap != np.round(th / (2 * np.pi)))),
        "check_not_below_exact": _not_below(sols, exact.time),
        "check_bang_bang": _bang_bang(sols[primary], exact),
        "naive_direct_failures": _naive_direct_failures(direct, exact.time),
        "acceptance_rel": ACCEPT_REL,
        "naive_tf_s": prob.naive_tf,
        "build_s": prob.build_s,
        "model": pm.name, "actuator": pm.actuator, "formulation": prob.form.name,
        "N_intervals": N, "T_frs_s": T_FRS, "dt_s": opts.dt, "wraps": wraps,
        "seed": opts.seed, "rows": rows,
    }
    if opts.per_motor:
        pmr = _per_motor(opts, N, wraps)
        ratios = [r["ratio"] for r in pmr if r["ratio"] is not None]
        taus = [t for r in pmr for t in (r["tau_min_s"], r["tau_max_s"]) if t is not None]
        result["per_motor"] = pmr
        result["per_motor_success_rate"] = float(np.mean([r["success"] for r in pmr]))
        result["per_motor_ratio_range"] = [min(ratios), max(ratios)] if ratios else None
        result["per_motor_tau_range_s"] = [min(taus), max(taus)] if taus else None
        result["per_motor_kink_pattern"] = _kink_pattern(pmr)
        result["per_motor_replay"] = _replay_check(pmr)
    result["wall_s"] = time.perf_counter() - t_start
    if opts.out:
        with io.staged(opts.out) as d:
            _report(d, result, prob, X, exact, sols)
    return result


# --------------------------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------------------------
def _report(out: Path, res: dict, prob: ShootingProblem, X, exact: MinTimeSolution,
            sols) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = res["rows"]
    no_lag = res["formulation"] == "no-lag"
    io.write_json(out / "ocp.json", res)
    io.write_csv(out / "ocp_rows.csv", rows, [k for k in rows[0] if not k.startswith("switch")]
                 + ["switch_error_intervals"])
    warm = sols["analytic"]
    io.write_npz(out / "ocp_trajectories.npz",
                 t=np.array([s.t for s in warm]), x=np.array([s.x for s in warm]),
                 u=np.array([s.u for s in warm]), x0=X, t_analytic=exact.time,
                 arc_u=exact.arc_u, arc_t=exact.arc_t,
                 target_theta_analytic=exact.target_theta,
                 state_names=np.array(prob.state_names),
                 params=io.dumps({k: res[k] for k in ("model", "actuator", "formulation",
                                                      "N_intervals", "T_frs_s", "dt_s",
                                                      "wraps", "seed")}))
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
    bx.axhline(100 * ACCEPT_REL, color="r", lw=0.8, ls="--",
               label=f"{100 * ACCEPT_REL:g} % acceptance")
    bx.set_xlabel("exact minimum time [s]")
    bx.set_ylabel("(t_ocp - t_analytic) / t_analytic [%]")
    bx.legend(fontsize=8)
    bx.grid(alpha=0.3)
    fig.suptitle(f"{res['model']} ({res['actuator']}), {res['formulation']}, "
                 f"N = {res['N_intervals']}")
    io.write_figure(out / "ocp_times.png", fig)
    # 2. trajectories (the two corners and two more states)
    pick = [i for i in range(min(len(warm), 4)) if warm[i].success and exact[i].success]
    names = ["u [rad/s^2]", "theta [deg]", "q [deg/s]", "a [rad/s^2]"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for c, i in enumerate(pick):
        s, col = warm[i], f"C{c}"
        t_ex, x_ex, u_ex = exact[i].trajectory(np.linspace(0.0, exact.time[i], 400))
        t_oc, x_oc, u_oc = s.trajectory()
        a_ex = u_ex[:, 0] if no_lag else x_ex[:, 2]
        a_oc = u_oc[:, 0] if no_lag else x_oc[:, 2]
        series_ocp = [u_oc[:, 0], np.degrees(x_oc[:, 0]), np.degrees(x_oc[:, 1]), a_oc]
        series_ex = [u_ex[:, 0], np.degrees(x_ex[:, 0]), np.degrees(x_ex[:, 1]), a_ex]
        for k, axk in enumerate(axes.flat):
            if k == 0:
                axk.step(t_oc, series_ocp[0], where="post", color=col, lw=1.4,
                         label=f"state {i}: OCP")
            else:
                axk.plot(t_oc, series_ocp[k], ".", ms=3, color=col)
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
    io.write_text(out / "ocp_report.md", markdown(res))


def _f(v, fmt: str) -> str:
    return "n/a" if v is None else format(v, fmt)


def _held(flag) -> str:
    return {True: "held", False: "did NOT hold", None: "could not be checked"}[flag]


def markdown(res: dict) -> str:
    """The Markdown report of a result of :func:`run`; every figure in it comes from ``res``."""
    nb = res["check_not_below_exact"]
    bb = res["check_bang_bang"]
    nd = res["naive_direct_failures"]
    start_rows = [("analytic warm", res["success_rate_warm"], res["max_rel_error_warm"],
                   res["median_rel_error_warm"], res["median_solve_s_warm"],
                   res["median_iterations_warm"]),
                  ("naive", res["success_rate_naive"], res["max_rel_error_naive"],
                   res["median_rel_error_naive"], res["median_solve_s_naive"],
                   res["median_iterations_naive"])]
    lines = [
        f"# OCP verification: {res['model']} ({res['actuator']}), {res['formulation']}",
        "",
        f"Direct multiple shooting (CasADi + IPOPT, RK4, N = {res['N_intervals']}) from "
        f"{res['n']} end states of the T = {res['T_frs_s']:g} s FRS (switch sampler, dt = "
        f"{res['dt_s']:g} s, seed {res['seed']}; states 0 and 1 are the constant-input "
        f"corners), towards the attitudes 2 pi k within {res['wraps']} wrap(s) of the nearest, "
        "compared with the exact minimum-time solution (`ocp.min_time`, same wraps). "
        f"The exact solution flips to another multiple of 360 deg for {res['n_flipped']} of "
        f"the {res['n']} states; the OCP kept the same target as the exact solution for "
        f"{_f(res['same_target_rate'], '.0%')} of its successful solves.",
        "",
        "| start | success | max rel. error | median rel. error | median solve [s] | "
        "median iterations |",
        "|---|---|---|---|---|---|",
    ]
    for name, ok, mx, med, sol_s, it in start_rows:
        lines.append(f"| {name} | {ok:.0%} | {_f(mx, '.2e')} | {_f(med, '.2e')} | "
                     f"{sol_s:.4f} | {it:.0f} |")
    acc = res["acceptance_rel"]
    worst = max((v for v in (res["max_rel_error_warm"], res["max_rel_error_naive"])
                 if v is not None), default=None)
    lines += [
        "",
        f"Largest relative error of any successful start: {_f(worst, '.2e')} "
        f"(acceptance {acc:.1%}: "
        f"{'met' if worst is not None and worst <= acc else 'NOT met'}).",
        "",
        f"The naive start is a linear state interpolation to the target, zero control and "
        f"t_f = {res['naive_tf_s']:.4g} s, followed by a feasibility phase at fixed t_f "
        "(doubled on failure) and the free-time solve. Without the feasibility phase (one "
        f"IPOPT call from the naive guess) the success rate is "
        f"{res['success_rate_naive_direct']:.0%} ({res['statuses_naive_direct']}).",
    ]
    if nd["n_failed"]:
        lines += [
            f"At the last iterate of those {nd['n_failed']} failed solves the median t_f is "
            f"{nd['median_tf_over_exact']:.3g} times the exact minimum time "
            f"({nd['n_tf_below_half_exact']} of them below half of it) and the median scaled "
            f"constraint residual is {nd['median_constraint_violation']:.2e}.",
        ]
    lines += [
        "",
        f"Build time of the NLP: {res['build_s']:.3f} s (once; every solve reuses it). "
        f"IPOPT statuses (warm): {res['statuses_warm']}; (naive): {res['statuses_naive']}.",
        "",
        f"Switch times agree with the exact ones within one interval for "
        f"{res['switch_agreement_rate']:.0%} of the states (largest difference "
        f"{_f(res['max_switch_error_intervals'], '.2f')} intervals). The median fraction of "
        f"intervals with the control at a bound is {res['median_at_bound_fraction']:.3f}. "
        "Expected: the discretized optimum is bang-bang except for one interval per switch "
        "(the intermediate value that gives the same impulse). This held for "
        f"{bb['held_states']} of the {bb['n_checked']} successful states.",
        "",
        "Expected: the OCP time is never below the exact one, since piecewise-constant "
        "controls on a uniform grid are a subset of the admissible controls. Over "
        f"{nb['n_checked']} successful solves (both starts) this {_held(nb['held'])} within "
        f"a relative tolerance of {nb['tolerance']:.0e}",
    ]
    if nb["n_checked"]:
        lines[-1] += (f": (t_ocp - t_exact) / t_exact ranged from {nb['min_rel_diff']:.2e} "
                      f"to {nb['max_rel_diff']:.2e}, {nb['n_below']} below the tolerance.")
    else:
        lines[-1] += "."
    lines += [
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
        lines += _per_motor_markdown(res, pm)
    return "\n".join(lines)


def _per_motor_markdown(res: dict, pm: list[dict]) -> list[str]:
    taus = res["per_motor_tau_range_s"]
    rep = res["per_motor_replay"]
    lines = [
        "## Per-motor model at the FRS corners",
        "",
        f"The five built-in configurations with actuator option {res['actuator']!s} "
        f"(independent of `--model`), N = {res['N_intervals']}, wraps {res['wraps']}.",
        "",
        "| config | corner | M1/M2 | theta [deg] | q [deg/s] | a [rad/s^2] | "
        "t per-motor [s] | target [deg] | t lumped analytic [s] | target [deg] | ratio | "
        "status | replay end theta [deg] / q [deg/s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in pm:
        lines.append(
            f"| {r['config']} | {r['corner']} | {r['M1_over_M2']:.3f} | {r['theta_deg']:.2f} | "
            f"{r['q_deg_s']:.1f} | {r['a_rad_s2']:.1f} | {_f(r['t_per_motor_s'], '.4f')} | "
            f"{r['target_theta_deg']:g} | {_f(r['t_lumped_analytic_s'], '.4f')} | "
            f"{r['lumped_target_theta_deg']:g} | {_f(r['ratio'], '.3f')} | {r['status']} | "
            f"{_f(r['replay_theta_deg'], '.3f')} / {_f(r['replay_q_deg_s'], '.3f')} |")
    rr = res["per_motor_ratio_range"]
    lines += [
        "",
        "![per-motor](ocp_per_motor.png)",
        "",
        f"Per-motor success {res['per_motor_success_rate']:.0%}; ratio per-motor / lumped "
        f"from {_f(rr[0] if rr else None, '.3f')} to {_f(rr[1] if rr else None, '.3f')}.",
        "",
        "The lumped model (science §1.3) replaces the four rotor lags by one lag with the mean "
        "time constant and treats the moment as linear in the lagging rotor speeds. The "
        "per-motor model differs by (i) individual time constants ("
        + (f"{taus[0]:.3f}-{taus[1]:.3f} s in this set" if taus else "none: no actuator lag")
        + "), (ii) the kinked moment, slope M1 for Uq > 0 and M2 for Uq < 0, (iii) the rotor "
        "speeds at the corner as its initial state, where the lumped model keeps only "
        "a = M/I_yy, and (iv) every rotor back at its hover trim speed at the end.",
        "",
        "Expected from (ii): with M1 > M2 the moment is convex in Uq and lies below the chord "
        "the lumped lag follows during a rotor transient, so braking the nose-up corner "
        "(negative moment) beats the lumped time (ratio < 1) and the nose-down corner loses "
        "(ratio > 1); with M1 < M2 the reverse. Checked where both recoveries target 0 deg:",
        "",
        "| config | M1/M2 | predicted | ratio up | ratio down | result |",
        "|---|---|---|---|---|---|",
    ]
    for k in res["per_motor_kink_pattern"]:
        lines.append(f"| {k['config']} | {k['M1_over_M2']:.3f} | {k['predicted']} | "
                     f"{_f(k['ratio_up'], '.3f')} | {_f(k['ratio_down'], '.3f')} | "
                     f"{_held(k['held'])} |")
    held = [k["held"] for k in res["per_motor_kink_pattern"] if k["held"] is not None]
    lines += ["", f"The predicted pattern held for {sum(held)} of the {len(held)} "
              "configurations where it could be checked."]
    if rep["n"]:
        lines += [
            "",
            "Replay: the OCP rotor commands simulated in the exact ZOH simulator (kinked "
            f"moment, no smoothing) end within {rep['max_abs_theta_deg']:.3f} deg and "
            f"{rep['max_abs_q_deg_s']:.3f} deg/s of the target; {rep['inside_box']} of "
            f"{rep['n']} end inside the safe box ({rep['box_theta_deg']:g} deg, "
            f"{rep['box_q_deg_s']:g} deg/s).",
        ]
    lines.append("")
    return lines
