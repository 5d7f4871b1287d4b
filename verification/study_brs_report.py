"""The report text of the study's return-time parts (:mod:`verification.study_brs`), rendered
from their results."""

from __future__ import annotations

import numpy as np

from ocp.feedback import ExactLaw, ThesisLaw
from ocp.target import DEFAULT_WRAPS, SAFE_Q, SAFE_THETA
from reach.plant import THESIS_SCHEME
from verification import io
from verification.plots import return_time_figure
from verification.report import Report
from verification.study_config import StudyConfig

__all__ = ["render_brs", "render_brs_maps", "rotor_state_sentence", "law_label", "SCHEME",
           "T_MAX_RETURN", "T_MAX_MAP", "MAP_HORIZONS"]

#: the return-time part reproduces the thesis' BRS: its FRS states and closed loops integrate
#: with the thesis' scheme, by name
SCHEME = THESIS_SCHEME
#: time limits of the closed-loop returns [s]
T_MAX_RETURN = 3.0
T_MAX_MAP = 2.0
#: horizons of the BRS maps [s]
MAP_HORIZONS = (0.1, 0.2, 0.3)


def law_label(law: ThesisLaw | ExactLaw) -> str:
    """``"thesis"`` or ``"exact, wraps K"``."""
    return "thesis" if isinstance(law, ThesisLaw) else f"exact, wraps {law.wraps}"


def rotor_state_sentence(gap: float) -> str:
    """What the largest gap (a fraction) between the end states inside the plane set and
    those that return from their own state says about the rotor state."""
    if gap > 0:
        return (f"The share of end states inside the plane set and the share that return from "
                f"their own state differ by up to {100 * gap:.1f} percentage points: the rotor "
                "state at the end of the window, which the a = 0 slice ignores, changes the "
                "return time of those states.")
    return ("The share of end states inside the plane set equals the share that return from "
            "their own state in every row: here the rotor state at the end of the window, "
            "which the a = 0 slice ignores, changes no verdict.")


def _separation(laws: list) -> str:
    """The sentence on what the exact-law columns separate, if the run has them."""
    from ocp.feedback import ExactLaw, ThesisLaw

    wraps = {law.wraps for law in laws if isinstance(law, ExactLaw)}
    if any(isinstance(law, ThesisLaw) for law in laws) and 0 in wraps and len(wraps) > 1:
        return ("The exact columns separate the two improvements over the thesis law: the "
                "exact law alone (no flips), then the angle flips. ")
    return ""


def render_brs(cfg: StudyConfig, act: str, res) -> Report:
    """The return-time part's report from its :class:`~verification.study_brs.BrsPart`."""
    rep = Report("")
    rep.text(_brs_intro(cfg, act, res.laws))
    rows = res.rows
    rep.blocks.append(("table", ["model", "law", "wraps", "min [s]", "median [s]", "p95 [s]",
                                 "max [s]", "states", "not recovered"],
                       [[r["model"], r["law"], "-" if r["wraps"] is None else str(r["wraps"])]
                        + [f"{r[k]:.3f}" if r[k] is not None else "-"
                           for k in ("min_s", "median_s", "p95_s", "max_s")]
                        + [str(r["n_states"]), str(r["n_unrecovered"])] for r in rows]))
    if res.effects:
        _effects_text(rep, res.effects)
    for name, panels in res.panels.items():
        rep.add_figure(f"brs_{io.safe_name(name)}.png", return_time_figure(panels),
                       f"Return times, {name}")
    return rep


def _brs_intro(cfg: StudyConfig, act: str, laws_used: list) -> str:
    """The part's first paragraph: the states, the plant and each law."""
    parts = []
    for law in laws_used:
        if isinstance(law, ThesisLaw):
            parts.append(f"thesis: bang toward the thesis surface, trim on it (margin "
                         f"{law.margin:g} dt)")
        else:
            target = ("to the multiple of 2 pi nearest the start angle (no flips)"
                      if law.wraps == 0 else f"to the fastest multiple of 2 pi within "
                      f"{law.wraps} of the nearest one (flips)")
            parts.append(f"exact, wraps {law.wraps}: the exact time-optimal law re-planned every"
                         f" {1e3 * law.replan:g} ms, {target}")
    return (f"Return times of T = {cfg.T:g} s FRS end states ({cfg.brs_n_traj} per model, "
             f"seed {cfg.seed}) until the safe box |theta| < {np.degrees(SAFE_THETA):g} deg, "
             f"|q| < {np.degrees(SAFE_Q):g} deg/s. Plant: the per-motor pitch model with the "
             f"{act} actuator set at dt = {cfg.dt:g} s, {SCHEME} integration (the thesis' scheme); "
             "the laws act on its lumped model. "
             + "; ".join(parts) + f". Time limit {T_MAX_RETURN:g} s. "
             + _separation(laws_used)
             + f"Rerun with `sfe brs --model M --law L --wraps K --scheme {SCHEME}`.")


def _effects_text(rep: Report, effects: list[dict]) -> None:
    """The per-state effect of each improvement, as text and a table after the intro."""
    sentences = []
    for e in effects:
        if e["n_both"] == 0:
            sentences.append(f"{e['model']}, {e['effect']}: no state recovered by both")
            continue
        sentences.append(
            f"{e['model']}, {e['effect']} ({e['from']} -> {e['to']}): median change "
            f"{e['median_change_s']:+.4f} s ({e['median_change_pct']:+.1f} %) over "
            f"{e['n_both']} states recovered by both, {e['n_faster']} faster, "
            f"{e['n_slower']} slower, largest saving {e['max_saving_s']:.4f} s")
    rep.blocks.append(("p", "Effect of each improvement, per state: "
                          + "; ".join(sentences) + "."))
    rep.blocks.append(("table", ["model", "effect", "median change [s]",
                                    "median change [%]", "faster", "slower"],
                          [[e["model"], e["effect"]]
                           + ([f"{e['median_change_s']:+.4f}",
                               f"{e['median_change_pct']:+.1f}"] if e["n_both"] else
                              ["-", "-"]) + [str(e["n_faster"]), str(e["n_slower"])]
                           for e in effects]))


def render_brs_maps(cfg: StudyConfig, act: str, res, grid: tuple) -> Report:
    """The BRS-map part's report from its :class:`~verification.study_brs.BrsMapsPart`;
    ``grid`` is (theta half-width [deg], q half-width [deg/s], nodes per axis)."""
    from verification.plots import return_time_map_figure

    MAP_THETA_DEG, MAP_Q_DEG_S, MAP_NODES = grid
    rows, maps, margin = res.rows, res.maps, res.margin
    rep = Report("")
    rep.text(f"Grid BRS of the lumped model ({act} actuator set) over theta in "
             f"[-{MAP_THETA_DEG:g}, {MAP_THETA_DEG:g}] deg, q in [-{MAP_Q_DEG_S:g}, "
             f"{MAP_Q_DEG_S:g}] deg/s at a = 0 ({MAP_NODES} x {MAP_NODES} nodes): the exact "
             f"solver's time to hover (wraps {DEFAULT_WRAPS}), and the thesis law in closed loop"
             f" (lumped plant, dt = {cfg.dt:g} s, margin {margin:g} dt, limit {T_MAX_MAP:g} s) "
             "until the safe box. BRS(T) areas in rad^2/s; rerun with "
             "`sfe brs-map --model M --law optimal|thesis`.")
    edge = [(r["model"], r["T_s"]) for r in rows
            if r["exact_reaches_edge"] or r["thesis_reaches_edge"]]
    rep.text("No BRS(T) reaches the edge of the map, so every area is the full set's."
             if not edge else
             f"{len(edge)} of {len(rows)} rows have a BRS(T) that reaches the map's edge ("
             + ", ".join(f"{m} T = {T:g} s" for m, T in edge) + "): their areas are lower "
             "bounds of the set's area.")
    smaller = [r for r in rows if r["thesis_area_rad2_s"] <= r["exact_area_rad2_s"]]
    rep.text(f"The thesis law's BRS(T) is no larger than the exact one in {len(smaller)} of "
             f"{len(rows)} rows.")
    rep.table(rows, [(k, k) for k in rows[0]], ".4g")
    show = "neutral" if "neutral" in maps else next(iter(maps))
    ex, tl = maps[show]
    rep.add_figure("brs_maps.png", return_time_map_figure(
        [(f"{show}: exact time to hover", ex), (f"{show}: thesis law to the safe box", tl)],
        MAP_HORIZONS), f"Return-time maps and BRS(T) contours, {show}")
    return rep
