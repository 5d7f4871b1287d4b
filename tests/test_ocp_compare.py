"""OCP methods as settings of the one builder, and `sfe compare-ocp`.

Independent references: the exact two-switch minimum time (``ocp.min_time``, itself checked
against an LP over all piecewise-constant inputs in test_ocp_api.py), the matrix exponential
of the lumped model (scipy), and the published stability functions of Gauss-Legendre and
Radau IIA collocation (Pade approximants of exp).
"""

import json
import math

import numpy as np
import pytest
from scipy.linalg import expm

from ocp import ShootingProblem, SqpSettings, min_time, parse_method
from ocp.formulations import formulation_of
from ocp.nlp import collocation_coefficients, interval_function
from reach.frs import sample
from sysid.errors import InputError
from sysid.models import load_model
from verification.cli import main

#: the issue's acceptance: OCP time within 0.5 % of the exact time
ACCEPT = 5e-3
#: optimality: a discretized optimum cannot beat the continuous one beyond the solver's
#: tolerance (IPOPT tol 1e-9 scaled, RK4 defect < 1e-6 at these steps)
NOT_BELOW = 1e-6
#: methods of the acceptance checks: every transcription, both collocation families
ACCEPT_METHODS = ("ms-rk4", "ms-exact", "ss-rk4", "col-legendre3", "col-radau3")


def frs_states(n: int, seed: int = 0):
    s = sample(load_model("neutral", "default"), 0.1, n, sampler="switch", seed=seed)
    return np.column_stack([s.theta, s.q, s.a])


@pytest.fixture(scope="module")
def lumped():
    return load_model("neutral", "default").lumped()


def check_methods_match_exact(lumped, X, methods, N=80):
    exact = min_time(lumped, *X.T).time
    for name in methods:
        prob = ShootingProblem(lumped, N=N, **parse_method(name).problem_options())
        sols = prob.solve_many(X, warm="analytic")
        assert all(s.success for s in sols), (name, {s.status for s in sols})
        t = np.array([s.time for s in sols])
        assert np.max(np.abs(t - exact) / exact) < ACCEPT, name
        assert np.all(t >= exact * (1 - NOT_BELOW)), name


def test_methods_match_exact_time_few_states(lumped):
    """Neutral, default lags, N = 80: every transcription within 0.5 % on 4 FRS states."""
    check_methods_match_exact(lumped, frs_states(4), ACCEPT_METHODS)


@pytest.mark.slow
def test_methods_match_exact_time_50_states(lumped):
    """The issue's check: 50 FRS states, N = 80, multiple shooting and collocation."""
    check_methods_match_exact(lumped, frs_states(50), ACCEPT_METHODS)


def test_time_error_converges_at_second_order(lumped):
    """Piecewise-constant control on a uniform grid: the switch falls inside an interval whose
    intermediate value keeps the impulse, and the time error is O(h^2), the same for every
    integrator and transcription (the exact flow has no integration error at all). Measured
    slope 2.0-2.1 (docs/ocp.md); the bounds allow the scatter of three states."""
    X = frs_states(3, seed=2)
    exact = min_time(lumped, *X.T).time
    Ns = np.array([20, 40, 80, 160])
    for name in ("ms-exact", "col-radau3"):
        med = []
        for N in Ns:
            prob = ShootingProblem(lumped, N=int(N), **parse_method(name).problem_options())
            t = np.array([s.time for s in prob.solve_many(X)])
            med.append(np.median((t - exact) / exact))
        slope = -np.polyfit(np.log(Ns), np.log(med), 1)[0]
        assert 1.7 < slope < 2.4, (name, slope, med)


def test_free_grid_with_the_exact_flow_reaches_the_exact_optimum(lumped):
    """On the free grid the nodes move onto the switches, so the bang-bang optimum is
    representable; with the exact flow only the solver tolerance (IPOPT tol 1e-9, scaled)
    separates the OCP from the exact time and switch times (no grid error at N = 40)."""
    X = frs_states(3, seed=1)
    exact = min_time(lumped, *X.T)
    prob = ShootingProblem(lumped, N=40, **parse_method("ms-exact:free").problem_options())
    assert prob.method == "ms-exact:free"
    for i, s in enumerate(prob.solve_many(X)):
        assert s.success, s.status
        assert abs(s.time - exact.time[i]) / exact.time[i] < 1e-7
        ref = exact.switches(i, min_arc=1e-6)
        assert len(s.switch_times) == len(ref)
        np.testing.assert_allclose(s.switch_times, ref, atol=1e-6)
        t, x, _ = s.trajectory()                   # the free grid's nodes
        np.testing.assert_allclose(t, s.t)
        np.testing.assert_allclose(x[-1], [s.target_theta, 0.0, 0.0], atol=1e-6)


def test_exact_integrator_is_the_matrix_exponential(lumped):
    """The exact interval map equals the zero-order-hold of the lumped model (scipy expm)."""
    F = interval_function(formulation_of(lumped, 20.0), "exact")
    tau, x, u, h = lumped.tau, np.array([0.3, -4.0, 120.0]), 250.0, 0.013
    A = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -1 / tau]])
    B = np.array([0, 0, 1 / tau])
    M = expm(np.block([[A, B[:, None]], [np.zeros((1, 4))]]) * h)
    ref = M[:3, :3] @ x + M[:3, 3] * u
    np.testing.assert_allclose(np.asarray(F(x, u, h)).ravel(), ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("scheme,degree,ratio", [
    ("legendre", 1, lambda z: (1 + z / 2) / (1 - z / 2)),                     # midpoint
    ("legendre", 2, lambda z: (1 + z / 2 + z**2 / 12) / (1 - z / 2 + z**2 / 12)),
    ("radau", 1, lambda z: 1 / (1 - z)),                                      # implicit Euler
    ("radau", 2, lambda z: (1 + z / 3) / (1 - 2 * z / 3 + z**2 / 6)),        # Radau IIA
])
def test_collocation_stability_function(scheme, degree, ratio):
    """Collocation of x' = lam x over one step gives the scheme's published Pade ratio."""
    tau, C, D = collocation_coefficients(degree, scheme)
    z = -0.7
    # unknowns x_1..x_d with x_0 = 1: sum_r C[r, j] x_r = z x_j, j = 1..d
    A = C[1:, 1:].T - z * np.eye(degree)
    xs = np.linalg.solve(A, -C[0, 1:])
    end = D[0] + D[1:] @ xs
    assert end == pytest.approx(ratio(z), rel=1e-12)


def test_previous_start_continues_from_the_last_success(lumped):
    prob = ShootingProblem(lumped, N=40)
    X = frs_states(3, seed=4)
    sols = prob.solve_many(X, warm="previous")
    assert sols[0].warm in ("naive", "naive-direct")        # nothing before the first state
    assert all(s.warm == "previous" for s in sols[1:] if sols[0].success)
    assert all(s.success for s in sols)


def test_sqp_method_matches_ipopt_from_the_warm_start(lumped):
    x0 = frs_states(3)[2]
    ip = ShootingProblem(lumped, N=40, transcription="single-shooting").solve(x0)
    sq = ShootingProblem(lumped, N=40, transcription="single-shooting", solver="sqpmethod",
                         settings=SqpSettings()).solve(x0)
    assert ip.success and sq.success and sq.status == "Solve_Succeeded"
    assert sq.time == pytest.approx(ip.time, rel=1e-7)        # both solve one NLP to 1e-9


@pytest.mark.parametrize("kwargs,needle", [
    ({"transcription": "collocation", "integrator": "rk4"}, "not integrator"),
    ({"transcription": "collocation", "degree": 12}, "degree"),
    ({"degree": 3}, "not collocation= or degree="),
    ({"transcription": "pseudo-spectral"}, "multiple-shooting, single-shooting"),
    ({"solver": "sqpmethod", "settings": SqpSettings(qpsol="cplex")}, "qpsol"),
    ({"solver": "ipopt", "settings": SqpSettings()}, "IpoptSettings"),
    ({"integrator": "exact", "steps": 4}, "rk4"),
])
def test_invalid_combinations_raise_input_error(lumped, kwargs, needle):
    with pytest.raises(InputError, match=needle):
        ShootingProblem(lumped, N=10, **kwargs)


def test_exact_integrator_refused_for_per_motor():
    with pytest.raises(InputError, match="closed-form flow"):
        ShootingProblem(load_model("neutral", "default"), N=10, integrator="exact")


def run(argv, capsys):
    code = main([str(a) for a in argv])
    return code, capsys.readouterr()


@pytest.mark.parametrize("methods,needle", [
    (["ms-euler"], "shooting takes rk4"),
    (["col-rk4"], "collocation takes legendreD or radauD"),
    (["ms-legendre3"], "collocation points belong to col-"),
    (["ms-rk4@snopt"], "unknown solver"),
    (["pseudo"], "allowed:"),
    (["col-radau0"], "need 1..9"),
    (["ms-rk4:coarse"], "unknown grid"),
])
def test_cli_bad_methods_exit_2_with_one_line(tmp_path, capsys, methods, needle):
    code, cap = run(["compare-ocp", "--model", "neutral", "--methods", *methods,
                     "--out", tmp_path / "o"], capsys)
    lines = cap.err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in cap.err, cap.err
    assert needle in lines[0]
    assert not (tmp_path / "o").exists()


def test_cli_bad_start_exits_2(capsys):
    code, cap = run(["compare-ocp", "--model", "neutral", "--starts", "cold"], capsys)
    assert code == 2 and "analytic, naive, previous" in cap.err.strip()


def test_cli_report_keeps_every_method_and_states_its_conclusions(tmp_path, capsys):
    """Every (method, start) keeps its row, with statuses accounting for every state; the
    report's conclusion sentences come from the JSON."""
    out = tmp_path / "cmp"
    code, cap = run(["compare-ocp", "--model", "neutral", "--n", "3", "--N", "20",
                     "--N-list", "10", "20", "--convergence-states", "2",
                     "--per-motor-states", "0", "--methods", "ms-rk4", "col-legendre2",
                     "ss-rk4@sqp", "--out", out, "--json"], capsys)
    assert code == 0, cap.err
    res = json.loads((out / "ocp_compare.json").read_text())
    assert json.loads(cap.out)["fastest_within"] == res["fastest_within"]
    summ = res["summary"]
    assert [(r["method"], r["start"]) for r in summ] == [
        (m, s) for m in ("ms-rk4", "col-legendre2", "ss-rk4@sqp")
        for s in ("analytic", "naive", "previous")]
    exact = np.array(res["exact_time_s"])
    for r in summ:
        rows = [x for x in res["rows"] if x["method"] == r["method"]
                and x["start"] == r["start"]]
        assert r["n"] == len(rows) == 3 and sum(r["statuses"].values()) == 3
        assert r["failed_states"] == [x["state"] for x in rows if not x["converged"]]
        for x in rows:
            if x["converged"]:     # the recorded error is the time against the exact one
                assert x["rel_error"] == pytest.approx(
                    (x["time_s"] - exact[x["state"]]) / exact[x["state"]], rel=1e-9)
    text = (out / "ocp_compare_report.md").read_text()
    fw = res["fastest_within"]
    if fw is None:
        assert "within 0.1% of the exact one: none." in text
    else:
        assert f"**{fw['method']}** from the {fw['start']} start" in text
    for c in res["convergence"]:
        errs = [g["median_rel_error"] for g in c["grid"]]
        slope = math.log(errs[0] / errs[1]) / math.log(2.0)        # N = 10 -> 20
        assert c["order_time"] == pytest.approx(slope, rel=1e-9)
        assert f"| {c['method']} | " in text and f"{c['order_time']:.2f}" in text
    assert (out / "ocp_compare_pareto.png").stat().st_size > 1000
    assert (out / "sfe-manifest.json").exists()


def test_study_part_sentences_come_from_its_summary():
    from verification.study import StudyConfig
    from verification.study_ocp_compare import part_ocp_compare

    part = part_ocp_compare(StudyConfig())
    summ = part.summary["ocp_compare"]["summary"]
    texts = [b[1] for b in part.report.blocks if b[0] == "p"]
    full = [r for r in summ if r["applicable"] and r["success_rate"] == 1.0]
    assert any(t.startswith(f"{len(full)} of {len(summ)} (method, start) pairs") for t in texts)
    fw = part.summary["ocp_compare"]["fastest_within"]
    want = f"{fw['method']} from the {fw['start']} start" if fw else "exact one: none."
    assert any(want in t for t in texts)
    assert [b[1] for b in part.report.blocks if b[0] == "fig"] == ["ocp_compare_pareto.png"]
