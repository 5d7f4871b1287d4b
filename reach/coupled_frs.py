"""Forward reachable sets of pitch and roll together, the two axes sharing the four rotors
(SPEC §11).

The state is ``(theta, q, phi, p)`` and the rotor speeds; the input is the four rotor
commands in the box ``[lo, hi]^4``, with the collective and yaw free (they are whatever the
vertex commands make them). Both axes are flown from the same commands by the single-axis
simulator (:func:`reach.simulate.simulate`), each through its own model's moment and lags, from
the common trim (:func:`coupled_trim`).

Samplers
--------
:func:`vertex_commands`
    Bang-bang on the 16 vertices of the rotor box with switch times, as the single-axis switch
    sampler (:func:`reach.frs.switch_signs`): each trajectory holds a uniform random vertex,
    switches to another one at a stratified-uniform step (two switches optional).
    Trajectories 0-3 hold the four vertices at the corners of the ``(Uq, Up)`` square: full
    pitch up, pitch down, roll right, roll left.
:func:`roll_held_commands`
    The pitch axis bang-bang with the single-axis switch signs while the roll input is held at
    a fraction ``rho`` of its authority: with ``h = (hi - lo) / 2`` the commands are
    ``lo + h (1 + (1 - rho) s sigma_q + rho sigma_p)``, so that ``|Uq| = (1 - rho) D`` and
    ``Up = rho D`` (``D = 2 (hi - lo)``, :func:`reach.coupled.differential_limit`) and the
    rotors stay in the box. At ``rho = 0`` these are the single-axis bang commands exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reach.coupled import check_pair
from reach.frs import FrsSample, switch_signs
from reach.plant import DEFAULT_SCHEME
from reach.simulate import DEFAULT_DT, n_steps, simulate
from sysid import checks
from sysid.axes import SIGNS
from sysid.errors import InputError, ModelError
from sysid.models import PitchModel

__all__ = ["CoupledSample", "ROLL_DEMANDS", "box_vertices", "coupled_trim",
           "roll_held_commands", "sample_coupled", "sample_pitch_under_roll",
           "vertex_commands"]

#: the roll demands of the conditional pitch sets, fractions of the roll authority
ROLL_DEMANDS: tuple[float, ...] = (0.0, 0.5, 1.0)


@dataclass(frozen=True)
class CoupledSample:
    """End states of a coupled Monte Carlo run.

    Attributes
    ----------
    theta, q, phi, p : (n,) end pitch angle [rad], pitch rate [rad/s], roll angle [rad] and
        roll rate [rad/s]
    params : run parameters
    """

    theta: np.ndarray
    q: np.ndarray
    phi: np.ndarray
    p: np.ndarray
    params: dict = field(default_factory=dict)

    @property
    def points(self) -> np.ndarray:
        """End states (n, 4) in (theta, q, phi, p)."""
        return np.column_stack([self.theta, self.q, self.phi, self.p])

    @property
    def pitch_points(self) -> np.ndarray:
        """The projection on (theta, q), shape (n, 2)."""
        return np.column_stack([self.theta, self.q])

    @property
    def roll_points(self) -> np.ndarray:
        """The projection on (phi, p), shape (n, 2)."""
        return np.column_stack([self.phi, self.p])


def coupled_trim(pitch: PitchModel, roll: PitchModel) -> np.ndarray:
    """Rotor speeds (4,) [rotor units] with zero pitch and zero roll moment, at the pitch
    hover's collective and zero yaw differential: ``w = c + x sigma_q + y sigma_p``, ``(x, y)``
    solved by ``scipy.optimize.root`` from the pitch hover's differential.

    Raises
    ------
    ModelError
        No such trim inside the rotor box.
    """
    from scipy.optimize import root

    check_pair(pitch, roll)
    c = float(np.mean(pitch.hover))
    sq, sp = SIGNS["pitch"], SIGNS["roll"]

    def w_of(xy):
        return c + xy[0] * sq + xy[1] * sp

    def residual(xy):
        w = w_of(xy)
        return [float(pitch.moment(w)) / pitch.inertia, float(roll.moment(w)) / roll.inertia]

    sol = root(residual, [float(pitch.hover @ sq) / 4, 0.0], method="hybr")
    w = w_of(sol.x)
    lo, hi = pitch.rotor_min_eRPM, pitch.rotor_max_eRPM
    if not sol.success or np.max(np.abs(residual(sol.x))) > 1e-6 or \
            not np.all((w >= lo) & (w <= hi)):
        raise ModelError(f"no rotor state in [{lo:g}, {hi:g}] trims both the pitch and the roll "
                         f"moment at the collective {4 * c:g}: {sol.message}")
    return w


def box_vertices(lo: float, hi: float) -> np.ndarray:
    """The 16 vertices of ``[lo, hi]^4``, shape (16, 4); row ``j`` sets motor ``i`` to ``hi``
    where bit ``i`` of ``j`` is 1.

    >>> box_vertices(0.0, 1.0)[[0, 5, 15]].tolist()
    [[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 1.0, 0.0], [1.0, 1.0, 1.0, 1.0]]
    """
    bits = (np.arange(16)[:, None] >> np.arange(4)[None, :]) & 1
    return np.where(bits == 1, float(hi), float(lo))


def _corner_vertices() -> np.ndarray:
    """Indices of the vertices at the square's corners: pitch up, down, roll right, left."""
    def index(positive: np.ndarray) -> int:
        return int(np.sum(positive.astype(int) << np.arange(4)))
    sq, sp = SIGNS["pitch"] > 0, SIGNS["roll"] > 0
    return np.array([index(sq), index(~sq), index(sp), index(~sp)])


def vertex_commands(n_traj: int, k: int, lo: float, hi: float, rng: np.random.Generator,
                    switches: int = 1) -> np.ndarray:
    """Rotor commands (k, n_traj, 4) of the vertex sampler (module docstring)."""
    checks.integer("n_traj", n_traj, lo=5)
    if switches not in (1, 2):
        raise InputError(f"switches = {switches!r} is invalid: choose 1 or 2")
    m = n_traj - 4
    first = rng.integers(0, 16, m)
    # the next vertex differs from the one before: an offset of 1..15 modulo 16
    second = (first + rng.integers(1, 16, m)) % 16
    frac = (np.arange(m) + rng.random(m)) / m
    steps = np.arange(k)[:, None]
    if switches == 1:
        sw = np.floor(frac * (k + 1)).astype(int)
        index = np.where(steps < sw[None, :], first, second)
    else:
        third = (second + rng.integers(1, 16, m)) % 16
        other = rng.random(m)
        a, b = np.minimum(frac, other), np.maximum(frac, other)
        sa, sb = np.floor(a * (k + 1)).astype(int), np.floor(b * (k + 1)).astype(int)
        index = np.where(steps < sa[None, :], first, np.where(steps < sb[None, :], second, third))
    corners = np.broadcast_to(_corner_vertices(), (k, 4))
    return box_vertices(lo, hi)[np.hstack([corners, index])]


def roll_held_commands(signs: np.ndarray, rho: float, lo: float, hi: float,
                       roll_sign: int = 1) -> np.ndarray:
    """Rotor commands (k, n, 4) of pitch signs (k, n) with the roll input held at ``rho`` of
    its authority in the direction ``roll_sign`` (module docstring)."""
    if not 0.0 <= rho <= 1.0:
        raise InputError(f"rho = {rho!r} is invalid: the roll demand is a fraction in [0, 1]")
    f = 0.5 * (1.0 + (1.0 - rho) * signs[..., None] * SIGNS["pitch"]
               + rho * roll_sign * SIGNS["roll"])
    return np.where(f >= 1.0, hi, np.where(f <= 0.0, lo, lo + (hi - lo) * f))


def _fly(pitch: PitchModel, roll: PitchModel, cmd: np.ndarray, dt: float, scheme: str,
         params: dict) -> CoupledSample:
    w0 = coupled_trim(pitch, roll)
    rp = simulate(pitch, cmd, dt, scheme=scheme, w0=w0)
    rr = simulate(roll, cmd, dt, scheme=scheme, w0=w0)
    return CoupledSample(rp.theta, rp.q, rr.theta, rr.q,
                         {"pitch_model": pitch.name, "roll_model": roll.name, "dt_s": dt,
                          "scheme": scheme, "trim_eRPM": w0.tolist(), **params})


def sample_coupled(pitch: PitchModel, roll: PitchModel, T_forward: float, n_traj: int = 2000,
                   *, dt: float = DEFAULT_DT, scheme: str = DEFAULT_SCHEME, seed: int = 0,
                   switches: int = 1) -> CoupledSample:
    """Monte Carlo end states of the coupled FRS from the common trim (vertex sampler).

    Examples
    --------
    >>> from sysid import load_model
    >>> from sysid.axis_view import axis_model
    >>> m = load_model("neutral")
    >>> s = sample_coupled(m, axis_model(m, "roll"), 0.05, 100)
    >>> s.points.shape
    (100, 4)
    """
    check_pair(pitch, roll)
    checks.integer("seed", seed, lo=0)
    k = n_steps(T_forward, dt)
    cmd = vertex_commands(n_traj, k, pitch.rotor_min_eRPM, pitch.rotor_max_eRPM,
                          np.random.default_rng(seed), switches)
    return _fly(pitch, roll, cmd, dt, scheme, {"T_s": k * dt, "n_traj": n_traj,
                                               "sampler": "vertex", "switches": switches,
                                               "seed": seed})


def sample_pitch_under_roll(pitch: PitchModel, roll: PitchModel, T_forward: float,
                            rhos: tuple[float, ...] = ROLL_DEMANDS, n_traj: int = 1000, *,
                            dt: float = DEFAULT_DT, scheme: str = DEFAULT_SCHEME, seed: int = 0,
                            switches: int = 1, roll_sign: int = 1) -> dict[float, FrsSample]:
    """The pitch FRS while the roll input is held at each ``rho`` of its authority: the pitch
    signs of :func:`reach.frs.sample` with the same seed (:func:`roll_held_commands`), flown
    from the common trim; the pitch end states only (the roll axis is not simulated). All
    demands fly in one batch (each trajectory as it would alone).

    Returns
    -------
    dict
        ``{rho: FrsSample}`` in the order of ``rhos``.
    """
    check_pair(pitch, roll)
    checks.integer("seed", seed, lo=0)
    k = n_steps(T_forward, dt)
    signs = switch_signs(n_traj, k, np.random.default_rng(seed), switches)
    lo, hi = pitch.rotor_min_eRPM, pitch.rotor_max_eRPM
    cmd = np.concatenate([roll_held_commands(signs, rho, lo, hi, roll_sign) for rho in rhos],
                         axis=1)
    w0 = coupled_trim(pitch, roll)
    r = simulate(pitch, cmd, dt, scheme=scheme, w0=w0)
    out = {}
    for i, rho in enumerate(rhos):
        part = slice(i * n_traj, (i + 1) * n_traj)
        out[rho] = FrsSample(r.theta[part], r.q[part], r.moment[part] / pitch.inertia,
                             r.w[part],
                             {"model": pitch.name, "roll_model": roll.name, "T_s": k * dt,
                              "dt_s": dt, "n_traj": n_traj, "sampler": "switch",
                              "switches": switches, "scheme": scheme, "seed": seed,
                              "roll_demand": rho, "roll_sign": roll_sign,
                              "trim_eRPM": w0.tolist()})
    return out
