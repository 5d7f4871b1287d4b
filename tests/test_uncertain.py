"""Probabilistic envelopes (reach.uncertain, reach.probabilistic, sfe frs/brs --uncertain).

References are independent of the code under test: numpy's sample covariance and the Wishart
variance for the draws; the nominal sampler ``reach.frs.sample`` flown per draw; shapely's
convex hull and point-in-polygon tests; the order-statistic law of a quantile for coverage; the
textbook minimum-time law of the symmetric double integrator for return times.
"""

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import shapely
from scipy.stats import norm

from reach.frs import sample
from reach.grid_brs import exact_map
from reach.probabilistic import (
    LEVEL_COLUMNS,
    LEVELS,
    ProbabilityMap,
    brs_probability,
    frs_grid,
    frs_hulls,
    probability_at,
    return_time_draws,
    sample_uncertain,
    sfe_probability,
    time_quantiles,
)
from reach.uncertain import draw_parameters
from sysid.errors import InputError, ModelError
from sysid.models import PitchModel, load_model
from verification.cli import main

NEUTRAL = load_model("neutral")               # the thesis' covariance, default lags
ZERO = np.zeros((3, 3))
#: synthetic model of the coverage tests: no lag, M0 = 0, M1 = M2 = M: the symmetric double
#: integrator with gain u = M Uq_max / I, so a draw with M1 = M2 = g M has every end state
#: (and set) exactly g times the nominal one
M, REL_SD = 1e-4, 0.2
SYNTH = PitchModel("synthetic", I_yy=0.001, M0=0.0, M1=M, M2=M, hover_eRPM=[1000.0] * 4,
                   covariance=((0, 0, 0), (0, (REL_SD * M) ** 2, (REL_SD * M) ** 2),
                               (0, (REL_SD * M) ** 2, (REL_SD * M) ** 2)))


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# --- draws ---------------------------------------------------------------------------------
def test_draws_follow_the_covariance():
    n = 20000
    d = draw_parameters(NEUTRAL, n, seed=3)
    cov = np.array(NEUTRAL.covariance)
    sd = np.sqrt(np.diag(cov))
    # sample mean: sd sigma / sqrt(n); sample covariance of normals: var (S_ij^2 + S_ii S_jj)/(n-1)
    assert np.all(np.abs(d.coeffs.mean(axis=0) - [NEUTRAL.M0, NEUTRAL.M1, NEUTRAL.M2])
                  < 4 * sd / math.sqrt(n))
    se = np.sqrt((cov**2 + np.outer(np.diag(cov), np.diag(cov))) / (n - 1))
    assert np.all(np.abs(np.cov(d.coeffs.T) - cov) < 4 * se)
    assert d.n_rejected == 0
    assert np.array_equal(draw_parameters(NEUTRAL, 50, seed=3).coeffs, d.coeffs[:50])


def test_non_physical_draws_are_rejected_and_counted():
    # sd of M1 = M1 / 1.5: P(M1 <= 0) = Phi(-1.5) = 6.68 % of the draws
    m1 = NEUTRAL.M1
    cov = np.diag([0.0, (m1 / 1.5) ** 2, 0.0])
    d = draw_parameters(NEUTRAL, 5000, seed=1, covariance=cov)
    assert d.n == 5000 and np.all(d.coeffs[:, 1] > 0)
    drawn = d.n + d.n_rejected
    p = norm.cdf(-1.5)
    # binomial: the rejected share of the drawn within 4 sd
    assert abs(d.n_rejected / drawn - p) < 4 * math.sqrt(p * (1 - p) / drawn)
    assert d.rejected_by["M1<=0"] == d.n_rejected        # M0, M2 fixed: only M1 breaks
    assert d.summary()["n_rejected"] == d.n_rejected


def test_lag_draws_have_the_stated_relative_sd():
    d = draw_parameters(NEUTRAL, 4000, seed=2, tau_rel_sd=0.1)
    rel = d.tau / np.array(NEUTRAL.tau_s) - 1
    # sample sd of normals: relative standard error 1 / sqrt(2 (n - 1))
    assert np.all(np.abs(rel.std(axis=0, ddof=1) / 0.1 - 1) < 4 / math.sqrt(2 * 3999))
    assert np.all(np.abs(rel.mean(axis=0)) < 4 * 0.1 / math.sqrt(4000))


@pytest.mark.parametrize("kw,err,needle", [
    (dict(n=0), InputError, "n = 0"),
    (dict(n=5, tau_rel_sd=-1.0), InputError, "tau_rel_sd"),
    (dict(n=5, covariance=[[1, 0], [0, 1]]), ModelError, "3x3"),
    (dict(n=5, covariance=-np.eye(3) * 1e-12), ModelError, "positive semidefinite"),
    (dict(n=5, covariance=np.diag([0.0, 1e4, 0.0])), InputError, "too wide"),   # sd 100 N m/eRPM
])
def test_bad_draw_arguments(kw, err, needle):
    with pytest.raises(err, match=needle):
        draw_parameters(NEUTRAL, **kw)


def test_a_model_without_covariance_or_lags_is_refused():
    with pytest.raises(ModelError, match="no covariance"):
        draw_parameters(replace(NEUTRAL, covariance=None), 5)
    with pytest.raises(InputError, match="no rotor lags"):
        draw_parameters(load_model("neutral", "none"), 5, tau_rel_sd=0.1)


# --- FRS of the draws ----------------------------------------------------------------------
@pytest.mark.parametrize("scheme", ["euler", "exact"])
def test_every_draw_is_the_nominal_sampler_flown_with_its_parameters(scheme):
    # independent path: reach.frs.sample on each draw as a PitchModel (no per-trajectory
    # coefficients, no linear superposition)
    d = draw_parameters(NEUTRAL, 4, seed=5, covariance=np.array(NEUTRAL.covariance) * 100)
    u = sample_uncertain(d, 0.05, 60, scheme=scheme, seed=2)
    for i in range(d.n):
        s = sample(d.pitch_model(i), 0.05, 60, scheme=scheme, seed=2)
        # the superposition of three unit runs differs from one run by round-off only
        np.testing.assert_allclose(u.theta[i], s.theta, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(u.q[i], s.q, rtol=1e-12, atol=1e-11)
        np.testing.assert_allclose(u.a[i], s.a, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("scheme", ["euler", "exact"])
def test_drawn_lags_are_flown_per_draw(scheme):
    d = draw_parameters(NEUTRAL, 3, seed=6, tau_rel_sd=0.3)
    u = sample_uncertain(d, 0.05, 40, scheme=scheme, seed=1)
    for i in range(d.n):
        s = sample(d.pitch_model(i), 0.05, 40, scheme=scheme, seed=1)
        np.testing.assert_array_equal(u.theta[i], s.theta)      # the same arithmetic
        np.testing.assert_array_equal(u.q[i], s.q)


@pytest.mark.parametrize("actuator", ["default", "none"])
@pytest.mark.parametrize("scheme", ["euler", "exact"])
def test_per_trajectory_parameters_equal_to_the_models_change_nothing(actuator, scheme):
    from reach.frs import make_signs
    from reach.simulate import simulate

    m = load_model("neutral", actuator)
    signs = make_signs("switch", 50, 60, np.random.default_rng(0))
    plain = simulate(m, signs, 0.001, scheme=scheme, history=True)
    per = simulate(m, signs, 0.001, scheme=scheme, history=True,
                   coeffs=np.tile([m.M0, m.M1, m.M2], (50, 1)),
                   tau=None if m.tau_s is None else np.tile(m.tau_s, (50, 1)))
    for a, b in zip((plain.theta, plain.q, plain.w, plain.moment),
                    (per.theta, per.q, per.w, per.moment)):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(InputError, match="coeffs has shape"):
        simulate(m, signs, 0.001, coeffs=np.ones((50, 2)))
    with pytest.raises(InputError, match="rows for 50 trajectories"):
        simulate(m, signs, 0.001, coeffs=np.ones((49, 3)))


def test_hulls_and_containment_agree_with_shapely():
    d = draw_parameters(NEUTRAL, 30, seed=4, covariance=np.array(NEUTRAL.covariance) * 400,
                        tau_rel_sd=0.2)
    u = sample_uncertain(d, 0.1, 300)
    hulls = frs_hulls(u)
    ref = shapely.convex_hull(shapely.multipoints(np.stack([u.theta, u.q], -1)))
    assert np.all(shapely.area(shapely.symmetric_difference(hulls.polygons(), ref))
                  <= 1e-12 * shapely.area(ref))
    x1, x2 = frs_grid(u, 61)
    X1, X2 = np.meshgrid(x1, x2, indexing="ij")
    shapely.prepare(ref)
    inside = shapely.contains_xy(ref[:, None, None], X1, X2)
    # shapely counts a node on the boundary as outside, the hulls as inside: only nodes within
    # round-off of a boundary may differ
    near = shapely.dwithin(shapely.boundary(ref)[:, None, None], shapely.points(X1, X2), 1e-9)
    member = hulls.contains_grid(x1, x2)
    assert np.array_equal(member[~near], inside[~near])
    assert member.any() and not member.all()


def test_zero_covariance_gives_the_nominal_set():
    d = draw_parameters(NEUTRAL, 5, covariance=ZERO)
    assert np.all(d.coeffs == [NEUTRAL.M0, NEUTRAL.M1, NEUTRAL.M2])
    u = sample_uncertain(d, 0.1, 500)
    s = sample(NEUTRAL, 0.1, 500)
    # superposition of unit runs: equal to the nominal sample up to round-off
    np.testing.assert_allclose(u.theta, np.broadcast_to(s.theta, u.theta.shape), atol=1e-13)
    np.testing.assert_allclose(u.q, np.broadcast_to(s.q, u.q.shape), atol=1e-11)
    x1, x2 = frs_grid(u, 81)
    p = frs_hulls(u).contains_grid(x1, x2).mean(axis=0)
    hull = shapely.convex_hull(shapely.multipoints(s.points))
    X1, X2 = np.meshgrid(x1, x2, indexing="ij")
    near = shapely.dwithin(hull.boundary, shapely.points(X1, X2), 1e-9)
    assert np.array_equal(p[~near], shapely.contains_xy(hull, X1, X2)[~near].astype(float))
    from reach.geometry import hausdorff
    grid_region = ProbabilityMap(x1, x2, p, d.n, "FRS").region(0.5)
    # every node is 0 or 1: the interpolated 50 % contour runs within a cell of the boundary
    assert hausdorff(grid_region, hull) <= math.hypot(x1[1] - x1[0], x2[1] - x2[0])
    # the level regions from the hulls are the nominal hull itself, up to the chords between
    # the columns: within (steepest edge slope) x (column spacing) of it
    ring = np.asarray(hull.exterior.coords)
    d_th, d_q = np.diff(ring[:, 0]), np.diff(ring[:, 1])
    slope = np.max(np.abs(d_q[d_th != 0] / d_th[d_th != 0]))
    step = (ring[:, 0].max() - ring[:, 0].min()) / (LEVEL_COLUMNS - 1)
    for level in LEVELS:
        region, n_superset = frs_hulls(u).level_region(level)
        assert n_superset == 0 and hausdorff(region, hull) <= slope * step


def test_median_contour_lies_near_the_nominal_set():
    """With the thesis' covariance the 50 % region is within D of the nominal hull, with
    D = c + 3 * 1.2533 * sigma / sqrt(N) in (rad, rad/s):

    * c, the chords between the region's columns: (steepest hull edge) x (column spacing);
    * the median's sampling error, at 3 sd, 1.2533 sigma / sqrt(N) for N draws: every end
      state is linear in (M0, M1, M2), its rate made of a pitch-up part M1 S1 and a pitch-down
      part M2 S2, each at most the corners' |q|, so a boundary point moves with an sd sigma of
      at most 0.46 % (the larger relative sd of M1, M2) of |q_min| + |q_max|.

    The second-order shift of a hull of linear images is below 1e-4 of the set here (relative
    parameter sd 0.5 %) and not counted.
    """
    n = 200
    d = draw_parameters(NEUTRAL, n)
    hulls = frs_hulls(sample_uncertain(d, 0.1, 1000))
    nominal = shapely.convex_hull(shapely.multipoints(sample(NEUTRAL, 0.1, 1000).points))
    cov = np.array(NEUTRAL.covariance)
    rel = max(math.sqrt(cov[1, 1]) / NEUTRAL.M1, math.sqrt(cov[2, 2]) / NEUTRAL.M2)
    x0, y0, x1, y1 = nominal.bounds
    sigma = rel * (abs(y0) + abs(y1))
    ring = np.asarray(nominal.exterior.coords)
    d_th, d_q = np.diff(ring[:, 0]), np.diff(ring[:, 1])
    chord = np.max(np.abs(d_q[d_th != 0] / d_th[d_th != 0])) * (x1 - x0) / (LEVEL_COLUMNS - 1)
    bound = chord + 3 * 1.2533 * sigma / math.sqrt(n)
    from reach.geometry import hausdorff
    r5, r50, r95 = (hulls.level_region(v)[0] for v in LEVELS)
    assert hausdorff(r50, nominal) <= bound, (hausdorff(r50, nominal), bound)
    # the regions are nested: 95 % inside 50 % inside 5 %
    assert r95.difference(r50).area < 1e-9 and r50.difference(r5).area < 1e-9


def _true_sets(n_true: int, rng) -> np.ndarray:
    """True gains g ~ Normal(1, REL_SD), drawn here (not by the code under test)."""
    g = 1 + REL_SD * rng.standard_normal(4 * n_true)
    return g[g > 0][:n_true]


def test_true_sets_lie_inside_the_contours_as_often_as_the_levels_say():
    """Coverage on the synthetic model, whose sets are nested (draw g is g times the nominal
    set): a true set (gain g drawn independently) lies inside the region of level p -- every
    point of it held by at least a fraction p of the N draws' sets -- exactly when at least pN
    draws have a gain >= g, which happens with probability 1 - p. Checked on the map at points
    of the true sets' boundaries and on the level regions themselves.

    Binomial bound: over M true sets the fraction has variance p(1-p)/M, and the N draws'
    empirical quantile adds p(1-p)/N; we allow 3 sd of the sum plus 1/N (the discrete levels).
    """
    n_draws, n_true, n_traj, T = 1000, 2000, 100, 0.05
    d = draw_parameters(SYNTH, n_draws, seed=11)
    u = sample_uncertain(d, T, n_traj, seed=4)
    hulls = frs_hulls(u)
    nominal = sample(SYNTH, T, n_traj, seed=4)
    # the scaling the argument rests on, checked on the nominal sampler
    for g in (0.7, 1.3):
        s = sample(replace(SYNTH, M1=g * M, M2=g * M), T, n_traj, seed=4)
        np.testing.assert_allclose(s.points, g * nominal.points, rtol=1e-12, atol=1e-12)
    hull = shapely.convex_hull(shapely.multipoints(nominal.points))
    ring = np.asarray(hull.exterior.coords)[:-1]
    ring = ring[:: max(1, len(ring) // 16)]                     # points along its boundary
    g = _true_sets(n_true, np.random.default_rng(12345))
    pts = g[:, None, None] * ring[None]                          # (M, 16, 2)
    p_at = probability_at(hulls, pts[..., 0], pts[..., 1]).min(axis=1)
    true_sets = shapely.polygons(g[:, None, None] * np.asarray(hull.exterior.coords)[None])
    for p in LEVELS:
        tol = 3 * math.sqrt(p * (1 - p) * (1 / n_true + 1 / n_draws)) + 1 / n_draws
        inside = np.mean(p_at >= p)                    # the map evaluated at the true sets
        assert abs(inside - (1 - p)) <= tol, (p, inside, tol)
        region, _ = hulls.level_region(p)              # the region of level p itself
        shapely.prepare(region)
        inside = np.mean(shapely.covers(region, true_sets))
        assert abs(inside - (1 - p)) <= tol, (p, inside, tol)


# --- return times and the SFE --------------------------------------------------------------
def _di_time(x1, x2, U):
    """Textbook minimum time to the origin of x'' = u, |u| <= U."""
    s = x1 + x2 * np.abs(x2) / (2 * U)
    above = (x2 + 2 * np.sqrt(np.maximum(0.5 * x2**2 + U * x1, 0))) / U
    below = (-x2 + 2 * np.sqrt(np.maximum(0.5 * x2**2 - U * x1, 0))) / U
    return np.where(s > 0, above, below)


def test_return_time_quantiles_against_the_double_integrator_law():
    """Draw i of the synthetic model is the symmetric double integrator with U_i = g_i U, so
    t_i(x) = t(x / g_i; U); the time decreases with g, so the p quantile over the draws is the
    time of the draw whose gain is the (N - ceil(p N) + 1)-th smallest."""
    n = 40
    d = draw_parameters(SYNTH, n, seed=8)
    x1, x2 = np.linspace(-0.8, 0.8, 9), np.linspace(-20.0, 20.0, 7)
    times = return_time_draws(d, x1, x2, wraps=0)
    quant = time_quantiles(times)
    U = M * SYNTH.uq_max / SYNTH.I_yy
    gains = np.sort(d.coeffs[:, 1] / M)
    X1, X2 = np.meshgrid(x1, x2, indexing="ij")
    for k, p in enumerate(LEVELS):
        g = gains[n - math.ceil(p * n)]
        # exact_map's event-based check allows 1e-6 relative residual
        np.testing.assert_allclose(quant[k], _di_time(X1 / g, X2 / g, U), rtol=1e-6, atol=1e-9)
    b = brs_probability(times, x1, x2, 0.2)
    ref = np.mean(_di_time(X1[None] / gains[:, None, None], X2[None] / gains[:, None, None], U)
                  <= 0.2, axis=0)
    assert np.array_equal(b.p, ref)


def test_sfe_of_zero_covariance_is_the_nominal_intersection_and_obeys_frechet_bounds():
    lag = load_model("neutral")
    d = draw_parameters(lag, 3, covariance=ZERO)
    u = sample_uncertain(d, 0.1, 200)
    x1, x2 = frs_grid(u, 21)
    member = frs_hulls(u).contains_grid(x1, x2)
    times = return_time_draws(d, x1, x2)
    sfe = sfe_probability(member, times, x1, x2, 0.2, 0.1)
    X1, X2 = np.meshgrid(x1, x2, indexing="ij")
    hull = shapely.convex_hull(shapely.multipoints(sample(lag, 0.1, 200).points))
    ref = shapely.contains_xy(hull, X1, X2) & exact_map(lag, x1, x2).brs(0.2)
    assert np.array_equal(sfe.p, ref.astype(float)) and ref.any()
    # with spread: P(A and B) between max(0, P(A) + P(B) - 1) and min(P(A), P(B))
    d = draw_parameters(lag, 12, covariance=np.array(lag.covariance) * 1e4, seed=2)
    u = sample_uncertain(d, 0.1, 200)
    member = frs_hulls(u).contains_grid(x1, x2)
    times = return_time_draws(d, x1, x2)
    pa, pb = member.mean(axis=0), brs_probability(times, x1, x2, 0.2).p
    ps = sfe_probability(member, times, x1, x2, 0.2, 0.1).p
    assert np.all(ps <= np.minimum(pa, pb)) and np.all(ps >= np.maximum(0, pa + pb - 1) - 1e-12)
    assert np.any((ps > 0) & (ps < 1))


# --- the commands --------------------------------------------------------------------------
def test_sfe_frs_uncertain_json_and_out(tmp_path, capsys):
    code, out, _ = run(["frs", "--model", "neutral", "--uncertain", 20, "--n-traj", 100,
                        "--grid", 41, "--json", "--out", tmp_path / "o"], capsys)
    assert code == 0
    res = json.loads(out)
    assert res["draws"]["n_draws"] == 20 and res["draws"]["n_rejected"] == 0
    assert [lv["level"] for lv in res["levels"]] == list(LEVELS)
    areas = [lv["area_rad2_s"] for lv in res["levels"]]
    assert areas[0] >= areas[1] >= areas[2] > 0
    files = {p.name for p in (tmp_path / "o").iterdir()}
    assert {"frs_uncertain.png", "frs_uncertain_neutral_default.npz",
            "frs_uncertain_neutral_default_contours.csv", "sfe-manifest.json"} <= files
    z = np.load(tmp_path / "o" / "frs_uncertain_neutral_default.npz")
    assert z["p_frs"].shape == (41, 41) and z["coeffs"].shape == (20, 3)


def test_sfe_brs_uncertain_json(capsys):
    code, out, _ = run(["brs", "--model", "neutral", "--uncertain", 4, "--n-traj", 60,
                        "--grid", 15, "--json"], capsys)
    assert code == 0
    res = json.loads(out)
    assert set(res["return_time_quantiles_s"]) == {"5", "50", "95"}
    assert len(res["sfe"]) == 3 and res["T_back_s"] == 0.2


COV_FILE = """name = "mine"
I_yy = 0.000916
M0 = 0.001716
M1 = 9.8e-05
M2 = 0.000104
hover_eRPM = [1075.1, 1064.81, 1075.1, 1064.81]
tau_s = [0.05, 0.08, 0.049, 0.056]
"""


@pytest.mark.parametrize("cov,needle", [
    ("[[1e-8, 1e-8, 0], [1e-8, 1e-8, 0], [0, 0, -1e-8]]", "not positive semidefinite"),
    ("[[1e-8, 2e-9, 0], [0, 1e-13, 0], [0, 0, 1e-13]]", "not symmetric"),
    ("[[1e-8, 0], [0, 1e-13]]", "3x3"),
])
def test_a_bad_covariance_is_status_2_naming_the_file(tmp_path, capsys, cov, needle):
    f = tmp_path / "mine.toml"
    f.write_text(COV_FILE + f"\n[covariance]\nmatrix = {cov}\n")
    code, _, err = run(["frs", "--model", f, "--uncertain", 5], capsys)
    line = one_line(err)
    assert code == 2 and needle in line and str(f) in line


@pytest.mark.parametrize("argv,needle", [
    (["frs", "--model", "MODEL", "--uncertain", 5], "no covariance"),
    (["frs", "--model", "neutral", "--uncertain", 0], "must be >= 1"),
    (["frs", "--model", "neutral", "--uncertain", "many"], "not an integer"),
    (["frs", "--model", "neutral", "--uncertain", 10**9], "--max-"),
    (["frs", "--model", "neutral", "--uncertain", 5, "--realizations", 2], "--realizations 1"),
    (["frs", "--model", "neutral", "--uncertain", 5, "--boundary", "alpha"], "convex hull"),
    (["frs", "--model", "neutral", "--actuator", "none", "--uncertain", 5,
      "--tau-rel-sd", 0.1], "no rotor lags"),
    (["brs", "--model", "neutral", "--uncertain", 5, "--law", "thesis"], "--law optimal"),
    (["brs", "--model", "neutral", "--uncertain", 10**6], "--max-"),
])
def test_bad_uncertain_input_is_status_2_one_line(tmp_path, capsys, argv, needle):
    f = tmp_path / "plain.toml"
    f.write_text(COV_FILE)
    code, out, err = run([f if a == "MODEL" else a for a in argv], capsys)
    assert code == 2 and needle in one_line(err) and out == ""


def test_study_part_reports_what_it_computed(monkeypatch):
    import verification.study_uncertain as vu
    from verification.study import StudyConfig

    for name, value in (("STUDY_DRAWS", 40), ("STUDY_NODES", 41), ("STUDY_RETURN_DRAWS", 8),
                        ("STUDY_RETURN_NODES", 15)):                 # smaller, same code
        monkeypatch.setattr(vu, name, value)
    part = vu.part_uncertain(StudyConfig(models=("neutral", "aft"), n_traj=150, seed=3))
    json.dumps(part.to_json())                                  # cacheable
    rows = part.summary["uncertain"]["frs"]
    assert [r["model"] for r in rows] == ["neutral", "aft"]
    text = " ".join(b[1] for b in part.report.blocks if b[0] == "p")
    worst = max(r["hausdorff_50pct"] for r in rows)
    assert f"{worst:.3g} (rad, rad/s)" in text and "40 draws" in text
    for r in rows:
        assert f"{r['model']} {r['area_95pct_rad2_s']:.3g}-{r['area_5pct_rad2_s']:.3g}" in text
    ret = part.summary["uncertain"]["returns"]
    a = ret["sfe_node_area_rad2_s"]
    assert f"area {a['5']:.3g} / {a['50']:.3g} / {a['95']:.3g} rad^2/s" in text
    assert a["5"] <= a["50"] <= a["95"]


def test_the_same_seed_gives_the_same_numbers(capsys):
    argv = ["frs", "--model", "neutral", "--uncertain", 6, "--n-traj", 60, "--grid", 21,
            "--json", "--seed", 4]
    first, second = (json.loads(run(argv, capsys)[1]) for _ in range(2))
    for res in (first, second):
        res.pop("wall_s")
    assert first == second
    other = json.loads(run(argv[:-1] + [5], capsys)[1])
    assert other["draws"]["coeff_mean"] != first["draws"]["coeff_mean"]
