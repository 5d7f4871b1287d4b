"""The envelope database's store keeps its integrity: checksums per cell, damaged cells named
and recomputed, one build at a time, near-duplicate nodes snapped (issue 27 item 13)."""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from reach.database import DatabaseConfig, Envelope, build_database
from sysid.errors import InputError
from verification.cli import main

ST = DatabaseConfig(T_forward=(0.05, 0.1), T_back=(0.15,), n_traj=60, nodes=11, K=120)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("store") / "env.zarr"
    build_database(path, x_c=(-0.2, 0.7), s=(1.0,), settings=ST)
    return path


def _chunk(path, var, i, j):
    """The file of cell (i, j) of ``var`` (zarr v3 layout, one chunk per cell)."""
    c = path / var / "c" / str(i) / str(j)
    return next(p for p in [c, *c.rglob("*")] if p.is_file())


DAMAGE = {
    "emptied": lambda f: f.write_bytes(b""),
    "deleted": lambda f: f.unlink(),
    "bit-flipped": lambda f: f.write_bytes(bytes([f.read_bytes()[0] ^ 0x10])
                                           + f.read_bytes()[1:]),
}


@pytest.mark.parametrize("var", ["support", "return_time", "params"])
@pytest.mark.parametrize("how", list(DAMAGE))
def test_a_damaged_chunk_is_refused_named_listed_and_rebuilt(tmp_path, store, how, var,
                                                            capsys):
    path = tmp_path / "env.zarr"
    shutil.copytree(store, path)
    DAMAGE[how](_chunk(path, var, 1, 0))
    with pytest.raises(InputError, match=r"damaged cells \(x_c=0.7, s=1\)"):
        Envelope(path)
    argv = ["envelope", "query", str(path), "--x-c", "-0.2", "--s", "1", "--T", "0.05",
            "--theta", "0", "--q", "0"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "x_c=0.7" in err and len(err.strip().splitlines()) == 1, err
    assert main(["envelope", "info", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["damaged_cells"] == [{"x_c_cm": 0.7, "s": 1.0}]
    res = build_database(path, x_c=(-0.2, 0.7), s=(1.0,), settings=ST)
    assert (res["computed"], res["reused"]) == (1, 1)
    fresh, again = Envelope(store), Envelope(path)
    assert np.array_equal(fresh.support, again.support) and not again.damaged


def test_a_store_missing_an_axis_or_its_settings_is_refused(tmp_path, store):
    for cut in ("s/zarr.json", "x_c"):
        path = tmp_path / cut.split("/")[0] / "env.zarr"
        shutil.copytree(store, path)
        p = path / cut
        shutil.rmtree(p) if p.is_dir() else p.unlink()
        with pytest.raises(InputError, match="missing .*" + cut.split("/")[0]):
            Envelope(path)
        with pytest.raises(InputError, match="missing"):
            build_database(path, x_c=(-0.2,), s=(1.0,), settings=ST)
    path = tmp_path / "nosettings" / "env.zarr"
    shutil.copytree(store, path)
    meta = json.loads((path / "zarr.json").read_text())
    del meta["attributes"]["settings"]
    (path / "zarr.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="settings"):
        Envelope(path)


def test_a_second_build_while_one_runs_is_refused(tmp_path, store):
    path = tmp_path / "env.zarr"
    shutil.copytree(store, path)
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        (tmp_path / ".env.zarr.lock").write_text(f"{holder.pid}\n")
        with pytest.raises(InputError, match=f"being built by process {holder.pid}"):
            build_database(path, x_c=(1.7,), s=(1.0,), settings=ST)
    finally:
        holder.kill()
        holder.wait()
    # the holder is gone: its lock is taken over, and released after the build
    res = build_database(path, x_c=(-0.2,), s=(1.0,), settings=ST)
    assert res["reused"] == 2 and not (tmp_path / ".env.zarr.lock").exists()


def test_two_builds_started_together_never_both_write(tmp_path):
    """Disjoint axes built by two processes at once: one refuses with status 2 (or waits for
    nothing), and the store holds every node of the build that reported success."""
    path = tmp_path / "env.zarr"
    cmd = [sys.executable, "-m", "verification.entry", "envelope", "build", str(path),
           "--s", "1", "--T-forward", "0.05", "--T-back", "0.15", "--n-traj", "60",
           "--nodes", "11", "--json"]
    procs = [subprocess.Popen(cmd + ["--x-c", *xs], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
             for xs in (("-0.2", "0.7"), ("-1.2", "1.7"))]
    outs = [(p.wait(), *p.communicate()) for p in procs]
    ok = [json.loads(o) for rc, o, _ in outs if rc == 0]
    refused = [e for rc, _, e in outs if rc == 2]
    assert ok and len(ok) + len(refused) == 2, outs
    assert all("being built by process" in e for e in refused)
    stored = set(Envelope(path).x_c.tolist())
    for r in ok:
        assert set(r["x_c"]) <= stored


def test_a_near_duplicate_node_is_the_node(tmp_path, store):
    path = tmp_path / "env.zarr"
    shutil.copytree(store, path)
    res = build_database(path, x_c=(-0.2000000001,), s=(1.0 + 1e-9,), settings=ST)
    assert res["x_c"] == [-0.2, 0.7] and res["s"] == [1.0] and res["computed"] == 0


def test_edited_settings_are_refused_with_one_line(tmp_path, store, capsys):
    path = tmp_path / "env.zarr"
    shutil.copytree(store, path)
    meta = json.loads((path / "zarr.json").read_text())
    meta["attributes"]["settings"]["n_traj"] = "many"
    (path / "zarr.json").write_text(json.dumps(meta))
    assert main(["envelope", "study", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "n_traj" in err and len(err.strip().splitlines()) == 1, err
    assert os.path.exists(path)
