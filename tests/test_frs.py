import numpy as np
import pytest
from shapely.geometry import box

from ocp.double_integrator import time_from_origin
from reach.frs import estimate, sample, switch_signs, thesis_signs
from reach.geometry import (
    area_error_pct,
    boundary,
    hausdorff,
    hausdorff_normalized,
    metrics,
    underestimate_pct,
)
from reach.simulate import constant_input
from sysid.models import CONFIG_NAMES, DoubleIntegrator, load_model

# science §1.4, thesis Table XII (without actuator dynamics), T = 0.1 s, area [rad*rad/s]
AREA_XII = {"aft": 68.11, "half-aft": 107.32, "neutral": 116.52, "half-forward": 95.59,
            "forward": 42.90}


@pytest.mark.parametrize("name", CONFIG_NAMES)
@pytest.mark.parametrize("actuator", ["none", "default"])
def test_extremes_equal_constant_input_corners(name, actuator):
    m = load_model(name, actuator)
    up, down = constant_input(m, 1, 0.1), constant_input(m, -1, 0.1)
    corners = np.array([down.theta[0], up.theta[0], down.q[0], up.q[0]])
    for smp, kw in (("switch", {}), ("thesis", {"p_c": 0.5, "n_switch": 100})):
        _, mt = estimate(sample(m, 0.1, 1000, sampler=smp, **kw))
        got = np.array([mt.theta_min, mt.theta_max, mt.q_min, mt.q_max])
        # both samplers draw the constant inputs (switch: columns 0 and 1; thesis: a
        # trajectory never flips with probability p_c), and those end at the extremes
        np.testing.assert_allclose(got, corners, rtol=1e-12)


@pytest.mark.parametrize("name", CONFIG_NAMES)
def test_no_lag_area_matches_thesis_table(name):
    _, mt = estimate(sample(load_model(name, "none"), 0.1, 1000))
    # the thesis' areas come from its own random sample and hull; ours resolves the boundary
    # with one-switch inputs. Same set, different samples: 1 % (Euler's shear keeps areas)
    assert mt.area_rad2_s == pytest.approx(AREA_XII[name], rel=0.01)
    assert mt.area_deg2_s == pytest.approx(mt.area_rad2_s * (180 / np.pi) ** 2)


@pytest.mark.parametrize("name", ["aft", "neutral", "forward"])
def test_switch_sampler_area_converges(name):
    m = load_model(name, "default")
    a1 = estimate(sample(m, 0.1, 1000))[1].area_rad2_s
    a2 = estimate(sample(m, 0.1, 2000, seed=1))[1].area_rad2_s
    # stratified switch times resolve the boundary to a spacing ~ 1/n; the hull's chords then
    # miss a relative area of order (1/n)^2 x curvature: well below 0.2 % at n = 1000
    assert abs(a2 / a1 - 1) < 0.002


@pytest.mark.parametrize("T", [1.0, 1.5, 2.0, 2.5])
def test_switch_sampler_matches_double_integrator_closed_form(T):
    # reference written independently of the sampler: membership test t_F <= T on a fine grid
    di = DoubleIntegrator(-1.0, 1.0)
    region, _ = estimate(sample(di, T, 1000, dt=0.001, scheme="exact"))
    x1, x2 = np.meshgrid(np.linspace(-T**2, T**2, 1601), np.linspace(-T, T, 1601))
    inside = time_from_origin(x1, x2) <= T
    cell = (2 * T**2 / 1600) * (2 * T / 1600)
    import shapely

    in_est = shapely.contains_xy(region, x1, x2)
    err_pct = np.sum(inside != in_est) * cell / (np.sum(inside) * cell) * 100
    assert err_pct <= 0.5


def test_thesis_sampler_euler_error_is_first_order():
    # science §6 reports the thesis' Euler error against the exact set. Isolated from sampling
    # (the exact flow on the same sign sequences, same seed), semi-implicit Euler moves every
    # end state by O(dt) (x1 gains dt T u / 2 under a constant input), so the hulls' symmetric
    # difference shrinks 10x for a 10x finer step; 5..20 separates first order from 0.5 or 2
    di = DoubleIntegrator()
    errs = []
    for dt in (0.01, 0.001):
        euler = estimate(sample(di, 1.0, 500, sampler="thesis", dt=dt, scheme="euler"))[0]
        exact_s = sample(di, 1.0, 500, sampler="thesis", dt=dt, scheme="exact")
        errs.append(area_error_pct(euler, estimate(exact_s)[0]))
        # exact end states of admissible inputs lie in the closed-form FRS (round-off 1e-9)
        assert np.all(time_from_origin(exact_s.theta, exact_s.q) <= 1.0 + 1e-9)
    assert 5 < errs[0] / errs[1] < 20


def test_thesis_sampler_statistics():
    rng = np.random.default_rng(0)
    s = thesis_signs(20000, 100, p_c=0.3, n_switch=50, rng=rng)
    assert set(np.unique(s)) == {-1.0, 1.0}
    changes = np.abs(np.diff(s, axis=0)) > 0
    assert not changes[0::2].any()                    # flips only at every 2nd step
    n_occ = 50
    never = np.mean(~changes.any(axis=0))
    # p_c = (1 - p_s)^N with N occasions; the first occasion only picks the sign
    p_s = 1 - 0.3 ** (1 / n_occ)
    assert never == pytest.approx((1 - p_s) ** (n_occ - 1), abs=0.015)
    assert np.mean(s[0]) == pytest.approx(0.0, abs=0.03)


def test_switch_signs_structure():
    s = switch_signs(101, 50, np.random.default_rng(0))
    assert np.all(s[:, 0] == 1) and np.all(s[:, 1] == -1)
    assert np.all((np.abs(np.diff(s, axis=0)) > 0).sum(axis=0) <= 1)
    s2 = switch_signs(101, 50, np.random.default_rng(0), switches=2)
    assert np.all((np.abs(np.diff(s2, axis=0)) > 0).sum(axis=0) <= 2)


def test_deterministic_seed():
    m = load_model("aft")
    a, b = sample(m, 0.1, 300, seed=4), sample(m, 0.1, 300, seed=4)
    np.testing.assert_array_equal(a.theta, b.theta)


def test_metrics_on_offset_squares():
    a, b = box(0, 0, 2, 2), box(1, 0, 3, 2)
    assert area_error_pct(a, b) == pytest.approx(100.0)      # sym diff 4 over area 4
    assert underestimate_pct(a, b) == pytest.approx(50.0)
    assert hausdorff(a, b) == pytest.approx(1.0)
    assert hausdorff_normalized(a, b) == pytest.approx(0.25)
    mt = metrics(b)
    assert mt.centroid == (2.0, 1.0) and mt.theta_min == 1 and mt.q_max == 2


def test_alpha_and_bad_input():
    pts = np.random.default_rng(0).uniform(size=(200, 2))
    assert boundary(pts, "alpha", 0.0).area == pytest.approx(boundary(pts, "hull").area)
    with pytest.raises(ValueError, match="alpha"):
        boundary(pts, "alpha", -1.0)
    with pytest.raises(ValueError, match="n_traj"):
        sample(load_model("aft"), 0.1, 2)
    with pytest.raises(ValueError, match="p_c"):
        sample(load_model("aft"), 0.1, 100, sampler="thesis", p_c=0.0)
    with pytest.raises(ValueError, match="n_switch"):
        sample(load_model("aft"), 0.1, 100, sampler="thesis", n_switch=120)
    with pytest.raises(ValueError, match="sampler"):
        sample(load_model("aft"), 0.1, 100, sampler="sobol")
