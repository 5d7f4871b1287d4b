"""Staged output sets and work limits (verification.io, verification.cli_common)."""

import argparse
import json
import os

import pytest

from sysid.errors import InputError, WorkSizeError
from verification import io
from verification.cli_common import check_work


def test_staged_moves_all_files_and_writes_manifest_last(tmp_path):
    out = tmp_path / "out"
    with io.staged(out) as d:
        io.write_text(d / "a.txt", "1")
        io.write_text(d / "sub" / "b.txt", "2")
        assert not (out / "a.txt").exists()                # nothing visible before the end
    assert (out / "a.txt").read_text() == "1" and (out / "sub" / "b.txt").read_text() == "2"
    assert json.loads((out / io.MANIFEST).read_text())["files"] == ["a.txt", "sub/b.txt"]
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_failed_set_leaves_the_old_one(tmp_path):
    out = tmp_path / "out"
    with io.staged(out) as d:
        io.write_text(d / "a.txt", "old")
    with pytest.raises(RuntimeError), io.staged(out) as d:
        io.write_text(d / "a.txt", "new")
        raise RuntimeError("disk full")
    assert (out / "a.txt").read_text() == "old" and (out / io.MANIFEST).exists()
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", io.MANIFEST]


def test_a_directory_in_the_way_refuses_before_moving_anything(tmp_path):
    out = tmp_path / "out"
    (out / "b.txt").mkdir(parents=True)
    with pytest.raises(InputError, match="not a regular file"), io.staged(out) as d:
        io.write_text(d / "a.txt", "1")
        io.write_text(d / "b.txt", "2")
    assert not (out / "a.txt").exists()


def test_empty_out_and_special_targets_are_refused(tmp_path):
    with pytest.raises(InputError, match="empty"), io.staged(""):
        pass
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="not a regular file"):
        io.write_text(fifo, "x")
    assert fifo.is_fifo()


def test_files_follow_the_umask(tmp_path):
    # the mode is fixed when verification.io is imported; compare with a plain open()
    plain = tmp_path / "plain"
    plain.write_text("x")
    io.write_text(tmp_path / "ours", "x")
    assert (os.stat(tmp_path / "ours").st_mode & 0o777) == (os.stat(plain).st_mode & 0o777)


def test_safe_name_stays_one_component():
    for bad in ("x/../../../escaped", "..", "/etc/passwd", "a\\b", ""):
        name = io.safe_name(bad)
        assert "/" not in name and "\\" not in name and not name.startswith(".") and name


def test_check_work_limits():
    args = argparse.Namespace(max_memory_gb=1.0, max_steps=1e6)
    check_work(args, "ok", memory_bytes=0.5e9, steps=1e6)
    with pytest.raises(WorkSizeError, match="--max-memory-gb"):
        check_work(args, "big", memory_bytes=2e9)
    with pytest.raises(WorkSizeError, match="--max-steps"):
        check_work(args, "long", steps=1e6 + 1)
    with pytest.raises(WorkSizeError):
        check_work(args, "overflow", steps=float("inf"))


@pytest.mark.parametrize("kind", ["fifo", "link-devnull", "link-dir", "link-fifo"])
def test_a_manifest_that_is_not_a_regular_file_is_never_replaced(tmp_path, kind):
    import os

    out = tmp_path / "out"
    out.mkdir()
    target = out / io.MANIFEST
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "link-devnull":
        target.symlink_to("/dev/null")
    elif kind == "link-dir":
        target.symlink_to(tmp_path)
    else:
        os.mkfifo(tmp_path / "pipe")
        target.symlink_to(tmp_path / "pipe")
    before = os.lstat(target)
    with pytest.raises(InputError, match="not a regular file"), io.staged(out) as d:
        io.write_text(d / "a.txt", "new")
    after = os.lstat(target)
    assert (before.st_mode, before.st_ino) == (after.st_mode, after.st_ino)
    assert not (out / "a.txt").exists()
