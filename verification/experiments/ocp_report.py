"""The report of `sfe verify ocp` (:mod:`verification.experiments.ocp`): its files, figures and
Markdown, every sentence computed from the run's result."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ocp.lumped import MinTimeSolution
from verification import io
from verification.ocp_vs_exact import ACCEPT_REL, T_FRS
from verification.report import number, verdict

__all__ = ["write_report", "markdown"]


def write_report(out: Path, res: dict, prob, X, exact: MinTimeSolution, sols) -> None:
    """Write the JSON, the CSV of the rows, the NPZ of the warm-started trajectories, the
    figures and the Markdown report of a `sfe verify ocp` run into ``out``."""
    rows = res["rows"]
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
    io.write_figure(out / "ocp_times.png", _times_figure(res, exact, sols))
    io.write_figure(out / "ocp_trajectories.png",
                    _trajectories_figure(warm, exact, res["formulation"] == "no-lag"))
    io.write_figure(out / "ocp_bang_bang.png", _bang_bang_figure(res, warm, exact))
    if res.get("per_motor", []):
        io.write_figure(out / "ocp_per_motor.png", _per_motor_figure(res))
    io.write_text(out / "ocp_report.md", markdown(res))


def _times_figure(res: dict, exact: MinTimeSolution, sols):
    """OCP against exact times, and their relative difference, for both starts."""
    from verification.plots import plt  # the CLI has selected Agg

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
    return fig


def _trajectories_figure(warm: list, exact: MinTimeSolution, no_lag: bool):
    """The two corners and two more states: OCP (steps, dots) against exact (lines)."""
    from verification.plots import plt  # the CLI has selected Agg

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
    return fig


def _bang_bang_figure(res: dict, warm: list, exact: MinTimeSolution):
    """Fraction of intervals at a bound against one interval off it per exact switch."""
    from verification.plots import plt  # the CLI has selected Agg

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
    return fig


def _per_motor_figure(res: dict):
    """Per-motor OCP times against the lumped exact times at the FRS corners."""
    from verification.plots import plt  # the CLI has selected Agg

    pm_rows = res["per_motor"]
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
    return fig


def markdown(res: dict) -> str:
    """The Markdown report of a result of :func:`run`; every figure in it comes from ``res``."""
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
        f"{number(res['same_target_rate'], '.0%')} of its successful solves.",
        "",
        "| start | success | max rel. error | median rel. error | median solve [s] | "
        "median iterations |",
        "|---|---|---|---|---|---|",
    ]
    for name, ok, mx, med, sol_s, it in start_rows:
        lines.append(f"| {name} | {ok:.0%} | {number(mx, '.2e')} | {number(med, '.2e')} | "
                     f"{sol_s:.4f} | {it:.0f} |")
    lines += _starts_markdown(res) + _checks_markdown(res) + [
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


def _starts_markdown(res: dict) -> list[str]:
    """The acceptance of the largest error and the naive start's feasibility phase."""
    nd = res["naive_direct_failures"]
    lines: list[str] = []
    acc = res["acceptance_rel"]
    worst = max((v for v in (res["max_rel_error_warm"], res["max_rel_error_naive"])
                 if v is not None), default=None)
    lines += [
        "",
        f"Largest relative error of any successful start: {number(worst, '.2e')} "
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
    return lines


def _checks_markdown(res: dict) -> list[str]:
    """Build time, statuses, switch agreement and the two optimality checks."""
    nb = res["check_not_below_exact"]
    bb = res["check_bang_bang"]
    lines: list[str] = []
    lines += [
        "",
        f"Build time of the NLP: {res['build_s']:.3f} s (once; every solve reuses it). "
        f"IPOPT statuses (warm): {res['statuses_warm']}; (naive): {res['statuses_naive']}.",
        "",
        f"Switch times agree with the exact ones within one interval for "
        f"{res['switch_agreement_rate']:.0%} of the states (largest difference "
        f"{number(res['max_switch_error_intervals'], '.2f')} intervals). The median fraction of "
        f"intervals with the control at a bound is {res['median_at_bound_fraction']:.3f}. "
        "Expected: the discretized optimum is bang-bang except for one interval per switch "
        "(the intermediate value that gives the same impulse). This held for "
        f"{bb['held_states']} of the {bb['n_checked']} successful states.",
        "",
        "Expected: the OCP time is never below the exact one, since piecewise-constant "
        "controls on a uniform grid are a subset of the admissible controls. Over "
        f"{nb['n_checked']} successful solves (both starts) this {verdict(nb['held'])} within "
        f"a relative tolerance of {nb['tolerance']:.0e}",
    ]
    if nb["n_checked"]:
        lines[-1] += (f": (t_ocp - t_exact) / t_exact ranged from {nb['min_rel_diff']:.2e} "
                      f"to {nb['max_rel_diff']:.2e}, {nb['n_below']} below the tolerance.")
    else:
        lines[-1] += "."
    return lines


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
            f"{r['q_deg_s']:.1f} | {r['a_rad_s2']:.1f} | {number(r['t_per_motor_s'], '.4f')} | "
            f"{r['target_theta_deg']:g} | {number(r['t_lumped_analytic_s'], '.4f')} | "
            f"{r['lumped_target_theta_deg']:g} | {number(r['ratio'], '.3f')} | {r['status']} | "
            f"{number(r['replay_theta_deg'], '.3f')} / {number(r['replay_q_deg_s'], '.3f')} |")
    rr = res["per_motor_ratio_range"]
    lines += [
        "",
        "![per-motor](ocp_per_motor.png)",
        "",
        f"Per-motor success {res['per_motor_success_rate']:.0%}; ratio per-motor / lumped "
        f"from {number(rr[0] if rr else None, '.3f')} to {number(rr[1] if rr else None, '.3f')}.",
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
                     f"{number(k['ratio_up'], '.3f')} | {number(k['ratio_down'], '.3f')} | "
                     f"{verdict(k['held'])} |")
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
