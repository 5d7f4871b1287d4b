"""The report text of the study's verification parts (:mod:`verification.study_verify`),
rendered from the experiments' results."""

from __future__ import annotations

from verification.report import Report, verdict
from verification.study_config import StudyConfig

__all__ = ["render_ocp", "render_ocp_compare", "render_verification", "OCP_REL_TOL"]

#: an OCP time below the exact one by more than this (relative) would contradict optimality;
#: smaller differences are the transcription's and IPOPT's tolerances
OCP_REL_TOL = 1e-6


def render_ocp(cfg: StudyConfig, res, stats: dict) -> Report:
    """The OCP part's report from the :class:`~verification.experiment_config.ExperimentResult`
    of `sfe verify ocp` and its headline numbers."""
    rep = Report("")
    f = res.fields
    rep.text(f"CasADi direct multiple shooting (N = {f['N_intervals']} intervals) against the "
             f"exact two-switch solution, on {f['n']} states of the T = {f['T_frs_s']:g} s "
             f"FRS of {f['model']} ({f['actuator']}). Rerun with `sfe verify ocp --n "
             f"{cfg.ocp_n} --seed {cfg.seed} --out DIR`.")
    rep.table([stats], [(k, k) for k in stats], ".4g")
    rel = [(r["t_ocp_s"] - r["t_analytic_s"]) / r["t_analytic_s"] for r in res.rows
           if r.get("t_ocp_s") is not None and r.get("t_analytic_s")]
    if rel:
        below = sum(e < -OCP_REL_TOL for e in rel)
        rep.text(f"'The OCP time is never below the exact time' (by more than {OCP_REL_TOL:g}"
                 f" relative) {verdict(below == 0)}: {below} of {len(rel)} solved states are "
                 f"below it; (t_ocp - t_exact) / t_exact ranges from {min(rel):+.2e} to "
                 f"{max(rel):+.2e}.")
    pm = f.get("per_motor") or []
    ratios = [r["ratio"] for r in pm if r.get("ratio") is not None]
    if pm:
        text = ("Per-motor 6-state problem (four rotor commands, the four lags, the piecewise "
                "moment) at the FRS corners of every configuration, beside the lumped analytic "
                "time (ratio = per-motor / lumped).")
        if ratios:
            text += (f" Ratios from {min(ratios):.4f} to {max(ratios):.4f}: the per-motor "
                     f"optimum is faster at {sum(x < 1 for x in ratios)} and slower at "
                     f"{sum(x > 1 for x in ratios)} of {len(ratios)} corners.")
        rep.text(text)
        rep.table(pm, [("config", "config"), ("corner", "corner"), ("theta_deg", "theta [deg]"),
                       ("q_deg_s", "q [deg/s]"), ("t_per_motor_s", "per-motor t_f [s]"),
                       ("t_lumped_analytic_s", "lumped analytic [s]"), ("ratio", "ratio"),
                       ("status", "status")], ".4g")
    return rep


def render_verification(cfg: StudyConfig, res: dict, lumped_model: str) -> Report:
    """The verification part's report from the experiments' results
    (:class:`~verification.experiment_config.ExperimentResult` by key: frs_mc, brs_grid, and
    with the level sets levelset, levelset_lumped)."""
    rep = Report("")
    mode = "--quick" if cfg.verify_quick else "default sizes"
    rep.text(f"Double-integrator verification, `sfe verify NAME --seed {cfg.seed}` at {mode}.")
    from verification.experiments.frs_mc import findings

    fm = res["frs_mc"]
    rep.heading("MC FRS against the closed form", 3)
    rep.text(" ".join(findings(fm.to_json())))
    rep.table(fm.rows, [("sampler", "sampler"), ("scheme", "scheme"), ("n_traj", "n_traj"),
                           ("T_s", "T [s]"), ("dt_s", "dt [s]"),
                           ("area_error_pct_mean", "area error [%]"),
                           ("area_error_pct_std", "std [%]"),
                           ("hausdorff_norm_mean", "Hausdorff / area")], ".3g")
    bg = res["brs_grid"]
    rep.heading("Grid BRS against the closed form", 3)
    rows = bg.rows
    sets = sorted({T for r in rows for T in r.get("n_wrong_by_T", {})}, key=float)
    opt = [r for r in rows if r["law"] == "optimal"]
    thesis = [r for r in rows if r["law"] == "thesis"]
    text = f"Wrongly classified grid states over the sets T = {', '.join(sets)} s."
    if opt:
        text += f" Exact law (event-based): {sum(r['n_wrong'] for r in opt)} wrong in all."
    if thesis:
        best = min(thesis, key=lambda r: r["n_wrong"])
        text += (f" Thesis law: fewest wrong ({best['n_wrong']}) at margin "
                 f"{best['margin_dt']:g} dt (spacing {best['spacing']:g}, dt {best['dt_s']:g}).")
    rep.text(text)
    rep.table(rows, [("law", "law"), ("spacing", "spacing"), ("dt_s", "dt [s]"),
                     ("margin_dt", "margin [dt]"), ("n_wrong", "wrong"),
                     ("n_total", "total"), ("pct_wrong", "% wrong"),
                     ("err_median_s", "time error median [s]"), ("err_p95_s", "p95 [s]"),
                     ("err_max_dt", "max [dt]")], ".3g")
    rep.text("Return time at every node against the closed form (`sfe verify brs-grid` gives "
             "the error maps): " + "; ".join(
                 f"{c['claim']}: {verdict(c['held'])} ({c['detail']})" for c in bg.checks)
             + ".")
    if "levelset" in res:
        ls = res["levelset"]
        rep.heading("Level-set baseline against the closed form", 3)
        rows = ls.rows
        if rows:
            rep.table(rows, [(k, k) for k in rows[0] if not isinstance(rows[0][k], (dict,
                                                                                     list))],
                      ".3g")
        lumped = res["levelset_lumped"]
        rep.heading(f"3-D level-set baseline: lumped lag model ({lumped_model}, default "
                    "lags)", 3)
        rep.text("BRS against the exact two-switch solver (`t* <= T`) and FRS from hover "
                 "against the MC switch sampler, on (theta, q, a) grids of N^3 nodes: nodes "
                 "misclassified (% of the reference's) and the a = 0 slice's area error. "
                 f"Rerun with `sfe verify levelset --system lumped --model {lumped_model}"
                 + (" --quick" if cfg.verify_quick else "") + " --out DIR`.")
        rep.text(" ".join(f"{c['claim']}: {verdict(c['held'])} ({c['detail']})."
                          for c in lumped.checks))
        rep.table(lumped.rows, [("set", "set"), ("method", "method"), ("N", "N"),
                                   ("T_s", "T [s]"), ("missed_pct", "missed [%]"),
                                   ("extra_pct", "extra [%]"),
                                   ("misclassified_pct", "misclassified [%]"),
                                   ("slice_0_area_error_pct", "a = 0 area error [%]"),
                                   ("wall_s", "wall [s]")], ".3g")
    return rep


def render_ocp_compare(cc, res: dict, name: str) -> Report:
    """The OCP-comparison part's report from :func:`verification.ocp_compare.compare`'s
    result ``res`` with the config ``cc``, on model ``name``."""
    from verification.ocp_compare_report import (
        conclusions,
        convergence_conclusions,
        pareto_figure,
    )

    rep = Report("")
    starts = {"analytic": "the warm (exact)", "naive": "naive", "previous": "previous-state"}
    rep.text(f"Each of {len(cc.parsed())} OCP methods ("
             + "; ".join(f"{m.name}: {m.describe()}" for m in cc.parsed())
             + f") solves {cc.n} end states of the T = {res['T_frs_s']:g} s FRS of "
             f"{res['model']} ({res['actuator']}, lumped model) on N = {cc.N} intervals from "
             + ", ".join(starts[s] for s in cc.starts) + " starts, against the exact two-switch "
             f"time. Rerun larger with `sfe compare-ocp --model {name} --n 50 --out DIR`.")
    rows = [r for r in res["summary"] if r["applicable"]]
    rep.table(rows, [("method", "method"), ("start", "start"),
                     ("success_rate", "optimal rate"), ("failed_states", "failed states"),
                     ("local_min_states", "local minima"), ("max_rel_error", "max rel. error"),
                     ("median_iterations", "median iterations"),
                     ("median_solve_s", "median solve [s]"), ("build_s", "build [s]")], ".3g")
    for text in conclusions(res) + convergence_conclusions(res):
        rep.text(text.replace("**", ""))
    conv = [{"method": c["method"], **{f"N = {g['N']}": g.get("median_rel_error")
                                       for g in c["grid"]},
             "order (time)": c["order_time"], "order (switch)": c["order_switch"]}
            for c in res["convergence"]]
    rep.table(conv, spec=".3g")
    rep.add_figure("ocp_compare_pareto.png", pareto_figure(res),
                   "accuracy against solve time per method and N (warm start)")
    return rep
