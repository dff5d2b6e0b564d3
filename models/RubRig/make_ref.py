"""Write the cross-check reference of the RubRig system (models/RubRig.ssp).

    python models/RubRig/make_ref.py [--check]

The system (georotor.build.systems.RUB_RIG: ROSS 2.3.0's run_rubbing case, rotor_example with
a rub at node 3) as one monolithic nonlinear ODE, written here from the model file and ROSS's
contact law with numpy and scipy alone (never from georotor's components, never a
co-simulation):

* the rotor: M q'' + W G q' + K q = f_unbalance(t) + P^T F_rub, the .npz's matrices at its
  export speed 500 rad/s (K with the bearings at nodes 0 and 6; C is zero in this model),
  me W^2 (cos W t, sin W t) at node 2, from rest;
* the rub at node 3 (ross/faults/rubbing.py, Rubbing.compute_rubbing_force, torque = False),
  q = (x, y), v = (vx, vy) of the node, rho = |q|: no force while rho < delta; in contact
  S = -k (rho - delta) q / rho - c v, the slip v_c = vx cos phi - vy sin phi + W r (phi the
  angle of q) and F_i = S_i + f s_i |S_i|, (s_x, s_y) = (-1, +1) for v_c > 0.

Piecewise smooth: the force jumps where the contact begins and ends (by S + friction: ROSS's
damping and friction need no penetration) and has a kink where S_x or S_y changes sign. Each
of these is an event of scipy's solve_ivp (rho - delta, S_x, S_y; and v_c, which is refused:
W r = 12.5 m/s is far above the node's speeds, so ROSS's other friction branch never occurs
here); the integration stops at each and restarts on the branch past it, so Radau (rtol 1e-10,
the exact Jacobian of the branch) integrates a smooth right-hand side only.

* ``RubRig_ref.csv``: "time", the rub node's (the port's) displacement and velocity and the
  probe's (node 2) displacement, every OUTPUT_STEP = 0.1 ms over the experiment (communication
  points of the 0.01 ms step);
* ``RubRig_ref.opt``: StartTime, StopTime, StepSize (the system's communication step), RelTol.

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

from georotor.build.systems import RUB_NODE  # noqa: E402
from georotor.build.systems import RUB_RIG as SYSTEM  # noqa: E402
from georotor.host import crosscheck  # noqa: E402

MODEL = "RubRig"
NPZ = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / "rotor_example.npz"
OUTPUT_STEP = 1e-4
RTOL = 1e-10
# the displacements reach ~1e-4 m (rotations ~1e-4 rad), the velocities ~1e-2 m/s: atol ~1e-11
# of their peaks
ATOL_Q, ATOL_V = 1e-15, 1e-12
# Radau's step sequence may differ with another BLAS: within its tolerance, ~1e-10 of the
# largest value (1e-4 m, 1e-2 m/s)
CHECK_TOL = 1e-13
COLUMNS = ("time", "rotor.port1_x", "rotor.port1_y", "rotor.port1_vx", "rotor.port1_vy",
           "rotor.probe_x", "rotor.probe_y")


class Contact:
    """ROSS's rub law on one branch: in contact or not, and the signs of S_x, S_y (written
    out here)."""

    def __init__(self, p: dict, W: float) -> None:
        self.delta, self.k, self.c = p["distance"], p["contact_stiffness"], p["contact_damping"]
        self.f, self.Wr = p["friction_coeff"], W * p["radius"]

    def spring_damper(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        rho = math.hypot(q[0], q[1])
        return -self.k * (rho - self.delta) / rho * q - self.c * v

    def slip(self, q: np.ndarray, v: np.ndarray) -> float:
        phi = math.atan2(q[1], q[0])
        return v[0] * math.cos(phi) - v[1] * math.sin(phi) + self.Wr

    def force(self, q: np.ndarray, v: np.ndarray, branch: tuple) -> np.ndarray:
        """F on a branch (touching, sign S_x, sign S_y): S_i + f s_i |S_i| with |S_i| =
        sign_i S_i, s = (-1, +1) (v_c > 0)."""
        touching, sx, sy = branch
        if not touching:
            return np.zeros(2)
        S = self.spring_damper(q, v)
        return S * np.array([1.0 - self.f * sx, 1.0 + self.f * sy])

    def jacobian(self, q: np.ndarray, branch: tuple) -> tuple[np.ndarray, np.ndarray]:
        """(dF/dq, dF/dv) on a branch."""
        touching, sx, sy = branch
        if not touching:
            return np.zeros((2, 2)), np.zeros((2, 2))
        rho = math.hypot(q[0], q[1])
        g = np.array([[1.0 - self.f * sx], [1.0 + self.f * sy]])
        dq = -self.k * ((1.0 - self.delta / rho) * np.eye(2)
                        + self.delta / rho**3 * np.outer(q, q))
        return g * dq, g * (-self.c * np.eye(2))

    def branch(self, q: np.ndarray, v: np.ndarray, touching: bool | None = None) -> tuple:
        """The branch at (q, v); ``touching`` given where rho = delta (at a contact event)."""
        if touching is None:
            touching = math.hypot(q[0], q[1]) >= self.delta
        if not touching:
            return (False, 0.0, 0.0)
        S = self.spring_damper(q, v)
        return (True, float(np.sign(S[0])), float(np.sign(S[1])))


def solve(stop: float | None = None, output_step: float = OUTPUT_STEP
          ) -> tuple[np.ndarray, dict]:
    """(rows at the output times, the columns of COLUMNS; a summary: the number of contact
    events and of kinks), from the experiment's start to ``stop`` (default its stop; the
    benchmark runs longer) every ``output_step`` (a multiple of the communication step)."""
    comps = SYSTEM["components"]
    rp = comps["rotor"][1]
    W, me, ph = rp["Omega"], rp["unbalance_me"], rp["unbalance_phase"]
    unb, probe = rp["unbalance_node"], rp["probe_node"]
    d = np.load(NPZ, allow_pickle=False)
    assert float(d["speed"]) == W  # K, C at the rig's speed
    M, K, C, G = (np.asarray(d[k], float) for k in ("M", "K", "C", "G"))
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    D = C + W * G
    rub = Contact(comps["rub"][1], W)
    ix = np.array([4 * RUB_NODE, 4 * RUB_NODE + 1])
    A_lin = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ D]])

    def parts(z):
        return z[:n][ix], z[n:][ix]

    def make(branch):
        def rhs(t, z):
            q, v = z[:n], z[n:]
            f = -K @ q - D @ v
            f[4 * unb] += me * W**2 * math.cos(W * t + ph)
            f[4 * unb + 1] += me * W**2 * math.sin(W * t + ph)
            f[ix] += rub.force(*parts(z), branch)
            return np.concatenate([v, Minv @ f])

        def jac(t, z):
            J = A_lin.copy()
            dq, dv = rub.jacobian(parts(z)[0], branch)
            J[n:, ix] += Minv[:, ix] @ dq
            J[n:, n + ix] += Minv[:, ix] @ dv
            return J

        def contact(t, z):
            q = parts(z)[0]
            return math.hypot(q[0], q[1]) - rub.delta

        def kink_x(t, z):
            return rub.spring_damper(*parts(z))[0] if branch[0] else 1.0

        def kink_y(t, z):
            return rub.spring_damper(*parts(z))[1] if branch[0] else 1.0

        def slip(t, z):
            return rub.slip(*parts(z)) if branch[0] else 1.0

        events = [contact, kink_x, kink_y, slip]
        # each event only in the direction that leaves the branch (a restart at the event's
        # root, where its value is zero to round-off, cannot find it again)
        touching, sx, sy = branch
        for e, direction in zip(events, (-1.0 if touching else 1.0, -sx, -sy, -1.0)):
            e.terminal, e.direction = True, direction
        return rhs, jac, events

    t0, t1 = SYSTEM["start"], SYSTEM["stop"] if stop is None else stop
    every = round(output_step / SYSTEM["step"])
    steps = round((t1 - t0) / SYSTEM["step"])
    grid = t0 + SYSTEM["step"] * np.arange(0, steps + 1, every)
    atol = np.concatenate([np.full(n, ATOL_Q), np.full(n, ATOL_V)])
    z, t = np.zeros(2 * n), t0
    branch = (False, 0.0, 0.0)
    rows = [np.concatenate([[t0], np.zeros(len(COLUMNS) - 1)])]
    count = {"contact": 0, "kink": 0}
    while t < t1:
        rhs, jac, events = make(branch)
        todo = grid[(grid > t) & (grid <= t1)]
        sol = solve_ivp(rhs, (t, t1), z, method="Radau", jac=jac, rtol=RTOL, atol=atol,
                        t_eval=todo, events=events, first_step=1e-7)
        if not sol.success:
            raise RuntimeError(f"Radau failed at t = {t}: {sol.message}")
        for k, tk in enumerate(sol.t):
            q, v = sol.y[:n, k], sol.y[n:, k]
            rows.append([tk, *q[ix], *v[ix], q[4 * probe], q[4 * probe + 1]])
        if sol.status == 0:
            break
        which = next(i for i, te in enumerate(sol.t_events) if len(te))
        t, z = float(sol.t_events[which][0]), sol.y_events[which][0]
        q, v = parts(z)
        if which == 3:
            raise RuntimeError(f"ROSS's slip v_c changes sign at t = {t}: the other friction "
                               "branch, not written out here")
        if which == 0:
            count["contact"] += 1
            # past a contact event the branch is the other one (the event's direction)
            branch = rub.branch(q, v, touching=not branch[0])
        else:
            count["kink"] += 1
            b = list(branch)
            b[which] = -b[which]  # S_x or S_y passes through zero
            branch = tuple(b)
    return np.array(rows), count


def files() -> crosscheck.Files:
    rows, _ = solve()
    return {f"{MODEL}_ref.csv": crosscheck.table(COLUMNS, rows),
            f"{MODEL}_ref.opt": crosscheck.opt_text(SYSTEM["start"], SYSTEM["stop"],
                                                    SYSTEM["step"], RTOL)}


OPTIONS = {"tol": CHECK_TOL, "relative": False, "exact_time": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
