"""Tight references of torque-driven FE rotors: scipy's Radau (or DOP853) on the monolithic
equations, read straight from a model's .npz (not through georotor's loader or stepper).

The equations (FERotor.fmu's shaft = "torque"; derived from the Lagrangian in
georotor/rotor/torque.py's docstring, written here again from it):

    M q'' + (C + W G) q' + (K + W' G/2) q = F_u,   F_u = -me (W' U(th) + W^2 U'(th))
    J W' + ((G/2) q + me U(th))^T q'' = T,         th = phi + phase, phi' = W

U(th) = (-sin th, cos th) on the x, y dofs of the unbalance node, U' = dU/dth; K, C the .npz's
(constant-coefficient models only). The accelerations solve the symmetric system
[[M, a], [a^T, J]] (q'', W') = (r_q, r_W), a = (G/2) q + me U, by its Schur complement on J.

The drive: a constant torque T, or a permanent-magnet DC motor with its rotor on the shaft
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
    """f(t, y) of y = (q, v, phi, W[, i])."""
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
        """The Jacobian of f without the speed coupling's small terms (the lateral linear
        system at the current speed, the speed's effect on it, the motor): Radau's Newton
        iteration only needs it near enough; the accuracy is that of its error control."""
        v, W = y[n:2 * n], y[2 * n + 1]
        th = y[2 * n] + phase
        nn = len(y)
        out = np.zeros((nn, nn))
        out[:n, n:2 * n] = np.eye(n)
        out[n:2 * n, :n] = -Minv @ K
        out[n:2 * n, n:2 * n] = -Minv @ (C + W * G)
        dW = -(G @ v)
        dW[ix] += 2.0 * me * W * np.cos(th)
        dW[iy] += 2.0 * me * W * np.sin(th)
        out[n:2 * n, 2 * n + 1] = Minv @ dW
        out[2 * n, 2 * n + 1] = 1.0
        if motor is not None:
            out[2 * n + 1, 2 * n + 2] = motor.k_t / Jt
            out[2 * n + 2, 2 * n + 1] = -motor.k_t / motor.L
            out[2 * n + 2, 2 * n + 2] = -motor.R / motor.L
        return out

    f.jac = jac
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
    f = rhs_factory(m, J, me, unbalance_node, phase, torque, motor)
    extra = {"jac": f.jac} if method in ("Radau", "BDF") else {}
    sol = solve_ivp(f, (t[0], t[-1]), y0, method=method, t_eval=t, rtol=rtol, atol=atol,
                    **extra)
    if not sol.success:
        raise RuntimeError(sol.message)
    Y = sol.y.T
    out = {"q": Y[:, :n], "v": Y[:, n:2 * n], "phi": Y[:, 2 * n], "W": Y[:, 2 * n + 1],
           "nfev": sol.nfev}
    if motor is not None:
        out["i"] = Y[:, 2 * n + 2]
    return out
