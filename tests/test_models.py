import math

import numpy as np
import pytest

from sysid.models import (
    CONFIG_NAMES,
    DoubleIntegrator,
    LumpedModel,
    ModelError,
    PitchModel,
    load_model,
)

# science §1.4 trim check: Uq at hover [eRPM]
UQ_HOVER = {"aft": -589.14, "half-aft": -313.94, "neutral": -20.58, "half-forward": 287.18,
            "forward": 788.24}


@pytest.mark.parametrize("name", CONFIG_NAMES)
def test_hover_trim(name):
    m = load_model(name)
    assert m.hover @ np.array([-1, 1, -1, 1]) == pytest.approx(UQ_HOVER[name], abs=0.01)
    assert abs(m.hover_moment) < 1.5e-3


def test_tau_sets_and_lumped():
    m = load_model("neutral", "updated")
    assert m.tau_s == (0.0262, 0.0332, 0.0229, 0.0256)
    lm = m.lumped()
    assert isinstance(lm, LumpedModel)
    assert lm.tau == pytest.approx(np.mean([0.0262, 0.0332, 0.0229, 0.0256]))
    # science §1.3 by hand: (M0 + M1 3800) / I, (M0 - M2 3800) / I
    assert lm.u_hi == pytest.approx((0.001716 + 0.000098 * 3800) / 0.000916)
    assert lm.u_lo == pytest.approx((0.001716 - 0.000104 * 3800) / 0.000916)
    nolag = load_model("neutral", "none").lumped()
    assert isinstance(nolag, DoubleIntegrator) and nolag.u_hi == lm.u_hi


def test_bang_commands():
    m = load_model("aft")
    assert list(m.bang_commands(1)) == [200, 2100, 200, 2100]
    assert list(m.bang_commands(-1)) == [2100, 200, 2100, 200]
    assert m.moment(m.bang_commands(1)) == pytest.approx(0.045714 + 0.000111 * 3800)


def test_round_trip_toml(tmp_path):
    m = load_model("forward", "updated")
    path = tmp_path / "m.toml"
    path.write_text(m.to_toml())
    back = load_model(path, None)
    assert back.tau_s == m.tau_s and back.M1 == m.M1 and back.hover_eRPM == m.hover_eRPM
    assert back.actuator == "file"
    assert load_model(path, "none").tau_s is None


@pytest.mark.parametrize("field,value,needle", [
    ("I_yy", -1.0, "I_yy"), ("M1", float("nan"), "M1"), ("hover_eRPM", (100, 1, 1, 1), "hover"),
])
def test_validation_names_field(field, value, needle):
    kw = dict(name="x", I_yy=1e-3, M0=0.0, M1=1e-4, M2=1e-4, hover_eRPM=(1000,) * 4)
    kw[field] = value
    with pytest.raises(ModelError, match=needle):
        PitchModel(**kw)


def test_lumped_and_di_validation():
    with pytest.raises(ModelError, match="tau"):
        LumpedModel(-1, 1, 0.0)
    with pytest.raises(ModelError, match="u_lo"):
        DoubleIntegrator(0.5, 1.0)


def test_bad_files(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("I_yy = [")
    with pytest.raises(ModelError, match="TOML"):
        load_model(p)
    p.write_text("I_yy = 0.001\nM0 = 0\nM1 = 1e-4\nM2 = 1e-4\n")
    with pytest.raises(ModelError, match="hover_eRPM"):
        load_model(p)
    with pytest.raises(ModelError, match="unknown model"):
        load_model("sideways")
    assert math.isfinite(load_model("neutral").u_hi)


def test_lumped_model_refuses_implausible_units():
    # a lag in ms (50 for 0.05 s) or bounds in deg/s^2 far beyond any multirotor
    with pytest.raises(ModelError, match="tau = 50.0 is invalid: implausible"):
        LumpedModel(-300.0, 350.0, 50.0)
    with pytest.raises(ModelError, match="u_hi"):
        LumpedModel(-300.0, 3.5e6, 0.05)
    with pytest.raises(ModelError, match="u_lo"):
        LumpedModel(-1e-3, 1.0, 0.05)
