"""The sweep executor (reach.executor): the same results on every backend, failures reported with
their parameters, resume from a results file, bad options as one-line errors.

One 2-worker LocalCluster is shared by the module (starting one costs seconds); the commands
reach it through ``--scheduler``, which is the remote-cluster path, and one test starts its own
through ``--workers``.
"""

from __future__ import annotations

import functools
import json
import logging
import sys

import cloudpickle
import pytest

import reach.dask_cluster as dask_cluster
import reach.dask_map as dask_map
import reach.executor as executor_mod
import reach.frs_tuning as frs_tuning
import reach.task_keys as task_keys
from reach.executor import Executor, ResultStore, TaskError, task_seed
from reach.frs_tuning import tune
from sysid import InputError, load_model
from verification.cli import main

#: one xdist worker runs this module, so its module fixtures are built once
pytestmark = pytest.mark.xdist_group("executor")


@pytest.fixture(scope="module")
def scheduler():
    """Address of a local 2-worker cluster (processes, one thread each)."""
    from distributed import LocalCluster

    # the workers cannot import this test module: send its functions by value
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.CRITICAL)
    yield cluster.scheduler_address
    cluster.close()
    cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


def run_json(capsys, argv):
    code = main(argv + ["--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def without_timings(obj):
    if isinstance(obj, dict):
        return {k: without_timings(v) for k, v in obj.items() if not k.startswith("wall_s")}
    if isinstance(obj, list):
        return [without_timings(v) for v in obj]
    return obj


TUNE = ["frs-tune", "--model", "aft", "--pc", "0.01", "0.5", "--n-switch", "50", "100",
        "--realizations", "3", "--n-traj", "150"]
SWEEP = ["frs-sweep", "--models", "neutral", "forward", "--actuators", "none", "default",
         "--T", "0.05", "0.1", "--n-traj", "150"]


def test_frs_tune_is_the_same_on_a_cluster(capsys, scheduler):
    serial = run_json(capsys, TUNE)
    assert run_json(capsys, TUNE + ["--scheduler", scheduler]) == serial


def test_frs_sweep_is_the_same_on_a_cluster_and_one_local_worker(capsys, scheduler):
    serial = run_json(capsys, SWEEP)
    assert run_json(capsys, SWEEP + ["--scheduler", scheduler]) == serial
    assert run_json(capsys, SWEEP + ["--workers", "1"]) == serial


def test_verify_frs_mc_is_the_same_on_a_cluster(capsys, scheduler):
    argv = ["verify", "frs-mc", "--quick", "--realizations", "2"]
    serial = without_timings(run_json(capsys, argv))
    assert without_timings(run_json(capsys, argv + ["--scheduler", scheduler])) == serial


@pytest.mark.parametrize("argv", [["verify", "brs-grid", "--quick"],
                                  ["verify", "levelset", "--quick", "--grids", "41", "61"],
                                  ["verify", "levelset", "--system", "lumped", "--model",
                                   "neutral", "--grids", "21", "25"]],
                         ids=["brs-grid", "levelset", "levelset-lumped"])
def test_verify_grids_are_the_same_on_a_cluster(capsys, scheduler, argv):
    serial = without_timings(run_json(capsys, argv))
    assert without_timings(run_json(capsys, argv + ["--scheduler", scheduler])) == serial


def test_many_small_tasks_come_back_complete_and_in_order(scheduler):
    # 600 tasks of microseconds are sent in chunks; the order must survive the reassembly
    tasks = [{"seed": i} for i in range(600)]
    with Executor(scheduler=scheduler) as ex:
        got = ex.map(task_seed, tasks)
    assert got == [task_seed(i) for i in range(600)]


def test_the_executor_leaves_dasks_global_scheduler_alone(scheduler):
    # its client is not dask's default: during and after a map, dask computations elsewhere
    # (an xarray write, say) keep their own scheduler
    import dask

    before = dask.config.get("scheduler", None)
    with Executor(scheduler=scheduler) as ex:
        assert ex.map(task_seed, [{"seed": 1}]) == [task_seed(1)]
        assert dask.config.get("scheduler", None) == before
    assert dask.config.get("scheduler", None) == before


def test_a_settings_numbers_do_not_depend_on_the_rest_of_the_grid():
    # per-task seeds: one setting alone gives the row it has inside a larger grid
    m = load_model("neutral")
    kw = {"T_forward": 0.05, "n_traj": 100, "realizations": 2}
    full = tune(m, pc_grid=[0.01, 0.5], nswitch_grid=[50.0, 100.0], **kw)["rows"]
    alone = tune(m, pc_grid=[0.5], nswitch_grid=[100.0], **kw)["rows"]
    assert alone == [r for r in full if (r["p_c"], r["n_switch_pct"]) == (0.5, 100.0)]


def _flaky(x: int, flag: str, log: str) -> int:
    """Fails for x == 3 while the file ``flag`` exists; logs every computation to ``log``."""
    import os

    with open(log, "a") as fh:
        fh.write(f"{x}\n")
    if x == 3 and os.path.exists(flag):
        raise ValueError(f"flag present for x = {x}")
    return 10 * x


def test_a_failing_task_is_reported_the_others_finish_and_a_rerun_does_only_it(tmp_path,
                                                                               scheduler):
    flag, log, store = tmp_path / "flag", tmp_path / "log", tmp_path / "results.json"
    flag.write_text("")
    shared = {"flag": str(flag), "log": str(log)}
    tasks = [{"x": x} for x in range(6)]
    with Executor(scheduler=scheduler, chunk=3) as ex:     # x = 4, 5 share x = 3's chunk
        with pytest.raises(TaskError) as err:
            ex.map(_flaky, tasks, shared=shared, store=store)
        msg = str(err.value)
        assert "1 of 6 tasks failed (5 finished" in msg and "x=3" in msg and "ValueError" in msg
        assert [f.task for f in err.value.failures] == [{"x": 3}]
        assert len(ResultStore(store)) == 5                  # the others were kept
        flag.unlink()
        log.write_text("")
        assert ex.map(_flaky, tasks, shared=shared, store=store) == [10 * x for x in range(6)]
    assert log.read_text().split() == ["3"]                  # only the missing task ran


def _die_once(x: int, flag: str) -> int:
    """Kills its worker process the first time x == 2 runs (as a crash or the OOM killer)."""
    import os

    if x == 2 and not os.path.exists(flag):
        open(flag, "w").close()
        os._exit(1)
    return x * x


def test_a_lost_worker_is_replaced_and_its_task_run_again(tmp_path, scheduler):
    with Executor(scheduler=scheduler) as ex:
        got = ex.map(_die_once, [{"x": x} for x in range(5)], shared={"flag": str(tmp_path / "f")})
    assert got == [0, 1, 4, 9, 16] and (tmp_path / "f").exists()


def test_a_rerun_after_a_partial_results_file_computes_only_the_missing(capsys, tmp_path,
                                                                        monkeypatch):
    ck = tmp_path / "tune.json"
    full = run_json(capsys, TUNE + ["--checkpoint", str(ck)])
    data = json.loads(ck.read_text())
    keys = sorted(data["entries"])
    assert len(keys) == 4
    for k in keys[:2]:                                       # as if interrupted after two
        del data["entries"][k]
    ck.write_text(json.dumps(data))
    calls = []

    @functools.wraps(frs_tuning._setting)                  # same name, hence same task keys
    def counting(*a, **kw):
        calls.append((kw["p_c"], kw["n_switch"]))
        return counting.__wrapped__(*a, **kw)

    monkeypatch.setattr(frs_tuning, "_setting", counting)
    assert run_json(capsys, TUNE + ["--checkpoint", str(ck)]) == full
    assert len(calls) == 2 and len(json.loads(ck.read_text())["entries"]) == 4


@pytest.mark.parametrize("error", [MemoryError, ZeroDivisionError])
def test_a_failed_setting_of_sfe_frs_tune(capsys, monkeypatch, error):
    # a fault of the machine is status 2 and one line naming the task; a bug keeps its traceback
    @functools.wraps(frs_tuning._setting)
    def failing(*a, **kw):
        if kw["p_c"] == 0.5 and kw["n_switch"] == 50.0:
            raise error("injected")
        return failing.__wrapped__(*a, **kw)

    monkeypatch.setattr(frs_tuning, "_setting", failing)
    if error is MemoryError:
        code = main(TUNE)
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1
        assert "1 of 4 tasks failed (3 finished)" in err
        assert "p_c=0.5, n_switch=50.0: MemoryError: injected" in err
    else:
        with pytest.raises(TaskError, match="p_c=0.5, n_switch=50.0") as exc:
            main(TUNE)
        assert isinstance(exc.value.__cause__, ZeroDivisionError)


def _interrupt_at_3(x: int) -> int:
    if x == 3:
        raise KeyboardInterrupt
    return x


def test_ctrl_c_keeps_what_finished_in_a_complete_results_file(tmp_path):
    store = tmp_path / "r.json"
    with pytest.raises(KeyboardInterrupt):
        Executor().map(_interrupt_at_3, [{"x": x} for x in range(6)], store=store)
    data = json.loads(store.read_text())                     # valid JSON, not a fragment
    assert sorted(e["result"] for e in data["entries"].values()) == [0, 1, 2]
    assert list(tmp_path.iterdir()) == [store]               # no temp file left behind


@pytest.mark.parametrize("extra,needle", [
    (["--workers", "0"], "--workers"),
    (["--workers", "-3"], "--workers"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "not allowed with"),
    (["--scheduler", ""], "--scheduler"),
    (["--scheduler", "nonsense"], "scheduler address 'nonsense' is invalid"),
    (["--scheduler", "tcp://127.0.0.1:1"], "no Dask scheduler answered at tcp://127.0.0.1:1"),
])
def test_bad_executor_options(capsys, monkeypatch, extra, needle):
    monkeypatch.setattr(dask_cluster, "CONNECT_TIMEOUT_S", 1.0)   # a closed port: no hang
    code = main(TUNE + extra)
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_the_environment_names_the_scheduler(capsys, monkeypatch):
    monkeypatch.setattr(dask_cluster, "CONNECT_TIMEOUT_S", 1.0)
    monkeypatch.setenv(executor_mod.SCHEDULER_ENV, "tcp://127.0.0.1:1")
    code = main(TUNE)
    err = capsys.readouterr().err
    assert code == 2 and "tcp://127.0.0.1:1" in err and len(err.strip().splitlines()) == 1


def test_workers_of_another_version_are_refused(scheduler, monkeypatch):
    # this process pretends to be another release; the workers answer with their own
    real = dask_cluster.workbench_version
    fake = functools.wraps(real)(lambda: "0")    # sent by reference: a worker runs the real one
    monkeypatch.setattr(dask_cluster, "workbench_version", fake)
    monkeypatch.setattr(task_keys, "workbench_version", fake)
    with pytest.raises(InputError, match=r"runs sfe-workbench .*, this machine 0$"):
        Executor(scheduler=scheduler).__enter__()


def test_a_checkpoint_that_is_not_a_results_file_is_refused(capsys, tmp_path):
    bad = tmp_path / "other.json"
    bad.write_text('{"rows": []}\n')
    code = main(TUNE + ["--checkpoint", str(bad)])
    err = capsys.readouterr().err
    assert code == 2 and "not a results file" in err and len(err.strip().splitlines()) == 1
    assert bad.read_text() == '{"rows": []}\n'               # and left as it was


def test_chunks_keep_the_overhead_below_its_budget():
    # the chunk's work is at least overhead / fraction, unless the load balance caps it
    from collections import deque

    f, o = dask_map.OVERHEAD_FRACTION, dask_map.TASK_OVERHEAD_S
    for t in (1e-6, 1e-4, 1e-3, 0.02, 1.0):
        for remaining, threads in ((10, 2), (10_000, 2), (1_000_000, 16)):
            n = dask_map.chunk_size(None, deque([t] * 5), remaining, threads)
            cap = -(-remaining // (threads * dask_map.IN_FLIGHT_PER_THREAD))
            assert n >= 1 and (o <= f * n * t * (1 + 1e-12) or n == cap)


def test_study_parts_are_the_same_on_a_cluster(scheduler, capsys, tmp_path):
    # the study's sweep parts (FRS, windows, tuning), serial and on the 2-worker cluster with
    # two parts at once (workers from a fork server, each with its own client), into separate
    # directories (no cache shared); the verification part's experiments are compared on the
    # cluster one by one above
    cfg = tmp_path / "s.toml"
    cfg.write_text('parts = ["frs", "windows", "tuning"]\n'
                   'models = ["neutral", "forward"]\nactuators = ["none", "default"]\n'
                   "windows = [0.05, 0.1]\nn_traj = 200\ntune_pc = [0.1, 0.5]\n"
                   "tune_nswitch = [100.0]\ntune_realizations = 2\ntune_n_traj = 100\n")
    runs = []
    for i, extra in enumerate((["--jobs", "1"], ["--scheduler", scheduler, "--jobs", "2"])):
        s = run_json(capsys, ["study", "--config", str(cfg), "--out", str(tmp_path / f"o{i}"),
                              "--quiet"] + extra)
        runs.append(without_timings(s))
    assert runs[0] == runs[1]
