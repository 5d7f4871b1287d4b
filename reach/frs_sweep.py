"""FRS sweeps over models, actuator sets and time windows (science §2), with the thesis' % changes.

Each row holds the set metrics of one (model, actuator, T); the derived columns are the %
change of the area and extremes versus the neutral configuration (same actuator and T) and
versus no actuator dynamics (same model and T).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from reach.executor import Executor, ResultStore
from reach.frs import DEFAULT_N_TRAJ, estimate, sample, sample_work
from reach.geometry import THESIS_ALPHA
from reach.plant import DEFAULT_SCHEME
from reach.simulate import DEFAULT_DT
from sysid.models import ACTUATOR_SETS, CONFIG_NAMES, PitchModel, load_model

__all__ = ["COMPARED", "WINDOWS", "pct_change", "sweep", "sweep_work"]

#: the thesis' time windows [s]
WINDOWS: tuple[float, ...] = (0.05, 0.1, 0.15, 0.2)
COMPARED = ("area_rad2_s", "theta_min_deg", "theta_max_deg", "q_min_deg_s", "q_max_deg_s")


def pct_change(value: float, base: float) -> float:
    """``100 (value - base) / |base|`` [%] (None-safe callers pass a nonzero base)."""
    return 100.0 * (value - base) / abs(base)


def sweep_work(n_models: int, n_actuators: int, windows: Iterable[float], n_traj: int,
               dt: float) -> tuple[float, float]:
    """Size of :func:`sweep`: ``(memory [bytes], steps)`` (largest set's memory, all steps)."""
    sizes = [sample_work(n_traj, T, dt) for T in windows]
    return (max(m for m, _ in sizes),
            float(n_models) * float(n_actuators) * sum(s for _, s in sizes))


def _combo(model: PitchModel, actuator: str, T: float, *, n_traj: int,
           sampler: str, dt: float, scheme: str, seed: int, boundary_method: str, alpha: float,
           p_c: float, n_switch: float) -> dict:
    """One row of :func:`sweep` (without the % changes): the FRS of ``model`` over ``T`` [s]."""
    s = sample(model, T, n_traj, sampler=sampler, dt=dt, scheme=scheme, seed=seed, p_c=p_c,
               n_switch=n_switch)
    _, mt = estimate(s, boundary_method, alpha)
    return {"model": model.name, "actuator": actuator, "T_s": T, **mt.to_dict(),
            "n_traj": n_traj, "sampler": sampler, "dt_s": dt, "scheme": scheme, "seed": seed}


def sweep(models: Iterable[str] = CONFIG_NAMES,
          actuators: Iterable[str] = ACTUATOR_SETS,
          windows: Iterable[float] = WINDOWS, *, n_traj: int = DEFAULT_N_TRAJ,
          sampler: str = "switch", dt: float = DEFAULT_DT, scheme: str = DEFAULT_SCHEME,
          seed: int = 0, boundary_method: str = "hull", alpha: float = THESIS_ALPHA,
          p_c: float = 0.1, n_switch: float = 100.0, executor: Executor | None = None,
          store: ResultStore | str | Path | None = None) -> list[dict]:
    """FRS metrics for every combination, with % changes.

    Parameters
    ----------
    models : iterable of str
        Model names or model files (loaded here with :func:`sysid.models.load_model`; the
        loaded models, not the files, are sent to the workers).
    actuators : iterable of str
        Tau sets (``default``, ``updated``, ``none``).
    windows : iterable of float
        Windows T [s].
    n_traj, sampler, dt, scheme, seed, boundary_method, alpha, p_c, n_switch
        As :func:`reach.frs.sample` and :func:`reach.frs.estimate` (``dt`` [s]). Every
        combination samples with ``seed`` itself: the models are compared on common random
        numbers, and a combination's numbers do not depend on the rest of the sweep.
    executor : Executor, optional
        Where the combinations run (one task each; default serial, no progress bar). The
        rows are the same on every backend.
    store : ResultStore or path, optional
        Results file: combinations already in it are not run again (:meth:`Executor.map`).

    Returns
    -------
    list of dict
        ``model``, ``actuator``, ``T_s``, the `sfe frs` metric keys, and
        ``pct_vs_neutral_<key>`` / ``pct_vs_no_actuator_<key>`` for the keys in
        :data:`COMPARED` (None where the base is not in the sweep).

    Raises
    ------
    TaskError
        If combinations failed (the others finished; see :meth:`Executor.map`).
    """
    # every model loads (or fails) before any set is sampled
    loaded = {(m, a): load_model(m, a) for m in models for a in actuators}
    tasks = [{"model": loaded[(m, a)], "actuator": a, "T": T}
             for m in models for a in actuators for T in windows]
    shared = {"n_traj": n_traj, "sampler": sampler, "dt": dt, "scheme": scheme, "seed": seed,
              "boundary_method": boundary_method, "alpha": alpha, "p_c": p_c,
              "n_switch": n_switch}
    rows = (executor or Executor()).map(_combo, tasks, shared=shared, store=store,
                                        desc="frs-sweep")
    index = {(r["model"], r["actuator"], r["T_s"]): r for r in rows}
    for r in rows:
        neutral = index.get(("neutral", r["actuator"], r["T_s"]))
        nolag = index.get((r["model"], "none", r["T_s"]))
        for key in COMPARED:
            r[f"pct_vs_neutral_{key}"] = None if neutral is None else pct_change(r[key],
                                                                                 neutral[key])
            r[f"pct_vs_no_actuator_{key}"] = None if nolag is None else pct_change(r[key],
                                                                                  nolag[key])
    return rows
