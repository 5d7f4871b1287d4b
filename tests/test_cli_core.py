import json

import numpy as np
import pytest

from sysid.models import ACTUATOR_SETS, CONFIG_NAMES
from verification.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_models_json(capsys):
    code, out, _ = run(capsys, "models", "--json")
    d = json.loads(out)
    assert code == 0 and [m["name"] for m in d["models"]] == list(CONFIG_NAMES)
    assert all(len(m["tau"]) == 4 and len(m["hover_eRPM"]) == 4 for m in d["models"])


@pytest.mark.parametrize("model", CONFIG_NAMES)
@pytest.mark.parametrize("act", ACTUATOR_SETS)
def test_simulate_all(capsys, model, act):
    for inp in ("up", "down"):
        code, out, _ = run(capsys, "simulate", "--model", model, "--actuator", act, "--input",
                           inp, "--T", "0.1", "--json")
        d = json.loads(out)
        assert code == 0 and set(d) >= {"theta_deg", "q_deg_s", "a_rad_s2", "T_s"}
        assert (d["theta_deg"] > 0) == (inp == "up")


def exit_code(argv) -> int:
    return main(argv)


@pytest.mark.parametrize("extra,needle", [
    (["--model", "sideways", "--T", "0.1"], "unknown model"),
    (["--model", "aft", "--T", "0"], "--T"),
    (["--model", "aft", "--T", "0.1", "--dt", "-0.1"], "--dt"),
    (["--model", "aft", "--T", "nan"], "--T"),
])
def test_simulate_bad_input(capsys, extra, needle):
    code = exit_code(["simulate", "--input", "up", *extra])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_malformed_model_file(capsys, tmp_path):
    p = tmp_path / "m.toml"
    p.write_text('name = "x"\nI_yy = -1\nM0 = 0\nM1 = 1e-4\nM2 = 1e-4\n'
                 "hover_eRPM = [1000, 1000, 1000, 1000]\n")
    code, _, err = run(capsys, "simulate", "--model", str(p), "--input", "up", "--T", "0.1")
    assert code == 2 and "I_yy" in err and len(err.strip().splitlines()) == 1


def test_models_list_the_lag_sets_only(capsys):
    code, out, _ = run(capsys, "models", "--actuator", "updated", "--json")
    d = json.loads(out)
    assert code == 0 and {m["actuator"] for m in d["models"]} == {"updated"}
    assert exit_code(["models", "--actuator", "none"]) == 2      # no tau to list


def test_simulate_exact_scheme_is_the_parabola_without_lag(capsys):
    # constant pitch-up without lag: theta = u_hi T^2 / 2 exactly, at any step (1e-9: round-off)
    from sysid.models import load_model

    m = load_model("forward", "none")
    code, out, _ = run(capsys, "simulate", "--model", "forward", "--actuator", "none", "--input",
                       "up", "--T", "0.1", "--dt", "0.02", "--scheme", "exact", "--json")
    d = json.loads(out)
    assert code == 0 and d["theta_deg"] == pytest.approx(
        float(np.degrees(0.5 * m.u_hi * 0.1**2)), rel=1e-9)
