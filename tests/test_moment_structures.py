"""The rotor-thrust moment structure: model, file, exact simulation, trim, refusals."""

from __future__ import annotations

import numpy as np
import pytest

from reach.simulate import Plant
from sysid.errors import ModelError
from sysid.models import PitchModel, model_from_dict
from sysid.moment import moment_basis

THRUST = PitchModel("thrust", I_yy=1.0, M0=0.0, M1=None, M2=None,
                    hover_eRPM=(1100.0, 1100.0, 1100.0, 1100.0),
                    tau_s=(0.02, 0.03, 0.025, 0.018), rotor_min_eRPM=138.0,
                    rotor_max_eRPM=2047.0, structure="thrust", kF=4.7e-5, kA=4.7e-5)


def _rk4(model: PitchModel, w0: np.ndarray, cmd: np.ndarray, T: float, n: int) -> np.ndarray:
    """(theta, q, w) after T under constant cmd, classic RK4 on the per-motor ODE."""
    tau = np.asarray(model.tau_s)

    def f(x):
        w = x[2:]
        a = model.M0 + model.kF * (w[1] ** 2 + w[3] ** 2) - model.kA * (w[0] ** 2 + w[2] ** 2)
        return np.concatenate([[x[1], a / model.I_yy], (cmd - w) / tau])

    x, h = np.concatenate([[0.0, 0.0], w0]), T / n
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def test_moment_is_the_rotor_thrust_form():
    w = np.array([1000.0, 1200.0, 900.0, 1300.0])
    want = 4.7e-5 * (1200.0 ** 2 + 1300.0 ** 2) - 4.7e-5 * (1000.0 ** 2 + 900.0 ** 2)
    assert float(THRUST.moment(w)) == pytest.approx(want, rel=1e-12)
    # equal arms: the moment is 2 k C Uq at collective C (science §10)
    c, d = 1100.0, 50.0
    w = np.array([c - d, c + d, c - d, c + d])
    assert float(THRUST.moment(w)) == pytest.approx(2 * 4.7e-5 * c * (4 * d), rel=1e-12)
    assert THRUST.u_hi == pytest.approx(float(THRUST.moment(THRUST.bang_commands(1))))


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_exact_step_matches_rk4(sign):
    plant = Plant(THRUST, 0.01, "exact")
    cmd = THRUST.bang_commands(sign)
    th, q, w = plant.step(np.zeros(1), np.zeros(1), THRUST.hover[None], cmd[None])
    ref = _rk4(THRUST, THRUST.hover, cmd, 0.01, 2000)
    assert th[0] == pytest.approx(ref[0], rel=1e-9, abs=1e-15)
    assert q[0] == pytest.approx(ref[1], rel=1e-9)
    np.testing.assert_allclose(w[0], ref[2:], rtol=1e-9)


def test_per_trajectory_coefficients_are_the_models():
    plant = Plant(THRUST, 0.005, "exact", coeffs=np.tile(THRUST.coefficients, (3, 1)))
    ref = Plant(THRUST, 0.005, "exact")
    cmd = np.stack([THRUST.bang_commands(s) for s in (1, -1, 0)])
    args = (np.zeros(3), np.zeros(3), np.tile(THRUST.hover, (3, 1)), cmd)
    for a, b in zip(plant.step(*args), ref.step(*args)):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)


def test_file_round_trip_and_refusals():
    from dataclasses import replace

    import tomllib

    back = model_from_dict(tomllib.loads(THRUST.to_toml()), "thrust.toml")
    assert back == replace(THRUST, actuator="file")       # the lags now come from a file
    with pytest.raises(ModelError, match="kF"):
        model_from_dict({"structure": "thrust", "I_yy": 1.0, "M0": 0.0, "kA": 1e-5,
                         "hover_eRPM": [1000.0] * 4}, "f")
    with pytest.raises(ModelError, match="M1 = .* must be None"):
        PitchModel("x", 1.0, 0.0, 1e-4, 1e-4, (1000.0,) * 4, structure="thrust", kF=1e-5,
                   kA=1e-5)
    with pytest.raises(ModelError, match="moment depends on each rotor"):
        THRUST.moment_of_uq(np.array([0.0]))


def test_per_motor_ocp_refuses_a_thrust_model():
    from ocp.per_motor import per_motor

    with pytest.raises(ModelError, match="per-motor OCP"):
        per_motor(THRUST)


def test_basis_is_linear_in_the_coefficients():
    rng = np.random.default_rng(0)
    w = rng.uniform(200, 2000, (50, 4))
    for s in ("linear", "thrust"):
        b = moment_basis(w, s)
        c1, c2 = rng.normal(size=(2, 3))
        np.testing.assert_allclose(b @ (c1 + c2), b @ c1 + b @ c2, rtol=1e-12)
