"""Tight references of FE run-ups and coast-downs: scipy's DOP853 on the run-up equation, read
straight from a model's .npz (not through georotor's loader or stepper).

    M q'' + (C(W) + W G) q' + (K(W) + W' Ksdt) q = F_unb(t),   W = W(t), W' = dW/dt

as the first-order system x = (q, v), x' = A(t) x + b(t), with W, W' and phi = int W in closed
form for a speed ramp through given points (piecewise-linear W: constant W' on each segment,
what SpeedProfile.fmu's tables give). K(W), C(W): the .npz's K, C for constant-coefficient
models; with a speed grid, ``K_shaft`` plus every bearing's ``bearing_K_grid`` coefficients
interpolated linearly in W (held outside the grid), the same model as the FMU's (not ROSS's
spline of its tables). The unbalance is ROSS's: me (W^2 cos(phi + phase) + W' sin(phi +
phase), W^2 sin(phi + phase) - W' cos(phi + phase)) at the unbalance node.

Used by the tests (tests/test_runup.py), the stored references (models/fe/export_ross.py
--runup-only, models/FERunup/make_ref.py) and benchmarks/fe_runup.py. DOP853 and Radau go
through M^-1: on a model with an ill-conditioned M (rotor_example_with_damping: cond 9.3e6)
its rounding perturbs the equation by about 1e-10 of the response. collocation_reference
(fixed-step Radau IIA in the mass-matrix form, no M^-1) is the tighter one there
(benchmarks/runup_precision.py --tight).

    python models/fe/runup_reference.py MODEL.npz --ramp 0:0,0.6:300 --unbalance 12 --probe 18
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp


@dataclass(frozen=True)
class Ramp:
    """Shaft speed through (t_i, W_i), linear in between, held outside; phi(0) = phi0."""

    times: tuple[float, ...]
    speeds: tuple[float, ...]
    phi0: float = 0.0

    def _seg(self, t: float) -> tuple[float, float, float, float]:
        """(t_i, W_i, slope, phi(t_i)) of the segment holding t."""
        T, V = self.times, self.speeds
        phi = self.phi0
        if t < T[0]:
            return T[0], V[0], 0.0, phi
        for i in range(len(T) - 1):
            a = (V[i + 1] - V[i]) / (T[i + 1] - T[i])
            if t < T[i + 1]:
                return T[i], V[i], a, phi
            dt = T[i + 1] - T[i]
            phi += V[i] * dt + 0.5 * a * dt * dt
        return T[-1], V[-1], 0.0, phi

    def state(self, t: float) -> tuple[float, float, float]:
        """(phi, W, W') at t (t >= times[0])."""
        t0, W0, a, phi0 = self._seg(t)
        s = t - t0
        return phi0 + W0 * s + 0.5 * a * s * s, W0 + a * s, a

    @classmethod
    def parse(cls, text: str) -> Ramp:
        """'t0:W0,t1:W1,...'"""
        pts = [tuple(float(v) for v in p.split(":")) for p in text.split(",")]
        return cls(tuple(p[0] for p in pts), tuple(p[1] for p in pts))


def load_npz(path: str | Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def speed_matrices(d: dict):
    """K(W), C(W) of the .npz as a function (module doc)."""
    if "coef_speed_grid" not in d:
        K, C = d["K"], d["C"]
        return lambda W: (K, C)
    g = d["coef_speed_grid"]
    nodes = d["bearing_nodes"]
    dpn = int(d["dofs_per_node"])

    def at(W: float):
        w = min(max(W, g[0]), g[-1])
        i = min(int(np.searchsorted(g, w, side="right")) - 1, len(g) - 2)
        f = (w - g[i]) / (g[i + 1] - g[i])
        K, C = d["K_shaft"].copy(), d["C_shaft"].copy()
        for b, nd in enumerate(nodes):
            k = slice(dpn * nd, dpn * nd + 2)
            K[k, k] += (1 - f) * d["bearing_K_grid"][b, i] + f * d["bearing_K_grid"][b, i + 1]
            C[k, k] += (1 - f) * d["bearing_C_grid"][b, i] + f * d["bearing_C_grid"][b, i + 1]
        return K, C

    return at


def unbalance_force(theta: float, W: float, a: float, me: float) -> tuple[float, float]:
    """ROSS's unbalance force (module doc) at angle theta = phi + phase, speed W, acceleration
    a."""
    c, s = np.cos(theta), np.sin(theta)
    return me * (W * W * c + a * s), me * (W * W * s - a * c)


def reference(path: str | Path, ramp: Ramp, t: np.ndarray, unbalance: int, me: float = 1e-3,
              phase: float = 0.0, rtol: float = 1e-10, atol_q: float | None = None,
              ksdt: bool = True, method: str = "DOP853") -> dict:
    """q and v at the times ``t`` (from rest at t[0]) by DOP853 (or ``method`` "Radau", with
    the exact Jacobian A(t): for the stiff damped models, whose overdamped modes hold an
    explicit method to tiny steps) at ``rtol``; also the number of right-hand-side
    evaluations and the wall time."""
    d = load_npz(path)
    n = d["M"].shape[0]
    dpn = int(d["dofs_per_node"])
    Minv = np.linalg.inv(d["M"])
    MG = Minv @ d["G"]
    MKs = Minv @ d["Ksdt"] if ksdt else np.zeros((n, n))
    bx, by = Minv[:, dpn * unbalance], Minv[:, dpn * unbalance + 1]
    KC = speed_matrices(d)
    const = "coef_speed_grid" not in d
    if const:
        MK, MC = Minv @ d["K"], Minv @ d["C"]

    def rhs(tt: float, x: np.ndarray) -> np.ndarray:
        q, v = x[:n], x[n:]
        phi, W, a = ramp.state(tt)
        if const:
            acc = -(MK @ q) - MC @ v
        else:
            K, C = KC(W)
            acc = -(Minv @ (K @ q + C @ v))
        acc -= W * (MG @ v) + a * (MKs @ q)
        fx, fy = unbalance_force(phi + phase, W, a, me)
        acc += fx * bx + fy * by
        return np.concatenate([v, acc])

    Z, eye = np.zeros((n, n)), np.eye(n)

    def jac(tt: float, x: np.ndarray) -> np.ndarray:
        _, W, a = ramp.state(tt)
        if const:
            Kq, Cv = MK, MC
        else:
            K, C = KC(W)
            Kq, Cv = Minv @ K, Minv @ C
        return np.block([[Z, eye], [-(Kq + a * MKs), -(Cv + W * MG)]])

    extra = {"jac": jac} if method == "Radau" else {}
    # absolute tolerances: displacements of these runs are below 1e-2 m, velocities 10 m/s
    aq = rtol * 1e-6 if atol_q is None else atol_q
    atol = np.concatenate([np.full(n, aq), np.full(n, aq * 1e3)])
    # the segments' ends are kinks of W(t): integrate segment by segment
    cuts = _cuts(ramp, t)
    x = np.zeros(2 * n)
    out = np.zeros((len(t), 2 * n))
    nfev = 0
    t0 = time.perf_counter()
    out[0] = x
    for a, b in zip(cuts, cuts[1:]):
        sel = (t > a) & (t <= b)
        te = np.union1d(t[sel], [b])
        sol = solve_ivp(rhs, (a, b), x, method=method, t_eval=te, rtol=rtol, atol=atol, **extra)
        if not sol.success:
            raise RuntimeError(sol.message)
        out[sel] = sol.y.T[np.isin(te, t[sel])]
        x = sol.y[:, -1]
        nfev += sol.nfev
    return {"q": out[:, :n], "v": out[:, n:], "t": t, "nfev": nfev,
            "wall": time.perf_counter() - t0, "rtol": rtol, "method": method}


def _cuts(ramp: Ramp, t: np.ndarray) -> list[float]:
    """t's ends and the ramp's kinks between them: W(t) is smooth between two cuts."""
    return sorted({float(c) for c in ramp.times if t[0] < c < t[-1]} | {float(t[0]),
                                                                      float(t[-1])})


def radau_iia(stages: int) -> tuple[np.ndarray, np.ndarray]:
    """(nodes c, matrix a) of the Radau IIA collocation method with ``stages`` stages (order
    2 s - 1, L-stable; Hairer and Wanner, Solving ODEs II, sec. IV.5): c the zeros of
    P_s(2c - 1) - P_s-1(2c - 1) (shifted Legendre polynomials; c_s = 1), a_ij the integral
    from 0 to c_i of the j-th Lagrange polynomial on c."""
    from numpy.polynomial import Legendre
    from numpy.polynomial import polynomial as P

    c = np.sort((Legendre.basis(stages, [0, 1]) - Legendre.basis(stages - 1, [0, 1])).roots()
                .real)
    a = np.empty((stages, stages))
    for j in range(stages):
        lj = np.array([1.0])
        for k in range(stages):
            if k != j:
                lj = P.polymul(lj, np.array([-c[k], 1.0]) / (c[j] - c[k]))
        a[:, j] = P.polyval(c, P.polyint(lj))
    return c, a


def collocation_reference(path: str | Path, ramp: Ramp, t: np.ndarray, unbalance: int,
                          me: float = 1e-3, phase: float = 0.0, h: float = 5e-5,
                          stages: int = 4, ksdt: bool = True, refine: int = 2) -> dict:
    """q and v at the times ``t`` (from rest at t[0]) by the Radau IIA collocation method of
    ``stages`` stages at a fixed step (at most h, equal between consecutive times of ``t`` and
    the ramp's kinks), on the equation in its mass-matrix form E y' = J(t) y + f(t), y =
    (w q, v), E = diag(I, M), J = [[0, w I], [-(K(W) + W' Ksdt) / w, -(C(W) + W G)]], f = (0,
    F_unb): each step is one dense solve for the stage values, E (Y_i - y) - h sum_j a_ij
    (J_j Y_j + f_j) = 0, and y_n+1 = Y_s. No inverse of M (cond(M) reaches 1e7 on the FE models,
    and M^-1's rounding would perturb the equation by as much); w = sqrt(max eig(K, M)) gives
    both blocks one scale, and the solve is refined with residuals in extended precision (the
    stage matrix is ill conditioned by the stiff modes, and its rounding would reach the slow
    ones). Implicit and L-stable: for the stiff damped models, where DOP853 is held to tiny
    steps; a mode with h omega above about 1 is damped by the step, so h must resolve the
    excited modes (benchmarks/runup_precision.py's doc)."""
    from scipy.linalg import eigh, lu_factor, lu_solve

    d = load_npz(path)
    M, G = d["M"], d["G"]
    n = M.shape[0]
    dpn = int(d["dofs_per_node"])
    Ks = d["Ksdt"] if ksdt else np.zeros((n, n))
    KC = speed_matrices(d)
    K0, _ = KC(ramp.state(float(t[0]))[1])
    w = float(np.sqrt(np.abs(eigh(0.5 * (K0 + K0.T), M, eigvals_only=True)).max()))
    c, a = radau_iia(stages)
    N = 2 * n
    E = np.zeros((N, N))
    E[:n, :n] = np.eye(n)
    E[n:, n:] = M
    ux, uy = dpn * unbalance, dpn * unbalance + 1

    def J(tt: float) -> np.ndarray:
        _, W, acc = ramp.state(tt)
        K, C = KC(W)
        out = np.zeros((N, N))
        out[:n, n:] = w * np.eye(n)
        out[n:, :n] = -(K + acc * Ks) / w
        out[n:, n:] = -(C + W * G)
        return out

    def f(tt: float) -> np.ndarray:
        phi, W, acc = ramp.state(tt)
        out = np.zeros(N)
        out[n + ux], out[n + uy] = unbalance_force(phi + phase, W, acc, me)
        return out

    grid = np.union1d(t, _cuts(ramp, t))
    y = np.zeros(N)
    out = np.zeros((len(t), N))
    big = np.empty((stages * N, stages * N))
    nsteps, k = 0, 1
    t0 = time.perf_counter()
    for ta, tb in zip(grid, grid[1:]):
        m = max(1, int(np.ceil((tb - ta) / h * (1 - 1e-12))))
        s = (tb - ta) / m
        for j in range(m):
            ts = ta + j * s + c * s
            Js = [J(tt) for tt in ts]
            fs = np.array([f(tt) for tt in ts])
            for i in range(stages):
                for jj in range(stages):
                    blk = -s * a[i, jj] * Js[jj]
                    if i == jj:
                        blk += E
                    big[i * N:(i + 1) * N, jj * N:(jj + 1) * N] = blk
            rhs = ((E @ y)[None, :] + s * (a @ fs)).ravel()
            lu = lu_factor(big, check_finite=False)
            Y = lu_solve(lu, rhs, check_finite=False)
            if refine:
                bigl, rhsl = big.astype(np.longdouble), rhs.astype(np.longdouble)
                for _ in range(refine):
                    r = (rhsl - bigl @ Y.astype(np.longdouble)).astype(float)
                    Y = Y + lu_solve(lu, r, check_finite=False)
            y = Y[-N:]
        nsteps += m
        while k < len(t) and t[k] <= tb * (1 + 1e-15):
            out[k] = y
            k += 1
    return {"q": out[:, :n] / w, "v": out[:, n:], "t": t, "nsteps": nsteps, "stages": stages,
            "wall": time.perf_counter() - t0, "h": h, "method": f"RadauIIA{stages}"}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("npz")
    ap.add_argument("--ramp", required=True, help="t0:W0,t1:W1,... [s:rad/s]")
    ap.add_argument("--unbalance", type=int, required=True)
    ap.add_argument("--probe", type=int, required=True)
    ap.add_argument("--dt", type=float, default=1e-4)
    ap.add_argument("--rtol", type=float, default=1e-10)
    args = ap.parse_args(argv)
    ramp = Ramp.parse(args.ramp)
    t = np.arange(int(round((ramp.times[-1] - ramp.times[0]) / args.dt)) + 1) * args.dt
    r = reference(args.npz, ramp, t + ramp.times[0], args.unbalance, rtol=args.rtol)
    q = r["q"][:, 4 * args.probe: 4 * args.probe + 2]
    print(f"nfev {r['nfev']}, wall {r['wall']:.1f} s, max |probe| {np.abs(q).max():.6e} m")


if __name__ == "__main__":
    main()
