"""The `reach` package's public API: exports, no heavy imports, SI warnings."""

import inspect
import subprocess
import sys
import warnings

import numpy as np
import pytest

import ocp
import reach
import sysid
import verification
from sysid.units import ImplausibleInputWarning


def test_exports_resolve_with_docstrings():
    for name in reach.__all__:
        obj = getattr(reach, name)
        if callable(obj):
            assert obj.__doc__, name
    # the simulator function, not its module of the same name
    assert inspect.isfunction(reach.simulate) and reach.simulate.__module__ == "reach.simulate"
    assert reach.INTEGRATION_SCHEMES == ("euler", "exact")


def test_names_unique_across_the_workbench():
    others = set(sysid.__all__) | set(ocp.__all__) | set(verification.__all__)
    assert not set(reach.__all__) & others


def test_levelset_is_a_subpackage_not_reexported():
    assert reach.levelset.solve.__module__.startswith("reach.levelset")
    assert not set(reach.levelset.__all__) & set(reach.__all__)


def test_import_stays_light():
    # the simulator hot path needs neither python-control nor the geometry/plot libraries
    code = ("import sys, numpy as np, reach\n"
            "from sysid import load_model\n"
            "reach.simulate(load_model('neutral'), np.ones((10, 5)), 0.001, scheme='exact')\n"
            "heavy = {'control', 'shapely', 'alphashape', 'matplotlib', 'casadi'}\n"
            "print(sorted(heavy & set(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_degrees_given_as_radians_warn():
    m = sysid.load_model("neutral")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ImplausibleInputWarning, match="theta"):
            reach.simulate(m, np.ones((5, 1)), 0.001, theta0=90.0)      # 90 "rad"
        with pytest.raises(ImplausibleInputWarning, match="q"):
            reach.exact_map(m, np.linspace(-1, 1, 3), np.linspace(-1000, 1000, 3))
        reach.simulate(m, np.ones((5, 1)), 0.001, theta0=np.pi / 2)     # plausible: silent
