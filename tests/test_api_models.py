"""Every public function that takes a model converts a PitchModel or raises TypeError (never
AttributeError) for anything else: the README's promise, walked over the public API (issue 27
item 9)."""

import inspect

import numpy as np
import pytest

import ocp
import reach
import sysid
import verification
from reach import levelset
from sysid import load_model

M = load_model("neutral")
X = np.linspace(-1.0, 1.0, 5)
SIGNS = np.ones((10, 3), np.int8)

CALLS = {
    sysid.as_lumped: lambda m: sysid.as_lumped(m),
    ocp.ExactLaw: lambda m: ocp.ExactLaw(m, 0.001),
    ocp.ThesisLaw: lambda m: ocp.ThesisLaw(m, 0.001),
    ocp.ShootingProblem: lambda m: ocp.ShootingProblem(m, 10),
    ocp.shooting_problem: lambda m: ocp.shooting_problem(m, 10),
    ocp.arc_flow: lambda m: ocp.arc_flow(m, 0.1, 1.0, 0.0, [3000.0], [0.01], [0.0, 0.01]),
    ocp.extremal_states: lambda m: ocp.extremal_states(m, 0.1, 8),
    ocp.min_time: lambda m: ocp.min_time(m, 0.1, 1.0),
    ocp.model_flow: lambda m: ocp.model_flow(m, 0.1, 1.0, 0.0, 1.0, 0.01),
    ocp.smooth_moment: lambda m: ocp.smooth_moment(m, 100.0, 10.0),
    ocp.solve_recovery: lambda m: ocp.solve_recovery(m, 0.1, 1.0, N=10),
    ocp.thesis_surface_points: lambda m: ocp.thesis_surface_points(m, 0.0, 0.1, 1.0),
    ocp.thesis_surface_q: lambda m: ocp.thesis_surface_q(m, 0.1, 0.0),
    reach.Plant: lambda m: reach.Plant(m, 0.001),
    reach.constant_input: lambda m: reach.constant_input(m, 1, 0.05, 0.001),
    reach.corners: lambda m: reach.corners(m, 0.05, 0.001),
    reach.draw_parameters: lambda m: reach.draw_parameters(m, 5),
    reach.end_states: lambda m: reach.end_states(m, SIGNS, 0.001),
    reach.exact_map: lambda m: reach.exact_map(m, X, 5 * X),
    reach.fly_manoeuvres: lambda m: reach.fly_manoeuvres(m, 0),
    reach.plant_name: lambda m: reach.plant_name(m),
    reach.safe_envelope: lambda m: reach.safe_envelope(m, 0.05, 0.1, n_traj=30, nodes=11),
    reach.safe_envelopes: lambda m: reach.safe_envelopes(m, 0.05, [0.1], n_traj=30, nodes=11),
    reach.sample: lambda m: reach.sample(m, 0.05, 30),
    reach.simulate: lambda m: reach.simulate(m, np.ones((10, 3)), 0.001),
    reach.synth_truth: lambda m: reach.synth_truth(m),
    reach.synthesize: lambda m: reach.synthesize(m, [0]),
    reach.tune: lambda m: reach.tune(m, 0.05, n_traj=30, realizations=1, pc_grid=(0.5,),
                                     nswitch_grid=(100,)),
    levelset.LumpedLagDynamics: lambda m: levelset.LumpedLagDynamics(m),
    levelset.dynamics_for_model: lambda m: levelset.dynamics_for_model(m),
}
#: functions of one model kind, which refuse a PitchModel with TypeError by design
ONE_KIND = {
    reach.simulate_double_integrator:
        lambda m: reach.simulate_double_integrator(m, SIGNS, 0.001),
    levelset.DoubleIntegratorDynamics: lambda m: levelset.DoubleIntegratorDynamics(m),
}
MODEL_PARAMS = ("model", "plant", "dynamics")


def _model_taking():
    """Public callables of the packages whose first parameter is a model."""
    found = set()
    for pkg in (sysid, ocp, reach, levelset, verification):
        for name in pkg.__all__:
            obj = getattr(pkg, name)
            try:
                params = list(inspect.signature(obj).parameters)
            except (TypeError, ValueError):
                continue
            if params and params[0] in MODEL_PARAMS:
                found.add(obj)
    return found


def test_the_table_covers_every_model_taking_function():
    # ExactRecovery and ParameterDraws are results (built by the solvers), law_map and
    # return_times take a reach.Plant, validate is checked in test_validate
    results = {ocp.ExactRecovery, reach.ParameterDraws, reach.law_map, reach.return_times,
               verification.validate}
    assert _model_taking() - results <= set(CALLS) | set(ONE_KIND)


@pytest.mark.parametrize("fn", list(CALLS) + list(ONE_KIND), ids=lambda f: f.__name__)
def test_anything_but_a_model_is_a_type_error(fn):
    call = (CALLS | ONE_KIND)[fn]
    for bogus in (object(), "neutral", 3.0):
        with pytest.raises(TypeError):
            call(bogus)


@pytest.mark.parametrize("fn", list(CALLS), ids=lambda f: f.__name__)
def test_a_pitch_model_is_taken(fn):
    CALLS[fn](M)


@pytest.mark.parametrize("fn", list(ONE_KIND), ids=lambda f: f.__name__)
def test_one_kind_functions_say_what_they_take(fn):
    with pytest.raises(TypeError, match="DoubleIntegrator"):
        ONE_KIND[fn](M)
