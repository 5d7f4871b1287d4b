"""The minimum-time NLP of one formulation: interval integrator, transcription, bounds.

Decision vector (scaled, see :mod:`ocp.formulations`), by transcription:

``"multiple-shooting"``
    ``z = (t_f / T_c, x_0 .. x_N, u_0 .. u_{N-1})``; constraints: the initial state and the
    shooting gaps ``x_{k+1} - F(x_k, u_k, h)``.
``"single-shooting"``
    ``z = (t_f / T_c, u_0 .. u_{N-1})``; the states are the rollout of ``F`` from ``x0``;
    constraints: the terminal state and, where a state is bounded (rotor speeds), the states
    at the inner nodes.
``"collocation"``
    ``z = (t_f / T_c, x_0 .. x_N, u_0 .. u_{N-1}, x_{k,j})``: ``d`` collocation states per
    interval (Legendre or Radau points, :func:`casadi.collocation_points`), the state a
    Lagrange polynomial through ``x_k`` and them; constraints: the initial state, the
    collocation equations and continuity at the nodes.

The parameter is ``p = x0`` (physical); ``h = t_f / N`` (uniform intervals, free ``t_f``), or,
on the free grid, ``h_k = t_f s_k`` with the fractions ``s_k`` appended to ``z`` and the
constraint ``sum s_k = 1``. The per-motor terminal angular acceleration is the last
constraint. Terminal conditions are bounds (on ``x_N``, or on the terminal constraint of single
shooting), so "origin" and "box" share one NLP.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ocp.formulations import Formulation
from ocp.settings import FREE_GRID_BOUNDS
from sysid.errors import InputError

__all__ = ["Nlp", "build_nlp", "collocation_coefficients", "interval_function"]


def interval_function(form: Formulation, integrator: str = "rk4", steps: int = 1
                      ) -> ca.Function:
    """``F(x, u, h)``: the state after holding ``u`` for ``h`` [s] from ``x`` (physical units).

    ``"rk4"``: ``steps`` classic Runge-Kutta steps (SX, expandable); ``"exact"``: the
    formulation's closed-form flow (no-lag and lumped models; ``steps`` unused); otherwise a
    CasADi ``integrator`` plugin with time normalized to [0, 1].

    Raises
    ------
    InputError
        ``"exact"`` for a formulation without a closed-form flow (per-motor).
    """
    nx, nu = form.nx, form.nu
    x, u, h = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("h")
    if integrator == "exact":
        if form.exact_flow is None:
            raise InputError(f"integrator 'exact' needs a closed-form flow, which the "
                             f"{form.name} model has not (kinked moment): use rk4")
        return ca.Function("F", [x, u, h], [form.exact_flow(x, u, h)], ["x", "u", "h"], ["xf"])
    if integrator == "rk4":
        xk, dt = x, h / steps
        for _ in range(steps):
            k1 = form.rhs(xk, u)
            k2 = form.rhs(xk + 0.5 * dt * k1, u)
            k3 = form.rhs(xk + 0.5 * dt * k2, u)
            k4 = form.rhs(xk + dt * k3, u)
            xk = xk + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function("F", [x, u, h], [xk], ["x", "u", "h"], ["xf"])
    p = ca.vertcat(u, h)
    dae = {"x": x, "p": p, "ode": h * form.rhs(x, u)}
    opts = {"abstol": 1e-12, "reltol": 1e-10} if integrator == "cvodes" else {}
    if integrator == "collocation":
        opts = {"number_of_finite_elements": 4, "interpolation_order": 4}
    if integrator == "rk":
        opts = {"number_of_finite_elements": 4}
    integ = ca.integrator("I", integrator, dae, 0.0, 1.0, opts)
    xs, us, hs = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("h")
    return ca.Function("F", [xs, us, hs], [integ(x0=xs, p=ca.vertcat(us, hs))["xf"]],
                       ["x", "u", "h"], ["xf"])


def collocation_coefficients(degree: int, scheme: str
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points and Lagrange coefficients of direct collocation on the unit interval.

    Parameters
    ----------
    degree : int
        Collocation points per interval ``d`` (>= 1).
    scheme : {"legendre", "radau"}
        Point family (:func:`casadi.collocation_points`; Radau includes the interval end).

    Returns
    -------
    tau : (d + 1,)
        0 and the collocation points in (0, 1].
    C : (d + 1, d + 1)
        ``C[r, j]``: derivative at ``tau[j]`` of the Lagrange basis polynomial ``r``.
    D : (d + 1,)
        Value at 1 of each basis polynomial (continuity to the next node).

    Examples
    --------
    >>> tau, C, D = collocation_coefficients(1, "radau")     # implicit Euler
    >>> tau.tolist(), C[:, 1].tolist(), D.tolist()
    ([0.0, 1.0], [-1.0, 1.0], [0.0, 1.0])
    """
    tau = np.concatenate([[0.0], ca.collocation_points(int(degree), scheme)])
    n = tau.size
    C, D = np.zeros((n, n)), np.zeros(n)
    for r in range(n):
        basis = np.poly1d([1.0])
        for s in range(n):
            if s != r:
                basis *= np.poly1d([1.0, -tau[s]]) / (tau[r] - tau[s])
        D[r] = basis(1.0)
        C[r] = np.polyder(basis)(tau)
    return tau, C, D


@dataclass(frozen=True)
class Nlp:
    """The NLP of a formulation on ``N`` intervals, with packing and bounds.

    ``nodes`` maps ``(z, x0)`` to the node states (nx, N + 1) [physical units] for the
    single-shooting transcription (None otherwise: the nodes are in ``z``); ``tau`` holds the
    collocation points of the collocation transcription (empty otherwise).
    """

    form: Formulation
    N: int
    problem: dict          # {"x": z, "p": x0, "f": t_f / T_c, "g": constraints}
    ng: int
    transcription: str = "multiple-shooting"
    tau: np.ndarray = field(default_factory=lambda: np.zeros(0))
    nodes: ca.Function | None = None
    path_states: tuple[int, ...] = ()      # single shooting: bounded states at inner nodes
    grid: str = "uniform"

    @property
    def degree(self) -> int:
        """Collocation states per interval (0 for the shooting transcriptions)."""
        return max(self.tau.size - 1, 0)

    def pack(self, tf: float, X: np.ndarray, U: np.ndarray,
             fractions: np.ndarray | None = None) -> np.ndarray:
        """Scaled ``z`` from ``t_f`` [s], states (N + 1, nx), controls (N, nu) and, on the
        free grid, the interval fractions (N,) (default uniform; ignored on the uniform grid).

        Single shooting ignores ``X``; collocation puts its inner states on the straight line
        between the nodes.
        """
        f = self.form
        xs = (X - f.x_offset) / f.x_scale
        us = (U - f.u_offset) / f.u_scale
        if self.transcription == "single-shooting":
            parts = [[tf / f.t_char], us.ravel()]
        else:
            parts = [[tf / f.t_char], xs.ravel(), us.ravel()]            # column-major = rows
        if self.degree:
            c = self.tau[1:]
            inner = xs[:-1, None, :] + c[None, :, None] * (xs[1:] - xs[:-1])[:, None, :]
            parts.append(inner.ravel())                                  # (N, d, nx)
        if self.grid == "free":
            parts.append(np.full(self.N, 1.0 / self.N) if fractions is None
                         else np.asarray(fractions, float))
        return np.concatenate(parts)

    def fractions(self, z: np.ndarray) -> np.ndarray:
        """Interval lengths (N,) as fractions of ``t_f`` (uniform: all ``1 / N``)."""
        if self.grid == "free":
            return np.asarray(z[-self.N:], float).copy()
        return np.full(self.N, 1.0 / self.N)

    def unpack(self, z: np.ndarray, x0: np.ndarray | None = None
               ) -> tuple[float, np.ndarray, np.ndarray]:
        """Inverse of :meth:`pack`: ``t_f`` [s], states (N + 1, nx), controls (N, nu).

        Single shooting needs the initial state ``x0`` to roll the states out.
        """
        f, N, nx, nu = self.form, self.N, self.form.nx, self.form.nu
        tf = float(z[0]) * f.t_char
        if self.transcription == "single-shooting":
            if x0 is None:
                raise ValueError("single shooting: unpack needs x0 to roll out the states")
            U = z[1:1 + nu * N].reshape(N, nu) * f.u_scale + f.u_offset
            X = np.asarray(self.nodes(z, x0)).T
            return tf, X, U
        X = z[1:1 + nx * (N + 1)].reshape(N + 1, nx) * f.x_scale + f.x_offset
        k = 1 + nx * (N + 1)
        U = z[k:k + nu * N].reshape(N, nu) * f.u_scale + f.u_offset
        return tf, X, U

    def bounds(self, terminal: str, box: tuple[float, float], t_max: float,
               rotor_terminal: str = "trim"):
        """``lbz, ubz, lbg, ubg`` for the terminal condition ``"origin"`` or ``"box"``.

        ``box`` = (theta [rad], q [rad/s]) half-widths; ``t_max`` [s] bounds ``t_f``.
        """
        f, N = self.form, self.N
        xl = np.tile(f.x_lo, (N + 1, 1))
        xh = np.tile(f.x_hi, (N + 1, 1))
        end_lo, end_hi = f.target.copy(), f.target.copy()
        if terminal == "box":
            end_lo[:2] -= np.asarray(box)
            end_hi[:2] += np.asarray(box)
        moment_free = f.name == "per-motor" and rotor_terminal == "moment"
        if moment_free:
            end_lo[2:], end_hi[2:] = f.x_lo[2:], f.x_hi[2:]
        xl[N], xh[N] = end_lo, end_hi
        ul, uh = np.tile(f.u_lo, (N, 1)), np.tile(f.u_hi, (N, 1))
        ul_s = ((ul - f.u_offset) / f.u_scale).ravel()
        uh_s = ((uh - f.u_offset) / f.u_scale).ravel()
        lbg, ubg = np.zeros(self.ng), np.zeros(self.ng)
        if self.transcription == "single-shooting":
            lbz, ubz = [np.concatenate([[0.0], ul_s])], [np.concatenate([[t_max / f.t_char],
                                                                         uh_s])]
            nx = f.nx
            lbg[:nx] = (end_lo - f.x_offset) / f.x_scale                # terminal state
            ubg[:nx] = (end_hi - f.x_offset) / f.x_scale
            if self.path_states:
                idx = list(self.path_states)
                lo = (f.x_lo[idx] - f.x_offset[idx]) / f.x_scale[idx]
                hi = (f.x_hi[idx] - f.x_offset[idx]) / f.x_scale[idx]
                n_path = len(idx) * (N - 1)
                lbg[nx:nx + n_path] = np.tile(lo, N - 1)
                ubg[nx:nx + n_path] = np.tile(hi, N - 1)
        else:
            parts_lo = [[0.0], ((xl - f.x_offset) / f.x_scale).ravel(), ul_s]
            parts_hi = [[t_max / f.t_char], ((xh - f.x_offset) / f.x_scale).ravel(), uh_s]
            if self.degree:
                parts_lo.append(np.tile((f.x_lo - f.x_offset) / f.x_scale, N * self.degree))
                parts_hi.append(np.tile((f.x_hi - f.x_offset) / f.x_scale, N * self.degree))
            lbz, ubz = parts_lo, parts_hi
        if self.grid == "free":
            lbz.append(np.full(N, FREE_GRID_BOUNDS[0] / N))
            ubz.append(np.full(N, FREE_GRID_BOUNDS[1] / N))
        lbz, ubz = np.concatenate(lbz), np.concatenate(ubz)
        if f.terminal_g is not None and not moment_free:
            lbg[-1], ubg[-1] = -np.inf, np.inf
        return lbz, ubz, lbg, ubg


def _physical(form: Formulation, xs, n: int):
    """Physical states from scaled columns (nx, n)."""
    return xs * ca.repmat(ca.DM(form.x_scale), 1, n) + ca.repmat(ca.DM(form.x_offset), 1, n)


def build_nlp(form: Formulation, N: int, F: ca.Function | None,
              transcription: str = "multiple-shooting", degree: int = 3,
              scheme: str = "legendre", grid: str = "uniform") -> Nlp:
    """The minimum-time NLP of ``form`` on ``N`` intervals.

    Parameters
    ----------
    form : Formulation
    N : int
        Intervals.
    F : casadi.Function or None
        Interval map ``F(x, u, h)`` of the shooting transcriptions (unused by collocation).
    transcription : {"multiple-shooting", "single-shooting", "collocation"}
    degree, scheme
        Collocation points per interval and their family (collocation only).
    grid : {"uniform", "free"}
        Intervals ``t_f / N``, or free lengths ``t_f s_k`` (``sum s_k = 1``).
    """
    nx, nu = form.nx, form.nu
    xsc = ca.DM(form.x_scale)
    usc, uoff = ca.DM(form.u_scale), ca.DM(form.u_offset)
    p = ca.MX.sym("x0", nx)
    free = grid == "free"
    d = int(degree) if transcription == "collocation" else 0
    if transcription == "single-shooting":
        z = ca.MX.sym("z", 1 + nu * N + N * free)
        tf = z[0] * form.t_char
        H = _steps(z, tf, N, free)
        U = ca.reshape(z[1:1 + nu * N], nu, N) * ca.repmat(usc, 1, N) + ca.repmat(uoff, 1, N)
        Xr = F.mapaccum("roll", N)(p, U, H)                           # x_1 .. x_N
        scaled = (Xr - ca.repmat(ca.DM(form.x_offset), 1, N)) / ca.repmat(xsc, 1, N)
        g = [scaled[:, N - 1]]
        path = tuple(i for i in range(nx)
                     if np.isfinite(form.x_lo[i]) or np.isfinite(form.x_hi[i]))
        if path and N > 1:
            g.append(ca.vec(scaled[list(path), :N - 1]))
        if free:
            g.append(ca.sum1(z[-N:]) - 1.0)
        if form.terminal_g is not None:
            g.append(form.terminal_g(Xr[:, N - 1]))
        nodes = ca.Function("nodes", [z, p], [ca.horzcat(p, Xr)])
        problem = {"x": z, "p": p, "f": z[0], "g": ca.vertcat(*g)}
        return Nlp(form, N, problem, int(problem["g"].shape[0]), transcription, np.zeros(0),
                   nodes, path, grid)
    nz = 1 + nx * (N + 1) + nu * N + nx * d * N + N * free
    z = ca.MX.sym("z", nz)
    tf = z[0] * form.t_char
    H = _steps(z, tf, N, free)
    k = 1 + nx * (N + 1)
    X = _physical(form, ca.reshape(z[1:k], nx, N + 1), N + 1)
    U = ca.reshape(z[k:k + nu * N], nu, N) * ca.repmat(usc, 1, N) + ca.repmat(uoff, 1, N)
    g = [(X[:, 0] - p) / xsc]
    tau = np.zeros(0)
    if transcription == "collocation":
        tau, C, D = collocation_coefficients(d, scheme)
        Xc = _physical(form, ca.reshape(z[k + nu * N:k + nu * N + nx * d * N], nx, d * N),
                       d * N)
        G = _collocation_interval(form, C, D)
        eqs, ends = G.map(N)(X[:, :N], ca.reshape(Xc, nx * d, N), U, H)
        g += [ca.vec(eqs), ca.vec((X[:, 1:] - ends) / ca.repmat(xsc, 1, N))]
    else:
        Xn = F.map(N)(X[:, :N], U, H)
        g.append(ca.vec((X[:, 1:] - Xn) / ca.repmat(xsc, 1, N)))
    if free:
        g.append(ca.sum1(z[-N:]) - 1.0)
    if form.terminal_g is not None:
        g.append(form.terminal_g(X[:, N]))
    problem = {"x": z, "p": p, "f": z[0], "g": ca.vertcat(*g)}
    return Nlp(form, N, problem, int(problem["g"].shape[0]), transcription, tau, grid=grid)


def _steps(z, tf, N: int, free: bool):
    """Interval lengths (1, N) [s]: ``t_f / N``, or ``t_f s_k`` from the last N entries."""
    return ca.transpose(tf * z[-N:]) if free else ca.repmat(tf / N, 1, N)


def _collocation_interval(form: Formulation, C: np.ndarray, D: np.ndarray) -> ca.Function:
    """``G(x_k, x_c (nx d), u, h) -> (scaled collocation residuals (nx d), x at the end)``."""
    nx, nu, d = form.nx, form.nu, C.shape[0] - 1
    if d < 1:
        raise InputError("collocation needs a degree >= 1")
    xk, xc = ca.SX.sym("xk", nx), ca.SX.sym("xc", nx * d)
    u, h = ca.SX.sym("u", nu), ca.SX.sym("h")
    pts = [xk] + [xc[j * nx:(j + 1) * nx] for j in range(d)]
    scale = ca.DM(form.x_scale)
    res = []
    for j in range(1, d + 1):
        slope = sum(C[r, j] * pts[r] for r in range(d + 1))
        res.append((slope - h * form.rhs(pts[j], u)) / scale)
    end = sum(D[r] * pts[r] for r in range(d + 1))
    return ca.Function("G", [xk, xc, u, h], [ca.vertcat(*res), end])
