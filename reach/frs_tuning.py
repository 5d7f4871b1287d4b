"""The thesis' MC-parameter tuning routine for the thesis sampler (science §2).

For every setting ``(p_c, N_switch)`` and realization the FRS is estimated; per setting the mean
and spread of the area and of the four extremes are reported. A setting counts as converged when
its mean extremes are within ``tol`` of the set's true extremes, which for bang-bang inputs are
the constant-input corners (the constant up/down trajectories end at the extreme angle and
rate). The chosen setting is the converged one with the largest mean area.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from reach.executor import Executor, ResultStore, task_seed
from reach.frs import DEFAULT_N_TRAJ, check_thesis_settings, end_states, make_signs, sample_work
from reach.geometry import THESIS_ALPHA, boundary, metrics
from reach.plant import DEFAULT_SCHEME
from reach.simulate import DEFAULT_DT, n_steps
from sysid.aliases import renamed_keywords
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, PitchModel

__all__ = ["EXTREMES", "NSWITCH_GRID", "PC_GRID", "corners", "tune", "tune_work"]

#: thesis grid (science §2)
PC_GRID = (0.001, 0.01, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
NSWITCH_GRID = (10, 20, 30, 40, 50, 60, 70, 80, 90, 100)
EXTREMES = ("theta_min", "theta_max", "q_min", "q_max")


def tune_work(n_traj: int, realizations: int, n_settings: int, T: float, dt: float
              ) -> tuple[float, float]:
    """Size of :func:`tune`: ``(memory [bytes], steps)``; one setting's realizations run in
    one batch of ``n_traj * realizations`` trajectories, the settings one after the other."""
    mem, steps = sample_work(float(n_traj) * float(realizations), T, dt)
    return mem, steps * float(n_settings)


def corners(model: PitchModel | DoubleIntegrator, T: float, dt: float, scheme: str = DEFAULT_SCHEME
            ) -> dict[str, float]:
    """True extremes of the bang-bang FRS: the constant-input end states.

    Parameters
    ----------
    model : PitchModel or DoubleIntegrator
    T, dt : float
        Window and step [s].
    scheme : {"exact", "euler"}, default "exact" (:data:`reach.plant.DEFAULT_SCHEME`)

    Returns
    -------
    dict
        ``theta_min``, ``theta_max`` [rad], ``q_min``, ``q_max`` [rad/s].
    """
    k = n_steps(T, dt)
    th, q, _, _ = end_states(model, np.column_stack([np.ones(k), -np.ones(k)]), dt, scheme)
    return {"theta_min": float(th[1]), "theta_max": float(th[0]),
            "q_min": float(q[1]), "q_max": float(q[0])}


def _setting(model: PitchModel | DoubleIntegrator, p_c: float, n_switch: float, *, k: int,
             dt: float, n_traj: int, realizations: int, seed: int, tol: float,
             boundary_method: str, alpha: float, scheme: str, ref: dict[str, float]) -> dict:
    """One row of :func:`tune`: ``realizations`` sets of ``n_traj`` trajectories at
    ``(p_c, n_switch)``, drawn in one batch from :func:`~reach.executor.task_seed` of the
    base seed and the setting (so a setting's numbers do not depend on the rest of the grid)."""
    rng = np.random.default_rng(task_seed(seed, p_c, n_switch))
    signs = make_signs("thesis", n_traj * realizations, k, rng, p_c=p_c, n_switch=n_switch)
    th, q, _, _ = end_states(model, signs, dt, scheme)
    th, q = th.reshape(realizations, n_traj), q.reshape(realizations, n_traj)
    sets = [metrics(boundary(pts, boundary_method, alpha), pts)
            for pts in (np.column_stack([th[r], q[r]]) for r in range(realizations))]
    areas = np.array([mt.area_rad2_s for mt in sets])
    ext = {"theta_min": th.min(axis=1), "theta_max": th.max(axis=1),
           "q_min": q.min(axis=1), "q_max": q.max(axis=1)}
    row = {"p_c": p_c, "n_switch_pct": n_switch, "area_mean": float(areas.mean()),
           "area_std": float(areas.std(ddof=1)) if realizations > 1 else 0.0}
    conv = True
    for key, v in ext.items():
        row[f"{key}_mean"] = float(v.mean())
        row[f"{key}_std"] = float(v.std(ddof=1)) if realizations > 1 else 0.0
        conv &= abs(v.mean() - ref[key]) <= tol * abs(ref[key])
    row["converged"] = bool(conv)
    row["n_parts_max"] = max(mt.n_parts for mt in sets)
    row["n_outside_max"] = max(mt.n_outside for mt in sets)
    return row


@renamed_keywords(T="T_forward")
def tune(model: PitchModel | DoubleIntegrator, T_forward: float = 0.1, *,
         dt: float = DEFAULT_DT,
         n_traj: int = DEFAULT_N_TRAJ, realizations: int = 10, pc_grid: Iterable[float] = PC_GRID,
         nswitch_grid: Iterable[float] = NSWITCH_GRID, seed: int = 0, tol: float = 0.01,
         boundary_method: str = "hull", alpha: float = THESIS_ALPHA, scheme: str = DEFAULT_SCHEME,
         executor: Executor | None = None, store: ResultStore | str | Path | None = None
         ) -> dict:
    """Run the tuning grid.

    Parameters
    ----------
    model : PitchModel or DoubleIntegrator
        TypeError for anything else.
    T_forward, dt : float
        Window and step [s] (``T=`` is the window's deprecated name).
    n_traj, realizations : int
        Trajectories per set (>= 3), sets per setting (>= 1).
    pc_grid, nswitch_grid : iterables
        ``p_c`` in (0, 1] and ``N_switch`` in (0, 100] [%].
    seed : int
        Base seed; setting ``(p_c, N_switch)`` draws all its realizations in one batch from
        ``task_seed(seed, p_c, N_switch)`` (:func:`reach.executor.task_seed`), the same for
        every model (common random numbers) and whatever else is in the grid.
    tol : float
        Relative tolerance on the extremes for "converged".
    executor : Executor, optional
        Where the settings run (one task each; default serial, no progress bar). The
        result is the same on every backend.
    store : ResultStore or path, optional
        Results file: settings already in it are not run again (:meth:`Executor.map`).

    Returns
    -------
    dict
        ``rows`` (one per setting: ``p_c``, ``n_switch_pct``, ``area_mean``, ``area_std``,
        mean/std of each extreme, ``converged``, and the most polygons and end states outside
        the boundary of any realization, ``n_parts_max`` and ``n_outside_max``), ``best`` (the
        chosen row), ``corners``, ``params``.

    Raises
    ------
    TaskError
        If settings failed (the others finished; see :meth:`Executor.map`).
    """
    if realizations < 1:
        raise InputError(f"realizations = {realizations!r} is invalid: need at least 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed = {seed!r} is invalid: need an integer >= 0")
    k = n_steps(T_forward, dt)
    pcs, nss = list(pc_grid), list(nswitch_grid)
    for pc in pcs:                     # fail before the long loop, not in its middle
        for ns in nss:
            check_thesis_settings(pc, ns)
    ref = corners(model, T_forward, dt, scheme)
    shared = {"model": model, "k": k, "dt": dt, "n_traj": n_traj, "realizations": realizations,
              "seed": int(seed), "tol": tol, "boundary_method": boundary_method, "alpha": alpha,
              "scheme": scheme, "ref": ref}
    rows = (executor or Executor()).map(
        _setting, [{"p_c": pc, "n_switch": ns} for pc in pcs for ns in nss], shared=shared,
        store=store, desc=f"frs-tune {getattr(model, 'name', 'double-integrator')}")
    pool = [r for r in rows if r["converged"]] or rows
    best = max(pool, key=lambda r: r["area_mean"])
    return {"rows": rows, "best": best, "corners": ref,
            "params": {"T_s": k * dt, "dt_s": dt, "n_traj": n_traj,
                       "realizations": realizations, "seed": seed, "tol": tol,
                       "boundary": boundary_method, "alpha": alpha, "scheme": scheme,
                       "model": getattr(model, "name", "double-integrator"),
                       "actuator": getattr(model, "actuator", "none")}}
