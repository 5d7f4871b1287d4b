"""Scale-out faults (issue 27 item 13): malformed addresses, listeners that are not Dask
schedulers, absurd worker counts, and a worker killed mid-run."""

import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from reach.executor import MAX_LOCAL_WORKERS, Executor, TaskFault
from reach.scheduler_address import parse_address, probe
from sysid.errors import InputError
from verification.cli import main

SWEEP = ["frs-sweep", "--models", "neutral", "--actuators", "none", "--T", "0.05",
         "--n-traj", "20"]


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:notaport", "udp://127.0.0.1:8786",
                                     "tcp://127.0.0.1", "tcp://127.0.0.1:99999999999999999999",
                                     "tcp://:8786", "garbage"])
def test_a_malformed_address_is_one_line_at_once(address, capsys):
    t0 = time.perf_counter()
    assert main(SWEEP + ["--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert "is invalid" in err and len(err.strip().splitlines()) == 1, err
    assert time.perf_counter() - t0 < 3.0


def test_a_garbage_environment_address_names_the_variable(monkeypatch, capsys):
    monkeypatch.setenv("SFE_SCHEDULER", "not an address")
    assert main(SWEEP) == 2
    err = capsys.readouterr().err
    assert "$SFE_SCHEDULER" in err and len(err.strip().splitlines()) == 1, err


def test_parse_address_keeps_a_good_one():
    assert parse_address(" tcp://10.0.0.5:8786 ") == "tcp://10.0.0.5:8786"


def _listener(mode: str):
    """A local TCP server that is not a Dask scheduler: silent, garbage or HTTP."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)

    def serve():
        conns = []
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            conns.append(c)
            if mode == "garbage":
                c.sendall(b"\xff" * 64)
            elif mode == "http":
                c.recv(100)
                c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")

    threading.Thread(target=serve, daemon=True).start()
    return srv, f"tcp://127.0.0.1:{srv.getsockname()[1]}"


@pytest.mark.parametrize("mode, needle", [("silent", "no Dask scheduler answered"),
                                          ("garbage", "does not speak the Dask protocol"),
                                          ("http", "does not speak the Dask protocol")])
def test_a_listener_that_is_not_a_scheduler_is_refused_within_the_timeout(mode, needle):
    srv, address = _listener(mode)
    try:
        t0 = time.perf_counter()
        with pytest.raises(InputError, match=needle):
            probe(address, 1.0)
        assert time.perf_counter() - t0 < 3.0
    finally:
        srv.close()


def test_worker_counts_are_capped():
    with pytest.raises(InputError, match=f"workers = {MAX_LOCAL_WORKERS + 1} is invalid"):
        Executor(workers=MAX_LOCAL_WORKERS + 1)
    with pytest.raises(InputError, match="workers"):
        Executor(workers=99999999999999999999)


def _cluster(port: int):
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                              "--port", str(port), "--no-dashboard"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker",
                               f"tcp://127.0.0.1:{port}", "--nthreads", "1", "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return sched, worker


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
@pytest.mark.parametrize("kill_nanny", [False, True])
def test_a_worker_killed_mid_run(kill_nanny):
    """The worker process is killed with -9 mid-run. Its nanny restarts it: the lost tasks run
    again and the results equal the serial ones. With the nanny killed too (a lost machine):
    the lost tasks fail as WorkerLost, a TaskFault (status 2), the finished ones are kept."""
    from ocp.double_integrator import time_to_origin

    port = _free_port()
    sched, worker = _cluster(port)
    tasks = [{"x1": 0.01 * i, "x2": 0.0} for i in range(400)]
    shared = {"u_lo": -1.0, "u_hi": 1.0}
    try:
        with Executor(scheduler=f"tcp://127.0.0.1:{port}", chunk=1,
                      connect_timeout_s=20) as ex:
            victim = next(iter(ex._connect().run(os.getpid).values()))
            if kill_nanny:
                threading.Timer(0.5, worker.kill).start()
            threading.Timer(0.5, os.kill, (victim, signal.SIGKILL)).start()
            if kill_nanny:
                ex.connect_timeout_s = 2.0
                with pytest.raises(TaskFault, match="WorkerLost"):
                    ex.map(time_to_origin, tasks, shared=shared)
            else:
                out = ex.map(time_to_origin, tasks, shared=shared)
                ref = [time_to_origin(**t, **shared) for t in tasks]
                assert all(str(a) == str(b) for a, b in zip(out, ref))
    finally:
        worker.kill()
        sched.kill()
