"""FRS sampling and boundaries (reach.frs, reach.geometry) against independent references."""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from ocp.double_integrator import time_from_origin
from reach.frs import estimate, make_signs, sample
from reach.geometry import boundary, metrics
from reach.simulate import constant_input, simulate
from sysid.errors import InputError
from sysid.models import UQ_SIGNS, DoubleIntegrator, LumpedModel, load_model


def pitch_up_end_state(model, T: float) -> tuple[float, float]:
    """Angle [rad] and rate [rad/s] after a constant pitch-up input from hover, by quadrature of
    the moment: rotor i follows w_i(t) = c_i + (h_i - c_i) exp(-t / tau_i), so
    q(T) = int_0^T a dt and theta(T) = int_0^T (T - t) a(t) dt with a = M_y(w(t)) / I_yy."""
    c, h, tau = model.bang_commands(1), model.hover, np.asarray(model.tau_s)

    def uq(t):
        return float(UQ_SIGNS @ (c + (h - c) * np.exp(-t / tau)))

    def accel(t):
        return float(model.moment_of_uq(uq(t))) / model.I_yy

    kinks = [brentq(uq, 0.0, T)] if uq(0.0) * uq(T) < 0 else []    # M_y has a kink at Uq = 0
    opts = {"points": kinks, "epsabs": 1e-13, "epsrel": 1e-13, "limit": 200}
    q = quad(accel, 0.0, T, **opts)[0]
    theta = quad(lambda t: (T - t) * accel(t), 0.0, T, **opts)[0]
    return theta, q


@pytest.mark.parametrize("name,actuator", [("neutral", "default"), ("aft", "updated"),
                                           ("forward", "default")])
def test_exact_scheme_equals_quadrature_at_any_step(name, actuator):
    # "exact" integrates the zero-order-hold model in closed form: a coarse step must give the
    # quadrature's end state to round-off (1e-9 relative); Euler at dt = 10 ms is off by ~10 %
    m = load_model(name, actuator)
    theta, q = pitch_up_end_state(m, 0.1)
    for dt in (0.01, 0.001):
        r = constant_input(m, 1, 0.1, dt, scheme="exact")
        assert r.theta[0] == pytest.approx(theta, rel=1e-9)
        assert r.q[0] == pytest.approx(q, rel=1e-9)
    assert abs(constant_input(m, 1, 0.1, 0.01, scheme="euler").theta[0] / theta - 1) > 0.01


def test_two_switch_sampler_stays_inside_the_closed_form_frs():
    # every end state of an admissible input lies in the FRS {t_F <= T} (closed form, ocp);
    # 1e-9 s allows for round-off in the exact flow and the closed form
    di, T = DoubleIntegrator(), 1.0
    s = sample(di, T, 2000, dt=0.001, scheme="exact", switches=2)
    assert np.all(time_from_origin(s.theta, s.q) <= T + 1e-9)
    signs = make_signs("switch", 2000, 1000, np.random.default_rng(0), switches=2)
    flips = (np.diff(signs.astype(int), axis=0) != 0).sum(axis=0)
    assert set(np.unique(flips)) <= {0, 1, 2} and np.mean(flips == 2) > 0.9
    # the corners (constant inputs) are still sampled, so the extremes are the set's
    _, mt = estimate(s)
    assert mt.theta_max == pytest.approx(0.5 * T**2) and mt.q_min == pytest.approx(-T)


def test_alpha_shape_split_and_points_left_out_are_counted():
    # two unit squares of lattice points 2 apart and one far point: with alpha = 2 (triangles
    # of circumradius < 0.5 kept) each square is kept whole (lattice triangles have
    # circumradius 0.071), every bridge and the far point's triangles are dropped
    g = np.linspace(0.0, 1.0, 11)
    square = np.array([(x, y) for x in g for y in g])
    pts = np.vstack([square, square + [3.0, 0.0], [[10.0, 10.0]]])
    region = boundary(pts, "alpha", 2.0)
    mt = metrics(region, pts)
    assert region.geom_type == "MultiPolygon"
    assert (mt.n_parts, mt.n_outside) == (2, 1)
    assert mt.area_rad2_s == pytest.approx(2.0)
    assert len(mt.warnings) == 2 and "2 polygons" in mt.warnings[0]
    hull = metrics(boundary(pts, "hull"), pts)
    assert (hull.n_parts, hull.n_outside, hull.warnings) == (1, 0, [])


def test_alpha_without_area_is_an_input_error():
    pts = np.random.default_rng(0).uniform(size=(100, 2))
    with pytest.raises(InputError, match="alpha = 1000"):
        boundary(pts, "alpha", 1000.0)


def test_model_types():
    with pytest.raises(TypeError, match="PitchModel or a DoubleIntegrator"):
        sample(LumpedModel(-1.0, 1.0, 0.03), 0.1, 10)
    with pytest.raises(TypeError, match="PitchModel"):
        simulate(DoubleIntegrator(), np.ones((10, 2)), 0.001)
    with pytest.raises(InputError, match="overflows"):
        sample(load_model("neutral"), 1e308, 10)


def test_end_states_on_a_line_have_no_region(capsys):
    from verification.cli import main

    # one step, three trajectories: constant up, constant down, and a switch at step 0 or 1,
    # which is one of the two: two distinct end states, no area
    code = main(["frs", "--model", "neutral", "--T", "0.001", "--n-traj", "3"])
    err = capsys.readouterr().err
    assert code == 2 and "span no area" in err and len(err.strip().splitlines()) == 1
