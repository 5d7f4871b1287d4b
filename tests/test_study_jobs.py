"""Parts in forked workers (verification.study_jobs): every result arrives once, under its
own index, and a failure stops the run and is raised in the parent."""

import os

import pytest

from sysid.errors import InputError
from verification.study_jobs import WorkerLost, default_jobs, run_parallel, usable_cores


def square_and_pid(x):
    return x * x, os.getpid()


def fail_on_three(x):
    if x == 3:
        raise InputError("three is refused")
    return x


def test_every_task_comes_back_under_its_index_from_other_processes():
    got = {}
    run_parallel(square_and_pid, [(x,) for x in range(7)], 2,
                 lambda i, v: got.setdefault(i, v))
    assert {i: v[0] for i, v in got.items()} == {x: x * x for x in range(7)}
    assert os.getpid() not in {pid for _, pid in got.values()}


def test_a_failing_task_is_raised_in_the_parent():
    done = []
    with pytest.raises(InputError, match="three is refused"):
        run_parallel(fail_on_three, [(x,) for x in range(6)], 2, lambda i, v: done.append(v))
    assert 3 not in done


def exit_on_two(x):
    if x == 2:
        os._exit(3)                          # as if the kernel had killed the worker
    return x


def test_a_dead_worker_is_a_fault_of_the_machine_not_a_traceback():
    with pytest.raises(WorkerLost, match="worker process died .* run again to resume"):
        run_parallel(exit_on_two, [(x,) for x in range(4)], 2, lambda i, v: None)


def test_default_jobs(monkeypatch):
    from verification import study_jobs

    assert 1 <= default_jobs() <= min(2, usable_cores())
    monkeypatch.setattr(study_jobs, "can_fork", lambda: False)
    assert default_jobs() == 1


def test_the_heavy_tasks_are_parts_and_pieces():
    """The submission order names real parts and pieces (a misspelt name would silently go
    last)."""
    from verification.study import HEAVY_FIRST
    from verification.study_config import LOG_PART_NAMES, PART_NAMES, StudyConfig
    from verification.study_parts import SPLIT_PARTS

    tasks = {*PART_NAMES, *LOG_PART_NAMES}
    tasks |= {f"{n}.{p}" for n, split in SPLIT_PARTS.items() for p in split[0](StudyConfig())}
    assert set(HEAVY_FIRST) <= tasks
    assert len(set(HEAVY_FIRST)) == len(HEAVY_FIRST)


def test_a_split_part_run_in_pieces_is_the_part_run_whole(tmp_path, monkeypatch):
    """A part of ``SPLIT_PARTS`` run as pieces side by side is merged (once all are in,
    whatever order they finish in) into what the part gives run whole, and cached."""
    import time

    from verification import study
    from verification.study_config import PartResult, StudyConfig

    marker = tmp_path / "fast-is-done"

    def pieces(cfg):
        return ("slow", "fast")

    def piece(cfg, name, executor=None, wait=True):
        if name == "fast" and wait:
            marker.touch()
        elif wait:                              # side by side: finish after "fast"
            t0 = time.monotonic()
            while not marker.exists() and time.monotonic() - t0 < 60:
                time.sleep(0.01)
            time.sleep(0.2)
        return {"piece": name, "seed": cfg.seed}

    def merge(cfg, res):
        return PartResult({"frs": [res[p] for p in pieces(cfg)]})

    def whole(cfg, executor=None):
        return merge(cfg, {p: piece(cfg, p, wait=False) for p in pieces(cfg)})

    title, _, keys = study.PARTS["frs"]
    monkeypatch.setitem(study.PARTS, "frs", (title, whole, keys))
    monkeypatch.setitem(study.SPLIT_PARTS, "frs", (pieces, piece, merge))
    cfg = StudyConfig(parts=("frs",)).validate()
    logs: dict[int, list[str]] = {1: [], 2: []}
    out = {j: study.run_study(tmp_path / f"o{j}", cfg, log=logs[j].append, jobs=j)
           for j in (1, 2)}
    assert out[1]["frs"] == out[2]["frs"] == [{"piece": "slow", "seed": cfg.seed},
                                              {"piece": "fast", "seed": cfg.seed}]
    assert [m.split(":")[0] for m in logs[2][1:]] == ["frs.fast", "frs.slow"]
    assert len(list((tmp_path / "o2" / ".cache").glob("frs-*.json"))) == 1
