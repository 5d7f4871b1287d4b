"""Coupled pitch-roll reachable sets (reach.coupled_frs, reach.coupled_brs): the consistency
checks of SPEC §11 and the closed forms of the double integrator."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from shapely.geometry import MultiPoint

from reach.coupled_brs import coupled_min_time
from reach.coupled_frs import (
    box_vertices,
    coupled_trim,
    roll_held_commands,
    sample_coupled,
    sample_pitch_under_roll,
    vertex_commands,
)
from reach.frs import sample
from reach.simulate import simulate
from sysid.axes import SIGNS
from sysid.axis_view import axis_model
from sysid.errors import InputError, ModelError
from sysid.models import PitchModel, load_model

PITCH = load_model("neutral")
ROLL = axis_model(PITCH, "roll")          # a symmetric frame: the same numbers on both axes


@pytest.fixture(scope="module")
def coverage():
    return {n: sample_coupled(PITCH, ROLL, 0.05, n) for n in (500, 2000, 8000)}


def test_roll_input_zero_is_the_single_axis_pitch_set():
    trim = coupled_trim(PITCH, ROLL)
    ref = sample(PITCH, 0.08, 300, seed=4, w0=trim)
    for rhos in ((0.0,), (0.5, 0.0, 1.0)):              # alone and in a batch
        s = sample_pitch_under_roll(PITCH, ROLL, 0.08, rhos, 300, seed=4)[0.0]
        assert np.array_equal(s.theta, ref.theta) and np.array_equal(s.q, ref.q)


def test_trim_holds_both_axes_at_zero_moment():
    w = coupled_trim(PITCH, ROLL)
    assert abs(float(PITCH.moment(w))) < 1e-9 * PITCH.inertia * PITCH.u_hi
    assert abs(float(ROLL.moment(w))) < 1e-9 * ROLL.inertia * ROLL.u_hi
    assert np.mean(w) == pytest.approx(np.mean(PITCH.hover))


def test_roll_demand_keeps_the_rotors_in_the_box_and_on_the_square():
    lo, hi = PITCH.rotor_min_eRPM, PITCH.rotor_max_eRPM
    d = 2 * (hi - lo)
    signs = np.array([[1, -1]], dtype=np.int8)
    for rho in (0.0, 0.3, 1.0):
        cmd = roll_held_commands(signs, rho, lo, hi)
        assert np.all((cmd >= lo) & (cmd <= hi))
        assert np.allclose(np.abs(cmd @ SIGNS["pitch"]), (1 - rho) * d)
        assert np.allclose(cmd @ SIGNS["roll"], rho * d)
    with pytest.raises(InputError):
        roll_held_commands(signs, 1.5, lo, hi)


def test_box_vertices_map_onto_the_square():
    v = box_vertices(200.0, 2100.0)
    uq, up = v @ SIGNS["pitch"], v @ SIGNS["roll"]
    d = 2 * 1900.0
    assert len({tuple(r) for r in v}) == 16
    assert np.all(np.abs(uq) + np.abs(up) <= d + 1e-9)
    corners = {(round(a), round(b)) for a, b in zip(uq, up) if abs(a) + abs(b) == d and
               (a == 0 or b == 0)}
    assert corners == {(d, 0), (-d, 0), (0, d), (0, -d)}


def test_full_roll_demand_leaves_only_the_trim_to_pitch():
    # at rho = 1 the pitch differential is zero: every run makes the same pitch motion
    sets = sample_pitch_under_roll(PITCH, ROLL, 0.05, (0.0, 0.5, 1.0), 50)
    s, half, zero = sets[1.0], sets[0.5], sets[0.0]
    assert np.ptp(s.theta) < 1e-12 and np.ptp(s.q) < 1e-9
    assert np.ptp(half.q) == pytest.approx(0.5 * np.ptp(zero.q), rel=0.02)


def test_symmetric_frame_gives_the_same_pitch_and_roll_sets(coverage):
    # one command history, mirrored (motors 2 and 3 swapped), flies pitch as roll exactly
    cmd = vertex_commands(50, 40, 200.0, 2100.0, np.random.default_rng(1))
    trim = coupled_trim(PITCH, ROLL)
    a = simulate(PITCH, cmd, 0.001, w0=trim)
    b = simulate(ROLL, cmd[..., [0, 2, 1, 3]], 0.001, w0=trim[[0, 2, 1, 3]])
    assert np.allclose(a.theta, b.theta, rtol=1e-12, atol=1e-15)
    s = coverage[8000]
    area_p = MultiPoint(s.pitch_points).convex_hull.area
    area_r = MultiPoint(s.roll_points).convex_hull.area
    assert area_r == pytest.approx(area_p, rel=0.02)


def test_monte_carlo_coverage_of_the_4d_set_converges(coverage):
    vol = {n: ConvexHull(s.points).volume for n, s in coverage.items()}
    assert vol[500] < vol[2000] < vol[8000]
    gap_small, gap_large = 1 - vol[2000] / vol[8000], 1 - vol[500] / vol[8000]
    assert gap_small < 0.1 and gap_small < gap_large / 2


def _symmetric_di(u: float = 200.0) -> tuple[PitchModel, PitchModel]:
    kw = dict(I_yy=1e-3, M0=0.0, M1=u * 1e-3 / 3800.0, M2=u * 1e-3 / 3800.0,
              hover_eRPM=(1150.0,) * 4, rotor_min_eRPM=200.0, rotor_max_eRPM=2100.0)
    p = PitchModel("p", **kw)
    return p, PitchModel("r", axis="roll", **kw)


@pytest.mark.parametrize("ratio", [1.0, 3.0])
def test_rest_to_rest_is_the_summed_double_integrator(ratio):
    # y = theta + phi has |y''| <= u, so 2 sqrt((theta + phi) / u) is a bound, and the split
    # f = theta / (theta + phi) (0.5 and 0.75: on the split grid) flies it
    u = 200.0
    p, r = _symmetric_di(u)
    phi = np.radians([5.0, 20.0, 60.0])
    t = coupled_min_time(p, r, ratio * phi, 0.0, phi, 0.0)
    exact = 2 * np.sqrt((1 + ratio) * phi / u)
    assert np.allclose(t.lower, exact, rtol=1e-9) and np.allclose(t.upper, exact, rtol=1e-9)
    assert np.allclose(t.split, ratio / (1 + ratio))
    assert np.allclose(t.uncoupled, 2 * np.sqrt(ratio * phi / u))


def test_coupled_time_lies_between_the_bounds():
    rng = np.random.default_rng(0)
    th, q, ph, pr = (rng.uniform(-1, 1, 400) * s for s in (1.5, 15.0, 1.5, 15.0))
    for model in (PITCH, load_model("neutral", "none")):
        t = coupled_min_time(model, axis_model(model, "roll"), th, q, ph, pr)
        assert np.all(t.lower <= t.upper * (1 + 1e-9))
        assert np.mean(t.lower > t.uncoupled * (1 + 1e-6)) > 0.2     # the combined bound acts
        assert np.median((t.upper - t.lower) / t.upper) < 0.05
    with pytest.raises(ModelError):
        coupled_min_time(PITCH, PITCH, 0.1, 0.0, 0.1, 0.0)


def test_cli_recover_both_axes(tmp_path, capsys):
    import json

    from sysid.export import with_roll_table
    from verification.cli import main

    p, r = _symmetric_di(200.0)
    path = tmp_path / "sym.toml"
    path.write_text(with_roll_table(p.to_toml(), r))
    argv = ["recover", "--model", str(path), "--actuator", "none", "--axes", "pitch,roll",
            "--theta", "20", "--q", "0",
            "--phi", "20", "--p", "0", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    exact = 2 * np.sqrt(2 * np.radians(20.0) / 200.0)
    assert out["exact"] and out["lower_s"] == pytest.approx(exact, rel=1e-9)
    assert main(argv[:-1] + ["--method", "ocp"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
