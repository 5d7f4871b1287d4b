"""Test-run configuration: matplotlib's Agg backend for the tests, the doctests and subprocesses;
bytecode is cached; studies run in this process take their parts one at a time; decoded logs
are cached in a directory of the run's own.

pytest loads this file before it collects anything of the default run (``tests`` is one of the
``testpaths``), so the doctests of the packages also see Agg. The variable is set, not
defaulted, because a user's interactive backend must not open windows during a test run, and
child processes (the examples, ``sfe`` runs) inherit it.
"""

import os
import sys

import pytest

os.environ["MPLBACKEND"] = "Agg"
# Bytecode is written (to the usual __pycache__ directories) even where the environment says
# PYTHONDONTWRITEBYTECODE, as container images often do: otherwise every xdist worker, every
# child ``sfe`` run and every Dask worker compiles the sources again, and pytest rewrites the
# test modules again (3.5 s of each worker's collection, 0.3 s of each child's start-up).
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
sys.dont_write_bytecode = False

import matplotlib  # noqa: E402 - after the variable, so the first import already picks Agg

matplotlib.use("Agg")


def pytest_configure(config):
    """The decoded-log cache of the run (:mod:`sysid.log_cache`): one directory of its own,
    never the user's, shared by the pytest-xdist workers and the child processes (they inherit
    the variable, set here in the controller before they start), removed at the end."""
    if hasattr(config, "workerinput"):
        return
    import tempfile

    config._sfe_log_cache = tempfile.TemporaryDirectory(prefix="sfe-test-log-cache-")
    os.environ["SFE_CACHE_DIR"] = config._sfe_log_cache.name


def pytest_unconfigure(config):
    held = getattr(config, "_sfe_log_cache", None)
    if held is not None:
        held.cleanup()


@pytest.fixture(scope="session", autouse=True)
def one_part_at_a_time_in_process():
    """A study run inside a test worker runs its parts one at a time: pytest-xdist already
    keeps every core busy, and forking a test worker (its heap grown by every test before)
    costs more than it saves. The parallel parts are tested in child processes
    (``test_persistence.py``, ``test_study_jobs.py``)."""
    from verification import study_jobs

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(study_jobs, "MAX_DEFAULT_JOBS", 1)
        yield


@pytest.fixture(scope="module")
def fixed_code_hash():
    """The code hash of the study cache as of the start of the module that uses it: edits to
    the sources while its tests run must not invalidate the cache the tests reuse."""
    from verification import study

    code = study.code_hash()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(study, "code_hash", lambda root=None: code)
        yield code
