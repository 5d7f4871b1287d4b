"""Coupled pitch and roll (issue 29, item 4c): the authority one axis leaves the other, against
a linear program over the rotor box and against the box's vertices."""

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from reach.coupled import authority_left, differential_limit, roll_differential
from sysid import ModelError
from sysid.axes import SIGNS
from sysid.models import PitchModel

KW = dict(hover_eRPM=[1150.0] * 4, rotor_min_eRPM=200.0, rotor_max_eRPM=2100.0)
PITCH = PitchModel("p", I_yy=9e-4, M0=2e-3, M1=1.0e-4, M2=1.2e-4, **KW)
ROLL = PitchModel("r", I_yy=6e-4, M0=-1e-3, M1=8e-5, M2=7e-5, axis="roll", **KW)


def test_the_differentials_range_over_the_square_of_the_box_vertices():
    lo, hi = 200.0, 2100.0
    corners = np.array(list(itertools.product((lo, hi), repeat=4)))
    pts = np.column_stack([corners @ SIGNS["pitch"], corners @ SIGNS["roll"]])
    hull = pts[ConvexHull(pts).vertices]
    d = differential_limit(PITCH)
    assert sorted(map(tuple, np.round(hull, 9))) == sorted([(d, 0.0), (-d, 0.0), (0.0, d),
                                                            (0.0, -d)])


@pytest.mark.parametrize("frac", [-1.0, -0.6, -0.1, 0.0, 0.3, 0.75, 1.0])
def test_the_pitch_left_equals_a_linear_program_over_the_rotors(frac):
    # maximize and minimize Uq over w in [lo, hi]^4 with Up held, then the linear moment
    d = differential_limit(PITCH)
    up = frac * d
    a_roll = (ROLL.M0 + (ROLL.M1 if up >= 0 else ROLL.M2) * up) / ROLL.inertia
    bounds = [(200.0, 2100.0)] * 4
    uq = [s * linprog(-s * SIGNS["pitch"], A_eq=[SIGNS["roll"]], b_eq=[up], bounds=bounds).fun
          * -1 for s in (1.0, -1.0)]
    expect_hi = (PITCH.M0 + PITCH.M1 * uq[0]) / PITCH.inertia
    expect_lo = (PITCH.M0 + PITCH.M2 * uq[1]) / PITCH.inertia
    lo, hi = authority_left(PITCH, ROLL, a_roll)
    assert float(hi) == pytest.approx(expect_hi, rel=1e-9)
    assert float(lo) == pytest.approx(expect_lo, rel=1e-9)
    assert float(roll_differential(ROLL, a_roll)) == pytest.approx(up, rel=1e-12, abs=1e-9)


def test_full_roll_leaves_only_the_trim_moment_and_beyond_is_nan():
    lo, hi = authority_left(PITCH, ROLL, [ROLL.u_hi, ROLL.u_lo, 1.01 * ROLL.u_hi])
    assert np.allclose(lo[:2], PITCH.M0 / PITCH.inertia)
    assert np.allclose(hi[:2], PITCH.M0 / PITCH.inertia)
    assert np.isnan(lo[2]) and np.isnan(hi[2])


def test_the_pair_must_be_a_pitch_and_a_roll_model_on_one_rotor_box():
    with pytest.raises(ModelError, match="need a pitch and a roll model"):
        authority_left(PITCH, PITCH, 0.0)
    other = PitchModel("r2", I_yy=6e-4, M0=0.0, M1=8e-5, M2=7e-5, axis="roll",
                       hover_eRPM=[1150.0] * 4, rotor_min_eRPM=300.0, rotor_max_eRPM=2100.0)
    with pytest.raises(ModelError, match="share the rotor limits"):
        authority_left(PITCH, other, 0.0)
