"""Closed-loop return times (reach.recovery) against the exact minimum time and across plants."""

import warnings

import numpy as np
import pytest

from ocp.feedback import ExactLaw, ThesisLaw
from ocp.lumped import min_time
from ocp.target import SAFE_Q, SAFE_THETA
from reach.frs import sample
from reach.recovery import recovery_work, return_times
from sysid.errors import InputError
from sysid.models import PitchModel, load_model
from sysid.units import ImplausibleInputWarning

# A fine step keeps the sampled law's error per switch, about (u_hi - u_lo) dt^2 / (2 tau)
# in rate (0.8 mrad/s here), far below the safe box's 17.5 mrad/s: then the sampled exact law
# is within a few steps of the continuous one. At dt = 1 ms that error (13 mrad/s) is as wide
# as the box and the law can circle the box for tens of ms.
DT = 2.5e-4


def _linear_equal_lag_model() -> PitchModel:
    """Per-motor model whose dynamics are exactly the lumped model's: four equal lags and a
    moment linear in Uq (M1 = M2), trimmed at hover (M0 = -M1 Uq_hover)."""
    nm = load_model("neutral")
    uq = float(nm.hover @ np.array([-1, 1, -1, 1]))
    return PitchModel("linear-equal-lags", I_yy=nm.I_yy, M0=-nm.M1 * uq, M1=nm.M1, M2=nm.M1,
                      hover_eRPM=nm.hover_eRPM, tau_s=(0.03,) * 4)


def _box_lower_bound(lm) -> float:
    """Largest minimum time to hover from any state of the safe box with a reachable a:
    from the box entry state x_b one can reach hover in t_min(x_b), so
    t_box(x0) >= t_min(x0) - max_b t_min(x_b)."""
    th, q, a = np.meshgrid([-SAFE_THETA, SAFE_THETA], [-SAFE_Q, SAFE_Q],
                           np.linspace(lm.u_lo, lm.u_hi, 41))
    return float(np.max(min_time(lm, th.ravel(), q.ravel(), a.ravel()).time))


def test_per_motor_plant_equals_lumped_when_the_models_coincide():
    # the per-motor exact scheme (reach.simulate) and the lumped exact flow (ocp.lumped) are
    # written independently; for a model whose dynamics coincide they must give the same
    # closed loop: same command each step, states equal to round-off, same return step
    pm = _linear_equal_lag_model()
    lm = pm.lumped()
    s = sample(pm, 0.1, 60, scheme="exact")
    law = ExactLaw(lm, 0.001)
    r_pm = return_times(pm, law, s.theta, s.q, w0=s.w, dt=0.001, scheme="exact")
    r_lm = return_times(lm, law, s.theta, s.q, a0=s.a, dt=0.001)
    assert r_pm.n_unrecovered == 0 and "pitch model" in r_pm.plant and "lumped" in r_lm.plant
    np.testing.assert_array_equal(r_pm.time, r_lm.time)


def test_exact_law_on_lumped_plant_within_bounds_of_min_time():
    lm = load_model("neutral").lumped()
    s = sample(load_model("neutral"), 0.1, 40, scheme="exact")
    t_min = min_time(lm, s.theta, s.q, s.a).time
    rec = return_times(lm, ExactLaw(lm, DT), s.theta, s.q, a0=s.a, dt=DT)
    assert rec.n_unrecovered == 0
    # the continuous law reaches hover (inside the box) at t_min; sampling costs at most one
    # step per switch (two) plus one step to see the box
    assert np.all(rec.time <= t_min + 3 * DT)
    assert np.all(rec.time >= t_min - _box_lower_bound(lm) - DT)


@pytest.mark.parametrize("actuator", ["default", "updated"])
def test_exact_law_on_per_motor_plant_within_lag_mismatch_of_min_time(actuator):
    m = load_model("neutral", actuator)
    lm = m.lumped()
    s = sample(m, 0.1, 30, scheme="exact")
    t_min = min_time(lm, s.theta, s.q, s.a).time
    rec = return_times(m, ExactLaw(lm, DT), s.theta, s.q, w0=s.w, dt=DT, scheme="exact")
    assert rec.n_unrecovered == 0
    # the lumped model replaces the four lags by their mean: an arc of the plant can end up to
    # the lag spread tau_max - tau_min later than planned before the next re-plan corrects it;
    # three arcs, plus the sampling bound of the lumped test
    spread = max(m.tau_s) - min(m.tau_s)
    assert np.all(rec.time <= t_min + 3 * spread + 3 * DT)
    assert np.all(rec.time >= t_min - _box_lower_bound(lm) - 3 * spread - DT)


def test_target_angles_and_model_types():
    m = load_model("neutral")
    th, q = np.radians([350.0, -350.0, 3.0]), np.zeros(3)
    rec = return_times(m.lumped(), ThesisLaw(m.lumped(), 0.001), th, q)
    # the wrapped box test returns 350 deg to 360 deg, -350 to -360, 3 deg at once to 0
    np.testing.assert_array_equal(rec.target_k, [1.0, -1.0, 0.0])
    assert rec.targets_deg() == {"-360": 1, "0": 1, "360": 1} and rec.time[2] == 0.0
    with pytest.raises(TypeError, match="PitchModel, LumpedModel or DoubleIntegrator"):
        return_times("neutral", ThesisLaw(m.lumped(), 0.001), th, q)
    with pytest.raises(InputError, match="t_max"):
        return_times(m, ThesisLaw(m.lumped(), 0.001), th, q, t_max=float("inf"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ImplausibleInputWarning, match="q"):   # degrees given as rad
            return_times(m, ThesisLaw(m.lumped(), 0.001), th, np.full(3, 500.0))


def test_work_estimate_counts_plans_and_wraps():
    lm = load_model("neutral").lumped()
    _, thesis = recovery_work(1000, 0.001, 2.0, ThesisLaw(lm, 0.001))
    _, exact = recovery_work(1000, 0.001, 2.0, ExactLaw(lm, 0.001))
    _, wide = recovery_work(1000, 0.001, 2.0, ExactLaw(lm, 0.001, wraps=1000))
    assert thesis < exact < wide
    assert not np.isfinite(recovery_work(10, 1e-300, 1e10)[1])      # T / dt overflows: inf
