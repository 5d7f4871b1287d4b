"""The multiple-shooting NLP of one formulation: interval integrator, constraints, bounds.

Decision vector ``z = (t_f / T_c, x_0 .. x_N, u_0 .. u_{N-1})`` (scaled, see
:mod:`ocp.formulations`); parameter ``p = x0`` (physical). Constraints ``g``: the initial state,
the scaled shooting gaps and, per-motor, the terminal angular acceleration. Terminal conditions
are bounds on ``x_N``, so "origin" and "box" share one NLP.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ocp.formulations import Formulation

__all__ = ["Nlp", "build_nlp", "interval_function"]


def interval_function(form: Formulation, integrator: str = "rk4", steps: int = 1
                      ) -> ca.Function:
    """``F(x, u, h)``: the state after holding ``u`` for ``h`` [s] from ``x`` (physical units).

    ``"rk4"``: ``steps`` classic Runge-Kutta steps (SX, expandable); otherwise a CasADi
    ``integrator`` plugin with time normalized to [0, 1].
    """
    nx, nu = form.nx, form.nu
    x, u, h = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("h")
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


@dataclass(frozen=True)
class Nlp:
    """The NLP of a formulation on ``N`` intervals, with packing and bounds."""

    form: Formulation
    N: int
    problem: dict          # {"x": z, "p": x0, "f": t_f / T_c, "g": constraints}
    ng: int

    def pack(self, tf: float, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Scaled ``z`` from ``t_f`` [s], states (N + 1, nx) and controls (N, nu)."""
        f = self.form
        xs = (X - f.x_offset) / f.x_scale
        us = (U - f.u_offset) / f.u_scale
        return np.concatenate([[tf / f.t_char], xs.ravel(), us.ravel()])   # column-major = rows

    def unpack(self, z: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Inverse of :meth:`pack`: ``t_f`` [s], states (N + 1, nx), controls (N, nu)."""
        f, N, nx, nu = self.form, self.N, self.form.nx, self.form.nu
        tf = float(z[0]) * f.t_char
        X = z[1:1 + nx * (N + 1)].reshape(N + 1, nx) * f.x_scale + f.x_offset
        U = z[1 + nx * (N + 1):].reshape(N, nu) * f.u_scale + f.u_offset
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
        lbz = np.concatenate([[0.0], ((xl - f.x_offset) / f.x_scale).ravel(),
                              ((ul - f.u_offset) / f.u_scale).ravel()])
        ubz = np.concatenate([[t_max / f.t_char], ((xh - f.x_offset) / f.x_scale).ravel(),
                              ((uh - f.u_offset) / f.u_scale).ravel()])
        lbg, ubg = np.zeros(self.ng), np.zeros(self.ng)
        if f.terminal_g is not None and not moment_free:
            lbg[-1], ubg[-1] = -np.inf, np.inf
        return lbz, ubz, lbg, ubg


def build_nlp(form: Formulation, N: int, F: ca.Function) -> Nlp:
    """The minimum-time shooting NLP of ``form`` on ``N`` intervals with interval map ``F``."""
    nx, nu = form.nx, form.nu
    nz = 1 + nx * (N + 1) + nu * N
    z = ca.MX.sym("z", nz)
    p = ca.MX.sym("x0", nx)
    tf = z[0] * form.t_char
    xs = ca.reshape(z[1:1 + nx * (N + 1)], nx, N + 1)
    us = ca.reshape(z[1 + nx * (N + 1):], nu, N)
    xsc, xoff = ca.DM(form.x_scale), ca.DM(form.x_offset)
    usc, uoff = ca.DM(form.u_scale), ca.DM(form.u_offset)
    X = xs * ca.repmat(xsc, 1, N + 1) + ca.repmat(xoff, 1, N + 1)
    U = us * ca.repmat(usc, 1, N) + ca.repmat(uoff, 1, N)
    Xn = F.map(N)(X[:, :N], U, ca.repmat(tf / N, 1, N))
    gaps = (X[:, 1:] - Xn) / ca.repmat(xsc, 1, N)
    g = [(X[:, 0] - p) / xsc, ca.vec(gaps)]
    if form.terminal_g is not None:
        g.append(form.terminal_g(X[:, N]))
    problem = {"x": z, "p": p, "f": z[0], "g": ca.vertcat(*g)}
    return Nlp(form, N, problem, int(problem["g"].shape[0]))
