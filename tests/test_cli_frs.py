import json

import numpy as np
import pytest

from verification.cli import main

FRS_KEYS = {"area_rad2_s", "area_deg2_s", "theta_min_deg", "theta_max_deg", "q_min_deg_s",
            "q_max_deg_s", "centroid_deg", "n_traj", "wall_s"}


def exit_code(argv) -> int:
    return main(argv)


def test_frs_contract_and_outputs(capsys, tmp_path):
    code = main(["frs", "--model", "neutral", "--T", "0.1", "--n-traj", "500", "--json",
                 "--out", str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and FRS_KEYS <= set(d) and d["n_traj"] == 500
    with np.load(tmp_path / "frs_neutral_default.npz") as z:
        assert z["theta"].shape == (500,)
        assert json.loads(str(z["params"]))["T_s"] == pytest.approx(0.1)
    assert (tmp_path / "frs.png").stat().st_size > 1000
    assert (tmp_path / "frs_neutral_default_boundary.csv").read_text().startswith("theta_deg")
    assert not list(tmp_path.glob(".*tmp"))


def test_frs_several_models_and_thesis_sampler(capsys):
    code = main(["frs", "--model", "aft", "forward", "--actuator", "none", "--sampler",
                 "thesis", "--pc", "0.4", "--n-switch", "90", "--n-traj", "300",
                 "--realizations", "2", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and [s["params"]["model"] for s in d["sets"]] == ["aft", "forward"]
    assert "area_rad2_s_std" in d["sets"][0]


def test_frs_tune_small(capsys, tmp_path):
    code = main(["frs-tune", "--model", "neutral", "--pc", "0.01", "0.5", "--n-switch", "50",
                 "100", "--realizations", "3", "--n-traj", "200", "--json", "--out",
                 str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and len(d["rows"]) == 4 and d["best"]["converged"]
    assert (tmp_path / "frs_tune_neutral_default.csv").exists()


def test_frs_sweep_pct(capsys):
    code = main(["frs-sweep", "--models", "neutral", "aft", "--actuators", "none", "default",
                 "--T", "0.1", "--n-traj", "200", "--json"])
    rows = json.loads(capsys.readouterr().out)["rows"]
    by = {(r["model"], r["actuator"]): r for r in rows}
    assert code == 0 and by[("neutral", "none")]["pct_vs_neutral_area_rad2_s"] == 0
    lag = by[("aft", "default")]
    assert lag["pct_vs_no_actuator_area_rad2_s"] == pytest.approx(
        100 * (lag["area_rad2_s"] / by[("aft", "none")]["area_rad2_s"] - 1))


@pytest.mark.parametrize("extra,needle", [
    (["--T", "0"], "--T"), (["--n-traj", "2"], "--n-traj"), (["--pc", "1.5"], "--pc"),
    (["--pc", "0"], "--pc"), (["--n-switch", "0"], "--n-switch"),
    (["--n-switch", "101"], "--n-switch"), (["--alpha", "-1"], "--alpha"),
    (["--sampler", "sobol"], "--sampler"), (["--model", "nope"], "unknown model"),
])
def test_frs_bad_input(capsys, extra, needle):
    argv = ["frs", "--model", "aft", "--n-traj", "50", *extra]
    code = exit_code(argv)
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def _outside_by_matplotlib(points: np.ndarray, rows: list[dict]) -> int:
    """End states outside a boundary CSV (parts, rings; ring 0 the exterior), counted with
    matplotlib's point-in-polygon (not shapely, which the command uses); a point within
    1e-6 deg of a ring counts as inside (alpha-shape vertices are end states)."""
    from matplotlib.path import Path

    inside = np.zeros(len(points), bool)
    parts = sorted({r["part"] for r in rows})
    for part in parts:
        rings = {}
        for r in rows:
            if r["part"] == part:
                rings.setdefault(r["ring"], []).append((r["theta_deg"], r["q_deg_s"]))
        ext = Path(np.array(rings.pop(0)))
        in_ext = ext.contains_points(points, radius=1e-6) | ext.contains_points(points,
                                                                                radius=-1e-6)
        in_hole = np.zeros(len(points), bool)
        for ring in rings.values():
            hole = Path(np.array(ring))
            in_hole |= hole.contains_points(points, radius=-1e-6) & hole.contains_points(
                points, radius=1e-6)
        inside |= in_ext & ~in_hole
    return int(np.sum(~inside))


def test_frs_alpha_shape_split_reported(capsys, tmp_path):
    import csv

    code = main(["frs", "--model", "neutral", "--boundary", "alpha", "--alpha", "1", "--json",
                 "--out", str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["n_parts"] >= 2 and d["n_outside"] > 0 and len(d["warnings"]) == 2
    with (tmp_path / "frs_neutral_default_boundary.csv").open() as fh:
        rows = [{k: float(v) if k in ("theta_deg", "q_deg_s") else int(v) for k, v in r.items()}
                for r in csv.DictReader(fh)]
    assert len({r["part"] for r in rows}) == d["n_parts"]
    with np.load(tmp_path / "frs_neutral_default.npz") as z:
        pts = np.degrees(np.column_stack([z["theta"], z["q"]]))
    assert _outside_by_matplotlib(pts, rows) == d["n_outside"]
    # the hull of the same end states keeps all of them, in one piece
    main(["frs", "--model", "neutral", "--json"])
    hull = json.loads(capsys.readouterr().out)
    assert (hull["n_parts"], hull["n_outside"], hull["warnings"]) == (1, 0, [])
    assert hull["area_rad2_s"] > d["area_rad2_s"]


def test_frs_alpha_without_area_is_refused(capsys):
    code = exit_code(["frs", "--model", "neutral", "--boundary", "alpha", "--alpha", "50"])
    err = capsys.readouterr().err
    assert code == 2 and "alpha" in err and len(err.strip().splitlines()) == 1


def test_frs_exact_scheme_reaches_the_parabola(capsys):
    # no lag: constant pitch-up is a parabola, theta = u_hi T^2 / 2 and q = u_hi T, exact for
    # the exact scheme at any dt (1e-9: round-off); Euler at dt = 10 ms is 10 % high
    from sysid.models import load_model

    m = load_model("neutral", "none")
    u_hi = (m.M0 + m.M1 * 2 * (m.rotor_max_eRPM - m.rotor_min_eRPM)) / m.I_yy
    argv = ["frs", "--model", "neutral", "--actuator", "none", "--dt", "0.01", "--json"]
    main(argv + ["--scheme", "exact"])
    d = json.loads(capsys.readouterr().out)
    assert d["params"]["scheme"] == "exact"
    assert d["theta_max_deg"] == pytest.approx(np.degrees(0.5 * u_hi * 0.1**2), rel=1e-9)
    assert d["q_max_deg_s"] == pytest.approx(np.degrees(u_hi * 0.1), rel=1e-9)
    main(argv + ["--scheme", "euler"])
    euler = json.loads(capsys.readouterr().out)
    assert euler["theta_max_deg"] > 1.05 * d["theta_max_deg"]


def test_frs_two_switches(capsys):
    from reach.simulate import constant_input
    from sysid.models import load_model

    code = main(["frs", "--model", "neutral", "--switches", "2", "--n-traj", "300", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["params"]["switches"] == 2 and d["n_outside"] == 0
    # the constant-input corners are sampled with two switches too: the extremes are theirs
    up = constant_input(load_model("neutral"), 1, 0.1)
    assert d["theta_max_deg"] == pytest.approx(np.degrees(up.theta[0]), rel=1e-12)
