"""The safety filter (reach.protection): it keeps the minimum return time within T_back for any
pilot, it is transparent inside the envelope, and on the boundary it flies the exact recovery."""

from __future__ import annotations

import numpy as np
import pytest

from ocp.double_integrator import time_to_origin
from ocp.lumped import min_time
from reach.protection import ProtectionFilter
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, load_model

DI = DoubleIntegrator(-1.0, 1.0)


def _pilot(rng, k: int, n: int, lo: float, hi: float, hold: int = 20) -> np.ndarray:
    """Random held commands in [lo, hi], a new level every ``hold`` steps."""
    return np.repeat(rng.uniform(lo, hi, (k // hold + 1, n)), hold, axis=0)[:k]


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_random_pilots_never_leave_the_brs_closed_form(backend):
    rng = np.random.default_rng(0)
    f = ProtectionFilter(DI, T_back=0.5, dt=0.01, backend=backend)
    run = f.run(0.0, 0.0, 0.0, _pilot(rng, 300, 200, -1.0, 1.0))
    # checked with the closed form, not with the solver the filter uses
    assert time_to_origin(run.theta, run.q)[0].max() <= 0.5 + 1e-12
    assert 0.05 < run.intervention_fraction < 0.5          # the pilots did push out


def test_random_pilots_on_the_lag_model_stay_within_t_back():
    rng = np.random.default_rng(1)
    m = load_model("neutral").lumped()
    f = ProtectionFilter(m, T_back=0.2, dt=0.002)
    run = f.run(0.0, 0.0, 0.0, _pilot(rng, 120, 12, m.u_lo, m.u_hi))
    assert run.t_star.max() <= 0.2 + 1e-9 and run.intervened.any()


def test_a_pilot_inside_the_envelope_sees_no_intervention():
    rng = np.random.default_rng(2)
    f = ProtectionFilter(DI, T_back=1.0, dt=0.01)
    pilot = _pilot(rng, 200, 50, -0.05, 0.05)
    run = f.run(0.0, 0.0, 0.0, pilot)
    assert not run.intervened.any() and np.array_equal(run.u, pilot) and run.rms_change == 0.0


def test_on_the_boundary_the_filter_flies_the_exact_arcs():
    # a state with t* = T_back and a pilot who pushes on: the filter's commands are the exact
    # solution's bang arcs, switching within a step of its switch, back at level in t*
    T, dt = 0.8, 0.001
    x1, x2 = 0.2, 0.2
    scale = (T / time_to_origin(x1, x2)[0]) ** 2        # t* scales with sqrt of the state
    x1, x2 = x1 * scale, x2 * np.sqrt(scale)
    assert time_to_origin(x1, x2)[0] == pytest.approx(T)
    f = ProtectionFilter(DI, T_back=T, dt=dt, hand_back_s=T)     # recover all the way
    k = int(round(T / dt))
    run = f.run(x1, x2, 0.0, np.full((k, 1), 1.0))
    sol = min_time(DI, x1, x2, 0.0, wraps=0)
    u = run.u[:, 0]
    assert u[0] == sol.arc_u[0, 0]
    switch = np.flatnonzero(np.diff(u) != 0)[0] + 1
    assert abs(switch * dt - sol.arc_t[0, 0]) <= dt
    assert time_to_origin(run.theta[-1], run.q[-1])[0][0] < 5 * dt


def test_t_back_must_be_positive():
    for bad in (0.0, -0.1, float("nan")):
        with pytest.raises(InputError, match="T_back"):
            ProtectionFilter(DI, T_back=bad, dt=0.01)
    with pytest.raises(InputError, match="hand_back_s"):
        ProtectionFilter(DI, T_back=0.5, dt=0.01, hand_back_s=0.6)


@pytest.mark.parametrize("model", [DI, load_model("neutral").lumped()], ids=["di", "lag"])
def test_compiled_and_numpy_filters_decide_alike(model):
    """The compiled decision is the numpy path's rule state by state: on random protected
    flights the two fly the same commands and intervene at the same steps."""
    rng = np.random.default_rng(4)
    T, dt = (0.5, 0.01) if model is DI else (0.2, 0.002)
    pilot = _pilot(rng, 100, 8, model.u_lo, model.u_hi)
    runs = [ProtectionFilter(model, T_back=T, dt=dt, backend=b).run(0.0, 0.0, 0.0, pilot)
            for b in ("numba", "numpy")]
    assert runs[0].intervened.any()
    assert np.array_equal(runs[0].intervened, runs[1].intervened)
    assert np.array_equal(runs[0].u, runs[1].u)
    assert np.max(np.abs(runs[0].t_star - runs[1].t_star)) <= 1e-12
    f = ProtectionFilter(model, T_back=T, dt=dt)
    one = [f.decide_state(runs[1].theta[i, 0], runs[1].q[i, 0], runs[1].a[i, 0],
                          pilot[i, 0], i > 0 and runs[1].intervened[i - 1, 0])[:2]
           for i in range(100)]
    assert [u for u, _ in one] == runs[1].u[:, 0].tolist()
    with pytest.raises(InputError, match="backend"):
        ProtectionFilter(model, T_back=T, dt=dt, backend="c")
