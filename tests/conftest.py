"""Test-run configuration: matplotlib's Agg backend for the tests, the doctests and subprocesses.

pytest loads this file before it collects anything of the default run (``tests`` is one of the
``testpaths``), so the doctests of the packages also see Agg. The variable is set, not
defaulted, because a user's interactive backend must not open windows during a test run, and
child processes (the examples, ``sfe`` runs) inherit it.
"""

import os

import pytest

os.environ["MPLBACKEND"] = "Agg"

import matplotlib  # noqa: E402 - after the variable, so the first import already picks Agg

matplotlib.use("Agg")



@pytest.fixture(scope="module")
def fixed_code_hash():
    """The code hash of the study cache as of the start of the module that uses it: edits to
    the sources while its tests run must not invalidate the cache the tests reuse."""
    from verification import study

    code = study.code_hash()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(study, "code_hash", lambda root=None: code)
        yield code
