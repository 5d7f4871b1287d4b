"""The parts of `sfe study`, each a function ``StudyConfig -> PartResult``, and the FRS parts
(per configuration, time windows, sampler tuning). The other parts live in ``study_brs``,
``study_envelope``, ``study_verify``, ``study_ocp_compare`` and ``uncertainty``.

``PARTS`` maps a part name to (title, function, the config fields it depends on); the fields
form the part's cache key, so changing an unrelated setting does not re-run a part.

Every sentence of a part's report that states a number, a comparison or a conclusion is
computed from that part's results; the thesis' published values are constants below and are
labelled as the thesis'. Where a statement is conditional, the text says whether it held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from reach.frs import estimate, sample
from reach.frs_sweep import pct_change, sweep
from reach.frs_tuning import tune
from reach.plant import THESIS_SCHEME
from sysid.models import load_model
from verification import io
from verification.study_brs import part_brs, part_brs_maps
from verification.study_config import PART_NAMES, PartResult, StudyConfig, lag_set, model_names
from verification.study_envelope import part_envelope
from verification.study_ocp_compare import part_ocp_compare
from verification.study_parts_report import render_frs, render_tuning, render_windows
from verification.study_uncertain import part_uncertain
from verification.study_verify import (
    merge_verification,
    part_ocp,
    part_verification,
    verification_piece,
    verification_pieces,
)
from verification.thesis_values import THESIS_IX, THESIS_SHRINK, THESIS_XII

FRS_KEYS = ("model", "actuator", "T_s", "scheme", "area_rad2_s", "area_deg2_s",
            "theta_min_deg", "theta_max_deg", "q_min_deg_s", "q_max_deg_s", "centroid_deg")
#: the FRS parts reproduce the thesis' tables: they integrate with its scheme, by name
SCHEME = THESIS_SCHEME

def _range_shrink(lag: dict, nolag: dict, lo: str, hi: str) -> float:
    """How much smaller [%] the range ``[lo, hi]`` is with actuator dynamics."""
    return -pct_change(lag[hi] - lag[lo], nolag[hi] - nolag[lo])


@dataclass(frozen=True)
class FrsPart:
    """The FRS part's results: sweep rows, the comparison with thesis Table XII, the lags'
    effect, and per actuator set the sets drawn (name, end states, hull)."""

    rows: list[dict]
    thesis_rows: list[dict]
    shrink: list[dict]
    sets: dict[str, list]


def part_frs(cfg: StudyConfig, executor=None) -> PartResult:
    """FRS per configuration and actuator set at ``cfg.T``, against thesis Table XII."""
    names = model_names(cfg)
    rows = sweep(cfg.models, cfg.actuators, [cfg.T], n_traj=cfg.n_traj, dt=cfg.dt,
                 scheme=SCHEME, seed=cfg.seed, executor=executor)
    by = {(r["model"], r["actuator"]): r for r in rows}
    res = FrsPart(rows, _vs_thesis(cfg, names, by), _actuator_effect(cfg, names, by),
                  _frs_sets(cfg, names))
    frs = [{k: r[k] for k in FRS_KEYS} for r in rows]
    return PartResult({"frs": frs, "frs_vs_thesis": res.thesis_rows,
                       "actuator_effect": res.shrink},
                      {"frs": rows, "frs_vs_thesis": res.thesis_rows,
                       "actuator_effect": res.shrink}, render_frs(cfg, res, names))


def _vs_thesis(cfg: StudyConfig, names: dict, by: dict) -> list[dict]:
    """Rows of the comparison with thesis Table XII (no-lag models, T = 0.1 s, dt = 1 ms)."""
    thesis_rows = []
    if not (math.isclose(cfg.T, 0.1) and math.isclose(cfg.dt, 0.001)):
        return thesis_rows
    for name in names.values():
        r = by.get((name, "none"))
        if r is None or name not in THESIS_XII:
            continue
        ours = (r["theta_min_deg"], r["theta_max_deg"], r["q_min_deg_s"], r["q_max_deg_s"],
                r["area_rad2_s"])
        for key, o, th in zip(("theta min [deg]", "theta max [deg]", "q min [deg/s]",
                               "q max [deg/s]", "area [rad^2/s]"), ours, THESIS_XII[name]):
            thesis_rows.append({"model": name, "quantity": key, "ours": o, "thesis": th,
                                "diff_pct": pct_change(o, th)})
    return thesis_rows


def _actuator_effect(cfg: StudyConfig, names: dict, by: dict) -> list[dict]:
    """How much the lags shrink the area and the ranges, beside the thesis' figures."""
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
    return shrink


def _frs_sets(cfg: StudyConfig, names: dict) -> dict[str, list]:
    """Per actuator set (none, the lagged) the sets of every configuration, for the figures."""
    out = {}
    for act in [a for a in ("none", lag_set(cfg)) if a in cfg.actuators]:
        out[act] = []
        for m, name in names.items():
            s = sample(load_model(m, act), cfg.T, cfg.n_traj, dt=cfg.dt, scheme=SCHEME,
                       seed=cfg.seed)
            out[act].append((name, s.points, estimate(s)[0]))
    return out


def part_windows(cfg: StudyConfig, executor=None) -> PartResult:
    """FRS areas and extremes against the time window."""
    acts = [a for a in cfg.actuators if a in ("none", lag_set(cfg))] or list(cfg.actuators)
    rows = sweep(cfg.models, acts, cfg.windows, n_traj=cfg.n_traj, dt=cfg.dt, scheme=SCHEME,
                 seed=cfg.seed, executor=executor)
    return PartResult({"windows": [{k: r[k] for k in FRS_KEYS} for r in rows]},
                      {"windows": rows}, render_windows(cfg, rows, acts))


@dataclass(frozen=True)
class TuningPart:
    """The tuning part's results: the chosen setting per model (``best``), every setting's
    rows per model, the spread of the converged settings' areas [%], the tuning settings."""

    best: list[dict]
    rows: dict[str, list[dict]]
    spreads: list[float]
    params: dict


def part_tuning(cfg: StudyConfig, executor=None) -> PartResult:
    """The thesis sampler's (p_c, N_switch) tuning per model, against Table IX."""
    act = lag_set(cfg)
    best, all_rows, spreads, params = [], {}, [], {}
    for m, name in model_names(cfg).items():
        res = tune(load_model(m, act), cfg.T, dt=cfg.dt, scheme=SCHEME, n_traj=cfg.tune_n_traj,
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
    res = TuningPart(best, all_rows, spreads, params)
    return PartResult({"tuning": best}, {"tuning_best": best,
                                         **{f"tuning_{io.safe_name(m)}": r
                                            for m, r in all_rows.items()}},
                      render_tuning(cfg, res, act))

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

#: parts whose pieces can run side by side: name -> (its pieces ``cfg -> names``, one piece
#: ``(cfg, piece, executor) -> result``, the part from its pieces ``(cfg, {piece: result}) ->
#: PartResult``); the part's function in :data:`PARTS` runs the pieces in order and merges them
SPLIT_PARTS = {"verification": (verification_pieces, verification_piece, merge_verification)}
