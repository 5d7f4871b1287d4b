"""OCP comparison reports: transcriptions, integrators, solvers, grids and starts side by side,
against the exact two-switch solution (science §3.3, §4).

For one pitch model, :func:`compare` draws end states of the T = 0.1 s FRS (switch sampler;
the two constant-input corners first) and solves each with every method
(:mod:`ocp.methods`) from every start, on the lumped model (or, without actuator dynamics,
the no-lag model) against the exact minimum time :func:`ocp.min_time`; it then repeats the
warm-started solves on a few states for a list of ``N`` to measure how the error converges,
and (optionally) solves the per-motor 6-state model, which has no closed form, against a
reference solve on a finer grid. Failure is data: every solve's status is kept, and a method
that fails on some states keeps its row with its failure rate and the failing states.

:mod:`verification.ocp_compare_report` renders the result (every conclusion computed from
it) and draws its figures.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass

import numpy as np

from ocp.lumped import min_time
from ocp.methods import OcpMethod, parse_methods
from ocp.settings import WARM_STARTS, shooting_work
from ocp.target import DEFAULT_WRAPS
from reach.frs import sample, sample_work
from sysid.errors import InputError
from sysid.models import PitchModel
from verification.experiment_config import ExperimentResult
from verification.ocp_vs_exact import ACCEPT_REL, T_FRS, finite_or_none, frs_states, switch_error_s

__all__ = ["ACCURATE_REL", "CompareConfig", "DEFAULT_METHODS", "compare", "compare_work",
           "fastest_within", "observed_order", "pareto"]

#: methods compared by default (the SQP method on single shooting, whose QP is small; the free
#: grid with the exact flow; ms-rk4:free is left out: slow and often in local minima)
DEFAULT_METHODS = ("ms-rk4", "ms-rk4x4", "ms-exact", "ss-rk4", "col-legendre3", "col-radau3",
                   "ss-rk4@sqp", "ms-exact:free")
#: relative time error of "within 0.1 %" (the question of the report's last line)
ACCURATE_REL = 1e-3
#: relative time error below which the error is the solver's tolerance (IPOPT tol 1e-9 on
#: scaled variables of order one), not a discretization error with an order
SOLVER_FLOOR = 1e-7
#: RK4 sub-steps and grid factor of the per-motor reference solve
REF_METHOD, REF_FACTOR = "ms-rk4x4", 4


@dataclass(frozen=True)
class CompareConfig:
    """Settings of one comparison (all times SI).

    Parameters
    ----------
    methods : tuple of str
        Method names (:func:`ocp.parse_method`).
    n : int
        FRS end states (>= 3; the two corners first).
    N : int
        Intervals of the main comparison.
    N_list : tuple of int
        Intervals of the convergence study (each >= 2).
    n_convergence : int
        States of the convergence study (the first ones; warm start).
    starts : tuple of str
        Starts (:data:`ocp.settings.WARM_STARTS`).
    per_motor_n : int
        FRS states of the per-motor comparison (0: skip it; needs a lagged pitch model).
    wraps : int
        Angle wraps of the OCP and the exact solver.
    seed : int
        Seed of the FRS sampler.
    dt : float
        Step of the FRS sampler [s].
    """

    methods: tuple[str, ...] = DEFAULT_METHODS
    n: int = 50
    N: int = 80
    N_list: tuple[int, ...] = (10, 20, 40, 80, 160)
    n_convergence: int = 5
    starts: tuple[str, ...] = WARM_STARTS
    per_motor_n: int = 3
    wraps: int = DEFAULT_WRAPS
    seed: int = 0
    dt: float = 0.001

    def parsed(self) -> list[OcpMethod]:
        """The methods, checked (:class:`~sysid.errors.InputError` names what is allowed)."""
        if self.n < 3:
            raise InputError(f"n = {self.n} is invalid: need >= 3 FRS states")
        if self.N < 2 or any(k < 2 for k in self.N_list):
            raise InputError("N and every N_list entry must be >= 2 intervals")
        bad = [s for s in self.starts if s not in WARM_STARTS]
        if bad or not self.starts:
            raise InputError(f"start {bad[0] if bad else '(none)'!r} is invalid: choose from "
                             f"{', '.join(WARM_STARTS)}")
        if not (self.n_convergence >= 1 and self.per_motor_n >= 0 and self.wraps >= 0):
            raise InputError("n_convergence must be >= 1, per_motor_n and wraps >= 0")
        return parse_methods(list(self.methods))


def _calls(starts: tuple[str, ...]) -> float:
    """Solver calls per state and target at worst: naive = feasibility phase (4) + solve."""
    return float(sum(5 if s == "naive" else 1 for s in starts))


def compare_work(cfg: CompareConfig, nx: int = 3) -> tuple[float, float]:
    """``(memory [bytes], steps)`` of :func:`compare` at worst, before anything runs.

    Steps are variable updates: every solver call at its iteration limit (300) times the NLP
    variables (N intervals x (states x (collocation degree + 1) x RK4 sub-steps + controls)),
    over (states x starts + convergence states x grids) x methods x candidate targets; memory
    is that of the largest NLP (:func:`ocp.settings.shooting_work`) and the FRS sampler.
    """
    methods = cfg.parsed()
    cands = 2 * cfg.wraps + 1
    max_iter = 300
    mem = steps = 0.0
    for m in methods:
        width = (m.degree or 0) + 1
        sub = m.steps or 1                     # RK4 sub-steps: each one more state update
        jobs = [(cfg.N, nx, 1, cfg.n * _calls(cfg.starts))]
        jobs += [(k, nx, 1, float(cfg.n_convergence)) for k in cfg.N_list]
        if cfg.per_motor_n:
            jobs += [(cfg.N, 6, 4, cfg.per_motor_n * _calls(cfg.starts)),
                     (REF_FACTOR * cfg.N, 6, 4, float(cfg.per_motor_n))]
        for N, n_x, n_u, calls in jobs:
            mm, _ = shooting_work(n_x * width, n_u, N, 1.0)
            mem = max(mem, mm)
            steps += calls * cands * max_iter * float(N) * (n_x * width * sub + n_u)
    mf, sf = sample_work(max(cfg.n, cfg.per_motor_n), T_FRS, cfg.dt)
    return mem + mf, steps + sf


def _median(values) -> float | None:
    vals = [float(v) for v in values if v is not None and math.isfinite(v)]
    return statistics.median(vals) if vals else None


def _build(model, method: OcpMethod, N: int):
    """The problem of ``method`` on ``N`` intervals, or the reason it does not apply."""
    from ocp.shooting import ShootingProblem

    try:
        return ShootingProblem(model, N=N, **method.problem_options()), None
    except InputError as exc:          # e.g. the exact flow of the per-motor model
        return None, str(exc)


def _rows(prob, states, t_ref, switches, starts, wraps, what, progress) -> list[dict]:
    """Solve every state from every start; one row per solve."""
    rows = []
    for start in starts:
        it = range(states.shape[0])
        if progress is not None:
            it = progress(it, desc=f"{what} {start}")
        last = None
        for i in it:
            sol = prob.solve(states[i], warm=start, wraps=wraps, previous=last)
            last = sol if sol.success else last
            rel = (sol.time - t_ref[i]) / t_ref[i] if math.isfinite(t_ref[i]) else math.nan
            rows.append({
                "state": i, "start": start, "warm_used": sol.warm, "status": sol.status,
                "converged": bool(sol.success), "time_s": finite_or_none(sol.time),
                "t_ref_s": finite_or_none(t_ref[i]), "rel_error": finite_or_none(rel),
                "switch_error_s": switch_error_s(sol, switches[i]) if switches else None,
                "iterations": int(sol.iterations), "solve_s": float(sol.solve_s),
                "target_theta_deg": float(np.degrees(sol.target_theta))})
    return rows


def _summary(method: str, start: str, rows: list[dict], build_s: float | None,
             reason: str | None = None) -> dict:
    """One table row: rates, errors, cost and every status of ``method`` from ``start``."""
    if reason is not None:
        return {"method": method, "start": start, "applicable": False, "reason": reason}
    n = len(rows)
    conv = [r for r in rows if r["converged"]]
    err = [abs(r["rel_error"]) for r in conv if r["rel_error"] is not None]
    optimal = [r for r in conv
               if r["rel_error"] is not None and abs(r["rel_error"]) <= ACCEPT_REL]
    statuses: dict[str, int] = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    sw = [r["switch_error_s"] for r in optimal if r["switch_error_s"] is not None]
    return {
        "method": method, "start": start, "applicable": True, "n": n,
        "converged_rate": len(conv) / n if n else None,
        "success_rate": len(optimal) / n if n else None,
        "failed_states": [r["state"] for r in rows if not r["converged"]],
        "local_min_states": [r["state"] for r in conv if r not in optimal],
        "max_rel_error": max((abs(r["rel_error"]) for r in optimal), default=None),
        "median_rel_error": _median(abs(r["rel_error"]) for r in optimal),
        "max_rel_error_converged": max(err, default=None),
        "median_switch_error_s": _median(sw),
        "max_switch_error_s": max(sw, default=None),
        "switch_count_mismatch": sum(r["switch_error_s"] is None for r in optimal),
        "median_iterations": _median(r["iterations"] for r in rows),
        "median_solve_s": _median(r["solve_s"] for r in rows),
        "build_s": build_s, "statuses": statuses}


def observed_order(N: Iterable[int], err: Iterable[float | None]) -> float | None:
    """Least-squares slope of ``-log(err)`` against ``log(N)`` (the order p of err ~ N^-p),
    over the finite positive errors; None with fewer than two.

    Examples
    --------
    >>> round(observed_order([10, 20, 40], [1e-2, 2.5e-3, 6.25e-4]), 6)
    2.0
    """
    pts = [(math.log(n), math.log(e)) for n, e in zip(N, err)
           if e is not None and math.isfinite(e) and e > 0]
    if len(pts) < 2:
        return None
    x, y = np.array(pts).T
    return float(-np.polyfit(x, y, 1)[0])


def _convergence(lm, methods, states, t_ref, switches, cfg, progress) -> list[dict]:
    """Warm-started error against N for every method on the first states."""
    out = []
    for m in methods:
        grid = []
        it = cfg.N_list if progress is None else progress(cfg.N_list, desc=f"grid {m.name}")
        for N in it:
            prob, reason = _build(lm, m, N)
            if prob is None:
                grid.append({"N": N, "reason": reason})
                continue
            rows = _rows(prob, states, t_ref, switches, ("analytic",), cfg.wraps, m.name, None)
            ok = [r for r in rows if r["converged"]]
            grid.append({
                "N": N, "converged": len(ok), "n": len(rows),
                "median_rel_error": _median(abs(r["rel_error"]) for r in ok),
                "max_rel_error": max((abs(r["rel_error"]) for r in ok), default=None),
                "median_switch_error_s": _median(r["switch_error_s"] for r in ok),
                "median_solve_s": _median(r["solve_s"] for r in rows),
                "build_s": prob.build_s,
                "statuses": sorted({r["status"] for r in rows})})
        out.append({"method": m.name, "grid": grid,
                    "order_time": observed_order([g["N"] for g in grid],
                                                 [g.get("median_rel_error") for g in grid]),
                    "order_switch": observed_order([g["N"] for g in grid],
                                                   [g.get("median_switch_error_s")
                                                    for g in grid])})
    return out


def _per_motor(pm: PitchModel, methods, cfg, progress) -> dict:
    """Per-motor model: every method against a reference solve on a finer grid."""
    from ocp.shooting import ShootingProblem

    s = sample(pm, T_FRS, max(cfg.per_motor_n, 3), sampler="switch", dt=cfg.dt,
               seed=cfg.seed)
    k = cfg.per_motor_n
    states = np.column_stack([s.theta[:k], s.q[:k], s.w[:k]])
    ref_m = parse_methods([REF_METHOD])[0]
    ref = ShootingProblem(pm, N=REF_FACTOR * cfg.N, **ref_m.problem_options())
    ref_sols = [ref.solve(x, wraps=cfg.wraps) for x in states]
    t_ref = np.array([r.time for r in ref_sols])
    a0 = np.array([pm.moment(w) / pm.inertia for w in s.w[:k]])
    lumped = min_time(pm.lumped(), s.theta[:k], s.q[:k], a0, wraps=cfg.wraps).time
    summary, rows = [], []
    for m in methods:
        prob, reason = _build(pm, m, cfg.N)
        if prob is None:
            summary += [_summary(m.name, st, [], None, reason) for st in cfg.starts]
            continue
        r = _rows(prob, states, t_ref, None, cfg.starts, cfg.wraps, f"per-motor {m.name}",
                  progress)
        for row in r:
            row["method"] = m.name
        rows += r
        summary += [_summary(m.name, st, [x for x in r if x["start"] == st], prob.build_s)
                    for st in cfg.starts]
    return {"n": k, "reference": {"method": REF_METHOD, "N": REF_FACTOR * cfg.N,
                                  "statuses": [x.status for x in ref_sols],
                                  "time_s": [finite_or_none(t) for t in t_ref]},
            "lumped_exact_time_s": [finite_or_none(t) for t in lumped],
            "summary": summary, "rows": rows}


def compare(pm: PitchModel, cfg: CompareConfig,
            progress: Callable[..., Iterable] | None = None) -> ExperimentResult:
    """Run the comparison of ``cfg`` on pitch model ``pm``.

    Parameters
    ----------
    pm : PitchModel
        The model; the lumped comparison uses ``pm.lumped()`` (no-lag without ``tau_s``), the
        per-motor one ``pm`` itself.
    cfg : CompareConfig
    progress : callable, optional
        ``progress(iterable, desc=...)`` wraps each loop (e.g. a tqdm bar).

    Returns
    -------
    ExperimentResult
        ``rows`` (one per solve) and the fields ``config``, ``formulation``, ``summary`` (one
        row per method and start), ``convergence`` (per method: the grid and the observed
        orders), ``per_motor`` (or None), ``fastest_within`` (see :func:`fastest_within`);
        ``to_json()`` is the JSON of `sfe compare-ocp`.
    """
    if not isinstance(pm, PitchModel):
        raise TypeError(f"compare needs a PitchModel, not {type(pm).__name__}")
    methods = cfg.parsed()
    lm = pm.lumped()
    frs = frs_states(pm, cfg.n, seed=cfg.seed, dt=cfg.dt, wraps=cfg.wraps)
    states, exact, no_lag = frs.states, frs.exact, frs.no_lag
    t_ref = exact.time
    switches = [exact.switches(i, min_arc=1e-9) for i in range(cfg.n)]
    summary, rows = [], []
    for m in methods:
        prob, reason = _build(lm, m, cfg.N)
        if prob is None:
            summary += [_summary(m.name, st, [], None, reason) for st in cfg.starts]
            continue
        r = _rows(prob, states, t_ref, switches, cfg.starts, cfg.wraps, m.name, progress)
        for row in r:
            row["method"] = m.name
        rows += r
        summary += [_summary(m.name, st, [x for x in r if x["start"] == st], prob.build_s)
                    for st in cfg.starts]
    nc = min(cfg.n_convergence, cfg.n)
    conv = _convergence(lm, methods, states[:nc], t_ref[:nc], switches[:nc], cfg, progress)
    pmr = None
    # the per-motor OCP formulates the linear moment structure (a rotor-thrust model has none)
    if cfg.per_motor_n and pm.has_lag and pm.structure == "linear":
        pmr = _per_motor(pm, methods, cfg, progress)
    result = {
        "config": asdict(cfg) | {"methods": [m.name for m in methods]},
        "model": pm.name, "actuator": pm.actuator,
        "formulation": "no-lag" if no_lag else "lumped",
        "T_frs_s": T_FRS, "scheme": frs.sample.params["scheme"], "local_min_rel": ACCEPT_REL,
        "accurate_rel": ACCURATE_REL,
        "exact_time_s": [finite_or_none(t) for t in t_ref],
        "states": states.tolist(), "state_names": ["theta", "q"] if no_lag
        else ["theta", "q", "a"],
        "summary": summary, "rows": rows, "convergence": conv, "per_motor": pmr}
    result["fastest_within"] = fastest_within(summary, ACCURATE_REL)
    return ExperimentResult.of(result)


def fastest_within(summary: list[dict], rel: float = ACCURATE_REL) -> dict | None:
    """The (method, start) of lowest median solve time among those that converged on every
    state with every time within ``rel`` of the exact one; None if none did."""
    ok = [r for r in summary if r.get("applicable") and r["converged_rate"] == 1.0
          and not r["local_min_states"] and r["max_rel_error"] is not None
          and r["max_rel_error"] <= rel]
    if not ok:
        return None
    best = min(ok, key=lambda r: r["median_solve_s"])
    return {k: best[k] for k in ("method", "start", "median_solve_s", "max_rel_error",
                                 "build_s")}


def pareto(points: list[dict]) -> list[dict]:
    """The points (``time``, ``error`` keys) not dominated in both (lower is better)."""
    front = []
    for p in points:
        if not any(q["time"] <= p["time"] and q["error"] <= p["error"]
                   and (q["time"] < p["time"] or q["error"] < p["error"]) for q in points):
            front.append(p)
    return sorted(front, key=lambda p: p["time"])
