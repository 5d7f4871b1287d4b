"""`sfe recover`: one time and one target per state and wraps value, whatever the method;
bad sizes refused up front."""

import json

import numpy as np
import pytest

import ocp
from sysid.models import load_model
from verification.cli import main

CORNER = ["--theta", "47.19", "--q", "1231", "--a", "331.78"]     # neutral's FRS corner


def run(capsys, *argv):
    code = main(["recover", "--model", "neutral", *CORNER, "--json", *argv])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if code == 0 else None), err


@pytest.mark.parametrize("wraps", [None, "0", "1"])
def test_same_time_and_target_through_every_entry_point(capsys, wraps):
    extra = [] if wraps is None else ["--wraps", wraps]
    k = ocp.DEFAULT_WRAPS if wraps is None else int(wraps)
    ref = ocp.min_time(load_model("neutral"), np.radians(47.19), np.radians(1231.0), 331.78,
                       wraps=k)[0]
    _, an, _ = run(capsys, "--method", "analytic", *extra)
    _, oc, _ = run(capsys, "--method", "ocp", *extra)
    for d in (an, oc):
        assert d["wraps"] == k
        assert d["target_theta_deg"] == pytest.approx(np.degrees(ref.target_theta))
        assert d["target_theta_rad"] == pytest.approx(ref.target_theta)
        for key in ("time_s", "switch_times_s", "status", "wall_s"):
            assert key in d
    assert an["time_s"] == pytest.approx(ref.time, rel=1e-12)
    # the OCP on 80 intervals is at most 0.5 % slower than the exact time (science §4)
    assert ref.time <= oc["time_s"] <= 1.005 * ref.time
    assert oc["analytic_time_s"] == pytest.approx(ref.time, rel=1e-12)
    # issue 13's figures: 0.231 s through 360 deg with wraps, 0.375 s to 0 deg without
    assert an["time_s"] == pytest.approx({1: 0.231, 0: 0.375}[k], abs=5e-4)


def test_thesis_states_its_target(capsys):
    code, d, _ = run(capsys, "--method", "thesis")
    assert code == 0 and d["target"] == "safe box"
    assert d["target_theta_deg"] in (0.0, 360.0)
    code, _, err = run(capsys, "--method", "thesis", "--wraps", "1")
    assert code == 2 and "--wraps" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("argv,needle", [
    (["--method", "ocp", "--intervals", "1000000"], "--max-memory-gb"),
    (["--method", "thesis", "--dt", "1e-9"], "--max-steps"),
    (["--method", "analytic", "--wraps", "-1"], "--wraps"),
])
def test_oversized_or_bad_work_is_refused(capsys, argv, needle):
    code, _, err = run(capsys, *argv)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
