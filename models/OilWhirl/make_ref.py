"""Write the cross-check reference of the OilWhirl system (models/OilWhirl.ssp).

    python models/OilWhirl/make_ref.py [--check]

The system (georotor.build.systems.OIL_WHIRL: the Jeffcott rotor of georotor.analysis.oil_whirl
with a FluidFilmBearing at each journal, its weight at the disc, from rest at the bearings'
centres: the journals drop onto the film and settle, whirling at about half the speed) is, as
one monolithic system, the FE rotor with the two films' forces at its journals:

    M q'' + K q = f_W + P1^T F(q1, q1', W) + P2^T F(q2, q2', W)

(the model file's M, K; C = G = 0; f_W the weight at the disc's y; q_k = (x, y) of journal
k), solved by scipy's Radau at rtol RTOL, never a co-simulation. The film force F is computed
here on its own, not by georotor's closed forms: Reynolds' short-bearing pressure
(models/FluidFilmBearing/make_ref.py's docstring) integrated over the film's positive half,
alpha in (beta + pi/2, beta + 3 pi/2) with beta the direction of g = (-(W/2) y - vx,
(W/2) x - vy), by Gauss-Legendre quadrature of GAUSS points (its integrand is analytic there:
the rule converges geometrically; GAUSS / 2 points agree to round-off).

* ``OilWhirl_ref.csv``: "time", the journals' and the disc's displacements
  "rotor.port1_x" ... "rotor.probe_y" at every communication point;
* ``OilWhirl_ref.opt``: StartTime, StopTime, StepSize (the system's communication step),
  RelTol.

``--check`` regenerates in memory and exits non-zero if the stored files differ by more than
CHECK_TOL of their largest value.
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

from georotor.build.systems import OIL_WHIRL as SYSTEM  # noqa: E402
from georotor.host import crosscheck  # noqa: E402

MODEL = "OilWhirl"
NPZ = ROOT / "fmu_src" / "georotor" / "analysis" / "jeffcott_oil_whirl.npz"
RTOL = 1e-10  # the issue's
GAUSS = 96
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by fixed-step co-simulation
# a regeneration with another BLAS or LAPACK: Radau's step sequence may differ, each run
# within its tolerance of the exact solution
CHECK_TOL = 1e-8
COLUMNS = ("time", "rotor.port1_x", "rotor.port1_y", "rotor.port2_x", "rotor.port2_y",
           "rotor.probe_x", "rotor.probe_y")
_X, _WG = np.polynomial.legendre.leggauss(GAUSS)


def film_force(q: np.ndarray, v: np.ndarray, omega: float, R: float, L: float, c: float,
               mu: float) -> np.ndarray:
    """The short-bearing pi-film force on the journal at q with velocity v (module docstring):
    F = -R int (int p dz) n dalpha, int p dz = -mu L^3 G / h^3 where G < 0."""
    a, b = -0.5 * omega * q[1] - v[0], 0.5 * omega * q[0] - v[1]
    if a == 0.0 and b == 0.0:
        return np.zeros(2)
    beta = math.atan2(b, a)
    al = beta + math.pi + 0.5 * math.pi * _X  # (beta + pi/2, beta + 3 pi/2)
    w = 0.5 * math.pi * _WG
    ca, sa = np.cos(al), np.sin(al)
    h = c - q[0] * ca - q[1] * sa
    G = a * ca + b * sa
    P = -mu * L ** 3 * G / h ** 3  # int p dz, positive here
    return -R * np.array([np.sum(w * P * ca), np.sum(w * P * sa)])


def reference_table() -> np.ndarray:
    rp = SYSTEM["components"]["rotor"][1]
    bearings = [SYSTEM["components"][f"bearing{k}"][1] for k in (1, 2)]
    d = np.load(NPZ, allow_pickle=False)
    M, K = d["M"], d["K"]
    n = len(M)
    ports = (0, 2)  # the variant's ports (georotor.analysis.oil_whirl.PORTS)
    f_W = np.zeros(n)
    f_W[4 * int(d["probe_node"]) + 1] = rp["Fy"]
    omega = rp["Omega"]
    Minv = np.linalg.inv(M)

    def rhs(_t: float, z: np.ndarray) -> np.ndarray:
        q, v = z[:n], z[n:]
        f = f_W - K @ q
        for node, bp in zip(ports, bearings):
            i = 4 * node
            f[i:i + 2] += film_force(q[i:i + 2], v[i:i + 2], omega, **bp)
        return np.concatenate([v, Minv @ f])

    steps = round((SYSTEM["stop"] - SYSTEM["start"]) / SYSTEM["step"])
    t = SYSTEM["start"] + SYSTEM["step"] * np.arange(steps + 1)
    c = bearings[0]["c"]
    # absolute tolerances: RTOL of the clearance (positions) and of clearance x speed
    atol = np.concatenate([np.full(n, RTOL * c), np.full(n, RTOL * c * omega)])
    sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(2 * n), method="Radau", t_eval=t,
                    rtol=RTOL, atol=atol)
    if not sol.success:
        raise RuntimeError(sol.message)
    q = sol.y[:n].T
    probe = int(d["probe_node"])
    cols = [t] + [q[:, 4 * node + j] for node in (*ports, probe) for j in (0, 1)]
    return np.column_stack(cols)


def files() -> crosscheck.Files:
    return {f"{MODEL}_ref.csv": crosscheck.table(COLUMNS, reference_table()),
            f"{MODEL}_ref.opt": crosscheck.opt_text(SYSTEM["start"], SYSTEM["stop"],
                                                    SYSTEM["step"], REL_TOL)}


OPTIONS = {"tol": CHECK_TOL, "relative": True, "exact_time": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
