"""The command-line contract under fault injection (issue 27 item 13): bad input is status 2
and one line on stderr, never a traceback or a silent acceptance."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from verification.cli import main

CONFIGS = Path(__file__).parents[1] / "sysid" / "data" / "configs"
OCP = ["compare-ocp", "--model", "neutral", "--n", "3", "--N", "10", "--N-list", "10",
       "--convergence-states", "1", "--per-motor-states", "0", "--starts", "analytic"]
LUMPED = ["verify", "levelset", "--system", "lumped", "--model", "neutral"]


def _files(tmp: Path) -> dict[str, Path]:
    (tmp / "binary.toml").write_bytes(b"\x00\xff\xfe\x89PNG")
    slow = (CONFIGS / "neutral.toml").read_text().replace(
        "hover_eRPM", "tau_s = [10.0, 10.0, 10.0, 10.0]\nhover_eRPM", 1)
    (tmp / "tau10.toml").write_text(slow)
    (tmp / "empty_windows.toml").write_text("[study]\nwindows = []\n")
    (tmp / "study5.toml").write_text("study = 5\n")
    return {p.stem: p for p in tmp.iterdir()}


CASES = {
    "method trailing colon": (OCP + ["--methods", "ms-rk4:"], "nothing after ':'"),
    "method trailing at": (OCP + ["--methods", "ms-rk4@"], "nothing after '@'"),
    "method empty item": (OCP + ["--methods", "ms-rk4,,ss-rk4"], "empty name"),
    "method huge sub-steps": (OCP + ["--methods", "ms-rk4x100000"], "K <= 64"),
    "levelset negative seed": (LUMPED + ["--seed", "-1"], "--seed"),
    "levelset huge grid": (LUMPED + ["--grids", "100000"], "--max-memory-gb"),
    "levelset binary model": (LUMPED + ["--model", "{binary}"], "not UTF-8"),
    "levelset slow lag": (LUMPED + ["--model", "{tau10}", "--grids", "11"], "faster lag"),
    "study empty windows": (["study", "--config", "{empty_windows}", "--out", "{tmp}/o"],
                            "windows: the list is empty"),
    "study not a table": (["study", "--config", "{study5}", "--out", "{tmp}/o"],
                          "must be a table"),
    "workers absurd": (["frs-sweep", "--models", "neutral", "--workers",
                        "99999999999999999999"], "--workers"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_fault_is_status_2_and_one_line(tmp_path, capsys, case):
    files = _files(tmp_path)
    argv, needle = CASES[case]
    argv = [a.format(tmp=tmp_path, **files) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1, err


def test_duplicate_grid_sizes_run_once(capsys):
    assert main(["verify", "levelset", "--quick", "--grids", "41", "41", "--json"]) == 0
    rows = [r for r in json.loads(capsys.readouterr().out)["rows"]
            if r["method"] == "time-dependent"]
    assert [r["N"] for r in rows] == [41, 41]             # one grid, its two windows


def test_closed_stdout_is_one_line_not_a_traceback():
    r = subprocess.run([sys.executable, "-m", "verification.entry", "simulate", "--model",
                        "neutral", "--input", "up", "--T", "0.02"], stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE, text=True, close_fds=True,
                       preexec_fn=lambda: __import__("os").close(1))
    assert r.returncode == 2 and "standard output is closed" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_an_altered_checkpoint_entry_runs_again(tmp_path, capsys):
    ck = tmp_path / "ck.json"
    argv = ["frs-tune", "--model", "neutral", "--T", "0.05", "--n-traj", "50",
            "--realizations", "2", "--pc", "0.5", "--n-switch", "100", "--checkpoint", str(ck),
            "--json"]
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out)
    data = json.loads(ck.read_text())
    for e in data["entries"].values():
        e["result"] = {"tampered": True}
    ck.write_text(json.dumps(data))
    assert main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    drop = ("wall_s",)
    assert {k: v for k, v in again.items() if k not in drop} == \
        {k: v for k, v in first.items() if k not in drop}


@pytest.mark.parametrize("col", ["q", "w1"])
def test_a_log_with_impossible_values_is_refused_by_validate(tmp_path, capsys, col):
    log = tmp_path / "synth.csv"
    assert main(["sysid", "synth", "--model", "neutral", "--duration", "12",
                 "--out", str(log)]) == 0
    lines = log.read_text().splitlines()
    head = next(i for i, ln in enumerate(lines) if ln and not ln.startswith("#"))
    j = lines[head].split(",").index(col)
    rows = [ln.split(",") for ln in lines[head + 1:]]
    for r in rows:
        r[j] = "1e300"
    log.write_text("\n".join(lines[: head + 1] + [",".join(r) for r in rows]) + "\n")
    capsys.readouterr()
    assert main(["validate", str(log), "--model", "neutral", "--n-traj", "20"]) == 2
    err = capsys.readouterr().err
    assert "implausible" in err and len(err.strip().splitlines()) == 1, err
    shutil.rmtree(tmp_path, ignore_errors=True)
