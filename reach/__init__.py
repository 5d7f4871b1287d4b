"""Sets of the pitch axis: trajectory simulation, Monte Carlo forward reachable sets, set
geometry, closed-loop return times and grid backward reachable sets (science §2-3). SI units
throughout (rad, rad/s, rad/s^2, s; rotor speeds in eRPM; set areas in rad^2/s).

The exports are loaded on first use, so ``import reach`` stays fast; the level-set solvers are
the subpackage :mod:`reach.levelset` (``reach.levelset.solve``), not re-exported here.

>>> import numpy as np, reach
>>> from sysid import load_model
>>> s = reach.sample(load_model("neutral"), 0.1, 500)       # FRS end states from hover
>>> region, mt = reach.estimate(s)
>>> round(mt.area_rad2_s, 1), mt.n_outside, s.params["scheme"]
(18.2, 0, 'exact')

``reach.simulate`` is the simulator function; its module's other names are imported with
``from reach.simulate import Plant`` (or from ``reach`` itself).
"""

from __future__ import annotations

import importlib

# the function shadows its module's name in the package on purpose (bound eagerly: cheap)
from reach.simulate import simulate as simulate

#: exported name -> the module that defines it (imported on first access)
_EXPORTS = {
    # trajectory simulation
    "DEFAULT_DT": "reach.simulate",
    "INTEGRATION_SCHEMES": "reach.simulate",
    "Plant": "reach.simulate",
    "SimResult": "reach.simulate",
    "constant_input": "reach.simulate",
    "lag_discretization": "reach.simulate",
    "n_steps": "reach.simulate",
    "simulate_double_integrator": "reach.simulate",
    "simulation_work": "reach.simulate",
    "step_count": "reach.simulate",
    # Monte Carlo FRS
    "DEFAULT_N_TRAJ": "reach.frs",
    "FrsSample": "reach.frs",
    "SAMPLERS": "reach.frs",
    "end_states": "reach.frs",
    "estimate": "reach.frs",
    "make_signs": "reach.frs",
    "sample": "reach.frs",
    "sample_work": "reach.frs",
    "switch_signs": "reach.frs",
    "thesis_signs": "reach.frs",
    # set geometry
    "BOUNDARIES": "reach.geometry",
    "SetMetrics": "reach.geometry",
    "THESIS_ALPHA": "reach.geometry",
    "area_error_pct": "reach.geometry",
    "boundary": "reach.geometry",
    "compare_sets": "reach.geometry",
    "hausdorff": "reach.geometry",
    "hausdorff_normalized": "reach.geometry",
    "metrics": "reach.geometry",
    "underestimate_pct": "reach.geometry",
    # the safe flight envelope and the envelope database
    "SafeEnvelope": "reach.envelope",
    "brs_region": "reach.envelope",
    "envelope_work": "reach.envelope",
    "safe_envelope": "reach.envelope",
    "safe_envelopes": "reach.envelope",
    "DATABASE_SCHEMA": "reach.database",
    "DatabaseConfig": "reach.database_settings",
    "DbSettings": "reach.database_settings",
    "Envelope": "reach.database_query",
    "blend_models": "reach.database",
    "build_database": "reach.database",
    "database_cell": "reach.database",
    "model_at": "reach.cg_models",
    "node_models": "reach.database",
    "polygon_of": "reach.database",
    "support_function": "reach.database",
    "interpolation_study": "reach.interpolation",
    "summarize_interpolation": "reach.interpolation",
    # the executor every sweep runs on (serial, local Dask cluster, Dask scheduler)
    "Executor": "reach.executor",
    "ResultStore": "reach.executor",
    "TaskError": "reach.executor",
    "TaskFailure": "reach.executor",
    "TaskFault": "reach.executor",
    "task_seed": "reach.executor",
    # FRS sweeps and the thesis' tuning routine
    "pct_change": "reach.frs_sweep",
    "sweep": "reach.frs_sweep",
    "sweep_work": "reach.frs_sweep",
    "corners": "reach.frs_tuning",
    "tune": "reach.frs_tuning",
    "tune_work": "reach.frs_tuning",
    # closed-loop return times and grid BRS
    "DEFAULT_T_MAX": "reach.recovery",
    "Recovery": "reach.recovery",
    "in_box": "reach.recovery",
    "min_time_work": "reach.recovery",
    "plant_name": "reach.recovery",
    "recovery_work": "reach.recovery",
    "return_times": "reach.recovery",
    "ReturnTimeMap": "reach.grid_brs",
    "exact_map": "reach.grid_brs",
    "grid_axes": "reach.grid_brs",
    "law_map": "reach.grid_brs",
    "map_work": "reach.grid_brs",
    # parameter uncertainty: draws from a model's covariance and probability maps over them
    "ParameterDraws": "reach.uncertain",
    "REJECTION_RULES": "reach.uncertain",
    "draw_parameters": "reach.uncertain",
    "Hulls": "reach.probabilistic",
    "LEVELS": "reach.probabilistic",
    "ProbabilityMap": "reach.probabilistic",
    "UncertainFrs": "reach.probabilistic",
    "brs_probability": "reach.probabilistic",
    "frs_grid": "reach.probabilistic",
    "frs_hulls": "reach.probabilistic",
    "frs_probability": "reach.probabilistic",
    "probability_at": "reach.probabilistic",
    "return_time_draws": "reach.probabilistic",
    "sample_uncertain": "reach.probabilistic",
    "sfe_probability": "reach.probabilistic",
    "time_quantiles": "reach.probabilistic",
    "uncertain_work": "reach.probabilistic",
    # synthetic flight logs (the identification round trip, sysid.fit_log)
    "SynthConfig": "reach.synthetic_log",
    "SynthLog": "reach.synthetic_log",
    "synthesize": "reach.synthetic_log",
    "synth_truth": "reach.synthetic_log",
    "write_synth": "reach.synthetic_log",
    "ManoeuvreConfig": "reach.synthetic_log",
    "fly_manoeuvres": "reach.synthetic_log",
}

__all__ = sorted([*_EXPORTS, "simulate"])


def __getattr__(name: str):
    """Import the module of an exported name (or the :mod:`reach.levelset` subpackage) on
    first access."""
    if name == "levelset":
        return importlib.import_module("reach.levelset")
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'reach' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | {"levelset"})
