"""Synthetic round trip: simulate the neutral model with noise and lags, identify it back."""

import json

import numpy as np
import pytest
from scipy import stats

from reach.synthetic_log import SynthConfig, synthesize
from sysid.estimate import fit_actuators, fit_moment
from sysid.logs import FlightLog
from sysid.models import load_model
from sysid.preprocess import PrepConfig, prepare
from verification.cli import main

SEEDS = list(range(20))
MODEL = load_model("neutral", "default")


@pytest.fixture(scope="module")
def fits():
    """Fit 20 synthetic logs (30 s each, default realistic noise), one vectorized simulation."""
    syn = synthesize(MODEL, SEEDS, SynthConfig(duration_s=30.0))
    out = []
    for j in range(len(SEEDS)):
        log = FlightLog(t=syn.t, q=np.radians(syn.q_deg_s[:, j]), w=syn.w[:, j],
                        cmd=syn.cmd[:, j], source=f"seed{j}")
        out.append((log, fit_moment(prepare(log, PrepConfig(I_yy=MODEL.I_yy)))))
    return out


TRUE = np.array([MODEL.M0, MODEL.M1, MODEL.M2])


def test_coefficients_recovered(fits):
    z0 = []
    for _, f in fits:
        th = f.ols.theta
        assert abs(th[1] / TRUE[1] - 1) < 0.05 and abs(th[2] / TRUE[2] - 1) < 0.05
        z0.append(abs(th[0] - TRUE[0]) / f.ols.std_hac[0])
    # M0 within 3 reported (Newey-West) std: seed 0 and all but at most one of 20 seeds
    # (P(|z| > 3) = 0.27% per seed)
    assert z0[0] < 3 and sum(z > 3 for z in z0) <= 1, z0
    assert fits[0][1].validation["r2_adj"] > 0.95


@pytest.fixture(scope="module")
def many_fits():
    """Estimates and Newey-West std of 100 synthetic logs (seeds 0-99, 30 s each)."""
    est, sd = [], []
    for start in range(0, 100, 20):
        seeds = list(range(start, start + 20))
        syn = synthesize(MODEL, seeds, SynthConfig(duration_s=30.0))
        for j in range(len(seeds)):
            log = FlightLog(t=syn.t, q=np.radians(syn.q_deg_s[:, j]), w=syn.w[:, j],
                            cmd=syn.cmd[:, j], source=f"seed{start + j}")
            fit = fit_moment(prepare(log, PrepConfig(I_yy=MODEL.I_yy))).ols
            est.append(fit.theta)
            sd.append(fit.std_hac)
    return np.array(est), np.array(sd)


@pytest.mark.slow
def test_reported_std_matches_scatter(many_fits):
    """The reported (Newey-West) std agrees with the scatter of 100 independent fits.

    chi^2 test of sum(((est - true) / std)^2) against chi^2(100) at the 0.1% / 99.9% quantiles,
    and the ratio scatter / mean std within [0.79, 1.21]: 3 times the relative error of a
    sample std of 100 draws, 1 / sqrt(2 * 99) = 7.1%. (Measured: ratios 1.13, 1.10, 1.08 for
    M0, M1, M2.) The fast counterpart in the default run is
    tests/test_sysid_estimate.py::test_hac_std_matches_closed_form_for_correlated_errors.
    """
    est, sd = many_fits
    chi2 = (((est - TRUE) / sd) ** 2).sum(axis=0)
    lo, hi = stats.chi2.ppf([0.001, 0.999], est.shape[0])
    assert np.all(chi2 > lo) and np.all(chi2 < hi), chi2
    ratio = est.std(axis=0, ddof=1) / sd.mean(axis=0)
    assert np.all((ratio > 0.79) & (ratio < 1.21)), ratio


def test_spec_ols_std_is_optimistic_for_colored_residuals(fits):
    """Documented property: the science §7 formula assumes white residuals; after the 100 Hz
    low-pass the residuals are correlated and it understates the scatter (seen here > 1.3x)."""
    est = np.array([f.ols.theta for _, f in fits])
    sd_ols = np.array([f.ols.std for _, f in fits])
    ratio = est.std(axis=0, ddof=1) / sd_ols.mean(axis=0)
    assert np.all(ratio > 1.3), ratio
    assert fits[0][1].acf["acf"][1] > fits[0][1].acf["bound"]


def test_tau_recovered(fits):
    for log, _ in fits[:4]:
        act = fit_actuators(log)
        assert act.tau_s == pytest.approx(MODEL.tau_s, rel=0.05)


def test_cli_synth_fit_model_round_trip(tmp_path, capsys):
    csv = tmp_path / "syn.csv"
    assert main(["sysid", "synth", "--model", "neutral", "--duration", "15", "--seed", "3",
                 "--out", str(csv), "--json"]) == 0
    syn = json.loads(capsys.readouterr().out)
    assert syn["truth"]["M1"] == MODEL.M1 and csv.exists()
    model_file = tmp_path / "fit.toml"
    rep = tmp_path / "report"
    assert main(["sysid", "fit", str(csv), "--inertia", str(MODEL.I_yy), "--model-out",
                 str(model_file), "--report", str(rep), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d) >= {"n_samples", "coefficients", "std", "r2", "r2_adj", "nrmse", "segments"}
    assert set(d["coefficients"]) == set(d["std"]) == {"M0", "M1", "M2"}
    assert d["coefficients"]["M1"] == pytest.approx(MODEL.M1, rel=0.05)
    m = load_model(model_file, None)
    assert m.tau_s == pytest.approx(MODEL.tau_s, rel=0.05)
    assert m.covariance is not None and abs(m.hover_moment) < 1e-9
    assert {p.name for p in rep.iterdir()} == {"report.md", "fit.png", "acf.png", "timeline.png",
                                               "summary.json", "sfe-manifest.json"}
    assert "| M1 |" in (rep / "report.md").read_text()
    assert main(["simulate", "--model", str(model_file), "--input", "up", "--T", "0.1",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["theta_deg"] > 0
    assert main(["frs", "--model", str(model_file), "--n-traj", "200", "--json"]) == 0
    fitted = json.loads(capsys.readouterr().out)["area_rad2_s"]
    assert main(["frs", "--model", "neutral", "--n-traj", "200", "--json"]) == 0
    assert fitted == pytest.approx(json.loads(capsys.readouterr().out)["area_rad2_s"], rel=0.05)
    for sub in ("actuator", "stepwise"):
        assert main(["sysid", sub, str(csv), "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        # stepwise: the linear model explains 99.8% of this log, so any selected structure must
        # validate at least at 0.95 (the thesis' own threshold for a usable model is lower)
        assert ("tau_s" in out) if sub == "actuator" else (out["validation"]["r2"] > 0.95)
