"""The return-time parts of `sfe study`: the FRS states' returns under each law (the thesis'
BRS) and the grid BRS maps per configuration. Their report text is
:mod:`verification.study_brs_report`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.feedback import ThesisLaw, make_law
from ocp.target import DEFAULT_WRAPS, SAFE_Q, SAFE_THETA
from reach.frs import sample
from reach.recovery import return_times
from sysid.models import load_model
from verification.study_brs_report import (
    MAP_HORIZONS,
    SCHEME,
    T_MAX_MAP,
    T_MAX_RETURN,
    law_label,
    render_brs,
    render_brs_maps,
    rotor_state_sentence,
)
from verification.study_config import PartResult, StudyConfig, lag_set, model_names

__all__ = ["part_brs", "part_brs_maps", "rotor_state_sentence", "BrsPart", "BrsMapsPart"]

#: grid of the BRS maps: theta [deg], q [deg/s], nodes per axis
MAP_THETA_DEG, MAP_Q_DEG_S, MAP_NODES = 60.0, 1200.0, 61


@dataclass(frozen=True)
class BrsPart:
    """Return times per model and law (``rows``), the effect of each improvement per state
    (``effects``), the laws, and per model the figure panels (label, theta, q, times)."""

    rows: list[dict]
    effects: list[dict]
    laws: list
    panels: dict[str, list]


def part_brs(cfg: StudyConfig) -> PartResult:
    """Return times of FRS end states: thesis law, exact law without and with flips."""
    act = lag_set(cfg)
    wraps_list = sorted({0, DEFAULT_WRAPS})
    rows, effects, panels = [], [], {}
    laws: list = []
    for m, name in model_names(cfg).items():
        model = load_model(m, act)
        s = sample(model, cfg.T, cfg.brs_n_traj, dt=cfg.dt, scheme=SCHEME, seed=cfg.seed)
        laws = []
        if "thesis" in cfg.laws:
            laws.append(make_law("thesis", model, cfg.dt))
        if "optimal" in cfg.laws:
            laws += [make_law("optimal", model, cfg.dt, wraps=w) for w in wraps_list]
        panels[name], times = [], {}
        for law in laws:
            rec = return_times(model, law, s.theta, s.q, w0=s.w, dt=cfg.dt, t_max=T_MAX_RETURN,
                               scheme=SCHEME)
            st = rec.stats()
            label = law_label(law)
            times[label] = rec.time
            rows.append({"model": name, "law": law.name, "scheme": SCHEME,
                         "wraps": getattr(law, "wraps", None), "min_s": st["min"],
                         "median_s": st["median"], "p95_s": st["p95"], "max_s": st["max"],
                         "n_states": int(s.theta.size), "n_unrecovered": rec.n_unrecovered})
            mx = f"max {st['max']:.3f} s" if st["max"] is not None else "none recovered"
            panels[name].append((f"{name}: {label} ({mx})", s.theta, s.q, rec.time))
        for what, a, b in [("exact law", "thesis", "exact, wraps 0"),
                           ("angle flips", "exact, wraps 0", f"exact, wraps {DEFAULT_WRAPS}")]:
            if a in times and b in times and a != b:
                effects.append({"model": name, "effect": what, "from": a, "to": b,
                                **_effect(times[a], times[b])})
    res = BrsPart(rows, effects, laws, panels)
    return PartResult({"brs": rows, "brs_effects": effects},
                      {"brs_return_times": rows, "brs_effects": effects},
                      render_brs(cfg, act, res))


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


@dataclass(frozen=True)
class BrsMapsPart:
    """BRS(T) areas per model (``rows``), the maps per model (exact, thesis law) and the
    thesis law's margin [steps]."""

    rows: list[dict]
    maps: dict
    margin: float


def part_brs_maps(cfg: StudyConfig) -> PartResult:
    """Grid return-time maps and BRS(T) areas: exact solver and thesis law."""
    from reach.grid_brs import exact_map, law_map

    act = lag_set(cfg)
    th = np.radians(np.linspace(-MAP_THETA_DEG, MAP_THETA_DEG, MAP_NODES))
    q = np.radians(np.linspace(-MAP_Q_DEG_S, MAP_Q_DEG_S, MAP_NODES))
    rows, maps, margin = [], {}, None
    for m, name in model_names(cfg).items():
        lm = load_model(m, act).lumped()
        law = ThesisLaw(lm, cfg.dt)
        margin = law.margin
        ex = exact_map(lm, th, q, wraps=DEFAULT_WRAPS)
        tl = law_map(lm, law, th, q, dt=cfg.dt, t_max=T_MAX_MAP, box=(SAFE_THETA, SAFE_Q),
                     wraps=None)
        maps[name] = (ex, tl)
        for T in MAP_HORIZONS:
            rows.append({"model": name, "T_s": T, "exact_area_rad2_s": ex.brs_area(T),
                         "exact_reaches_edge": ex.reaches_edge(T),
                         "thesis_area_rad2_s": tl.brs_area(T),
                         "thesis_reaches_edge": tl.reaches_edge(T),
                         "thesis_unrecovered": int(np.sum(~np.isfinite(tl.time)))})
    res = BrsMapsPart(rows, maps, margin)
    grid = (MAP_THETA_DEG, MAP_Q_DEG_S, MAP_NODES)
    return PartResult({"brs_maps": rows}, {"brs_maps": rows},
                      render_brs_maps(cfg, act, res, grid))
