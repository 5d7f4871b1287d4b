"""Every public entry point checks its arguments the same way: InputError (or ModelError for a
model) naming the parameter, its value and the rule (issue 27 item 8)."""

import dataclasses

import numpy as np
import pytest

import reach
from ocp import ExactLaw, ThesisLaw, min_time
from reach.database import DatabaseConfig, build_database
from sysid import load_model
from sysid.errors import InputError, ModelError
from sysid.models import LumpedModel, model_from_dict

M = load_model("neutral")

CASES = [
    (lambda: reach.sample(M, "0.1", 100), InputError, "T = '0.1'", "string"),
    (lambda: reach.sample(M, 0.1, "100"), InputError, "n_traj = '100'", "string"),
    (lambda: reach.sample(M, 0.1, 100.0), InputError, "n_traj = 100.0", "integer"),
    (lambda: reach.sample(M, 0.1, 100, dt=True), InputError, "dt = True", "boolean"),
    (lambda: reach.sample(M, 0.1, 2), InputError, "n_traj = 2", ">= 3"),
    (lambda: DatabaseConfig(n_traj="100"), InputError, "n_traj = '100'", "string"),
    (lambda: DatabaseConfig(nodes=5), InputError, "nodes = 5", ">= 11"),
    (lambda: DatabaseConfig(K=10), InputError, "K = 10", "divisible by 4"),
    (lambda: DatabaseConfig(T_forward=("0.1",)), InputError, "T_forward = '0.1'", "string"),
    (lambda: dataclasses.replace(M, I_yy="0.001"), ModelError, "I_yy = '0.001'", "string"),
    (lambda: min_time(M, "0.5", 1.0), InputError, "theta = '0.5'", "strings"),
    (lambda: min_time(M, 0.5, [1.0, np.inf]), InputError, "q = ", "finite"),
    (lambda: min_time(M, 0.5, 1.0, wraps=1.5), InputError, "wraps = 1.5", "integer"),
    (lambda: ExactLaw(M, -0.001), InputError, "dt = -0.001", "> 0 s"),
    (lambda: ExactLaw(M, 0.001, replan=0.0005), InputError, "replan = 0.0005", ">= 0.001"),
    (lambda: ThesisLaw(M, "0.001"), InputError, "dt = '0.001'", "string"),
    (lambda: LumpedModel(-3000.0, 3000.0, "0.02"), ModelError, "tau = '0.02'", "string"),
    (lambda: build_database("unused.zarr", x_c=()), InputError, "x_c and s", "at least one"),
]


@pytest.mark.parametrize("call, error, names, rule", CASES,
                         ids=[c[2].split(" =")[0] + "-" + c[3] for c in CASES])
def test_bad_arguments_name_the_parameter_and_the_rule(call, error, names, rule):
    with pytest.raises(error) as exc:
        call()
    msg = str(exc.value)
    assert names in msg and rule in msg and "\n" not in msg


def test_a_model_file_value_given_as_a_string_is_refused():
    d = {"name": "x", "I_yy": "0.0011", "M0": 0.0, "M1": 1e-5, "M2": 1e-5,
         "hover_eRPM": [900.0] * 4}
    with pytest.raises(ModelError, match=r"I_yy = '0.0011' is invalid: must be a number, not"):
        model_from_dict(d)


def test_numpy_numbers_are_numbers():
    s = reach.sample(M, np.float64(0.05), np.int64(50), seed=np.int32(1))
    assert s.points.shape == (50, 2)
