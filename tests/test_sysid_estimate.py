"""Estimators of sysid.estimate against independent computations."""

import numpy as np
import pytest

from sysid.estimate import (
    autocorrelation,
    candidate_pool,
    fit_actuators,
    fit_metrics,
    hac_covariance,
    ols,
    stepwise,
)
from sysid.logs import FlightLog


def test_ols_hand_example():
    # z = 1 + 2 x with residuals (+0.1, -0.1, +0.1, -0.1) around a line fitted by hand
    A = np.array([[1.0, 0.0], [1.0, 1.0], [1.0, 2.0], [1.0, 3.0]])
    z = np.array([1.0, 2.9, 5.1, 7.0])
    r = ols(A, z, ("b", "x"), hac_lags=0)
    # closed form for a straight line
    x = A[:, 1]
    sxx = ((x - x.mean()) ** 2).sum()
    slope = ((x - x.mean()) * (z - z.mean())).sum() / sxx
    icpt = z.mean() - slope * x.mean()
    assert r.theta == pytest.approx([icpt, slope], rel=1e-12)
    e = z - (icpt + slope * x)
    s2 = (e @ e) / (4 - 2)
    assert r.std[1] == pytest.approx(np.sqrt(s2 / sxx), rel=1e-12)
    assert r.std[0] == pytest.approx(np.sqrt(s2 * (1 / 4 + x.mean() ** 2 / sxx)), rel=1e-12)
    ref, *_ = np.linalg.lstsq(A, z, rcond=None)
    assert r.theta == pytest.approx(ref, rel=1e-12)
    r2 = 1 - (e @ e) / ((z - z.mean()) ** 2).sum()
    assert r.metrics["r2"] == pytest.approx(r2)
    assert r.metrics["r2_adj"] == pytest.approx(1 - (1 - r2) * 3 / 2)   # k = 1 without bias
    assert r.metrics["nrmse"] == pytest.approx(np.sqrt((e @ e) / 4) / 6.0)


def test_ols_random_against_lstsq():
    rng = np.random.default_rng(3)
    A = np.column_stack([np.ones(500), rng.normal(size=(500, 3))])
    z = A @ [0.5, -1.0, 2.0, 0.1] + rng.normal(0, 0.3, 500)
    r = ols(A, z, hac_lags=0)
    ref, res, *_ = np.linalg.lstsq(A, z, rcond=None)
    assert r.theta == pytest.approx(ref, rel=1e-10)
    cov = res[0] / (500 - 4) * np.linalg.inv(A.T @ A)
    assert r.cov == pytest.approx(cov, rel=1e-10)


def test_hac_lag0_is_white_sandwich():
    rng = np.random.default_rng(4)
    A = np.column_stack([np.ones(200), rng.normal(size=200)])
    e = rng.normal(size=200)
    inv = np.linalg.inv(A.T @ A)
    meat = sum(np.outer(a, a) * ei**2 for a, ei in zip(A, e, strict=True))
    assert hac_covariance(A, e, 0) == pytest.approx(inv @ meat @ inv, rel=1e-10)


def test_hac_groups_leave_out_products_across_segments():
    """By hand: A = 1, e = (1, 2, 3, 4), one lag (Bartlett weight 1/2). One segment:
    S = 30 + 2 * 0.5 * (2 + 6 + 12) = 50; two segments (0, 0, 1, 1): the pair (2, 3) spans the
    boundary, S = 30 + 2 * 0.5 * (2 + 12) = 44; the covariance is S / N^2."""
    from sysid.estimate import segment_groups

    A, e = np.ones((4, 1)), np.array([1.0, 2.0, 3.0, 4.0])
    assert hac_covariance(A, e, 1)[0, 0] == pytest.approx(50 / 16)
    groups = segment_groups([(0, 2), (7, 9)])
    assert hac_covariance(A, e, 1, groups)[0, 0] == pytest.approx(44 / 16)


def test_hac_std_matches_closed_form_for_correlated_errors():
    """y = 1 + 2 x + e with independent AR(1) x (phi = 0.9) and e (rho = 0.8), N = 2000, 300
    replicates. Closed form: Var(b1) = (1 + phi rho) / (1 - phi rho) var(e) / (var(x) N) (the
    long-run variance of the AR(1) product x e). The automatic Newey-West (1994) lag window
    recovers it up to the Bartlett kernel's own bias (about -6% in std at the 20-30 lags it
    picks: sum |l| r^|l| / ((m + 1) sum r^|l|) with r = phi rho); the rule-of-thumb window (7
    lags) misses 20%. The Monte Carlo scatter checks the closed form (sample std of 300: 4%)."""
    from scipy.signal import lfilter

    from sysid.estimate import newey_west_lags

    rng = np.random.default_rng(1)
    n, reps, phi, rho = 2000, 300, 0.9, 0.8
    u = rng.normal(size=(2, reps, n + 500))
    x = lfilter([1.0], [1.0, -phi], u[0], axis=1)[:, 500:]   # 500 samples of burn-in
    e = lfilter([1.0], [1.0, -rho], u[1], axis=1)[:, 500:]
    b1, auto, thumb = [], [], []
    for r in range(reps):
        A = np.column_stack([np.ones(n), x[r]])
        y = 1.0 + 2.0 * x[r] + e[r]
        fit = ols(A, y)
        b1.append(fit.theta[1])
        auto.append(fit.std_hac[1])
        thumb.append(ols(A, y, hac_lags=newey_west_lags(n)).std_hac[1])
    closed = np.sqrt((1 + phi * rho) / (1 - phi * rho) * (1 - phi**2) / (1 - rho**2) / n)
    assert np.std(b1, ddof=1) / closed == pytest.approx(1.0, abs=0.1)
    assert 0.86 < np.mean(auto) / closed < 1.03
    assert np.mean(thumb) / closed < 0.84


def test_collinear_regressors_rejected():
    A = np.column_stack([np.ones(50), np.zeros(50), np.arange(50.0)])
    with pytest.raises(ValueError, match="collinear"):
        ols(A, np.arange(50.0))


def test_acf_white_and_ar1():
    rng = np.random.default_rng(5)
    e = rng.normal(size=20000)
    a = autocorrelation(e, 40)
    assert a["acf"][0] == pytest.approx(1.0)
    assert a["bound"] == pytest.approx(1.96 / np.sqrt(20000))
    assert a["frac_outside"] <= 0.2
    ar = np.zeros(20000)
    for k in range(1, 20000):
        ar[k] = 0.7 * ar[k - 1] + e[k]
    b = autocorrelation(ar, 5)
    assert b["acf"][1] == pytest.approx(0.7, abs=0.03)
    assert b["acf"][2] == pytest.approx(0.49, abs=0.04)
    assert b["frac_outside"] == 1.0


def test_fit_metrics_perfect_and_mean():
    y = np.linspace(0, 1, 11)
    assert fit_metrics(y, y, 1)["r2"] == 1.0
    assert fit_metrics(y, np.full(11, y.mean()), 1)["r2"] == pytest.approx(0.0)


def test_actuator_tau_first_order_lag():
    # exact first-order response to random steps, independent of the workbench simulator
    dt, n = 0.001, 20000
    rng = np.random.default_rng(6)
    taus = [0.03, 0.05, 0.07, 0.09]
    u = np.repeat(rng.uniform(300, 1800, (n // 250, 4)), 250, axis=0)
    y = np.empty_like(u)
    y[0] = u[0]
    a = np.exp(-dt / np.array(taus))
    for k in range(n - 1):
        y[k + 1] = a * y[k] + (1 - a) * u[k]
    t = np.arange(n) * dt
    log = FlightLog(t=t, q=np.zeros(n), w=y + rng.normal(0, 5, y.shape), cmd=u, source="lag")
    fit = fit_actuators(log, rate_hz=1000.0)
    assert fit.tau_s == pytest.approx(taus, rel=0.03)
    assert all(m["r2"] > 0.99 for m in fit.sim)


def test_candidate_pool_and_stepwise_recovers_terms():
    rng = np.random.default_rng(7)
    n = 4000
    v = {"a": rng.uniform(-1, 1, n), "b": rng.uniform(-1, 1, n)}
    names, X, scales = candidate_pool(v, 4)
    assert len(names) == 14 and len(set(names)) == 14       # C(6, 2) - 1 monomials
    assert "a*b^2" in names
    y = 2.0 + 3.0 * v["a"] - 1.5 * v["a"] * v["b"] ** 2 + rng.normal(0, 0.05, n)
    res = stepwise(X, y, names)
    assert sorted(res.terms) == ["a", "a*b^2"]
    assert res.fit.theta[0] == pytest.approx(2.0, abs=0.01)
    up = candidate_pool({"Uq_plus": np.maximum(v["a"], 0), "Uq_minus": np.minimum(v["a"], 0)},
                        2)[0]
    assert not any("Uq_plus" in t and "Uq_minus" in t for t in up)


def test_stepwise_stops_at_max_terms():
    rng = np.random.default_rng(8)
    X = rng.normal(size=(3000, 30))
    y = X @ rng.uniform(1, 2, 30) + rng.normal(0, 0.01, 3000)
    res = stepwise(X, y, [f"x{i}" for i in range(30)], max_terms=15)
    assert len(res.terms) == 15 and "15 terms" in res.stop_reason


def test_actuator_output_error_is_unbiased_and_unit_free():
    # commands in another unit than the speeds (y = 2 u + 100 in steady state, as motor
    # outputs against eRPM) and noisy speeds: the output-error fit recovers tau and the gain;
    # the derivative regression (which assumes equal units) cannot
    dt, n = 0.001, 30000
    rng = np.random.default_rng(8)
    taus = np.array([0.03, 0.05, 0.07, 0.09])
    u = np.repeat(rng.uniform(200, 900, (n // 150, 4)), 150, axis=0)
    z = np.empty_like(u)
    z[0] = u[0]
    a = np.exp(-dt / taus)
    for k in range(n - 1):
        z[k + 1] = a * z[k] + (1 - a) * u[k]
    y = 2.0 * z + 100.0 + rng.normal(0, 20, u.shape)
    log = FlightLog(t=np.arange(n) * dt, q=np.zeros(n), w=y, cmd=u, source="units")
    fit = fit_actuators(log, rate_hz=1000.0)
    # 3 standard deviations of the reported std, and the std itself is small
    assert np.all(np.abs(fit.tau_s - taus) < 3 * fit.std_s) and np.all(fit.std_s < 0.01 * taus)
    np.testing.assert_allclose(fit.gain, np.tile([2.0, 100.0], (4, 1)), rtol=0.01, atol=2.0)
    deriv = fit_actuators(log, rate_hz=1000.0, method="derivative")
    assert np.all(np.abs(deriv.tau_s / taus - 1) > 0.2)
