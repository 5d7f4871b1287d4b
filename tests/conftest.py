"""Test-run configuration: matplotlib's Agg backend for the tests, the doctests and subprocesses.

pytest loads this file before it collects anything of the default run (``tests`` is one of the
``testpaths``), so the doctests of the packages also see Agg. The variable is set, not
defaulted, because a user's interactive backend must not open windows during a test run, and
child processes (the examples, ``sfe`` runs) inherit it.
"""

import os

os.environ["MPLBACKEND"] = "Agg"

import matplotlib  # noqa: E402 - after the variable, so the first import already picks Agg

matplotlib.use("Agg")

