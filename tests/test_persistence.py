"""Guarantees that must keep holding: reproducible outputs, resumable and clean interruption,
pure JSON on stdout, the umask, and refusal of output targets that are not regular files.

Most tests run ``sfe`` as a separate process, because what they check (environment variables
read at start-up, signals, the umask, file descriptors) belongs to a process.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

#: one xdist worker runs this module, so its module fixtures are built once
pytestmark = pytest.mark.xdist_group("persistence")


def _console_script() -> list[str]:
    """The ``sfe`` console script's command line (its entry point, run by this Python)."""
    from importlib.metadata import entry_points

    (ep,) = entry_points(group="console_scripts", name="sfe")
    module, func = ep.value.split(":")
    return [sys.executable, "-c", f"import sys; from {module} import {func}; sys.exit({func}())"]


SFE = _console_script()

#: a small study: two cheap parts and the return times (the slowest of the three)
TINY = """
[study]
models = ["neutral", "forward"]
actuators = ["none", "default"]
windows = [0.05, 0.1]
n_traj = 200
brs_n_traj = 30
parts = ["frs", "windows", "brs"]
"""
#: keys whose values are timings, which differ between runs by nature
TIMING = re.compile(r"wall|solve_s|build_s")


@pytest.fixture(scope="module", autouse=True)
def snapshot(tmp_path_factory):
    """A copy of the packages as they are now, imported by every child process: the study's
    cache is keyed by a hash of the sources, so runs compared here must see the same code."""
    import shutil

    from verification.study import PACKAGES

    root = Path(__file__).resolve().parents[1]
    snap = tmp_path_factory.mktemp("snapshot")
    for pkg in PACKAGES:           # numba's caches too: their stamps (mtime, size) still match
        shutil.copytree(root / pkg, snap / pkg, ignore=shutil.ignore_patterns("*.pyc"))
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = str(snap) + (os.pathsep + old if old else "")
    CHILD_CWD[:] = [snap]            # `python -c` puts its working directory first on the path
    yield snap
    if old is None:
        del os.environ["PYTHONPATH"]
    else:
        os.environ["PYTHONPATH"] = old


CHILD_CWD: list[Path] = []


def popen(argv, **kw) -> subprocess.Popen:
    """Start ``sfe argv`` in a child process (pipes for stdout and stderr), with Ctrl-C at its
    default as in a terminal: a run from a background job inherits SIGINT ignored, which ``sfe``
    rightly keeps."""
    kw.setdefault("cwd", CHILD_CWD[0])
    return subprocess.Popen(SFE + [str(a) for a in argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **kw)


def sfe(argv, *, env=None, umask=None, timeout=600, **kw) -> subprocess.CompletedProcess:
    """Run ``sfe argv`` in a child process (environment ``env`` added to ours)."""
    full_env = {**os.environ, **(env or {})}
    pre = (lambda: os.umask(umask)) if umask is not None else None
    kw.setdefault("cwd", CHILD_CWD[0])
    return subprocess.run(SFE + [str(a) for a in argv], env=full_env, preexec_fn=pre,
                          capture_output=True, text=True, timeout=timeout, **kw)


def untimed(obj):
    """``obj`` without timing entries (recursively)."""
    if isinstance(obj, dict):
        return {k: untimed(v) for k, v in obj.items() if not TIMING.search(k)}
    if isinstance(obj, list):
        return [untimed(v) for v in obj]
    return obj


def output_set(out: Path) -> dict[str, object]:
    """Every file of a study's output set (cache and manifest excluded), timings removed."""
    files = {}
    for p in sorted(out.rglob("*")):
        rel = p.relative_to(out).as_posix()
        if not p.is_file() or rel.startswith(".cache/") or rel == "sfe-manifest.json":
            continue
        if p.suffix == ".json":
            files[rel] = untimed({k: v for k, v in json.loads(p.read_text()).items()
                                  if k != "reused_parts"})
        else:
            files[rel] = p.read_bytes()
    return files


def leftovers(root: Path) -> list[str]:
    """Temporary files and staging directories anywhere under ``root``."""
    return [str(p) for p in root.rglob("*")
            if p.name.endswith(".tmp") or p.name.startswith(".sfe-staging-")]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, snapshot):
    """The tiny study's config and an uninterrupted reference run of it."""
    root = tmp_path_factory.mktemp("tiny")
    cfg = root / "tiny.toml"
    cfg.write_text(TINY)
    ref = root / "ref"
    r = sfe(["study", "--config", cfg, "--out", ref, "--quiet"])
    assert r.returncode == 0, r.stderr
    return cfg, ref


@pytest.mark.parametrize("env, args", [
    ({"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
      "PYTHONHASHSEED": "12345"}, []),
    ({}, ["--jobs", "1"]),
], ids=["one-thread-and-hashseed", "serial"])
def test_same_seed_same_study(tiny, tmp_path, env, args):
    """The same files with one BLAS thread and another hash seed (together: a dependence on
    either shows), or with the parts run one at a time (the reference runs 2 at a time on a 2-core
    machine)."""
    cfg, ref = tiny
    r = sfe(["study", "--config", cfg, "--out", tmp_path / "o", "--quiet", *args], env=env)
    assert r.returncode == 0, r.stderr
    mine, theirs = output_set(tmp_path / "o"), output_set(ref)
    assert mine.keys() == theirs.keys() and "summary.json" in mine
    for name in mine:
        assert mine[name] == theirs[name], name


def test_same_seed_same_json_across_threads_and_hashseed():
    argv = ["frs", "--model", "neutral", "--T", "0.05", "--n-traj", "300", "--json"]
    runs = [sfe(argv, env=e) for e in ({}, {"OMP_NUM_THREADS": "1"},
                                       {"PYTHONHASHSEED": "987"})]
    assert all(r.returncode == 0 for r in runs)
    first, *rest = (untimed(json.loads(r.stdout)) for r in runs)
    assert all(x == first for x in rest)


def _wait_for(pattern: str, where: Path, proc, timeout: float = 300.0) -> None:
    t0 = time.monotonic()
    while not list(where.glob(pattern)):
        assert proc.poll() is None, "the study ended before the signal could be sent"
        assert time.monotonic() - t0 < timeout
        time.sleep(0.005)


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGKILL, -9)],
                         ids=["SIGINT", "SIGKILL"])
def test_resume_after_interrupt_matches_uninterrupted(tiny, tmp_path, sig, code):
    cfg, ref = tiny
    out = tmp_path / "o"
    proc = popen(["study", "--config", cfg, "--out", out, "--quiet"])
    _wait_for("frs-*.json", out / ".cache", proc)          # the first part is finished
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code
    assert not (out / "sfe-manifest.json").exists() and not (out / "report.md").exists()
    if sig == signal.SIGINT:
        assert err.strip() == "sfe study: interrupted"
        assert leftovers(tmp_path) == []                    # cleaned up on Ctrl-C
    cached = sorted(p.name for p in (out / ".cache").iterdir())
    r = sfe(["study", "--config", cfg, "--out", out, "--json"])
    assert r.returncode == 0, r.stderr
    assert "frs" in json.loads(r.stdout)["reused_parts"], (cached, err)
    assert output_set(out) == output_set(ref)
    assert leftovers(tmp_path) == []                        # nothing left after the resume
    manifest = json.loads((out / "sfe-manifest.json").read_text())
    assert {"summary.json", "report.md", "report.html"} <= set(manifest["files"])


def _wait_until_imports_start(proc, timeout: float = 60.0) -> None:
    """Wait until the child maps numpy's extension modules: the interpreter is up, the
    workbench's own code runs and the heavy imports have begun."""
    maps = Path(f"/proc/{proc.pid}/maps")
    t0 = time.monotonic()
    while "numpy" not in maps.read_text():
        assert proc.poll() is None and time.monotonic() - t0 < timeout
        time.sleep(0.002)


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc")
@pytest.mark.parametrize("delay", [0.0, 0.05, 0.1, 0.2, 0.4])
def test_sigint_during_startup_is_one_line_and_130(tmp_path, delay):
    """Ctrl-C while the libraries are imported (and just after): 130 and one line."""
    proc = popen(["study", "--out", tmp_path / "o", "--quiet"])
    _wait_until_imports_start(proc)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert err.strip().endswith("interrupted") and out == ""


@pytest.mark.parametrize("mask,mode", [(0o022, 0o644), (0o077, 0o600)])
def test_output_files_respect_the_umask(tiny, tmp_path, mask, mode):
    cfg, _ = tiny
    one = tmp_path / "one.toml"
    one.write_text(cfg.read_text().replace('parts = ["frs", "windows", "brs"]',
                                           'parts = ["frs"]'))
    out = tmp_path / "o"
    r = sfe(["study", "--config", one, "--out", out, "--quiet"], umask=mask)
    assert r.returncode == 0, r.stderr
    files = [p for p in out.rglob("*") if p.is_file()]
    assert len(files) >= 5
    assert {stat.S_IMODE(p.stat().st_mode) for p in files} == {mode}


# --- stdout is pure JSON with --json ----------------------------------------------------------

def _json_commands() -> list[str]:
    """Every ``sfe`` command (nested ones as 'sysid fit') that has a ``--json`` option."""
    from verification.cli import build_parser

    found = []

    def walk(p, prefix):
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if subs:
            for name, sp in subs[0].choices.items():
                walk(sp, prefix + [name])
        elif any("--json" in a.option_strings for a in p._actions):
            found.append(" ".join(prefix))

    walk(build_parser(), [])
    return found


LOG = "{tmp}/log.csv"
#: the rate settings `sfe protect` needs in a blackbox header
RATE_HEADERS = {"rc_rates": "100,100,100", "rc_expo": "0,0,0", "rates": "70,70,70",
                "rates_type": "0", "pitchPID": "50,50,27", "pidsum_limit": "500"}
#: cheap arguments for every command with --json ({tmp}: a scratch directory)
CHEAP = {
    "brs": "--model neutral --T 0.05 --n-traj 8 --law optimal",
    "brs-map": "--model neutral --n 9",
    "compare-ocp": "--model neutral --n 3 --N 10 --N-list 10 --convergence-states 1 "
                   "--per-motor-states 0 --methods ms-rk4 --starts analytic",
    "envelope build": "{tmp}/new.zarr --x-c -0.2 --s 1 --T-forward 0.05 --T-back 0.1 "
                      "--n-traj 20 --nodes 11",
    "envelope info": "{tmp}/db.zarr",
    "envelope query": "{tmp}/db.zarr --x-c -0.2 --s 1 --T 0.04 --theta 0 --q 0",
    "envelope sfe": "--model neutral --n-traj 30 --nodes 21 --T-back 0.15",
    "envelope study": "{tmp}/db.zarr",
    "frs": "--model neutral --T 0.05 --n-traj 50",
    "frs-sweep": "--models neutral --actuators none --T 0.05 --n-traj 50",
    "frs-tune": "--model neutral --T 0.05 --n-traj 50 --realizations 2 --pc 0.5 --n-switch 100",
    "levelset": "--set brs --grid 21 --T 0.2",
    "models": "",
    "monitor": LOG + " --model neutral --n-traj 20",
    "protect": "{tmp}/rates.bfl --model neutral --start 1 --end 1.3",
    "recover": "--model neutral --theta 10 --q 100",
    "simulate": "--model neutral --input up --T 0.02",
    "study": "--config {tmp}/one.toml --out {tmp}/study",
    "surfaces": "--out {tmp}/surfaces",
    "sysid synth": "--model neutral --duration 12 --out " + LOG,
    "sysid fit": LOG,
    "sysid actuator": LOG,
    "sysid stepwise": LOG + " --max-order 2",
    "validate": LOG + " --model neutral --n-traj 20",
    "verify brs-grid": "--quick",
    "verify frs-mc": "--quick --realizations 2",
    "verify levelset": "--quick",
    "verify ocp": "--quick --n 3 --no-per-motor",
}
SLOW = {"verify all": "--quick --out {tmp}/all"}


def test_every_json_command_has_a_cheap_case():
    assert set(_json_commands()) == set(CHEAP) | set(SLOW)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory, snapshot):
    tmp = tmp_path_factory.mktemp("json")
    (tmp / "one.toml").write_text(TINY.replace('parts = ["frs", "windows", "brs"]',
                                               'parts = ["frs"]'))
    r = sfe(["sysid", "synth"] + CHEAP["sysid synth"].format(tmp=tmp).split())
    assert r.returncode == 0, r.stderr
    from reach.synthetic_log import ManoeuvreConfig, fly_manoeuvres
    from sysid.models import load_model

    flips = fly_manoeuvres(load_model("neutral"), 1, ManoeuvreConfig(n=1, settle_s=0.5))
    (tmp / "rates.bfl").write_bytes(flips.blackbox_bytes(headers=RATE_HEADERS))
    from reach.database import DatabaseConfig, build_database

    build_database(tmp / "db.zarr", x_c=(-0.2,), s=(1.0,),
                   settings=DatabaseConfig(T_forward=(0.03, 0.05), T_back=(0.1,), n_traj=20,
                                       nodes=11, K=180))
    return tmp


def _check_pure_json(code: int, stdout: str, stderr: str) -> None:
    assert code == 0, stderr
    doc = json.loads(stdout)                # the whole of stdout is one JSON document
    assert isinstance(doc, dict)
    assert stdout.strip().startswith("{") and stdout.strip().endswith("}")


@pytest.fixture(scope="module")
def json_runs(scratch):
    """Every cheap ``--json`` command, run one after the other in one child process
    (``tests/cli_batch.py``: each with its own stdout and stderr at the descriptor level)."""
    spec = {c: c.split() + CHEAP[c].format(tmp=scratch).split() + ["--json"] for c in CHEAP}
    (scratch / "batch.json").write_text(json.dumps(spec))
    batch = Path(__file__).with_name("cli_batch.py")
    r = subprocess.run([sys.executable, str(batch), str(scratch / "batch.json"),
                        str(scratch / "batch-out.json")], cwd=CHILD_CWD[0],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    return json.loads((scratch / "batch-out.json").read_text())


@pytest.mark.parametrize("command", sorted(CHEAP))
def test_json_stdout_is_pure(json_runs, command):
    _check_pure_json(*json_runs[command])


@pytest.mark.slow
@pytest.mark.parametrize("command", sorted(SLOW))
def test_json_stdout_is_pure_slow(scratch, command):
    r = sfe(command.split() + SLOW[command].format(tmp=scratch).split() + ["--json"])
    _check_pure_json(r.returncode, r.stdout, r.stderr)


# --- output targets ---------------------------------------------------------------------------

def _one_line_status_2(r: subprocess.CompletedProcess, needle: str) -> None:
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert needle in r.stderr


@pytest.mark.parametrize("kind,name", [("directory", "report.html"), ("fifo", "summary.json"),
                                       ("fifo", "sfe-manifest.json")])
def test_study_refuses_a_target_that_is_not_a_regular_file(tiny, tmp_path, kind, name):
    cfg, _ = tiny
    out = tmp_path / "o"
    out.mkdir()
    target = out / name
    if kind == "directory":
        target.mkdir()
    else:
        os.mkfifo(target)
    r = sfe(["study", "--config", cfg, "--out", out, "--quiet"], timeout=120)
    _one_line_status_2(r, "not a")
    assert sorted(p.name for p in out.iterdir()) == [name]       # no partial set, not even cache
    assert stat.S_ISFIFO(target.lstat().st_mode) if kind == "fifo" else target.is_dir()


def test_verify_refuses_a_fifo_target_and_keeps_the_old_set(tmp_path):
    out = tmp_path / "o"
    r = sfe(["verify", "brs-grid", "--quick", "--quiet", "--out", out])
    assert r.returncode == 0, r.stderr
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    (out / "brs_grid.png").unlink()
    os.mkfifo(out / "brs_grid.png")
    r = sfe(["verify", "brs-grid", "--quick", "--quiet", "--out", out], timeout=120)
    _one_line_status_2(r, "brs_grid.png")
    after = {p.name: (p.read_bytes() if p.is_file() else "fifo") for p in out.iterdir()}
    assert after == {**before, "brs_grid.png": "fifo"} and leftovers(out) == []


@pytest.mark.parametrize("command", [["study", "--config", "{cfg}"],
                                     ["verify", "brs-grid", "--quick"]])
def test_bad_out_is_status_2(tiny, tmp_path, command):
    cfg, _ = tiny
    argv = [a.format(cfg=cfg) for a in command] + ["--quiet"]
    blocker = tmp_path / "file"
    blocker.write_text("x")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    for out in ("", blocker / "sub", fifo, blocker):     # empty, unwritable, FIFO, a file
        r = sfe(argv + ["--out", str(out)], timeout=120, cwd=cwd)
        _one_line_status_2(r, "error")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cwd", "fifo", "file"]
    assert list(cwd.iterdir()) == []                     # '' is not the current directory
    assert stat.S_ISFIFO(fifo.lstat().st_mode) and blocker.read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_out_is_status_2(tmp_path):
    out = tmp_path / "ro"
    out.mkdir(mode=0o500)
    r = sfe(["verify", "brs-grid", "--quick", "--quiet", "--out", out])
    _one_line_status_2(r, "error")


def test_study_config_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "cfg.toml"
    os.mkfifo(fifo)
    r = sfe(["study", "--config", fifo, "--out", tmp_path / "o"], timeout=60)
    _one_line_status_2(r, "not a regular file")


# --- the study's cache follows the code -------------------------------------------------------

def test_study_cache_is_invalidated_by_the_code_hash(tmp_path, monkeypatch):
    from verification import study
    from verification.study import StudyConfig, run_study

    cfg = StudyConfig(models=("neutral",), actuators=("none",), n_traj=50, parts=("frs",))
    out = tmp_path / "o"
    assert run_study(out, cfg)["reused_parts"] == []
    assert run_study(out, cfg)["reused_parts"] == ["frs"]
    monkeypatch.setattr(study, "code_hash", lambda root=None: "0123456789abcdef")
    s = run_study(out, cfg)
    assert s["reused_parts"] == [] and s["code"] == "0123456789abcdef"


def test_code_hash_changes_with_any_source_file(tmp_path):
    from verification.study import PACKAGES, code_hash

    root = Path(__file__).resolve().parents[1]
    for pkg in PACKAGES:
        for f in (root / pkg).rglob("*"):
            if f.suffix in (".py", ".toml") and "__pycache__" not in f.parts:
                dest = tmp_path / f.relative_to(root)
                dest.parent.mkdir(parents=True, exist_ok=True)
                dest.write_bytes(f.read_bytes())
    assert code_hash(tmp_path) == code_hash(root) == code_hash()
    touched = tmp_path / "reach" / "frs.py"
    touched.write_text(touched.read_text() + "\n# edited\n")
    assert code_hash(tmp_path) != code_hash(root)


# --- importing the library has no side effects ------------------------------------------------

def test_import_is_light_and_keeps_the_matplotlib_backend():
    code = (
        "import sys, matplotlib\n"
        "matplotlib.use('svg')\n"
        "import verification, verification.plots\n"
        "print(matplotlib.get_backend())\n"
        "import verification.plots as p\n"
        "p.frs_figure([], 'x')\n"
        "print(matplotlib.get_backend())\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=CHILD_CWD[0], timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["svg", "svg"]
    r = subprocess.run([sys.executable, "-c", "import sys, verification; print(sorted(m for m in "
                        "('numpy', 'matplotlib', 'casadi', 'shapely', 'scipy') if m in "
                        "sys.modules))"], capture_output=True, text=True, cwd=CHILD_CWD[0])
    assert r.stdout.strip() == "[]"


def test_every_export_resolves_with_a_docstring():
    import verification

    for name in verification.__all__:
        obj = getattr(verification, name)
        if callable(obj) and not isinstance(obj, type(tuple[int])):
            assert (obj.__doc__ or "").strip(), name


def test_an_interrupt_cpython_cannot_raise_prints_nothing(capsys, monkeypatch):
    """A KeyboardInterrupt raised inside a callback (as an import lock's, when Ctrl-C hits a
    lazy import) goes to sys.unraisablehook: the command's hook prints nothing for it, and
    the default report for anything else."""
    import weakref

    from verification.cli_common import quiet_interrupts

    monkeypatch.setattr(sys, "unraisablehook", quiet_interrupts)

    class Thing:
        pass

    for exc, printed in ((KeyboardInterrupt, False), (ValueError, True)):
        thing = Thing()

        def callback(ref, exc=exc):
            raise exc

        ref = weakref.ref(thing, callback)
        del thing                                   # the callback runs, and cannot raise
        assert ref() is None
        err = capsys.readouterr().err
        assert ("ValueError" in err) is printed and ("KeyboardInterrupt" not in err)
