"""Output sets of the reachable-set commands: names built from model names stay inside --out,
every set is staged and complete with its manifest."""

import json

import pytest

from sysid.models import load_model
from verification.cli import main

EVIL = "x/../../../escaped"

COMMANDS = {
    "frs": ["frs", "--n-traj", "50"],
    "brs": ["brs", "--n-traj", "20", "--law", "thesis", "--t-max", "1"],
    "brs-map": ["brs-map", "--n", "7", "--theta", "-10", "10", "--q", "-100", "100"],
    "frs-tune": ["frs-tune", "--pc", "0.5", "--n-switch", "100", "--realizations", "2",
                 "--n-traj", "30"],
    "surfaces": ["surfaces"],
}


@pytest.fixture
def evil_model(tmp_path):
    text = load_model("neutral", "default").to_toml().replace('name = "neutral"',
                                                            f'name = "{EVIL}"')
    path = tmp_path / "evil.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_model_names_cannot_leave_out(capsys, tmp_path, evil_model, command):
    out = tmp_path / "a" / "b" / "out"
    argv = COMMANDS[command] + ["--model", str(evil_model), "--out", str(out), "--json"]
    assert main(argv) == 0
    capsys.readouterr()
    written = [p for p in tmp_path.rglob("*") if p.is_file() and p != evil_model]
    assert written and all(p.parent == out for p in written), written
    manifest = json.loads((out / "sfe-manifest.json").read_text())
    assert manifest["complete"] is True
    assert sorted(manifest["files"]) == sorted(p.name for p in written if p.name !=
                                               "sfe-manifest.json")
    assert not [p for p in out.iterdir() if p.name.startswith(".")]    # no staging left


def test_failed_write_leaves_no_partial_set(capsys, tmp_path):
    out = tmp_path / "out"
    (out / "frs.png").mkdir(parents=True)         # the figure's name is taken by a directory
    code = main(["frs", "--model", "neutral", "--n-traj", "50", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == ["frs.png"]       # nothing else written


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_empty_out_is_refused(capsys, tmp_path, monkeypatch, command):
    monkeypatch.chdir(tmp_path)                   # '' must not mean the current directory
    code = main(COMMANDS[command] + ["--model", "neutral", "--out", ""])
    err = capsys.readouterr().err
    assert code == 2 and "--out is empty" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_empty_out_is_refused_by_the_sweep(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(["frs-sweep", "--models", "neutral", "--actuators", "none", "--T", "0.05",
                 "--n-traj", "20", "--out", ""])
    assert code == 2 and "--out is empty" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
