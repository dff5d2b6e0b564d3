"""Write the cross-check reference of the AMBRig system (models/AMBRig.ssp).

    python models/AMBRig/make_ref.py [--check]

The system (georotor.build.systems.AMB_RIG: ROSS's rotor_amb_example on its two active
magnetic bearings, each a MagneticBearing actuator and an AMBController at a port) as one
monolithic sampled-data system, written here from the model file and the published laws with
numpy and scipy alone (never from georotor's components, never a co-simulation):

* the rotor: M q'' + (C_shaft + W G) q' + K_shaft q = f_unbalance(t) + P^T F_amb, the .npz's
  matrices without the bearings (their coefficients are what the AMBs replace), 1e-6 kg.m of
  unbalance at its node 29, me W^2 (cos W t, sin W t), from rest;
* each actuator's force on the shaft at its node, instantaneous in the displacement:
  (v, w) = R (x, y), F_a = k_m ((i0 + i_a)^2 / (g0 - s_a)^2 - (i0 - i_a)^2 / (g0 + s_a)^2),
  F = R^T (F_v, F_w), k_m = mu0 nw^2 ag cos(alpha) / 4 (Schweitzer and Maslen, eq. 4.20);
* each controller sampled at the communication points t_k = k H: e_k = -k_sense (v, w)(t_k),
  Tustin's recurrence of ROSS's PID with its filtered derivative (P = kp e_k, I_k = I_(k-1) +
  ki (H / 2)(e_k + e_(k-1)), D_k = a D_(k-1) + b (e_k - e_(k-1)), a = (2 - n_f H) / (2 + n_f H),
  b = 2 kd n_f / (2 + n_f H); the first sample at rest), u_k = clip(k_amp (P + I + D), i_max);
* the timing of the SSD's masters (Jacobi, every output read before any input is set): the
  sample of t_k reaches the actuator's current input at t_(k+1) (the controller's output read
  at t_(k+1) is the sample it committed at t_k) and the actuator's force with that current
  acts on the rotor from t_(k+2) (read at t_(k+2), applied over the next step): over
  [t_j, t_(j+1)) the current is u_(j-2), zero before. The rotor's port linearization
  (port_delay = 1) makes the force over a step the actuator's force at the step's
  displacement to second order in the step's change, with the centre's stiffness ks in
  place of the local one (a relative difference 3 (s / g0)^2 + (i / i0)^2, below 1e-4 on
  this orbit): the monolithic force is the instantaneous F_amb(q(t), u_(j-2)).

Solved by scipy's Radau at rtol 1e-10 (atol far below the displacements and velocities) over
each sampling interval, restarted at every sample with its exact Jacobian (the currents are
piecewise constant: the right-hand side is smooth inside an interval).

* ``AMBRig_ref.csv``: "time", the rotor's probe (node 29) and port (12, 43) displacements and
  the controllers' currents as a Jacobi master records them at t_k (after the step: u_(k-1)),
  every OUTPUT_STEP = 0.2 ms over the experiment (communication points of the 0.1 ms step);
* ``AMBRig_ref.opt``: StartTime, StopTime, StepSize (the system's communication step),
  RelTol.

``--check`` regenerates in memory and exits non-zero if the stored files differ by more than
CHECK_TOL.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))

from georotor.build.systems import AMB_RIG as SYSTEM  # noqa: E402
from georotor.host import crosscheck  # noqa: E402

MODEL = "AMBRig"
NPZ = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / "rotor_amb_example.npz"
OUTPUT_STEP = 2e-4
RTOL = 1e-10
# the displacements reach ~1e-7 m, the velocities ~1e-4 m/s over the run: atol ~1e-6 of their
# peaks (the stiffest modes, 1.4e6 rad/s, then need no resolving below it)
ATOL_Q, ATOL_V = 1e-13, 1e-10
MU0 = 4e-7 * math.pi  # ROSS's 4 pi 1e-7
# Radau's step sequence may differ with another BLAS: within its tolerance, ~1e-10 of the
# largest value (a few 1e-6 m, 1e-3 A)
CHECK_TOL = 1e-13
DELAY = 2  # samples from a displacement to the current acting on the rotor (Jacobi)
COLUMNS = ("time", "rotor.probe_x", "rotor.probe_y", "rotor.port1_x", "rotor.port1_y",
           "rotor.port2_x", "rotor.port2_y", "ctrl1.ix", "ctrl1.iy", "ctrl2.ix", "ctrl2.iy")


class Actuator:
    """The two pairs' force law and its Jacobian in x, y (written out here)."""

    def __init__(self, p: dict) -> None:
        self.km = MU0 * p["nw"] ** 2 * p["ag"] * math.cos(p["alpha"]) / 4.0
        self.g0, self.i0 = p["g0"], p["i0"]
        c, s = math.cos(p["sensors_axis_rotation"]), math.sin(p["sensors_axis_rotation"])
        self.R = np.array([[c, s], [-s, c]])

    def force(self, q: np.ndarray, i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self.R @ q
        a, b = (self.i0 + i) ** 2, (self.i0 - i) ** 2
        F = self.km * (a / (self.g0 - s) ** 2 - b / (self.g0 + s) ** 2)
        dF = 2 * self.km * (a / (self.g0 - s) ** 3 + b / (self.g0 + s) ** 3)
        return self.R.T @ F, self.R.T @ np.diag(dF) @ self.R


class Controller:
    """Tustin's PID per axis, sampled every H (written out here)."""

    def __init__(self, p: dict, H: float) -> None:
        self.p, self.H = p, H
        c, s = math.cos(p["sensors_axis_rotation"]), math.sin(p["sensors_axis_rotation"])
        self.R = np.array([[c, s], [-s, c]])
        den = 2 + p["n_f"] * H
        self.a, self.b = (2 - p["n_f"] * H) / den, 2 * p["kd_pid"] * p["n_f"] / den
        self.I = np.zeros(2)
        self.D = np.zeros(2)
        self.e: np.ndarray | None = None

    def sample(self, q: np.ndarray) -> np.ndarray:
        p = self.p
        e = -p["k_sense"] * (self.R @ q)
        if self.e is not None:
            I = self.I + p["ki_pid"] * self.H / 2 * (e + self.e)
            self.D = self.a * self.D + self.b * (e - self.e)
        else:
            I = self.I
        raw = p["k_amp"] * (p["kp_pid"] * e + I + self.D)
        u = np.clip(raw, -p["i_max"], p["i_max"])
        # the integral held while it drives the clipped output further into the limit
        self.I = np.where((u != raw) & ((I - self.I) * raw > 0), self.I, I)
        self.e = e
        return u


def solve() -> tuple[np.ndarray, np.ndarray]:
    """(rows at the output times, the columns of COLUMNS)."""
    comps = SYSTEM["components"]
    rp = comps["rotor"][1]
    W, me, H = rp["Omega"], rp["unbalance_me"], SYSTEM["step"]
    d = np.load(NPZ, allow_pickle=False)
    M, K, C, G = (np.asarray(d[k], float) for k in ("M", "K_shaft", "C_shaft", "G"))
    n = M.shape[0]
    unb, probe = int(d["unbalance_node"]), int(d["probe_node"])
    ports = [int(v) for v in d["bearing_nodes"]]
    Minv = np.linalg.inv(M)
    D = C + W * G
    acts = [Actuator(comps[f"amb{k}"][1]) for k in (1, 2)]
    ctrls = [Controller(comps[f"ctrl{k}"][1], H) for k in (1, 2)]
    idx = [np.array([4 * p, 4 * p + 1]) for p in ports]
    A_lin = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ D]])

    def rhs_jac(currents):
        def rhs(t, z):
            q, v = z[:n], z[n:]
            f = -K @ q - D @ v
            f[4 * unb] += me * W**2 * math.cos(W * t)
            f[4 * unb + 1] += me * W**2 * math.sin(W * t)
            for a, ix, i in zip(acts, idx, currents):
                f[ix] += a.force(q[ix], i)[0]
            return np.concatenate([v, Minv @ f])

        def jac(t, z):
            J = A_lin.copy()
            for a, ix, i in zip(acts, idx, currents):
                dF = a.force(z[:n][ix], i)[1]
                J[n:, ix] += Minv[:, ix] @ dF
            return J
        return rhs, jac

    steps = int(round((SYSTEM["stop"] - SYSTEM["start"]) / H))
    every = int(round(OUTPUT_STEP / H))
    atol = np.concatenate([np.full(n, ATOL_Q), np.full(n, ATOL_V)])
    z = np.zeros(2 * n)
    u = [[np.zeros(2), np.zeros(2)]] * DELAY  # the currents of the samples before the start
    rows = []
    recorded = [np.zeros(2), np.zeros(2)]  # the controllers' outputs a master records
    for k in range(steps + 1):
        t = SYSTEM["start"] + k * H
        q = z[:n]
        if k % every == 0:
            rows.append([t, *q[[4 * probe, 4 * probe + 1]], *q[idx[0]], *q[idx[1]],
                         *recorded[0], *recorded[1]])
        if k == steps:
            break
        samples = [c.sample(q[ix]) for c, ix in zip(ctrls, idx)]
        u.append(samples)
        recorded = samples  # read at t_(k+1), after the step: the sample of t_k
        rhs, jac = rhs_jac(u[-1 - DELAY])
        sol = solve_ivp(rhs, (t, t + H), z, method="Radau", jac=jac, rtol=RTOL, atol=atol,
                        first_step=H / 4)
        if not sol.success:
            raise RuntimeError(f"Radau failed at t = {t}: {sol.message}")
        z = sol.y[:, -1]
    return np.array(rows)


def files() -> crosscheck.Files:
    return {f"{MODEL}_ref.csv": crosscheck.table(COLUMNS, solve()),
            f"{MODEL}_ref.opt": crosscheck.opt_text(SYSTEM["start"], SYSTEM["stop"],
                                                    SYSTEM["step"], RTOL)}


OPTIONS = {"tol": CHECK_TOL, "relative": False, "exact_time": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
