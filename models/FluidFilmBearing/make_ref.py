"""Write the cross-check input and reference of FluidFilmBearing.fmu by direct quadrature of
the short-bearing pressure, never from the FMU or its closed forms.

    python models/FluidFilmBearing/make_ref.py [--check]

The reference integrates Reynolds' short-bearing pressure itself, in the bearing's fixed
frame: at the angle alpha the film is h = c - x cos(alpha) - y sin(alpha), the pressure

    p(alpha, z) = max(0, 6 mu G(alpha) (z^2 - L^2/4) / h^3),
    G(alpha) = (phi_dot / 2) dh/dalpha + dh/dt
             = (phi_dot / 2) (x sin(alpha) - y cos(alpha)) - vx cos(alpha) - vy sin(alpha)

(the solution of d/dz (h^3 dp/dz) = 12 mu G with p = 0 at z = +-L/2; Childs, Turbomachinery
Rotordynamics, 1993, ch. 3; the half-Sommerfeld condition sets the negative pressure to
0), and the force on the shaft F = -int int p (cos, sin)(alpha) R dalpha dz. The z integral by
three-point Gauss-Legendre (exact for the quadratic in z); the alpha integral by
scipy.integrate.quad over [0, 2 pi] split at the film's rupture and reformation angles (the
zeros of G, found by brentq on a sign change, not from a formula), epsrel 1e-12 and epsabs
1e-12 of the integral of |integrand|. The Jacobians by quadrature too, of the derivatives of
the integrand (G vanishes at the ends of the positive region, so the ends contribute nothing):

    -dF/dv_j = -R int int (dp/dv_j) n,  dp/dvx = -6 mu cos(alpha) w(z) / h^3, ...

with w(z) = z^2 - L^2/4, and dp/dx = 6 mu w [(phi_dot / 2) sin(alpha) / h^3 + 3 G cos(alpha)
/ h^4] (d h^-3 / dx = 3 cos(alpha) / h^4), likewise in y.

``FluidFilmBearing_in.csv``: the journal's x, y, vx, vy and spin phi_dot, piecewise linear,
through eccentricity ratios 0.1 .. 0.85, squeeze velocities of either sign, the spin 100 ..
600 rad/s. ``FluidFilmBearing_ref.csv``: Fx, Fy and kxx ... cyy at the FMU's start values
(R = 0.025 m, L = 0.02 m, c = 5e-5 m, mu = 0.02 Pa.s) on the DefaultExperiment 0 .. 1 s every
0.01 s. Direct feedthrough: the tests set the inputs at every point and read the outputs
(fmpy's simulate_fmu shows them one step late; models/LinearBearing/README.md).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from scipy.integrate import quad
from scipy.optimize import brentq

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent / "fmu_src"))

from georotor.host import crosscheck  # noqa: E402

MODEL = "FluidFilmBearing"
START, STOP, STEP = 0.0, 1.0, 0.01  # the FMU's DefaultExperiment
PARAMS = {"R": 0.025, "L": 0.02, "c": 5e-5, "mu": 0.02}  # the FMU's start values
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by an algebraic element
QUAD_REL = 1e-12  # quad's relative tolerance: the reference's accuracy, below the tests' 1e-10
CHECK_TOL = 1e-11
# time, x, y [m], vx, vy [m/s], phi_dot [rad/s]
INPUT_ROWS = (
    (0.00, 5e-6, -5e-6, 0.0, 0.0, 300.0),
    (0.25, 2e-5, -3e-5, 4e-3, -2e-3, 100.0),
    (0.50, -1e-5, -4e-5, -3e-3, 1e-3, 600.0),
    (0.75, -3.5e-5, 2.5e-5, 1e-3, 5e-3, 250.0),
    (1.00, 1e-5, 3e-5, -6e-3, -1e-3, 450.0),
)
INPUTS = ("x", "y", "vx", "vy", "phi_dot")
JACOBIANS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")
OUTPUTS = ("Fx", "Fy") + JACOBIANS
SAMPLES = 720  # sign changes of G(alpha) = a cos + b sin: two, far more than 2 pi / 720 apart


def _z_rule(L: float) -> tuple[np.ndarray, np.ndarray]:
    z, w = np.polynomial.legendre.leggauss(3)
    return z * L / 2, w * L / 2


def quadrature(x: float, y: float, vx: float, vy: float, phi_dot: float, R: float, L: float,
               c: float, mu: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(F, K, C) of the short-bearing film by direct quadrature (module docstring)."""
    z, wz = _z_rule(L)
    wz_int = float(np.sum(wz * (z ** 2 - L ** 2 / 4)))  # int w(z) dz over the length
    half = 0.5 * phi_dot

    def h(al: float) -> float:
        return c - x * math.cos(al) - y * math.sin(al)

    def G(al: float) -> float:
        return half * (x * math.sin(al) - y * math.cos(al)) - vx * math.cos(al) - vy * math.sin(
            al)

    grid = np.linspace(0.0, 2 * math.pi, SAMPLES + 1)
    vals = [G(a) for a in grid]
    cuts = [brentq(G, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
            for i in range(SAMPLES) if vals[i] * vals[i + 1] < 0]
    edges = [0.0, *cuts, 2 * math.pi]
    pieces = [(a, b) for a, b in zip(edges, edges[1:]) if G(0.5 * (a + b)) < 0]

    def integral(f) -> float:
        # to QUAD_REL of int |f| (an integral that cancels to near 0, a cross term, has no
        # relative accuracy to reach)
        size = sum(quad(lambda al: abs(f(al)), a, b, epsrel=1e-6, limit=200)[0]
                   for a, b in pieces)
        return sum(quad(f, a, b, epsabs=QUAD_REL * size, epsrel=QUAD_REL, limit=200)[0]
                   for a, b in pieces)

    def p_of(al: float) -> float:  # int p dz, with the pressure's sign (positive: G < 0)
        return 6 * mu * G(al) * wz_int / h(al) ** 3

    n = (math.cos, math.sin)
    F = np.array([-R * integral(lambda al, k=k: p_of(al) * n[k](al)) for k in range(2)])

    def dp_dq(al: float, j: int) -> float:
        dG = half * (math.sin(al) if j == 0 else -math.cos(al))
        return 6 * mu * wz_int * (dG / h(al) ** 3 + 3 * G(al) * n[j](al) / h(al) ** 4)

    def dp_dv(al: float, j: int) -> float:
        return 6 * mu * wz_int * (-n[j](al)) / h(al) ** 3

    K = np.array([[R * integral(lambda al, i=i, j=j: dp_dq(al, j) * n[i](al)) for j in range(2)]
                  for i in range(2)])
    C = np.array([[R * integral(lambda al, i=i, j=j: dp_dv(al, j) * n[i](al)) for j in range(2)]
                  for i in range(2)])
    return F, K, C


def inputs_at(t: np.ndarray) -> dict[str, np.ndarray]:
    rows = np.array(INPUT_ROWS)
    return {name: np.interp(t, rows[:, 0], rows[:, j + 1]) for j, name in enumerate(INPUTS)}


def files() -> crosscheck.Files:
    t = crosscheck.grid(START, STOP, STEP)
    u = inputs_at(t)
    rows = []
    for i in range(len(t)):
        F, K, C = quadrature(*(float(u[n][i]) for n in INPUTS), **PARAMS)
        rows.append([t[i], *F, *K.ravel(), *C.ravel()])
    return crosscheck.component_files(MODEL, INPUTS, INPUT_ROWS, OUTPUTS, np.array(rows), START,
                                      STOP, STEP, REL_TOL)


# how --check compares (georotor.host.crosscheck.differing): relative to the largest value
OPTIONS = {"tol": CHECK_TOL, "relative": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
