"""The compiled (numba) stage evaluation equals the numpy reference implementation.

``SolverSettings(backend="numpy")`` is the original numpy implementation, kept as the
reference. The kernels perform the same floating-point operations in the same order without
fast-math, so the values must be equal bit for bit (tolerance 0: any reordering, a fused
multiply-add or a changed formula shows up as a difference of at least one ulp, which the
scheme carries on over the steps).
"""

import numpy as np
import pytest

from reach.levelset import (
    Ball,
    DoubleIntegratorDynamics,
    Grid,
    IsotropicSpeed,
    LumpedLagDynamics,
    SolverSettings,
    solve,
)
from reach.levelset.derivatives import sum_and_difference
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, LumpedModel

G2 = Grid.from_bounds([-1.0, -1.2], [1.0, 1.2], [41, 37])


def _both(grid, dyn, target, T, **kw):
    """Values of the numba and numpy backends (snapshots included)."""
    opts = {k: kw.pop(k) for k in ("mode", "tube", "save_times") if k in kw}
    out = []
    for backend in ("numba", "numpy"):
        r = solve(grid, dyn, target, T, settings=SolverSettings(backend=backend, **kw), **opts)
        out.append(r.snapshots)
    return out


@pytest.mark.parametrize("mode,tube,kw", [
    ("brs", True, {}),                                             # the CLI defaults
    ("frs", False, {"dissipation": "global", "threads": 1}),
    ("brs", True, {"dtype": "float32", "chunk_size": 300, "threads": 2}),
    ("brs", True, {"active_box": True, "box_margin": 12}),         # slabs of partial rows
    ("frs", True, {"scheme": "eno2", "time_order": 2}),            # numpy scheme, fused LF
    ("brs", False, {"time_order": 1, "workers": "thread", "threads": 2}),
])
def test_double_integrator_bit_identical(mode, tube, kw):
    dyn = DoubleIntegratorDynamics(DoubleIntegrator(-0.7, 1.3))    # asymmetric: mid != 0
    a, b = _both(G2, dyn, Ball((0.1, -0.05), 0.15), 0.4, mode=mode, tube=tube,
                 save_times=[0.2], **kw)
    for t in (0.2, 0.4):
        assert a[t].dtype == b[t].dtype
        assert np.array_equal(a[t], b[t]), np.abs(a[t] - b[t]).max()
    assert (a[0.4] <= 0).sum() > (a[0.2] <= 0).sum() if tube else True


def test_lumped_3d_bit_identical():
    """The 3-D lumped lag model: drift -a / tau, input matrix 1 / tau."""
    g = Grid.from_bounds([-0.6, -1.5, -1.2], [0.6, 1.5, 1.2], [17, 19, 15])
    dyn = LumpedLagDynamics(LumpedModel(-1.0, 1.5, 0.05))
    a, b = _both(g, dyn, Ball((0.0, 0.0, 0.0), 0.3), 0.05, chunk_size=500, threads=2)
    assert np.array_equal(a[0.05], b[0.05])


def test_other_dynamics_and_periodic_axes_bit_identical():
    """Dynamics without a constant input matrix and a periodic axis take the numpy
    Hamiltonian and the padding by wrap, with the compiled WENO5."""
    g = Grid.from_bounds([-1.0, -1.0], [1.0, 1.0], [32, 29], periodic=[True, False])
    a, b = _both(g, IsotropicSpeed(0.5), Ball((0.9, 0.0), 0.25), 0.3, mode="frs",
                 chunk_size=200)
    assert np.array_equal(a[0.3], b[0.3])


@pytest.mark.parametrize("shape,axis", [((13, 11), 0), ((9, 14), 1), ((8, 7, 12), 1)])
def test_weno5_kernel_equals_numpy(shape, axis):
    from reach.levelset.kernels import weno5_sum_difference

    up = np.random.default_rng(1).standard_normal(shape)
    out_shape = list(shape)
    out_shape[axis] -= 6
    ps, pd = np.empty(out_shape), np.empty(out_shape)
    weno5_sum_difference(up, axis, 0.03, 1e-4, {}, ps, pd)
    rs, rd = sum_and_difference(up, axis, 0.03, "weno5", None, 1e-4)
    assert np.array_equal(ps, rs) and np.array_equal(pd, rd)


def test_unknown_backend_is_refused():
    with pytest.raises(InputError, match="backend"):
        SolverSettings(backend="cuda")
