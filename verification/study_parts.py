"""The parts of `sfe study`, each a function ``StudyConfig -> PartResult``.

``PARTS`` maps a part name to (title, function, the config fields it depends on); the fields
form the part's cache key, so changing an unrelated setting does not re-run a part.

Every sentence of a part's report that states a number, a comparison or a conclusion is
computed from that part's results; the thesis' published values are constants below and are
labelled as the thesis'. Where a statement is conditional, the text says whether it held.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from ocp.feedback import ExactLaw, ThesisLaw, make_law
from ocp.target import DEFAULT_WRAPS, SAFE_Q, SAFE_THETA
from reach.frs import estimate, sample
from reach.frs_sweep import pct_change, sweep
from reach.frs_tuning import tune
from reach.recovery import return_times
from sysid.models import load_model
from verification import io
from verification.plots import frs_figure, return_time_figure, sweep_figure, tuning_figure
from verification.report import Report, verdict
from verification.study_config import PART_NAMES, PartResult, StudyConfig, lag_set
from verification.study_ocp_compare import part_ocp_compare
from verification.uncertainty import part_uncertain

#: thesis Table XII (model without actuator dynamics), T = 0.1 s: theta min/max [deg],
#: q min/max [deg/s], area [rad^2/s]
THESIS_XII = {
    "aft": (-64.23, 120.91, -1271.92, 2394.18, 68.11),
    "half-aft": (-99.35, 133.11, -1967.32, 2635.83, 107.32),
    "neutral": (-124.32, 117.65, -2461.80, 2329.66, 116.52),
    "half-forward": (-122.24, 96.91, -2420.67, 1919.04, 95.59),
    "forward": (-95.27, 51.68, -1886.57, 1023.41, 42.90),
}
#: thesis Table IX: optimal (p_c, N_switch %)
THESIS_IX = {"aft": (0.3, 90), "half-aft": (0.4, 90), "neutral": (0.5, 100),
             "half-forward": (0.5, 100), "forward": (0.4, 90)}
#: the thesis' neutral set at T = 0.1 s with the default actuator dynamics [rad^2/s]
THESIS_NEUTRAL_AREA = 18.85
#: the thesis: actuator dynamics shrink area / angle range / rate range by about [%]
THESIS_SHRINK = {"area": 85.0, "theta": 60.0, "q": 47.0}
FRS_KEYS = ("model", "actuator", "T_s", "area_rad2_s", "area_deg2_s", "theta_min_deg",
            "theta_max_deg", "q_min_deg_s", "q_max_deg_s", "centroid_deg")
#: integration scheme of the sampler as the sweep calls it (its default)
SCHEME = inspect.signature(sample).parameters["scheme"].default
#: time limits of the closed-loop returns [s]
T_MAX_RETURN = 3.0
T_MAX_MAP = 2.0
#: grid of the BRS maps: theta [deg], q [deg/s], nodes per axis, horizons [s]
MAP_THETA_DEG, MAP_Q_DEG_S, MAP_NODES, MAP_HORIZONS = 60.0, 1200.0, 61, (0.1, 0.2, 0.3)
#: an OCP time below the exact one by more than this (relative) would contradict optimality;
#: smaller differences are the transcription's and IPOPT's tolerances
OCP_REL_TOL = 1e-6
#: the model of the verification section's 3-D level-set baseline (with its default lags)
LUMPED_MODEL = "neutral"


def _names(cfg: StudyConfig) -> dict[str, str]:
    """Model spec (name or file) -> the model's name, as results label it."""
    return {m: load_model(m, "none").name for m in cfg.models}


def _range_shrink(lag: dict, nolag: dict, lo: str, hi: str) -> float:
    """How much smaller [%] the range ``[lo, hi]`` is with actuator dynamics."""
    return -pct_change(lag[hi] - lag[lo], nolag[hi] - nolag[lo])


def part_frs(cfg: StudyConfig, executor=None) -> PartResult:
    """FRS per configuration and actuator set at ``cfg.T``, against thesis Table XII."""
    names = _names(cfg)
    rows = sweep(cfg.models, cfg.actuators, [cfg.T], n_traj=cfg.n_traj, dt=cfg.dt,
                 seed=cfg.seed, executor=executor)
    rep = Report("")
    rep.text(f"Monte Carlo FRS from hover at T = {cfg.T:g} s, sampler {rows[0]['sampler']}, "
             f"{cfg.n_traj} trajectories, {SCHEME} integration at dt = {cfg.dt:g} s, convex "
             f"hull, seed {cfg.seed}. Rerun a row with `sfe frs --model M --actuator A --T "
             f"{cfg.T:g} --n-traj {cfg.n_traj} --dt {cfg.dt:g} --seed {cfg.seed}`.")
    rep.table(rows, [("model", "model"), ("actuator", "actuator"),
                     ("area_rad2_s", "area [rad^2/s]"), ("area_deg2_s", "area [deg^2/s]"),
                     ("theta_min_deg", "theta min [deg]"), ("theta_max_deg", "theta max [deg]"),
                     ("q_min_deg_s", "q min [deg/s]"), ("q_max_deg_s", "q max [deg/s]"),
                     ("centroid_deg", "centroid [deg, deg/s]"),
                     ("pct_vs_neutral_area_rad2_s", "area vs neutral [%]"),
                     ("pct_vs_no_actuator_area_rad2_s", "area vs no lag [%]")], ".4g")
    by = {(r["model"], r["actuator"]): r for r in rows}
    thesis_rows = []
    comparable = math.isclose(cfg.T, 0.1) and math.isclose(cfg.dt, 0.001)
    for name in names.values():
        r = by.get((name, "none"))
        if r is None or name not in THESIS_XII or not comparable:
            continue
        ours = (r["theta_min_deg"], r["theta_max_deg"], r["q_min_deg_s"], r["q_max_deg_s"],
                r["area_rad2_s"])
        for key, o, th in zip(("theta min [deg]", "theta max [deg]", "q min [deg/s]",
                               "q max [deg/s]", "area [rad^2/s]"), ours, THESIS_XII[name]):
            thesis_rows.append({"model": name, "quantity": key, "ours": o, "thesis": th,
                                "diff_pct": pct_change(o, th)})
    if thesis_rows:
        worst = max(thesis_rows, key=lambda r: abs(r["diff_pct"]))
        rep.text("Against thesis Table XII (model without actuator dynamics; the table's "
                 "With/Without headers are swapped and its area unit is rad*rad/s). The largest "
                 f"difference is {worst['diff_pct']:+.2f} % ({worst['model']}, "
                 f"{worst['quantity']}).")
        rep.table(thesis_rows, [("model", "model"), ("quantity", "quantity"),
                                ("ours", "ours"), ("thesis", "thesis Table XII"),
                                ("diff_pct", "difference [%]")], ".4g")
    elif any(n in THESIS_XII for n in names.values()) and "none" in cfg.actuators:
        rep.text(f"No comparison with thesis Table XII: it holds for T = 0.1 s and dt = "
                 f"0.001 s, this run used T = {cfg.T:g} s and dt = {cfg.dt:g} s.")
    shrink = []
    lagged = lag_set(cfg)
    for name in names.values():
        lag, nolag = by.get((name, lagged)), by.get((name, "none"))
        if lag and nolag:
            shrink.append({
                "model": name,
                "area_shrink_pct": -pct_change(lag["area_rad2_s"], nolag["area_rad2_s"]),
                "theta_shrink_pct": _range_shrink(lag, nolag, "theta_min_deg", "theta_max_deg"),
                "q_shrink_pct": _range_shrink(lag, nolag, "q_min_deg_s", "q_max_deg_s"),
                "thesis_area_pct": THESIS_SHRINK["area"],
                "thesis_theta_pct": THESIS_SHRINK["theta"], "thesis_q_pct": THESIS_SHRINK["q"]})
    if shrink:
        means = {k: float(np.mean([s[f"{k}_shrink_pct"] for s in shrink]))
                 for k in ("area", "theta", "q")}
        rep.text(f"Effect of the {lagged} actuator dynamics on the area and the ranges of theta "
                 f"and q: on average over the {len(shrink)} model(s) the set shrinks by "
                 f"{means['area']:.1f} % / {means['theta']:.1f} % / {means['q']:.1f} % (area / "
                 f"theta / q); the thesis reports about {THESIS_SHRINK['area']:g} % / "
                 f"{THESIS_SHRINK['theta']:g} % / {THESIS_SHRINK['q']:g} % for its default "
                 "set.")
        rep.table(shrink, [(k, k) for k in shrink[0]], ".3g")
    neutral = by.get(("neutral", "default"))
    if neutral and math.isclose(cfg.T, 0.1):
        rep.text(f"Neutral with the default actuator dynamics (dt = {cfg.dt:g} s): area "
                 f"{neutral['area_rad2_s']:.3f} rad^2/s against the thesis' "
                 f"{THESIS_NEUTRAL_AREA} "
                 f"({pct_change(neutral['area_rad2_s'], THESIS_NEUTRAL_AREA):+.2f} %).")
    for act in [a for a in ("none", lagged) if a in cfg.actuators]:
        sets = []
        for m, name in names.items():
            s = sample(load_model(m, act), cfg.T, cfg.n_traj, dt=cfg.dt, seed=cfg.seed)
            sets.append((name, s.points, estimate(s)[0]))
        rep.add_figure(f"frs_{act}.png", frs_figure(sets, f"FRS at T = {cfg.T:g} s, actuator: "
                                                    f"{act}"), f"FRS per configuration ({act})")
    frs = [{k: r[k] for k in FRS_KEYS} for r in rows]
    return PartResult({"frs": frs, "frs_vs_thesis": thesis_rows, "actuator_effect": shrink},
                      {"frs": rows, "frs_vs_thesis": thesis_rows, "actuator_effect": shrink},
                      rep)


def part_windows(cfg: StudyConfig, executor=None) -> PartResult:
    """FRS areas and extremes against the time window."""
    acts = [a for a in cfg.actuators if a in ("none", lag_set(cfg))] or list(cfg.actuators)
    rows = sweep(cfg.models, acts, cfg.windows, n_traj=cfg.n_traj, dt=cfg.dt, seed=cfg.seed,
                 executor=executor)
    rep = Report("")
    rep.text(f"FRS areas and extremes for windows {', '.join(f'{w:g}' for w in cfg.windows)} s "
             f"(actuator sets {', '.join(acts)}); sampler {rows[0]['sampler']}, "
             f"{cfg.n_traj} trajectories, dt = {cfg.dt:g} s.")
    grows = []
    for (name, act) in dict.fromkeys((r["model"], r["actuator"]) for r in rows):
        areas = [r["area_rad2_s"] for r in sorted(rows, key=lambda r: r["T_s"])
                 if r["model"] == name and r["actuator"] == act]
        grows.append(all(b >= a for a, b in zip(areas, areas[1:])))
    rep.text(f"The area grows with the window for {sum(grows)} of {len(grows)} (model, "
             "actuator) pairs.")
    rep.table(rows, [("model", "model"), ("actuator", "actuator"), ("T_s", "T [s]"),
                     ("area_rad2_s", "area [rad^2/s]"), ("area_deg2_s", "area [deg^2/s]"),
                     ("theta_min_deg", "theta min"), ("theta_max_deg", "theta max"),
                     ("q_min_deg_s", "q min"), ("q_max_deg_s", "q max"),
                     ("pct_vs_neutral_area_rad2_s", "vs neutral [%]"),
                     ("pct_vs_no_actuator_area_rad2_s", "vs no lag [%]")], ".4g")
    rep.add_figure("windows.png", sweep_figure(rows), "FRS area against the time window")
    return PartResult({"windows": [{k: r[k] for k in FRS_KEYS} for r in rows]},
                      {"windows": rows}, rep)


def part_tuning(cfg: StudyConfig, executor=None) -> PartResult:
    """The thesis sampler's (p_c, N_switch) tuning per model, against Table IX."""
    act = lag_set(cfg)
    best, all_rows, spreads, params = [], {}, [], {}
    for m, name in _names(cfg).items():
        res = tune(load_model(m, act), cfg.T, dt=cfg.dt, n_traj=cfg.tune_n_traj,
                   realizations=cfg.tune_realizations, pc_grid=cfg.tune_pc,
                   nswitch_grid=cfg.tune_nswitch, seed=cfg.seed, executor=executor)
        b, params = res["best"], res["params"]
        th = THESIS_IX.get(name, (None, None))
        conv = [r for r in res["rows"] if r["converged"]]
        best.append({"model": name, "p_c": b["p_c"], "n_switch_pct": b["n_switch_pct"],
                     "area_mean_rad2_s": b["area_mean"], "area_std_rad2_s": b["area_std"],
                     "best_converged": b["converged"],
                     "thesis_p_c": th[0], "thesis_n_switch_pct": th[1],
                     "converged_settings": len(conv), "settings": len(res["rows"])})
        if len(conv) > 1:
            spreads.append(100.0 * (1 - min(r["area_mean"] for r in conv) / b["area_mean"]))
        all_rows[name] = res["rows"]
    rep = Report("")
    rep.text(f"Thesis sampler tuning with the {act} actuator set at T = {cfg.T:g} s, dt = "
             f"{cfg.dt:g} s: p_c in {list(cfg.tune_pc)}, N_switch in {list(cfg.tune_nswitch)} %,"
             f" {cfg.tune_realizations} realizations x {cfg.tune_n_traj} trajectories. A "
             f"setting has converged when its mean extremes are within {100 * params['tol']:g} %"
             " of the constant-input corners; the choice is the converged setting of largest "
             "mean area (the largest mean area of all settings where none converged). Rerun "
             f"with `sfe frs-tune --model M --actuator {act}`.")
    unconverged = [b["model"] for b in best if not b["best_converged"]]
    counts = ", ".join(f"{b['model']} {b['converged_settings']}/{b['settings']}" for b in best)
    rep.text(f"Settings converged: {counts}."
             + (f" No setting converged for {', '.join(unconverged)}." if unconverged else ""))
    rep.table(best, [(k, k) for k in best[0]], ".4g")
    matches = [b for b in best if b["thesis_p_c"] is not None]
    same = [b["model"] for b in matches if math.isclose(b["p_c"], b["thesis_p_c"])
            and math.isclose(b["n_switch_pct"], b["thesis_n_switch_pct"])]
    if matches:
        rep.text(f"The choice equals thesis Table IX for {len(same)} of {len(matches)} "
                 "model(s)" + (f" ({', '.join(same)})" if same else "") + ".")
    if spreads:
        rep.text(f"The mean areas of the converged settings lie within {max(spreads):.2f} % of "
                 "the chosen one (largest spread over the models), against a realization-to-"
                 f"realization standard deviation of up to "
                 f"{max(100 * b['area_std_rad2_s'] / b['area_mean_rad2_s'] for b in best):.2f} "
                 "% of the chosen setting's area.")
    show = "neutral" if "neutral" in all_rows else next(iter(all_rows))
    rep.add_figure("tuning.png", tuning_figure(all_rows[show], f"Tuning, {show} ({act})"),
                   f"Area and extremes against p_c and N_switch, {show}")
    return PartResult({"tuning": best}, {"tuning_best": best,
                                         **{f"tuning_{io.safe_name(m)}": r
                                            for m, r in all_rows.items()}}, rep)


def _law_label(law: ThesisLaw | ExactLaw) -> str:
    return "thesis" if isinstance(law, ThesisLaw) else f"exact, wraps {law.wraps}"


def _effect(before: np.ndarray, after: np.ndarray) -> dict:
    """Per-state change of return time from ``before`` to ``after`` on states both recover."""
    both = np.isfinite(before) & np.isfinite(after)
    d = after[both] - before[both]
    rel = d / np.maximum(before[both], 1e-12)
    return {"n_both": int(both.sum()),
            "median_change_s": float(np.median(d)) if d.size else None,
            "median_change_pct": float(100 * np.median(rel)) if d.size else None,
            "max_saving_s": float(-d.min()) if d.size else None,
            "n_faster": int(np.sum(d < -1e-9)), "n_slower": int(np.sum(d > 1e-9))}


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


def part_brs(cfg: StudyConfig) -> PartResult:
    """Return times of FRS end states: thesis law, exact law without and with flips."""
    act = lag_set(cfg)
    wraps_list = sorted({0, DEFAULT_WRAPS})
    rows, effects, rep = [], [], Report("")
    laws_used: list = []
    for m, name in _names(cfg).items():
        model = load_model(m, act)
        s = sample(model, cfg.T, cfg.brs_n_traj, dt=cfg.dt, seed=cfg.seed)
        laws = []
        if "thesis" in cfg.laws:
            laws.append(make_law("thesis", model, cfg.dt))
        if "optimal" in cfg.laws:
            laws += [make_law("optimal", model, cfg.dt, wraps=w) for w in wraps_list]
        laws_used = laws
        panels, times = [], {}
        for law in laws:
            rec = return_times(model, law, s.theta, s.q, w0=s.w, dt=cfg.dt, t_max=T_MAX_RETURN)
            st = rec.stats()
            label = _law_label(law)
            times[label] = rec.time
            rows.append({"model": name, "law": law.name,
                         "wraps": getattr(law, "wraps", None), "min_s": st["min"],
                         "median_s": st["median"], "p95_s": st["p95"], "max_s": st["max"],
                         "n_states": int(s.theta.size), "n_unrecovered": rec.n_unrecovered})
            mx = f"max {st['max']:.3f} s" if st["max"] is not None else "none recovered"
            panels.append((f"{name}: {label} ({mx})", s.theta, s.q, rec.time))
        pairs = [("exact law", "thesis", "exact, wraps 0"),
                 ("angle flips", "exact, wraps 0", f"exact, wraps {DEFAULT_WRAPS}")]
        for what, a, b in pairs:
            if a in times and b in times and a != b:
                effects.append({"model": name, "effect": what, "from": a, "to": b,
                                **_effect(times[a], times[b])})
        rep.add_figure(f"brs_{io.safe_name(name)}.png", return_time_figure(panels),
                       f"Return times, {name}")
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
    intro = (f"Return times of T = {cfg.T:g} s FRS end states ({cfg.brs_n_traj} per model, "
             f"seed {cfg.seed}) until the safe box |theta| < {np.degrees(SAFE_THETA):g} deg, "
             f"|q| < {np.degrees(SAFE_Q):g} deg/s. Plant: the per-motor pitch model with the "
             f"{act} actuator set at dt = {cfg.dt:g} s; the laws act on its lumped model. "
             + "; ".join(parts) + f". Time limit {T_MAX_RETURN:g} s. "
             + _separation(laws_used)
             + "Rerun with `sfe brs --model M --law L --wraps K`.")
    rep.blocks.insert(0, ("p", intro))
    rep.blocks.insert(1, ("table", ["model", "law", "wraps", "min [s]", "median [s]", "p95 [s]",
                                    "max [s]", "states", "not recovered"],
                          [[r["model"], r["law"], "-" if r["wraps"] is None else str(r["wraps"])]
                           + [f"{r[k]:.3f}" if r[k] is not None else "-"
                              for k in ("min_s", "median_s", "p95_s", "max_s")]
                           + [str(r["n_states"]), str(r["n_unrecovered"])] for r in rows]))
    if effects:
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
        rep.blocks.insert(2, ("p", "Effect of each improvement, per state: "
                              + "; ".join(sentences) + "."))
        rep.blocks.insert(3, ("table", ["model", "effect", "median change [s]",
                                        "median change [%]", "faster", "slower"],
                              [[e["model"], e["effect"]]
                               + ([f"{e['median_change_s']:+.4f}",
                                   f"{e['median_change_pct']:+.1f}"] if e["n_both"] else
                                  ["-", "-"]) + [str(e["n_faster"]), str(e["n_slower"])]
                               for e in effects]))
    return PartResult({"brs": rows, "brs_effects": effects},
                      {"brs_return_times": rows, "brs_effects": effects}, rep)


def part_brs_maps(cfg: StudyConfig) -> PartResult:
    """Grid return-time maps and BRS(T) areas: exact solver and thesis law."""
    from reach.grid_brs import exact_map, law_map
    from verification.plots import return_time_map_figure

    act = lag_set(cfg)
    th = np.radians(np.linspace(-MAP_THETA_DEG, MAP_THETA_DEG, MAP_NODES))
    q = np.radians(np.linspace(-MAP_Q_DEG_S, MAP_Q_DEG_S, MAP_NODES))
    rows, maps, margin = [], {}, None
    for m, name in _names(cfg).items():
        lm = load_model(m, act).lumped()
        law = ThesisLaw(lm, cfg.dt)
        margin = law.margin
        ex = exact_map(lm, th, q, wraps=DEFAULT_WRAPS)
        tl = law_map(lm, law, th, q, dt=cfg.dt, t_max=T_MAX_MAP, box=(SAFE_THETA, SAFE_Q),
                     wrap=True)
        maps[name] = (ex, tl)
        for T in MAP_HORIZONS:
            rows.append({"model": name, "T_s": T, "exact_area_rad2_s": ex.brs_area(T),
                         "exact_reaches_edge": ex.reaches_edge(T),
                         "thesis_area_rad2_s": tl.brs_area(T),
                         "thesis_reaches_edge": tl.reaches_edge(T),
                         "thesis_unrecovered": int(np.sum(~np.isfinite(tl.time)))})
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
    return PartResult({"brs_maps": rows}, {"brs_maps": rows}, rep)


#: backward windows of the study's safe flight envelopes [s]
SFE_BACK = (0.15, 0.2, 0.3)
#: return-time map nodes per axis of the study's envelopes
SFE_NODES = 121


def part_envelope(cfg: StudyConfig) -> PartResult:
    """SFE(T, T_B) per configuration, and the double integrator against its closed form."""
    from reach.envelope import safe_envelope, safe_envelopes
    from reach.geometry import compare_sets
    from sysid.models import DoubleIntegrator
    from verification.plots import envelope_figure
    from verification.references import brs_polygon, frs_polygon

    act = lag_set(cfg)
    rows, panels = [], {}
    for m, name in _names(cfg).items():
        model = load_model(m, act)
        for env in safe_envelopes(model, cfg.T, SFE_BACK, n_traj=cfg.n_traj, dt=cfg.dt,
                                  seed=cfg.seed, nodes=SFE_NODES):
            T_B = env.T_back
            d = env.to_dict()
            sfe = d["sfe"] or {}
            rows.append({"model": name, "T_forward_s": cfg.T, "T_back_s": T_B,
                         "area_rad2_s": sfe.get("area_rad2_s", 0.0),
                         "area_fraction": d["area_fraction"],
                         "theta_min_deg": sfe.get("theta_min_deg"),
                         "theta_max_deg": sfe.get("theta_max_deg"),
                         "q_min_deg_s": sfe.get("q_min_deg_s"),
                         "q_max_deg_s": sfe.get("q_max_deg_s"),
                         "states_inside": d["states_inside"],
                         "states_returning": d["states_returning"]})
            panels.setdefault(name, []).append((f"{name}: T_F = {cfg.T:g} s, T_B = {T_B:g} s",
                                                env))
    di_rows = []
    for T_F, T_B in ((1.0, 1.0), (1.0, 2.0), (2.0, 1.0)):
        env = safe_envelope(DoubleIntegrator(), T_F, T_B, n_traj=cfg.n_traj, seed=cfg.seed,
                            nodes=2 * SFE_NODES - 1)
        c = compare_sets(env.region, frs_polygon(T_F).intersection(brs_polygon(T_B)))
        di_rows.append({"T_forward": T_F, "T_back": T_B, "area": c["area"],
                        "area_closed_form": c["area_true"], "area_error_pct": c["area_error_pct"],
                        "hausdorff_normalized": c["hausdorff_normalized"]})
    rep = Report("")
    rep.text(f"SFE(T_F, T_B) = FRS(T_F) intersected with BRS(T_B) = {{t* <= T_B}}: the FRS from "
             f"hover at T_F = {cfg.T:g} s ({cfg.n_traj} trajectories, {act} actuator set, convex "
             "hull) and the exact law's return times to hover (wraps "
             f"{DEFAULT_WRAPS}) on a {SFE_NODES} x {SFE_NODES} grid over the FRS, slice a = 0, "
             "its T_B level line interpolated linearly. 'returning' is the share of the FRS end "
             "states that the exact law returns within T_B from their own state (their rotor "
             "state included); 'inside' the share inside the plane set. Rerun with `sfe "
             "envelope sfe --model M --T-forward T_F --T-back T_B`.")
    rep.table(rows, [("model", "model"), ("T_back_s", "T_B [s]"),
                     ("area_rad2_s", "SFE area [rad^2/s]"), ("area_fraction", "of FRS"),
                     ("theta_min_deg", "theta min"), ("theta_max_deg", "theta max"),
                     ("q_min_deg_s", "q min"), ("q_max_deg_s", "q max"),
                     ("states_inside", "inside"), ("states_returning", "returning")], ".4g")
    full = [r for r in rows if r["area_fraction"] > 1 - 1e-9]
    gap = max(abs(r["states_inside"] - r["states_returning"]) for r in rows)
    rep.text(f"The SFE is the whole FRS in {len(full)} of {len(rows)} rows. "
             + rotor_state_sentence(gap))
    worst = max(di_rows, key=lambda r: r["area_error_pct"])
    rep.text(f"Double integrator (u in [-1, 1]) against the closed-form sets: largest area error "
             f"{worst['area_error_pct']:.3f} % (T_F = {worst['T_forward']:g}, T_B = "
             f"{worst['T_back']:g}).")
    rep.table(di_rows, None, ".4g")
    show = "neutral" if "neutral" in panels else next(iter(panels))
    rep.add_figure("sfe.png", envelope_figure(panels[show]), f"Safe flight envelopes, {show}")
    return PartResult({"envelope": rows, "envelope_double_integrator": di_rows},
                      {"envelope": rows, "envelope_double_integrator": di_rows}, rep)


def _verify(name: str, cfg: StudyConfig, executor=None, **settings) -> dict:
    """Run experiment NAME (as `sfe verify NAME`) with the study's sizes and seed and no
    output files, on the executor's scheduler when it has one and the experiment uses one."""
    from verification.commands.verify import experiments

    mod = experiments()[name]
    if executor is not None and executor.backend != "serial" and \
            getattr(mod, "USES_EXECUTOR", False):
        settings["scheduler"] = executor.address
    return mod.run(mod.Config(seed=cfg.seed, quick=cfg.verify_quick, **settings))


def part_ocp(cfg: StudyConfig) -> PartResult:
    """`sfe verify ocp` at the study's sizes, with its optimality check."""
    res = _verify("ocp", cfg, n=cfg.ocp_n)
    rep = Report("")
    rep.text(f"CasADi direct multiple shooting (N = {res['N_intervals']} intervals) against the "
             f"exact two-switch solution, on {res['n']} states of the T = {res['T_frs_s']:g} s "
             f"FRS of {res['model']} ({res['actuator']}). Rerun with `sfe verify ocp --n "
             f"{cfg.ocp_n} --seed {cfg.seed} --out DIR`.")
    keys = ["success_rate_warm", "success_rate_naive", "max_rel_error", "median_rel_error",
            "switch_agreement_rate", "max_switch_error_intervals", "median_solve_s_warm",
            "median_solve_s_naive", "median_at_bound_fraction", "build_s"]
    stats = {k: res.get(k) for k in keys}
    rep.table([stats], [(k, k) for k in keys], ".4g")
    rel = [(r["t_ocp_s"] - r["t_analytic_s"]) / r["t_analytic_s"] for r in res["rows"]
           if r.get("t_ocp_s") is not None and r.get("t_analytic_s")]
    if rel:
        below = sum(e < -OCP_REL_TOL for e in rel)
        rep.text(f"'The OCP time is never below the exact time' (by more than {OCP_REL_TOL:g}"
                 f" relative) {verdict(below == 0)}: {below} of {len(rel)} solved states are "
                 f"below it; (t_ocp - t_exact) / t_exact ranges from {min(rel):+.2e} to "
                 f"{max(rel):+.2e}.")
    pm = res.get("per_motor") or []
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
    summary_rows = [{k: r.get(k) for k in ("theta_deg", "q_deg_s", "a_rad_s2", "t_ocp_s",
                                           "t_analytic_s", "rel_error", "status", "solve_s")}
                    for r in res["rows"]]
    return PartResult({"ocp": {"stats": stats, "rows": summary_rows, "per_motor": pm}},
                      {"ocp_rows": summary_rows, "ocp_per_motor": pm}, rep)


def part_verification(cfg: StudyConfig, executor=None) -> PartResult:
    """The double-integrator experiments (`sfe verify frs-mc/brs-grid/levelset`)."""
    from verification.commands.verify import experiments

    rep = Report("")
    mode = "--quick" if cfg.verify_quick else "default sizes"
    rep.text(f"Double-integrator verification, `sfe verify NAME --seed {cfg.seed}` at {mode}.")
    out: dict = {}
    from verification.experiments.frs_mc import findings

    fm = _verify("frs-mc", cfg, executor=executor)
    rep.heading("MC FRS against the closed form", 3)
    rep.text(" ".join(findings(fm)))
    rep.table(fm["rows"], [("sampler", "sampler"), ("scheme", "scheme"), ("n_traj", "n_traj"),
                           ("T_s", "T [s]"), ("dt_s", "dt [s]"),
                           ("area_error_pct_mean", "area error [%]"),
                           ("area_error_pct_std", "std [%]"),
                           ("hausdorff_norm_mean", "Hausdorff / area")], ".3g")
    out["frs_mc"] = fm["rows"]
    bg = _verify("brs-grid", cfg, executor=executor)
    rep.heading("Grid BRS against the closed form", 3)
    rows = bg["rows"]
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
                     ("n_total", "total"), ("pct_wrong", "% wrong")], ".3g")
    out["brs_grid"] = rows
    if "levelset" in experiments():
        ls = _verify("levelset", cfg, executor=executor)
        rep.heading("Level-set baseline against the closed form", 3)
        rows = ls.get("rows", [])
        if rows:
            rep.table(rows, [(k, k) for k in rows[0] if not isinstance(rows[0][k], (dict,
                                                                                     list))],
                      ".3g")
        out["levelset"] = rows
        lumped = _verify("levelset", cfg, executor=executor, system="lumped",
                         model=LUMPED_MODEL)
        rep.heading(f"3-D level-set baseline: lumped lag model ({LUMPED_MODEL}, default "
                    "lags)", 3)
        rep.text("BRS against the exact two-switch solver (`t* <= T`) and FRS from hover "
                 "against the MC switch sampler, on (theta, q, a) grids of N^3 nodes: nodes "
                 "misclassified (% of the reference's) and the a = 0 slice's area error. "
                 f"Rerun with `sfe verify levelset --system lumped --model {LUMPED_MODEL}"
                 + (" --quick" if cfg.verify_quick else "") + " --out DIR`.")
        rep.text(" ".join(f"{c['claim']}: {verdict(c['held'])} ({c['detail']})."
                          for c in lumped["checks"]))
        rep.table(lumped["rows"], [("set", "set"), ("method", "method"), ("N", "N"),
                                   ("T_s", "T [s]"), ("missed_pct", "missed [%]"),
                                   ("extra_pct", "extra [%]"),
                                   ("misclassified_pct", "misclassified [%]"),
                                   ("slice_0_area_error_pct", "a = 0 area error [%]"),
                                   ("wall_s", "wall [s]")], ".3g")
        out["levelset_lumped"] = lumped["rows"]
    return PartResult({"verification": out},
                      {f"verify_{k}": v for k, v in out.items()}, rep)


PARTS = {
    "frs": ("FRS per configuration and actuator set", part_frs,
            ("models", "actuators", "T", "n_traj", "dt", "seed")),
    "windows": ("Time-window effect", part_windows,
                ("models", "actuators", "windows", "n_traj", "dt", "seed")),
    "tuning": ("MC-parameter tuning of the thesis sampler", part_tuning,
               ("models", "actuators", "T", "dt", "seed", "tune_pc", "tune_nswitch",
                "tune_realizations", "tune_n_traj")),
    "brs": ("Return times (the thesis' BRS): thesis law, exact law, exact law with flips",
            part_brs, ("models", "actuators", "T", "dt", "seed", "laws", "brs_n_traj")),
    "brs_maps": ("Grid BRS maps per configuration", part_brs_maps,
                 ("models", "actuators", "dt")),
    "envelope": ("Safe flight envelope: FRS within reach of hover", part_envelope,
                 ("models", "actuators", "T", "n_traj", "dt", "seed")),
    "uncertain": ("Probabilistic envelopes (parameter uncertainty)", part_uncertain,
                  ("models", "actuators", "T", "n_traj", "dt", "seed", "mode")),
    "ocp": ("Optimal control (CasADi) against the analytic solution", part_ocp,
            ("ocp_n", "seed", "verify_quick")),
    "ocp_compare": ("OCP methods side by side against the exact solution", part_ocp_compare,
                    ("models", "actuators", "ocp_n", "seed", "dt", "mode")),
    "verification": ("Verification against closed forms", part_verification,
                     ("seed", "verify_quick")),
}
assert tuple(PARTS) == PART_NAMES, "PART_NAMES must list the parts in order"
