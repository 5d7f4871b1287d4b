"""The study's result set is replaced as a whole (issue 27 items 1 and 3)."""

import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from verification import io, result_set
from verification.cli import main

TINY = """
[study]
models = ["{model}"]
actuators = ["none"]
windows = [0.05]
n_traj = 40
parts = ["frs"]
"""


def _write_set(d: Path, tag: str, names=("a.txt", "b.txt")):
    for n in names:
        io.write_text(d / n, tag)
    io.write_text(d / "tables" / "t.csv", tag)


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _snapshot(d: Path) -> dict[str, str]:
    return {str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(d.rglob("*")) if p.is_file() and ".cache" not in p.parts}


@pytest.mark.parametrize("atomic", [True, False])
def test_swap_keeps_foreign_entries_and_drops_the_old_set(tmp_path, monkeypatch, atomic):
    if not atomic:
        monkeypatch.setattr(result_set, "_exchange", lambda a, b: False)
    out = tmp_path / "D"
    with result_set.replaced(out, owned=("a.txt", "b.txt", "tables")) as d:
        _write_set(d, "old")
    io.write_text(out / ".cache" / "part.json", "cached")
    io.write_text(out / "mine.txt", "user")
    with result_set.replaced(out, owned=("a.txt", "b.txt", "tables")) as d:
        _write_set(d, "new", names=("a.txt",))                # b.txt is not in the new set
    assert (out / "a.txt").read_text() == "new" and not (out / "b.txt").exists()
    assert (out / ".cache" / "part.json").read_text() == "cached"
    assert (out / "mine.txt").read_text() == "user"
    manifest = json.loads((out / io.MANIFEST).read_text())
    assert manifest["files"] == ["a.txt", "tables/t.csv"]
    assert [p.name for p in tmp_path.iterdir()] == ["D"]     # no swap directory left


def test_failure_before_the_swap_keeps_the_old_set(tmp_path):
    out = tmp_path / "D"
    with result_set.replaced(out, owned=("a.txt", "b.txt", "tables")) as d:
        _write_set(d, "old")
    before = _snapshot(out)
    with pytest.raises(KeyboardInterrupt), result_set.replaced(out, owned=("a.txt",)) as d:
        _write_set(d, "new")
        raise KeyboardInterrupt
    assert _snapshot(out) == before and [p.name for p in tmp_path.iterdir()] == ["D"]


@pytest.mark.parametrize("new_complete", [True, False])
def test_recover_finishes_a_swap_killed_between_the_renames(tmp_path, new_complete):
    out, pid = tmp_path / "D", _dead_pid()
    old, new = tmp_path / f".D.sfe-old-{pid}", tmp_path / f".D.sfe-new-{pid}"
    _write_set(old, "old")
    _write_set(new, "new")
    if new_complete:
        io.write_json(new / io.MANIFEST, {"complete": True})
    result_set.recover(out)
    assert (out / "a.txt").read_text() == ("new" if new_complete else "old")
    assert [p.name for p in tmp_path.iterdir()] == ["D"]


def test_a_live_runs_swap_directory_is_left_alone(tmp_path):
    out = tmp_path / "D"
    live = tmp_path / f".D.sfe-new-{os.getpid()}"
    _write_set(out, "old")
    _write_set(live, "new")
    result_set.recover(out)
    assert live.exists()


def test_an_edited_model_file_reruns_the_parts_that_use_it(tmp_path, fixed_code_hash):
    model = tmp_path / "m.toml"
    shutil.copy(Path(__file__).parents[1] / "sysid/data/configs/neutral.toml", model)
    cfg = tmp_path / "study.toml"
    cfg.write_text(TINY.format(model=model))
    out = tmp_path / "out"
    argv = ["study", "--out", str(out), "--config", str(cfg), "--quiet"]
    assert main(argv) == 0
    area = json.loads((out / "summary.json").read_text())["frs"][0]["area_rad2_s"]
    assert main(argv) == 0
    assert json.loads((out / "summary.json").read_text())["reused_parts"] == ["frs"]
    model.write_text("\n".join("I_yy = 0.001832"
                               if line.startswith("I_yy") else line
                               for line in model.read_text().splitlines()))
    assert main(argv) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["reused_parts"] == []
    assert s["frs"][0]["area_rad2_s"] < 0.9 * area         # twice the inertia: a smaller set


def _sfe(argv, **kw):
    """``sfe argv`` in a child process with Ctrl-C at its default, as in a terminal: a test run
    started from a background job inherits SIGINT ignored, which ``sfe`` rightly keeps (the
    kills would then never stop it)."""
    return subprocess.Popen([sys.executable, "-m", "verification.entry", *argv],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                            **kw)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_a_signal_anywhere_leaves_the_old_or_the_new_set(tmp_path, sig):
    """Kill the second run of a cached study at random moments: D is one set or the other.

    The moments are drawn from a bracket around the swap, narrowed after each kill (a kill
    that found the new set moves the bracket's end before it, one that found the old set its
    start after it), so the kills hit both sides however long a run takes on the machine."""
    cfg = tmp_path / "study.toml"
    cfg.write_text(TINY.format(model="neutral"))
    out, keep = tmp_path / "D", tmp_path / "old-set"
    argv = ["study", "--out", str(out), "--config", str(cfg), "--quiet"]
    assert _sfe(argv).wait() == 0
    shutil.copytree(out, keep, ignore=shutil.ignore_patterns(".cache"))
    old = _snapshot(out)
    t0 = time.perf_counter()
    assert _sfe(argv).wait() == 0                           # all parts reused: a new set
    duration = time.perf_counter() - t0
    new = _snapshot(out)
    assert old != new                                        # reused_parts differs
    rng, seen = random.Random(0), set()
    lo, hi = 0.25, 1.2                                       # fractions of a run's duration
    for _ in range(12):
        _restore(out, keep)
        assert _snapshot(out) == old
        p = _sfe(argv)
        f = rng.uniform(lo, hi)
        time.sleep(f * duration)
        p.send_signal(sig)
        rc, err = p.wait(), p.stderr.read().decode()
        result_set.recover(out)
        snap = _snapshot(out)
        assert snap in (old, new)
        seen.add("old" if snap == old else "new")
        lo, hi = (lo, max(f, lo + 0.02)) if snap == new else (min(f, hi - 0.02), hi)
        if sig == signal.SIGINT:
            assert rc in (0, 130), err
            assert rc == 0 or err.strip().endswith("interrupted"), err
        assert not [q for q in tmp_path.iterdir() if q.name.startswith(".D.")]
    assert seen == {"old", "new"}                           # the kills hit both sides
    _restore(out, keep)
    assert _sfe(argv).wait() == 0 and _snapshot(out) == new  # a resumed run: the clean set


def _restore(out: Path, keep: Path) -> None:
    """Put the first run's result set (kept in ``keep``) back into ``out``, keeping the cache."""
    for entry in list(out.iterdir()):
        if entry.name != ".cache":
            shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
    shutil.copytree(keep, out, dirs_exist_ok=True)
