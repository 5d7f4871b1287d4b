"""The decoded-log cache (sysid.log_cache): a second read of the same content comes from disk
and equals the decoding; another content, options or reader code is another entry; warnings
come again; a cache that is off or cannot be written changes nothing but the time."""

import dataclasses
import warnings

import numpy as np
import pytest

from sysid import log_cache, logs
from sysid.blackbox_writer import encode_blackbox
from sysid.logs import TruncatedLogWarning, read_log

N = 400


def _bytes(seed: int = 0) -> bytes:
    rng = np.random.default_rng(seed)
    k = np.arange(N)
    f = {"loopIteration": k, "time": 1_000_000 + 2000 * k,
         "gyroADC[0]": rng.integers(-500, 500, N), "gyroADC[1]": rng.integers(-900, 900, N),
         "gyroADC[2]": rng.integers(-300, 300, N), "rcCommand[3]": rng.integers(1070, 2000, N)}
    for i in range(4):
        f[f"motor[{i}]"] = rng.integers(140, 2047, N)
        f[f"eRPM[{i}]"] = rng.integers(0, 40000, N)
    return encode_blackbox(f, {"flightModeFlags": np.ones(N, int)},
                           {"motorOutput": "138,2047", "Firmware revision": "test"})


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache directory of the test's own, and the in-process memo cleared (so that
    every read goes through the disk cache)."""
    where = tmp_path / "cache"
    monkeypatch.setenv(log_cache.CACHE_ENV, str(where))
    logs._blackbox.cache_clear()
    yield where
    logs._blackbox.cache_clear()


def _equal(a, b) -> bool:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if x is None or y is None or not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


def _no_decoding(monkeypatch):
    def refuse(*a, **kw):
        raise AssertionError("decoded again instead of read from the cache")

    monkeypatch.setattr(logs, "read_blackbox", refuse)


def test_a_second_read_comes_from_disk_and_equals_the_decoding(tmp_path, cache, monkeypatch):
    path = tmp_path / "a.bfl"
    path.write_bytes(_bytes())
    first = read_log(path)
    assert len(list(cache.glob("*.log.pickle"))) == 1
    reference = logs.read_blackbox(path)                     # decoded here, without the cache
    assert _equal(first, reference)
    logs._blackbox.cache_clear()
    _no_decoding(monkeypatch)
    again = read_log(path)
    assert _equal(again, reference) and again.source == str(path)
    copy = tmp_path / "copy of a.bfl"                        # the same content elsewhere
    copy.write_bytes(path.read_bytes())
    assert read_log(copy).source == str(copy)


def test_content_options_and_reader_code_key_the_entry(tmp_path, cache, monkeypatch):
    path = tmp_path / "a.bfl"
    path.write_bytes(_bytes(0))
    read_log(path)
    read_log(path, input="motor")                            # other options: another entry
    assert len(list(cache.glob("*.log.pickle"))) == 2
    path.write_bytes(_bytes(1))                              # other content, same name
    logs._blackbox.cache_clear()
    assert _equal(read_log(path), logs.read_blackbox(path))
    assert len(list(cache.glob("*.log.pickle"))) == 3
    monkeypatch.setattr(log_cache, "_CODE", ["another reader"])
    logs._blackbox.cache_clear()
    read_log(path)
    assert len(list(cache.glob("*.log.pickle"))) == 4


def test_the_decodings_warnings_come_again_with_the_path(tmp_path, cache, monkeypatch):
    data = _bytes()
    path = tmp_path / "cut.bfl"
    path.write_bytes(data[: len(data) * 2 // 3 + 7])         # stops inside a frame
    with pytest.warns(TruncatedLogWarning, match="cut.bfl"):
        read_log(path)
    copy = tmp_path / "cut copy.bfl"
    copy.write_bytes(path.read_bytes())
    logs._blackbox.cache_clear()
    _no_decoding(monkeypatch)
    with pytest.warns(TruncatedLogWarning, match="cut copy.bfl"):
        read_log(copy)


def test_off_or_unwritable_changes_nothing_but_the_time(tmp_path, monkeypatch):
    path = tmp_path / "a.bfl"
    path.write_bytes(_bytes())
    reference = logs.read_blackbox(path)
    blocker = tmp_path / "not a directory"
    blocker.write_text("x")
    for setting in ("off", str(blocker / "cache")):
        monkeypatch.setenv(log_cache.CACHE_ENV, setting)
        logs._blackbox.cache_clear()
        with warnings.catch_warnings():
            warnings.simplefilter("error")                   # and no warning about it
            assert _equal(read_log(path), reference)
    assert blocker.read_text() == "x" and not list(tmp_path.rglob("*.log.pickle"))
    logs._blackbox.cache_clear()


def test_only_the_most_recent_entries_are_kept(tmp_path, cache, monkeypatch):
    monkeypatch.setattr(log_cache, "KEEP", 2)
    for seed in range(3):
        path = tmp_path / f"{seed}.bfl"
        path.write_bytes(_bytes(seed))
        read_log(path)
    assert len(list(cache.glob("*.log.pickle"))) == 2
    assert not list(cache.glob(".*.tmp"))


def test_the_default_directory_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.delenv(log_cache.CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert log_cache.cache_dir() == tmp_path / "sfe-workbench"
    monkeypatch.setenv(log_cache.CACHE_ENV, "OFF")
    assert log_cache.cache_dir() is None
