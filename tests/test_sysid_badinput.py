"""Bad input to `sfe sysid`: status 2 and one line, nothing written."""

from pathlib import Path

import numpy as np
import pytest

from reach.synthetic_log import SynthConfig, write_synth
from sysid.errors import InputError, LogError
from sysid.logs import read_csv
from sysid.models import load_model
from sysid.preprocess import PrepConfig
from verification.cli import main


@pytest.fixture(scope="module")
def good_csv(tmp_path_factory):
    p = tmp_path_factory.mktemp("bad") / "good.csv"
    write_synth(p, load_model("neutral", "default"), 2, SynthConfig(duration_s=6.0))
    return p


def _retimed(good: Path, tmp: Path, name: str, f) -> Path:
    lines = good.read_text().splitlines()
    head, body = lines[:3], lines[3:]
    out = []
    for i, ln in enumerate(body):
        parts = ln.split(",")
        parts[0] = repr(f(i, float(parts[0])))
        out.append(",".join(parts))
    p = tmp / name
    p.write_text("\n".join(head + out) + "\n")
    return p


def _fails(argv, capsys, needle):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err


def test_cut_inside_last_number(good_csv, tmp_path, capsys):
    text = good_csv.read_text()
    p = tmp_path / "cut.csv"
    p.write_text(text.rstrip("\n")[:-2])           # the last number loses two digits
    with pytest.raises(LogError, match="no line end"):
        read_csv(p)
    _fails(["sysid", "fit", str(p)], capsys, "truncated")


@pytest.mark.parametrize("unit,scale,needle", [("ms", 1e3, "milliseconds"),
                                               ("us", 1e6, "microseconds")])
def test_time_not_in_seconds(unit, scale, needle, good_csv, tmp_path, capsys):
    p = _retimed(good_csv, tmp_path, f"{unit}.csv", lambda i, t: t * scale)
    _fails(["sysid", "fit", str(p)], capsys, needle)


def test_gap_of_1e9_seconds(good_csv, tmp_path, capsys):
    p = _retimed(good_csv, tmp_path, "gap.csv", lambda i, t: t + (1e9 if i > 3000 else 0.0))
    _fails(["sysid", "fit", str(p)], capsys, "spans")


def test_ixx_minus_izz_not_finite(good_csv, capsys):
    for v in ("nan", "inf"):
        _fails(["sysid", "fit", str(good_csv), "--ixx-minus-izz", v], capsys, "not finite")
    with pytest.raises(InputError):
        PrepConfig(I_yy=0.001, ixx_minus_izz=float("nan"))
    with pytest.raises(InputError, match="needs the pitch inertia"):
        PrepConfig(ixx_minus_izz=1e-4)


def test_lag_option_on_a_speed_log_refused(good_csv, capsys):
    _fails(["sysid", "fit", str(good_csv), "--lag", "default"], capsys, "motor-command logs")


def test_work_size_refused_up_front(good_csv, tmp_path, capsys):
    out = tmp_path / "big.csv"
    _fails(["sysid", "synth", "--model", "neutral", "--duration", "1e9", "--out", str(out)],
           capsys, "--max-memory-gb")
    assert not out.exists()
    _fails(["sysid", "fit", str(good_csv), "--rate", "1e12"], capsys, "--max-memory-gb")
    _fails(["sysid", "stepwise", str(good_csv), "--max-order", "100"], capsys, "--max-memory-gb")


def test_fit_set_is_atomic(good_csv, tmp_path, capsys):
    """A report name that exists as a file: status 2, and the model file is not written."""
    model_file = tmp_path / "m.toml"
    rep = tmp_path / "rep"
    rep.write_text("not a directory")
    _fails(["sysid", "fit", str(good_csv), "--inertia", "0.000916", "--model-out",
            str(model_file), "--report", str(rep)], capsys, "not a directory")
    assert not model_file.exists() and rep.read_text() == "not a directory"


def test_per_unit_inertia_is_labelled(good_csv, tmp_path, capsys):
    """Without --inertia the model is per unit inertia and says so; its M/I_yy equals the
    model fitted with the true inertia (the same data, moments scaled by I_yy)."""
    import json

    files = {}
    for tag, extra in (("unit", []), ("given", ["--inertia", "0.000916"])):
        files[tag] = tmp_path / f"{tag}.toml"
        assert main(["sysid", "fit", str(good_csv), "--model-out", str(files[tag]), "--json",
                     *extra]) == 0
        json.loads(capsys.readouterr().out)
    text = files["unit"].read_text()
    assert 'inertia_convention = "per-unit"' in text
    unit, given = load_model(files["unit"]), load_model(files["given"])
    assert unit.I_yy == 1.0 and given.I_yy == 0.000916
    assert unit.u_hi == pytest.approx(given.u_hi, rel=1e-9)
    assert unit.u_lo == pytest.approx(given.u_lo, rel=1e-9)
    assert np.allclose(unit.hover_eRPM, given.hover_eRPM)
