"""Managed aliases of the renamed API (issue 28): each old name still works for one release,
gives what the new name gives, and says so with a DeprecationWarning."""

import numpy as np
import pytest

from ocp.feedback import ThesisLaw
from reach import DatabaseConfig, DbSettings
from reach.frs import sample
from reach.levelset import Ball, DoubleIntegratorDynamics, Grid
from reach.levelset.mintime import solve_min_time
from reach.recovery import return_times
from sysid import DoubleIntegrator, load_model


def test_the_old_window_keyword_gives_the_same_sample():
    m = load_model("neutral")
    new = sample(m, T_forward=0.05, n_traj=50, seed=2)
    with pytest.warns(DeprecationWarning, match=r"sample\(T=\.\.\.\) is deprecated: use "
                      r"T_forward="):
        old = sample(m, T=0.05, n_traj=50, seed=2)
    np.testing.assert_array_equal(old.points, new.points)
    with pytest.raises(TypeError, match="both T= and T_forward="):
        sample(m, T=0.05, T_forward=0.05, n_traj=50)


def test_the_old_horizon_keyword_of_the_min_time_solver():
    g = Grid.from_bounds(-1.0, 1.0, 41, ndim=2)
    args = (g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.1))
    new = solve_min_time(*args, T=1.0)
    with pytest.warns(DeprecationWarning, match="use T="):
        old = solve_min_time(*args, horizon=1.0)
    np.testing.assert_array_equal(old.times, new.times)


def test_the_old_wrap_flag_is_wraps():
    di = DoubleIntegrator()
    law = ThesisLaw(di, 0.01, periodic=False)
    x = np.array([0.5, -0.8]), np.array([0.2, 0.4])
    new = return_times(di, law, *x, dt=0.01, t_max=5.0, box=(0.01, 0.01), wraps=0)
    with pytest.warns(DeprecationWarning, match=r"return_times\(wrap=\.\.\.\)"):
        old = return_times(di, law, *x, dt=0.01, t_max=5.0, box=(0.01, 0.01), wrap=False)
    np.testing.assert_array_equal(old.time, new.time)
    assert np.all(np.isfinite(new.time))
    with pytest.warns(DeprecationWarning, match=r"ThesisLaw\(wrap=\.\.\.\) is deprecated"):
        assert ThesisLaw(di, 0.01, wrap=False).periodic is False


def test_wraps_zero_ends_only_at_the_nearest_multiple():
    # a pitch-up from theta = 2 pi - 0.3 rad: the box around 2 pi counts for wraps=0 (the
    # multiple nearest the start), the box around 0 does not
    from reach.recovery import in_box

    th = np.array([2 * np.pi + 0.01, 0.01])
    assert in_box(th, np.zeros(2), (0.05, 1.0), wraps=0, k0=np.array([1.0, 1.0])).tolist() \
        == [True, False]
    assert in_box(th, np.zeros(2), (0.05, 1.0)).tolist() == [True, True]


def test_the_old_database_settings_name():
    with pytest.warns(DeprecationWarning, match="DbSettings is deprecated: use DatabaseConfig"):
        old = DbSettings(n_traj=50, K=8)
    assert isinstance(old, DatabaseConfig) and old.to_attrs() == \
        DatabaseConfig(n_traj=50, K=8).to_attrs()
