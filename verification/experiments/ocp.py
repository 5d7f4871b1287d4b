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
from typing import TYPE_CHECKING

import numpy as np

from ocp.lumped import MinTimeSolution, min_time
from ocp.settings import shooting_work
from ocp.target import DEFAULT_WRAPS, SAFE_BOX
from reach.frs import sample_work
from reach.simulate import constant_input, simulate
from sysid.models import ACTUATOR_SETS, CONFIG_NAMES, DoubleIntegrator, PitchModel, load_model
from verification import io
from verification.cli_common import check_work, int_at_least, positive_float, progress
from verification.experiment_config import ExperimentResult, RunOptions
from verification.experiments.ocp_report import write_report
from verification.ocp_vs_exact import (
    ACCEPT_REL,
    T_FRS,
    FrsStates,
    finite_or_none,
    frs_states,
    switch_error_s,
)

if TYPE_CHECKING:  # casadi is imported only when the experiment runs (fast `sfe` start-up)
    from ocp.shooting import OcpSolution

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
    """Largest switch-time difference in intervals of the OCP grid; None if the counts differ
    or the solve failed."""
    if not sol.success:
        return None
    h = sol.time / sol.N
    err = switch_error_s(sol, exact.switches(i, min_arc=0.01 * h))
    return None if err is None else err / h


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


def _rows(sols: list[OcpSolution], other: list[OcpSolution], frs: FrsStates) -> list[dict]:
    """One row per state: the reported start's solve against the exact solution, with the
    other start's time and status."""
    th, q, a = frs.states[:, 0], frs.states[:, 1], np.asarray(frs.sample.a)
    exact = frs.exact
    rows = []
    for i, s in enumerate(sols):
        sn = other[i]
        t_an = float(exact.time[i])
        rows.append({
            "theta_deg": float(np.degrees(th[i])), "q_deg_s": float(np.degrees(q[i])),
            "a_rad_s2": 0.0 if frs.no_lag else float(a[i]),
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
    return rows


def _summary(sols: dict, direct: list, primary: str, rows: list[dict], frs: FrsStates
             ) -> dict:
    """Rates, errors, costs and checks of both starts (the keys of the JSON result)."""
    exact = frs.exact
    st = {w: _stats(sols[w], exact.time) for w in sols}
    sw = [r["switch_error_intervals"] for r in rows]
    same_target = [r["target_theta_deg"] == r["target_theta_analytic_deg"]
                   for r in rows if r["success"]]
    out = {k: st[primary][k] for k in ("success_rate", "max_rel_error", "median_rel_error",
                                      "median_solve_s")}
    out.update({
        "start": primary,
        "success_rate_warm": st["analytic"]["success_rate"],
        "success_rate_naive": st["naive"]["success_rate"],
        "success_rate_naive_direct": float(np.mean([s.success for s in direct])),
        "statuses_naive_direct": _stats(direct, exact.time)["statuses"]})
    for w, tag in (("analytic", "warm"), ("naive", "naive")):
        out.update({f"max_rel_error_{tag}": st[w]["max_rel_error"],
                    f"median_rel_error_{tag}": st[w]["median_rel_error"]})
    for key in ("median_solve_s", "median_iterations", "statuses"):
        out.update({f"{key}_warm": st["analytic"][key], f"{key}_naive": st["naive"][key]})
    out.update({
        "switch_agreement_rate": float(np.mean([e is not None and e <= 1.0 for e in sw])),
        "max_switch_error_intervals": finite_or_none(max((e for e in sw if e is not None),
                                                         default=math.nan)),
        "median_at_bound_fraction": float(np.median([r["at_bound_fraction"] for r in rows])),
        "same_target_rate": float(np.mean(same_target)) if same_target else None,
        "n_flipped": int(np.sum(exact.wrap != np.round(frs.states[:, 0] / (2 * np.pi)))),
        "check_not_below_exact": _not_below(sols, exact.time),
        "check_bang_bang": _bang_bang(sols[primary], exact),
        "naive_direct_failures": _naive_direct_failures(direct, exact.time),
        "acceptance_rel": ACCEPT_REL})
    return out


def _per_motor_summary(pmr: list[dict]) -> dict:
    """The per-motor rows and their rates, ranges and checks."""
    ratios = [r["ratio"] for r in pmr if r["ratio"] is not None]
    taus = [t for r in pmr for t in (r["tau_min_s"], r["tau_max_s"]) if t is not None]
    return {"per_motor": pmr,
            "per_motor_success_rate": float(np.mean([r["success"] for r in pmr])),
            "per_motor_ratio_range": [min(ratios), max(ratios)] if ratios else None,
            "per_motor_tau_range_s": [min(taus), max(taus)] if taus else None,
            "per_motor_kink_pattern": _kink_pattern(pmr),
            "per_motor_replay": _replay_check(pmr)}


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
            a0 = float(m.moment(r.w[0])) / m.inertia if m.has_lag else 0.0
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


def run(opts: Config) -> ExperimentResult:
    """Solve the FRS states of ``opts.model`` from every start against the exact solutions
    (module docstring); writes the report into ``opts.out``."""
    n = opts.n if opts.n is not None else (8 if opts.quick else 50)
    N, wraps = opts.N_intervals, opts.wraps
    pm: PitchModel = load_model(opts.model, opts.actuator)
    _check_size(opts, n, N, 2 if isinstance(pm.lumped(), DoubleIntegrator) else 3, wraps)
    from ocp.shooting import ShootingProblem

    t_start = time.perf_counter()
    frs = frs_states(pm, n, seed=opts.seed, dt=opts.dt, wraps=wraps)
    prob = ShootingProblem(pm.lumped(), N=N)
    sols = {warm: [prob.solve(x, warm=warm, wraps=wraps)
                   for x in progress(frs.states, opts, desc=f"ocp {warm}")]
            for warm in ("analytic", "naive")}
    direct = [prob.solve(x, warm="naive", direct=True, wraps=wraps)
              for x in progress(frs.states, opts, desc="ocp naive-direct")]
    primary = "naive" if opts.naive else "analytic"
    rows = _rows(sols[primary], sols["analytic" if primary == "naive" else "naive"], frs)
    result = {"n": n, **_summary(sols, direct, primary, rows, frs), "naive_tf_s": prob.naive_tf,
              "build_s": prob.build_s, "model": pm.name, "actuator": pm.actuator,
              "formulation": prob.form.name, "N_intervals": N, "T_frs_s": T_FRS,
              "dt_s": opts.dt, "scheme": frs.sample.params["scheme"], "wraps": wraps,
              "seed": opts.seed, "rows": rows}
    if opts.per_motor:
        result.update(_per_motor_summary(_per_motor(opts, N, wraps)))
    result["wall_s"] = time.perf_counter() - t_start
    if opts.out:
        with io.staged(opts.out) as d:
            write_report(d, result, prob, frs.states, frs.exact, sols)
    return ExperimentResult.of(result)
