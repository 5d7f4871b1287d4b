"""Numerics of the time-dependent level-set solver (:func:`reach.levelset.solver.solve`):
:class:`SolverSettings` and the names it accepts."""

from __future__ import annotations

from dataclasses import dataclass, replace

from reach.levelset.derivatives import FD_SCHEMES, GHOST
from reach.levelset.hamiltonian import DISSIPATIONS
from reach.levelset.integration import ORDERS
from sysid.errors import InputError

__all__ = ["BACKENDS", "DTYPES", "PRESETS", "SolverSettings"]

DTYPES: tuple[str, ...] = ("float64", "float32")
"""Working precisions of :class:`SolverSettings`."""
BACKENDS: tuple[str, ...] = ("numba", "numpy")
"""Implementations of the stage evaluation (:class:`SolverSettings`)."""


@dataclass(frozen=True)
class SolverSettings:
    """Numerics of :func:`reach.levelset.solver.solve`; the defaults are ``sfe levelset``'s.

    Parameters
    ----------
    scheme : {"first", "eno2", "weno3", "weno5"}
        Spatial derivative scheme (:data:`~reach.levelset.derivatives.FD_SCHEMES`).
    time_order : {1, 2, 3}
        TVD Runge-Kutta order.
    cfl : float
        CFL number in (0, 1].
    dissipation : {"local", "global"}
        Lax-Friedrichs dissipation coefficient (see :mod:`reach.levelset.hamiltonian`).
        ``"local"`` is the default: ``"global"`` (the Level-Set Toolbox's) smears a grid-scale
        target almost away (99.5 % area error for the double integrator's r = 0.01 disk at
        N = 201, T = 1; docs/levelset.md).
    active_box : bool
        Integrate only a box around the set (see the module docstring).
    box_margin : int
        Nodes between the set's bounding box and the integrated box.
    chunk_size : int
        Nodes per slab of the right-hand side evaluation (cache blocking; results do not
        depend on it).
    threads : int
        Workers over slabs; 0 = one per core (at most 8).
    workers : {"process", "thread"}
        ``"process"``: the calling process and ``threads - 1`` forked processes share the
        grid arrays (anonymous shared memory) and each evaluates a fixed band of slabs (no
        GIL: threads overlap poorly on many short ufuncs); falls back to threads where
        ``fork`` is unavailable. ``"thread"``: a thread pool. Results are identical.
    dtype : {"float64", "float32"}
        Working precision. float32 halves memory traffic; its round-off (~1e-7 relative)
        is far below the discretization error on any practical grid.
    backend : {"numba", "numpy"}
        ``"numba"``: compiled kernels for WENO5 and, for a control-affine system with a
        constant input matrix, the fused Lax-Friedrichs stage (:mod:`reach.levelset.kernels`);
        other schemes and dynamics run their numpy pieces. ``"numpy"``: numpy throughout,
        the reference implementation. Both perform the same floating-point operations in
        the same order: the results are identical (tested bit for bit).

    Raises
    ------
    InputError
        For a setting outside the values above.

    Examples
    --------
    >>> SolverSettings.preset("very_high")
    SolverSettings(scheme='weno5', time_order=3, cfl=0.75, dissipation='local', \
active_box=False, box_margin=24, chunk_size=16000, threads=0, dtype='float64', \
workers='process', backend='numba')
    """

    scheme: str = "weno5"
    time_order: int = 3
    cfl: float = 0.75
    dissipation: str = "local"
    active_box: bool = False
    box_margin: int = 24
    chunk_size: int = 16_000
    threads: int = 0
    dtype: str = "float64"
    workers: str = "process"
    backend: str = "numba"

    def __post_init__(self) -> None:
        if self.scheme not in FD_SCHEMES:
            raise InputError(f"scheme = {self.scheme!r} is unknown: choose one of "
                             f"{', '.join(FD_SCHEMES)}")
        if self.time_order not in ORDERS:
            raise InputError(f"time_order = {self.time_order!r} is invalid: choose 1, 2 or 3")
        if not 0 < self.cfl <= 1:
            raise InputError(f"cfl = {self.cfl!r} is invalid: must lie in (0, 1]")
        if self.dissipation not in DISSIPATIONS:
            raise InputError(f"dissipation = {self.dissipation!r} is unknown: choose "
                             f"{' or '.join(DISSIPATIONS)}")
        if self.dtype not in DTYPES:
            raise InputError(f"dtype = {self.dtype!r} is invalid: choose float64 or float32")
        if self.backend not in BACKENDS:
            raise InputError(f"backend = {self.backend!r} is invalid: choose numba or numpy")
        if self.workers not in ("process", "thread"):
            raise InputError(f"workers = {self.workers!r} is invalid: choose process or thread")
        if self.chunk_size < 1 or self.threads < 0:
            raise InputError(f"chunk_size = {self.chunk_size!r}, threads = {self.threads!r} "
                             "are invalid: need chunk_size >= 1 and threads >= 0")
        if self.box_margin < 4 * GHOST[self.scheme]:
            raise InputError(f"box_margin = {self.box_margin} is too small for {self.scheme}: "
                             f"need >= {4 * GHOST[self.scheme]}")

    @classmethod
    def preset(cls, name: str, **overrides) -> SolverSettings:
        """Named accuracy levels after the Level-Set Toolbox (ENO3 there, WENO3 here).

        ``low`` first order + RK1, ``medium`` ENO2 + RK2, ``high`` WENO3 + RK3,
        ``very_high`` WENO5 + RK3; all with the default (local) Lax-Friedrichs dissipation
        unless ``dissipation="global"`` is passed among ``overrides``.

        Raises
        ------
        InputError
            For an unknown name.
        """
        table = {"low": ("first", 1), "medium": ("eno2", 2), "high": ("weno3", 3),
                 "very_high": ("weno5", 3)}
        if name not in table:
            raise InputError(f"preset = {name!r} is unknown: choose one of {', '.join(table)}")
        scheme, order = table[name]
        return replace(cls(scheme=scheme, time_order=order), **overrides)


PRESETS: tuple[str, ...] = ("low", "medium", "high", "very_high")
"""Names accepted by :meth:`SolverSettings.preset`."""
