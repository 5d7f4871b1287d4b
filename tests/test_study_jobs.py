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


def test_default_jobs():
    assert default_jobs(sweeps_elsewhere=True) == 1
    assert 1 <= default_jobs(sweeps_elsewhere=False) <= min(2, usable_cores())


def test_the_heavy_parts_are_parts():
    """The submission order names real parts (a misspelt name would silently go last)."""
    from verification.study import HEAVY_FIRST
    from verification.study_config import LOG_PART_NAMES, PART_NAMES

    assert set(HEAVY_FIRST) <= set(PART_NAMES) | set(LOG_PART_NAMES)
    assert len(set(HEAVY_FIRST)) == len(HEAVY_FIRST)


def test_parts_at_once_need_fork(tmp_path, monkeypatch):
    """Where processes cannot fork, more than one job is refused before any part runs."""
    from verification import study

    monkeypatch.setattr(study, "can_fork", lambda: False)
    with pytest.raises(InputError, match="fork"):
        study.run_study(tmp_path / "o", study.load_study_config(None), jobs=2)
    assert not (tmp_path / "o").exists()
