"""Every script in ``examples/`` runs as a user would run it and prints what it claims.

Each example runs in a fresh interpreter with an output directory argument; the numbers it
prints are then checked against references that do not come from the example's own code path
(published thesis numbers, closed forms, an independent integration, the bound on a grid's
resolution).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PNG = b"\x89PNG\r\n\x1a\n"
NUMBER = r"([-+]?\d+(?:\.\d*)?(?:e[-+]?\d+)?)"


def run_example(name: str, out: Path) -> str:
    """Run ``examples/name`` with ``out`` as its output directory; return its stdout."""
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONHASHSEED="0")
    env.pop("SFE_EXAMPLE_OUT", None)
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), str(out)], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"{name} exited {proc.returncode}:\n{proc.stderr}"
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc.stdout


def value(text: str, pattern: str) -> float:
    """The number that follows ``pattern`` (a regex) in ``text``."""
    match = re.search(pattern + r"\s*" + NUMBER, text)
    assert match, f"no {pattern!r} in the output:\n{text}"
    return float(match.group(1))


def figure(text: str) -> Path:
    match = re.search(r"^figure: (.+)$", text, re.M)
    assert match, f"no figure line in the output:\n{text}"
    path = Path(match.group(1))
    assert path.read_bytes()[:8] == PNG, f"{path} is not a PNG file"
    return path


def test_every_example_has_a_test():
    tested = {"own_model_frs.py", "exact_vs_ocp.py", "vectorized_recoveries.py",
              "grid_brs_double_integrator.py", "levelset_brs.py", "levelset_lumped_3d.py",
              "fit_synthetic_log.py", "protection_filter.py", "monitor_flight.py",
              "protect_replay.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_own_model_frs(tmp_path):
    out = run_example("own_model_frs.py", tmp_path)
    # thesis: 18.85 rad^2/s for neutral with the default lags at T = 0.1 s; M1 and M2 are
    # printed with 2-3 significant digits, so about 1 % difference is expected (science 1.4)
    assert value(out, r"neutral \(euler\): area_rad2_s =") == pytest.approx(18.85, rel=0.01)
    # my-quad is built mirror-symmetric (M0 = 0, M1 = M2, hover midway between the rotor
    # limits), so its extreme angles are opposite; 0.0015 deg = the printed 3 decimals
    lo = value(out, r"my-quad \(euler\): .*theta_min_deg =")
    hi = value(out, r"my-quad \(euler\): .*theta_max_deg =")
    assert hi > 0 and lo == pytest.approx(-hi, abs=0.0015)
    assert "actuator: file" in out                # the model file's own lags were kept
    assert (tmp_path / "my-quad.toml").is_file()
    assert figure(out).parent == tmp_path


def test_exact_vs_ocp(tmp_path):
    out = run_example("exact_vs_ocp.py", tmp_path)
    t_exact = value(out, r"exact: time_s =")
    t_ocp = value(out, r"ocp: time_s =")
    n = 60
    # inputs constant on N intervals are a subset of all inputs: the OCP cannot beat the
    # exact minimum (1e-6 s: the printed digits), and loses less than one interval t_f / N
    assert t_exact - 1e-6 <= t_ocp < t_exact * (1 + 1 / n)
    assert "status = Solve_Succeeded" in out
    assert out.count("target_theta_deg = 0.0") == 2  # both end at the same attitude
    figure(out)


def test_vectorized_recoveries(tmp_path):
    out = run_example("vectorized_recoveries.py", tmp_path)
    assert value(out, r"states:") == 10_000
    assert value(out, r"solved:") == 10_000
    # scipy's RK45 at rtol 1e-10 integrates the arcs to about 1e-9 rad; a wrong switch time
    # of even 1e-6 s misses hover by about |u| t dt = 1e-5 rad
    assert value(out, r"worst end-state error =") < 1e-7


def test_grid_brs_double_integrator(tmp_path):
    out = run_example("grid_brs_double_integrator.py", tmp_path)
    h = value(out, r"spacing")
    for T in (1.0, 1.5, 2.0):
        row = re.search(rf"^T = {T}: .*$", out, re.M)
        assert row, out
        assert value(row.group(0), r"nodes misclassified =") == 0
        # BRS(T) has area 2 T^3 / 3 and lies in the box |x1| <= T^2 / 2, |x2| <= T; it is
        # convex, so its perimeter is below the box's, and node counting misplaces at most
        # the cells along the perimeter: |error| <= h * perimeter
        area = value(row.group(0), r"area =")
        assert abs(area - 2 * T**3 / 3) <= h * 2 * (T**2 + 2 * T)
    figure(out)


def test_levelset_brs(tmp_path):
    out = run_example("levelset_brs.py", tmp_path)
    h = value(out, r"spacing")
    exact = value(out, r"exact area =")
    perimeter = value(out, r"perimeter =")
    # the disk's BRS contains the origin's BRS(1), whose area is 2/3
    assert exact > 2 / 3
    # a level-set solver places the set's boundary to within about one cell, so the area
    # error is at most h * perimeter / area
    bound = 100 * h * perimeter / exact
    for solver in ("time-dependent", "min-time"):
        assert value(out, rf"{solver}: .*area_error_pct =") < bound
    figure(out)


def test_levelset_lumped_3d(tmp_path):
    out = run_example("levelset_lumped_3d.py", tmp_path)
    assert value(out, r"exact nodes =") > 500
    # the time-dependent solver's dissipation only shrinks the set; the min-time solver with
    # exact arrivals misses fewer of the exact set's nodes
    td_missed = value(out, r"time-dependent: .*missed_pct =")
    assert value(out, r"time-dependent: .*extra_pct =") <= 1.0 < td_missed
    assert value(out, r"min-time: .*missed_pct =") < td_missed
    figure(out)


def test_fit_synthetic_log(tmp_path):
    out = run_example("fit_synthetic_log.py", tmp_path)
    for k in ("M0", "M1", "M2"):
        row = re.search(rf"^{k} = .*$", out, re.M)
        assert row, out
        fitted, std, true = (value(row.group(0), p) for p in (rf"{k} =", "std", "true"))
        # OLS on noisy data: (fitted - true) / std is about standard normal, so 4 std fails
        # a correct fit with probability 6e-5
        assert abs(fitted - true) <= 4 * std, row.group(0)
    taus = re.search(r"tau_s fitted = \[(.*)\], true = \[(.*)\]", out)
    assert taus, out
    fitted, true = ([float(x) for x in g.split(",")] for g in taus.groups())
    # a 1 kHz log holds each command from the start of its step: the lag fit is biased by
    # about dt / (2 tau) = 1 % (docs/sysid.md); 5 % also covers the noise
    assert fitted == pytest.approx(true, rel=0.05)
    assert value(out, r"FRS fitted: area_rad2_s =") > 0
    assert (tmp_path / "fitted.toml").is_file()


def test_protection_filter(tmp_path):
    out = run_example("protection_filter.py", tmp_path)
    # the example's own Athans-Falb formula: the protected flights never need more than
    # T_back to return, the same pilots unprotected do
    assert value(out, r"largest t\* with the filter \(Athans-Falb\) =") <= 0.6 + 1e-9
    assert value(out, r"largest t\* without it =") > 1.0
    assert 1.0 < value(out, r"interventions:") < 60.0
    assert figure(out).parent == tmp_path


def test_monitor_flight(tmp_path):
    out = run_example("monitor_flight.py", tmp_path)
    # each flip leaves the SFE once; the exact arcs end at hover (scipy, rtol 1e-10)
    assert re.search(r"in 2 excursions", out)
    assert value(out, r"worst end-state error =") < 1e-7
    assert 0.0 < value(out, r"largest t\* =") < 0.3
    assert figure(out).parent == tmp_path


def test_protect_replay(tmp_path):
    out = run_example("protect_replay.py", tmp_path)
    # the cut motor makes the unprotected flips unrecoverable within T_back = 0.25 s; the
    # filter keeps them recoverable, and scipy confirms the worst protected state's recovery
    assert value(out, r"unprotected: largest t\* =") > 0.25
    assert value(out, r"\nprotected: largest t\* =") <= 0.25 + 1e-9
    assert value(out, r"worst state: t\* =") <= 0.25 + 1e-9
    assert value(out, r"end-state error =") < 1e-7
    assert figure(out).parent == tmp_path
