"""The report text of the study's probabilistic-envelope part
(:mod:`verification.study_uncertain`), rendered from its results."""

from __future__ import annotations

from verification.report import Report
from verification.uncertainty import probability_figure, regions_of

__all__ = ["render_uncertain", "levels_text"]


def levels_text() -> str:
    """The probability levels as prose, ``5, 50 and 95 %`` (from :data:`LEVELS`)."""
    from reach.probabilistic import LEVELS

    pct = [f"{100 * lv:g}" for lv in LEVELS]
    return (", ".join(pct[:-1]) + " and " + pct[-1] if len(pct) > 1 else pct[0]) + " %"


def render_uncertain(cfg, act: str, n_draws: int, rows: list[dict], runs: dict,
                     skipped: list[str], back: dict | None) -> Report:
    """The part's report: the FRS regions of every model (``rows``, ``runs`` by name) and the
    return-time run ``back`` of the shown model (None: no model had a covariance; see
    :func:`_returns_text`)."""
    rep = Report("")
    if not runs:
        rep.text("No studied model carries a parameter covariance: no probabilistic envelope.")
        return rep
    show = "neutral" if "neutral" in runs else next(iter(runs))
    run = runs[show]
    rep.text(f"Parameter uncertainty ({act} actuator set): {n_draws} draws of (M0, M1, M2) "
             f"from each model's covariance (for the built-in models the thesis', science "
             f"§1.4), the FRS at T = {cfg.T:g} s of each draw with the same {cfg.n_traj} "
             f"inputs ({run.u.params['scheme']} integration), its convex hull, and the regions "
             f"of the states held by at least {levels_text()} of the draws' sets. Rerun with "
             f"`sfe frs --model M --uncertain {n_draws} --out DIR`.")
    if skipped:
        rep.text(f"Without a covariance, skipped: {', '.join(skipped)}.")
    widest = max(rows, key=lambda r: r["hausdorff_50pct"] or 0.0)
    rep.text(f"The 50 % region lies within a Hausdorff distance of "
             f"{widest['hausdorff_50pct']:.3g} (rad, rad/s) of the nominal set for every model "
             f"(largest: {widest['model']}); the 5 % to 95 % areas span "
             + ", ".join(f"{r['model']} {r['area_95pct_rad2_s']:.3g}-{r['area_5pct_rad2_s']:.3g}"
                         for r in rows) + " rad^2/s.")
    rep.table(rows, [(k, k) for k in rows[0]], ".4g")
    rep.add_figure("uncertain_frs.png", probability_figure(
        [(f"{show}: P_FRS({cfg.T:g} s)", run.frs, run.nominal, regions_of(run))]),
        f"Probabilistic FRS of {show}: fraction of draws, contours 5/50/95 %, nominal dashed")
    rep.text(_returns_text(run.model.name, back))
    rep.add_figure("uncertain_sfe.png", probability_figure(
        [(f"{show}: P(t <= {back['T_back']:g} s)", back["run"].brs, None),
         (f"{show}: P_SFE", back["run"].sfe, back["run"].nominal)]),
        f"Probabilistic BRS and SFE of {show} (slice a = 0)")
    return rep


def _returns_text(name: str, back: dict) -> str:
    """The return-time run's sentences: ``back`` holds its summary
    (:func:`~verification.uncertainty.brs_summary`), draws, grid nodes and ``T_back`` [s]."""
    s, n_draws, nodes, T_back = back["summary"], back["n_draws"], back["nodes"], back["T_back"]
    q50 = s["return_time_quantiles_s"]["50"]
    med = {k: ("-" if q50[k] is None else f"{q50[k]:.3f}") for k in ("min", "max")}
    a, reg = s["sfe_node_area_rad2_s"], [r["area_rad2_s"] for r in s["sfe"]]
    return (f"Return times of {name}: the exact law's time to hover of each of "
            f"{n_draws} draws on a {nodes} x {nodes} grid "
            f"over the FRS (slice a = 0). Over the {s['n_frs_nodes']} nodes some draw's FRS "
            f"holds, the median return time runs from {med['min']} to {med['max']} s "
            f"({q50['n_not_returned']} nodes not returned) and the 5-95 % spread is at most "
            f"{s['max_spread_5_95_s'] or float('nan'):.3g} s. The draws' SFE with "
            f"T_B = {T_back:g} s, counted by grid nodes, has area {a['5']:.3g} / "
            f"{a['50']:.3g} / {a['95']:.3g} rad^2/s at its 5 / 50 / 95 % quantiles (nominal "
            f"{a['nominal']:.3g}); the regions held by 5 / 50 / 95 % of the draws' SFEs have "
            f"{reg[0]:.3g} / {reg[1]:.3g} / {reg[2]:.3g} rad^2/s, their contours placed to "
            f"about one grid cell ({s['cell_rad2_s']:.2g} rad^2/s).")
