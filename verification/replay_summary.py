"""The replay's numbers (:mod:`verification.replay`): per run the minimum return time of every
state, the time outside the SFE and the BRS, the filter's interventions, the setpoint change;
and the transparency check (the two runs agree exactly until the first intervention)."""

from __future__ import annotations

import numpy as np

from ocp.lumped import min_time
from verification.monitor import frs_hull, in_hull

__all__ = ["summarize", "t_star_of"]


def t_star_of(setup, scenario, run: dict, wraps: int) -> np.ndarray:
    """``t*`` [s] of a run's states (K + 1,): the nominal lumped model before the scenario's
    fault, the degraded one from its onset."""
    k = min(scenario.k_fault, run["theta"].size)
    out = np.empty(run["theta"].size)
    for sl, lm in ((slice(0, k), setup.lumped), (slice(k, None), scenario.lumped_fault)):
        if out[sl].size:
            # the angle modulo a turn: t* searches the wraps around it either way
            theta = (run["theta"][sl] + np.pi) % (2 * np.pi) - np.pi
            out[sl] = min_time(lm, theta, run["q"][sl], run["a"][sl], wraps=wraps).time
    return out


def _run_summary(run: dict, dt: float, T_back: float) -> dict:
    """One run's numbers; ``run["t_star"]`` (K + 1,) covers every state, the end state
    included, and the times outside count the K steps."""
    ts_all = run["t_star"]
    finite = ts_all[np.isfinite(ts_all)]
    ts, in_frs = ts_all[:-1], run["in_frs"]
    outside_brs = ~(ts <= T_back)                  # NaN: no recovery found, so outside
    change = np.degrees(run["sp"] - run["sp_pilot"])
    hit = run["intervened"]
    return {
        "max_return_time_s": float(finite.max()) if finite.size else None,
        "nan_t_star": int(ts_all.size - finite.size),
        "time_outside_s": float(np.sum(~in_frs | outside_brs) * dt),
        "time_outside_brs_s": float(np.sum(outside_brs) * dt),
        "time_outside_frs_s": float(np.sum(~in_frs) * dt),
        "intervention_fraction": float(np.mean(hit)),
        "rms_setpoint_change_deg_s": float(np.sqrt(np.mean(change**2))),
        "first_intervention_s": float(np.argmax(hit) * dt) if hit.any() else None,
        # the pilot's setpoint against the rate, where the pilot had the command
        "rms_tracking_error_deg_s": float(np.degrees(np.sqrt(np.mean(
            (run["sp"] - run["q"][:-1])[~hit] ** 2)))) if not hit.all() else None,
    }


def _within(r: dict, T_back: float) -> bool:
    """Every state of the run has a recovery within ``T_back`` (none without one)."""
    return (r["nan_t_star"] == 0 and r["max_return_time_s"] is not None
            and r["max_return_time_s"] <= T_back + 1e-9)


def _transparency(runs: dict, dt: float) -> dict:
    """The protected run against the unprotected one before the first intervention: the rate
    and the rate-tracking error must agree exactly there."""
    un, pr = runs["unprotected"], runs["protected"]
    hit = pr["intervened"]
    k = int(np.argmax(hit)) if hit.any() else hit.size
    # state k is the last one both runs reach with the same commands
    dq = np.abs(un["q"][:k + 1] - pr["q"][:k + 1])
    de = np.abs((un["sp"][:k] - un["q"][:k]) - (pr["sp"][:k] - pr["q"][:k]))
    return {"steps_before_first_intervention": k, "seconds": k * dt,
            "max_rate_difference_deg_s": float(np.degrees(dq.max(initial=0.0))),
            "max_tracking_error_difference_deg_s": float(np.degrees(de.max(initial=0.0)))}


def _scenario_summary(setup, sc, runs: dict, cfg, hull) -> dict:
    out = {}
    for name, run in runs.items():
        run["t_star"] = t_star_of(setup, sc, run, cfg.wraps)
        run["in_frs"] = in_hull(hull, run["theta"][:-1], run["q"][:-1])
        out[name] = _run_summary(run, setup.dt, cfg.T_back)
    d, lf = sc.degrade, sc.lumped_fault
    return {
        "degrade": None if d is None else {"motor": d.motor, "fraction": d.fraction,
                                           "t_s": d.t_s, "u_lo": lf.u_lo, "u_hi": lf.u_hi},
        "unprotected": out["unprotected"], "protected": out["protected"],
        "transparency": _transparency(runs, setup.dt),
        "protected_within_T_back": _within(out["protected"], cfg.T_back),
        "unprotected_within_T_back": _within(out["unprotected"], cfg.T_back),
    }


def summarize(setup, runs: dict, cfg) -> dict:
    """The JSON-ready summary: the settings, and per scenario (``scenarios``) the two runs;
    the first scenario's entries also at the top level. Adds ``t_star`` and ``in_frs`` to
    every run."""
    hull = frs_hull(setup.model, cfg.T_forward, cfg.T_back, cfg.n_traj)     # the nominal FRS
    scen = {sc.name: _scenario_summary(setup, sc, runs[sc.name], cfg, hull)
            for sc in setup.scenarios}
    lm = setup.lumped
    return {
        "axis": setup.model.axis, "model": setup.model.name,
        "T_back_s": cfg.T_back, "T_forward_s": cfg.T_forward,
        "filter_T_back_s": cfg.filter_T_back, "guard": cfg.guard,
        "hand_back_s": cfg.hand_back * cfg.T_back, "dt_s": setup.dt,
        "start_s": setup.t0_log, "duration_s": float(setup.t[-1]),
        "rate_curve": {"rc_rate": setup.curve.rc_rate, "expo": setup.curve.expo,
                       "super_rate": setup.curve.super_rate,
                       "full_stick_deg_s": setup.curve.full_stick_deg_s},
        "pid": {"source": setup.pid.source, "kp": setup.pid.kp, "ki": setup.pid.ki,
                "kd": setup.pid.kd, "limit": setup.pid.limit},
        "collective": setup.collective_source,
        "authority_rad_s2": {"u_lo": lm.u_lo, "u_hi": lm.u_hi}, "lag_s": lm.tau,
        "wraps": cfg.wraps,
        **scen[setup.scenarios[0].name], "scenario": setup.scenarios[0].name,
        "scenarios": scen,
    }
