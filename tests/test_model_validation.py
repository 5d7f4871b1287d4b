"""Model files and model objects: provenance, refused input, tuples, the untrimmed-hover warning,
and type conversion to the lumped model (issues 13 and 14)."""

import warnings

import numpy as np
import pytest

from sysid.errors import ModelError
from sysid.models import (
    DoubleIntegrator,
    LumpedModel,
    PitchModel,
    UntrimmedHoverWarning,
    as_lumped,
    load_model,
)

NEUTRAL = dict(I_yy=0.000916, M0=0.001716, M1=9.8e-05, M2=0.000104,
               hover_eRPM=[1075.1, 1064.81, 1075.1, 1064.81])
TAU = [0.051, 0.08, 0.049, 0.0563]


def _toml(**kw) -> str:
    fields = {**NEUTRAL, **kw}
    return "\n".join(f"{k} = {v!r}".replace("'", '"').replace("True", "true")
                     .replace("False", "false") for k, v in fields.items()) + "\n"


def test_file_keeps_its_own_lags(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(_toml(tau_s=[0.03, 0.03, 0.03, 0.03]))
    m = load_model(p)
    assert m.tau_s == (0.03,) * 4 and m.actuator == "file"
    # an explicit set replaces them, and says so
    assert load_model(p, "updated").actuator == "updated"
    assert load_model(p, "none").tau_s is None


def test_provenance_of_models_built_in_code():
    assert PitchModel("x", **NEUTRAL, tau_s=TAU).actuator == "custom"
    assert PitchModel("x", **NEUTRAL).actuator == "none"
    with pytest.raises(ModelError, match="actuator"):
        PitchModel("x", **NEUTRAL, tau_s=TAU, actuator="none")


def test_sequences_are_tuples_and_models_hash():
    m = PitchModel("x", **NEUTRAL, tau_s=np.array(TAU))
    assert isinstance(m.hover_eRPM, tuple) and isinstance(m.tau_s, tuple)
    assert hash(m) == hash(PitchModel("x", **NEUTRAL, tau_s=tuple(TAU)))


@pytest.mark.parametrize("text, match", [
    (_toml(tau=[0.03] * 4), "unknown key"),                # typo of tau_s
    (_toml(I_yy=True), "boolean"),
    (_toml(I_yy=1e-300), "implausible"),
    (_toml(tau_s=[1e-9] * 4), "implausible"),
    (_toml(M1=1e3), "implausible"),
    (_toml() + "[covariance]\nmatrix = [[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n",
     "not symmetric"),
    (_toml() + "[covariance]\nmatrix = [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n",
     "positive semidefinite"),                             # eigenvalues 3, -1, 1
    (_toml() + "[covariance]\nmatrix = [[1.0, 0.0], [0.0, 1.0]]\n", "3x3"),
])
def test_bad_model_files_are_refused(tmp_path, text, match):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ModelError, match=match):
        load_model(p)


def test_model_file_must_be_regular(tmp_path):
    with pytest.raises(ModelError, match="not a regular file"):
        load_model(tmp_path)                               # a directory
    fifo = tmp_path / "m.toml"
    import os

    os.mkfifo(fifo)
    with pytest.raises(ModelError, match="not a regular file"):
        load_model(fifo)                                   # must not block on open


def test_untrimmed_hover_warns():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        PitchModel("x", **NEUTRAL)            # trimmed: |M_y| = 4.2e-4 N m, 0.1 % of the bang
    # all rotors equal but M0 = 0.0457 N m (aft's bias) -> M_y = M0, 13 % of the bang moment
    with pytest.warns(UntrimmedHoverWarning, match="not an equilibrium"):
        PitchModel("x", **{**NEUTRAL, "M0": 0.045714, "hover_eRPM": [1000.0] * 4})


def test_as_lumped_converts_or_refuses():
    pm = PitchModel("x", **NEUTRAL, tau_s=TAU)
    lm = as_lumped(pm)
    assert isinstance(lm, LumpedModel) and lm.tau == pytest.approx(np.mean(TAU))
    assert isinstance(as_lumped(PitchModel("x", **NEUTRAL)), DoubleIntegrator)
    assert as_lumped(lm) is lm
    with pytest.raises(TypeError, match="PitchModel, LumpedModel or DoubleIntegrator"):
        as_lumped("neutral")
