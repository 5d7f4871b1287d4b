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


_COV = "[[2.8e-08, -5.0e-11, 4.6e-11], [-5.0e-11, 2.0e-13, -8.1e-14], [4.6e-11, -8.1e-14, 1.7e-13]]"
BAD_FILES = {
    "string I_yy": (_toml(I_yy="0.0011"), "I_yy = '0.0011' is invalid: must be a number"),
    "number name": (_toml(name=3), "name = 3 is invalid: must be a string"),
    "list name": (_toml(name=["a"]), "name = \\['a'\\] is invalid"),
    "string x_c": (_toml(x_c_cm="1"), "x_c_cm = '1' is invalid"),
    "unknown convention": (_toml(inertia_convention="si"), "inertia_convention = 'si'"),
    "string covariance": (_toml() + "[covariance]\nmatrix = " + _COV.replace("2.8e-08", '"2.8e-08"')
                          + "\n", "covariance matrix is invalid: needs a 3x3 matrix of numbers"),
    "covariance extra key": (_toml() + "[covariance]\nmatrix = " + _COV + "\nunits = 1\n",
                             "only matrix"),
    "covariance top-level": (_toml(matrix=[[1.0]]), "unknown key"),
    "string variance": (_toml() + "[variance]\nM0 = \"big\"\n", "variance"),
    "deeply nested": ("a = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply|TOML"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_model_file_fields_are_refused_by_the_cli(tmp_path, capsys, case):
    from verification.cli import main

    text, needle = BAD_FILES[case]
    p = tmp_path / "m.toml"
    p.write_text(text)
    assert main(["frs", "--model", str(p), "--T", "0.02", "--n-traj", "10"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    import re

    assert re.search(needle, err), err


@pytest.mark.parametrize("data", [b"\x00\xff\xfe binary \x89PNG", "I_yy = 1".encode("utf-16")])
def test_a_binary_or_utf16_model_file_is_refused(tmp_path, capsys, data):
    from verification.cli import main

    p = tmp_path / "m.toml"
    p.write_bytes(data)
    assert main(["frs", "--model", str(p), "--T", "0.02", "--n-traj", "10"]) == 2
    err = capsys.readouterr().err
    assert "not UTF-8 text" in err and len(err.strip().splitlines()) == 1, err


def test_a_huge_covariance_loads_and_its_draws_are_refused(tmp_path, capsys):
    """1e308 entries: a valid (if absurd) covariance. Plain commands do not use it; drawing
    from it is refused as too wide (status 2), no LinAlgError anywhere."""
    from verification.cli import main

    p = tmp_path / "m.toml"
    p.write_text(_toml() + "[covariance]\nmatrix = [[1e308, 0, 0], [0, 1e308, 0], "
                 "[0, 0, 1e308]]\n")
    assert main(["frs", "--model", str(p), "--T", "0.02", "--n-traj", "10"]) == 0
    capsys.readouterr()
    assert main(["frs", "--model", str(p), "--T", "0.02", "--n-traj", "10",
                 "--uncertain", "20"]) == 2
    err = capsys.readouterr().err
    assert "too wide" in err and len(err.strip().splitlines()) == 1, err
