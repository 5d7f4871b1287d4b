import json

import numpy as np
import pytest

from ocp.double_integrator import switching_curve, time_to_origin
from ocp.feedback import ExactLaw, ThesisLaw, thesis_surface_points, thesis_surface_q
from ocp.lumped import flow
from reach.frs import sample
from reach.grid_brs import exact_map, grid_axes, law_map
from reach.recovery import return_times
from sysid.models import CONFIG_NAMES, DoubleIntegrator, LumpedModel, load_model
from verification.cli import main


def exit_code(argv):
    return main(argv)


def test_thesis_surface_parametric_and_closed_form_agree():
    m = load_model("aft", "default").lumped()
    rng = np.random.default_rng(0)
    a0, ts = rng.uniform(m.u_lo, m.u_hi, 300), rng.uniform(0, 0.3, 300)
    for u in (m.u_lo, m.u_hi):
        th0, q0 = thesis_surface_points(m, a0, ts, u)
        np.testing.assert_allclose(thesis_surface_q(m, th0, a0), q0, atol=1e-9)
        # phase 1 (bang u for t_s) then phase 2 (trim) ends at rest at the origin
        th1, q1, a1 = flow(th0, q0, a0, u, ts, m.tau)
        th2, q2, _ = flow(th1, q1, a1, 0.0, 50 * m.tau, m.tau)
        assert np.max(np.abs(th2)) < 1e-9 and np.max(np.abs(q2)) < 1e-9


def test_thesis_surface_tends_to_curve():
    di = load_model("forward", "none").lumped()
    th = np.linspace(-2, 2, 41)
    q_di = thesis_surface_q(di, th)
    np.testing.assert_allclose(switching_curve(q_di, di.u_lo, di.u_hi), th, atol=1e-12)
    q_small = thesis_surface_q(LumpedModel(di.u_lo, di.u_hi, 1e-6), th)
    np.testing.assert_allclose(q_small, q_di, atol=1e-3)


@pytest.mark.parametrize("dt", [0.01, 0.001])
def test_di_optimal_law_return_time_within_dt_scale(dt):
    di = DoubleIntegrator(-1.5, 0.8)
    x1, x2 = grid_axes((-2, -2), (2, 2), 0.25)
    law_m = law_map(di, ExactLaw(di, dt, wraps=0), x1, x2, dt=dt, t_max=10, box=(dt, dt),
                    wraps=0)
    X1, X2 = np.meshgrid(x1, x2, indexing="ij")        # maps are [x1, x2]
    err = law_m.time - time_to_origin(X1, X2, di.u_lo, di.u_hi)[0]
    assert np.all(np.isfinite(err))
    # sampled at dt the law switches up to one step early at each of two switches, and the
    # box test sees the return up to one step late
    assert np.max(np.abs(err)) <= 3 * dt


def test_lumped_exact_map_returns_all():
    m = load_model("neutral").lumped()
    x1, x2 = grid_axes((-1, -20), (1, 20), (0.1, 2.0))
    rt = exact_map(m, x1, x2)
    assert np.all(np.isfinite(rt.time)) and rt.brs_area(0.2) > 0


@pytest.mark.parametrize("name", CONFIG_NAMES)
def test_optimal_law_beats_thesis_law_on_frs(name):
    model = load_model(name, "default")
    s = sample(model, 0.1, 200)
    lm = model.lumped()
    t_th = return_times(model, ThesisLaw(lm, 0.001), s.theta, s.q, w0=s.w, t_max=3.0)
    t_op = return_times(model, ExactLaw(lm, 0.001), s.theta, s.q, w0=s.w, t_max=3.0)
    assert t_th.n_unrecovered == 0 and t_op.n_unrecovered == 0
    assert t_op.stats()["max"] < t_th.stats()["max"]


def test_time_limit_counts_unrecovered():
    model = load_model("neutral", "default")
    rec = return_times(model, ThesisLaw(model.lumped(), 0.001), np.radians([100.0, 1.0]),
                       np.radians([0.0, 0.0]), t_max=0.05)
    assert rec.n_unrecovered == 1 and rec.time[1] == 0.0


def test_brs_cli(capsys, tmp_path):
    code = main(["brs", "--model", "aft", "--n-traj", "100", "--law", "thesis", "--json",
                 "--out", str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and set(d["return_time_s"]) == {"min", "median", "p95", "max"}
    assert d["n_states"] == 100 and d["n_unrecovered"] == 0 and "pitch model" in d["plant"]
    assert (tmp_path / "brs_aft_default.png").exists()
    with np.load(tmp_path / "brs_aft_default.npz") as z:
        assert z["time_optimal"].shape == (100,)


def test_recover_cli(capsys):
    code = main(["recover", "--model", "neutral", "--theta", "30", "--q", "-300", "--method",
                 "analytic", "--json"])
    d = json.loads(capsys.readouterr().out)
    m = load_model("neutral").lumped()
    from ocp.lumped import min_time

    ref = min_time(m, np.radians(30), np.radians(-300)).time[0]
    assert code == 0 and d["time_s"] == pytest.approx(ref)
    # independently: the lumped model flown bang-bang with these switch times, piece by piece
    # with scipy's integrator, ends at hover (for one of the two sign patterns)
    from scipy.integrate import solve_ivp

    t1, t2 = d["switch_times_s"]
    bounds = [0.0, t1, t2, d["time_s"]]

    def fly(uA, uB):
        x = [np.radians(30), np.radians(-300), 0.0]
        for k, u in enumerate((uA, uB, uA)):
            x = solve_ivp(lambda t, x, u=u: [x[1], x[2], (u - x[2]) / m.tau], bounds[k:k + 2], x,
                          rtol=1e-11, atol=1e-12).y[:, -1]
        return x

    ends = [fly(m.u_hi, m.u_lo), fly(m.u_lo, m.u_hi)]
    best = min(ends, key=lambda x: np.abs(x).sum())
    assert np.allclose(best, 0.0, atol=1e-5), ends
    assert d["box_time_s"] < d["time_s"]
    code = main(["recover", "--model", "neutral", "--theta", "30", "--q", "-300", "--method",
                 "thesis", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["time_s"] > ref and d["switch_times_s"]


@pytest.mark.parametrize("argv,needle", [
    (["recover", "--model", "aft", "--theta", "nan", "--q", "0"], "--theta"),
    (["recover", "--model", "aft", "--theta", "1", "--q", "inf"], "--q"),
    (["recover", "--model", "aft", "--theta", "1", "--q", "0", "--method", "x"], "--method"),
    (["brs", "--model", "aft", "--T", "0"], "--T"),
    (["brs", "--model", "aft", "--law", "pid"], "--law"),
])
def test_bad_input(capsys, argv, needle):
    code = exit_code(argv)
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_recover_ocp_matches_analytic(capsys):
    argv = ["recover", "--model", "half-aft", "--theta", "-20", "--q", "400", "--a", "50",
            "--json"]
    main(argv + ["--method", "analytic"])
    ref = json.loads(capsys.readouterr().out)
    code = main(argv + ["--method", "ocp", "--intervals", "60"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["success"] and d["status"] == "Solve_Succeeded"
    assert d["time_s"] == pytest.approx(ref["time_s"], rel=5e-3)
    # the OCP's switches lie where the exact solution has them, to about one interval
    assert np.allclose(d["switch_times_s"], ref["switch_times_s"], atol=1.5 * d["time_s"] / 60)


def test_brs_map_cli(capsys, tmp_path):
    # (the double integrator's areas against the closed form: tests/test_cli_brs.py)
    code = main(["brs-map", "--model", "forward", "--law", "thesis", "--n", "15", "--theta", "-20",
                 "20", "--q", "-300", "300", "--json"])
    d = json.loads(capsys.readouterr().out)
    # the thesis law can end in a chattering cycle outside the box: counted, never looped on
    assert code == 0 and 0 <= d["n_unrecovered"] < 15 * 15 // 4
    areas = [r["area"] for r in d["brs"]]
    assert areas == sorted(areas) and areas[0] > 0
    assert exit_code(["brs-map", "--model", "forward", "--n", "3"]) == 2
