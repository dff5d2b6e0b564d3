"""Tight references of torque-driven FE rotors: scipy's Radau (or DOP853) on the monolithic
equations, read straight from a model's .npz (not through georotor's loader or stepper).

The equations (FERotor.fmu's shaft = "torque"; derived from the Lagrangian in
georotor/rotor/torque.py's docstring, written here again from it):

    M q'' + (C + W G) q' + (K + W' G/2) q = F_u,   F_u = -me (W' U(th) + W^2 U'(th))
    J W' + ((G/2) q + me U(th))^T q'' = T,         th = phi + phase, phi' = W

U(th) = (-sin th, cos th) on the x, y dofs of the unbalance node, U' = dU/dth; K, C the .npz's
(constant-coefficient models only). The accelerations solve the symmetric system
[[M, a], [a^T, J]] (q'', W') = (r_q, r_W), a = (G/2) q + me U, by its Schur complement on J.

Integrated in (q, p = M q', phi, W[, i]) with the exact Jacobian (:func:`rhs_factory`). The drive:
a constant torque T, or a permanent-magnet DC motor with its rotor on the shaft
(DCMotor.fmu's equations: L i' = V - R i - k_t W, T = k_t i, its inertia J_m added to J), the
motor's current then a state too. Used by tests/test_torque.py and models/MotorStart/make_ref.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp


@dataclass(frozen=True)
class Motor:
    """A permanent-magnet DC motor: armature R [Ohm], L [H], torque constant k_t [N.m/A],
    rotor inertia J_m [kg.m2], supply voltage V [V], initial current i0 [A]."""

    R: float
    L: float
    k_t: float
    J_m: float
    V: float
    i0: float = 0.0


def load(npz: Path) -> dict:
    d = np.load(npz, allow_pickle=False)
    if "coef_speed_grid" in d.files:
        raise ValueError("constant-coefficient models only")
    return {k: np.asarray(d[k], float) for k in ("M", "K", "C", "G")} | {
        "dpn": int(d["dofs_per_node"]), "Ip": float(d["Ip"]) if "Ip" in d.files else np.nan}


def rhs_factory(m: dict, J: float, me: float, unbalance_node: int, phase: float = 0.0,
                torque: float = 0.0, motor: Motor | None = None):
    """f(t, y) of y = (q, v, phi, W[, i]), with its exact Jacobian f.jac; f.momentum: the same
    system in y = (q, p, phi, W[, i]), p = M v, what :func:`solve` integrates (in (q, v) the
    accelerations M^-1 (...) of the light rotational dofs carry rounding noise that made
    Radau's error control reject step after step below rtol 1e-8; in (q, p) M^-1 acts on p
    alone, for q' = v)."""
    M, K, C, G = m["M"], m["K"], m["C"], m["G"]
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    ix, iy = m["dpn"] * unbalance_node, m["dpn"] * unbalance_node + 1
    Jt = J + (motor.J_m if motor is not None else 0.0)

    def f(t: float, y: np.ndarray) -> np.ndarray:
        q, v, phi, W = y[:n], y[n:2 * n], y[2 * n], y[2 * n + 1]
        th = phi + phase
        s, c = np.sin(th), np.cos(th)
        a = 0.5 * (G @ q)
        a[ix] -= me * s
        a[iy] += me * c
        r = -(C @ v) - W * (G @ v) - K @ q
        r[ix] += me * W * W * c  # -me W^2 U', U' = (-cos, -sin)
        r[iy] += me * W * W * s
        T = torque if motor is None else motor.k_t * y[2 * n + 2]
        Mr, Ma = Minv @ r, Minv @ a
        Wd = (T - a @ Mr) / (Jt - a @ Ma)
        qdd = Mr - Wd * Ma
        out = [v, qdd, [W, Wd]]
        if motor is not None:
            out.append([(motor.V - motor.R * y[2 * n + 2] - motor.k_t * W) / motor.L])
        return np.concatenate(out)

    def jac(t: float, y: np.ndarray) -> np.ndarray:
        """The exact Jacobian of f (Radau's Newton iteration converges in few iterations
        with it; an approximate one made rtol 1e-10 take hours), from the derivatives of
        Wd = (T - a.Mr) / den, den = J - a.Ma, and q'' = Mr - Wd Ma (Mr = M^-1 r,
        Ma = M^-1 a)."""
        q, v, phi, W = y[:n], y[n:2 * n], y[2 * n], y[2 * n + 1]
        th = phi + phase
        s, c = np.sin(th), np.cos(th)
        a = 0.5 * (G @ q)
        a[ix] -= me * s
        a[iy] += me * c
        D = C + W * G
        r = -(D @ v) - K @ q
        r[ix] += me * W * W * c
        r[iy] += me * W * W * s
        T = torque if motor is None else motor.k_t * y[2 * n + 2]
        Mr, Ma = Minv @ r, Minv @ a
        den = Jt - a @ Ma
        Wd = (T - a @ Mr) / den
        uP = np.zeros(n)  # da/dphi = me U'(th)
        uP[ix], uP[iy] = -me * c, -me * s
        rP = np.zeros(n)  # dr/dphi = me W^2 U(th)
        rP[ix], rP[iy] = -me * W * W * s, me * W * W * c
        rW = -(G @ v)  # dr/dW
        rW[ix] += 2.0 * me * W * c
        rW[iy] += 2.0 * me * W * s
        gq = (0.5 * (G @ Mr) + K.T @ Ma - Wd * (G @ Ma)) / den  # dWd/dq
        gv = (D.T @ Ma) / den  # dWd/dv
        gphi = (-(uP @ Mr) - Ma @ rP + 2.0 * Wd * (Ma @ uP)) / den
        gW = -(Ma @ rW) / den
        nn = len(y)
        out = np.zeros((nn, nn))
        out[:n, n:2 * n] = np.eye(n)
        out[n:2 * n, :n] = -Minv @ K - np.outer(Ma, gq) - 0.5 * Wd * (Minv @ G)
        out[n:2 * n, n:2 * n] = -Minv @ D - np.outer(Ma, gv)
        out[n:2 * n, 2 * n] = Minv @ rP - gphi * Ma - Wd * (Minv @ uP)
        out[n:2 * n, 2 * n + 1] = Minv @ rW - gW * Ma
        out[2 * n, 2 * n + 1] = 1.0
        out[2 * n + 1, :n], out[2 * n + 1, n:2 * n] = gq, gv
        out[2 * n + 1, 2 * n], out[2 * n + 1, 2 * n + 1] = gphi, gW
        if motor is not None:
            out[n:2 * n, 2 * n + 2] = -(motor.k_t / den) * Ma
            out[2 * n + 1, 2 * n + 2] = motor.k_t / den
            out[2 * n + 2, 2 * n + 1] = -motor.k_t / motor.L
            out[2 * n + 2, 2 * n + 2] = -motor.R / motor.L
        return out

    f.jac = jac

    def to_v(y: np.ndarray) -> np.ndarray:
        z = y.copy()
        z[n:2 * n] = Minv @ y[n:2 * n]
        return z

    def g(t: float, y: np.ndarray) -> np.ndarray:
        d = f(t, to_v(y))
        d[n:2 * n] = M @ d[n:2 * n]
        return d

    def gjac(t: float, y: np.ndarray) -> np.ndarray:
        """T J T^-1, T = diag(I, M, 1, ...): the Jacobian in (q, p)."""
        Jm = jac(t, to_v(y))
        Jm[:, n:2 * n] = Jm[:, n:2 * n] @ Minv
        Jm[n:2 * n, :] = M @ Jm[n:2 * n, :]
        return Jm

    g.jac = gjac
    f.momentum = g
    return f


def solve(npz: Path, t: np.ndarray, J: float, me: float, unbalance_node: int,
          phase: float = 0.0, torque: float = 0.0, motor: Motor | None = None,
          W0: float = 0.0, method: str = "Radau", rtol: float = 1e-10,
          atol: float = 1e-14) -> dict[str, np.ndarray]:
    """From rest (q = v = 0, phi = 0, speed W0): q, v, phi, W (and i) at the times t."""
    m = load(npz)
    n = m["M"].shape[0]
    y0 = np.zeros(2 * n + 2 + (motor is not None))
    y0[2 * n + 1] = W0
    if motor is not None:
        y0[-1] = motor.i0
    g = rhs_factory(m, J, me, unbalance_node, phase, torque, motor).momentum
    extra = {"jac": g.jac} if method in ("Radau", "BDF") else {}
    sol = solve_ivp(g, (t[0], t[-1]), y0, method=method, t_eval=t, rtol=rtol, atol=atol,
                    **extra)  # (from rest: p = M v = 0 at the start too)
    if not sol.success:
        raise RuntimeError(sol.message)
    Y = sol.y.T
    out = {"q": Y[:, :n], "v": Y[:, n:2 * n] @ np.linalg.inv(m["M"]).T, "phi": Y[:, 2 * n],
           "W": Y[:, 2 * n + 1], "nfev": sol.nfev}
    if motor is not None:
        out["i"] = Y[:, 2 * n + 2]
    return out
