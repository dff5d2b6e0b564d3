"""Write the cross-check input and reference of MagneticBearing.fmu from the closed form.

    python models/MagneticBearing/make_ref.py [--check]

``MagneticBearing_in.csv``: the journal displacement x, y and the control currents ix, iy of
the magnet pairs on the bearing's axes v, w, piecewise linear between the rows (the
cross-check rule for inputs): an orbit out to 0.6 of the air gap in all four quadrants, the
currents of either sign up to 0.8 of the bias current, kinks at 0.25, 0.5, 0.75 s.
``MagneticBearing_ref.csv``: the force on the shaft and its Jacobians at the FMU's start values
(ROSS 2.3.0's rotor_amb_example: g0 = 1e-3 m, i0 = 1 A, ag = 1e-4 m2, nw = 200, alpha =
0.392 rad, sensors_axis_rotation = 0.78539816 rad) with the inputs interpolated linearly, on
0 .. 1 s every 0.01 s; never from the FMU or its core.

The force law, written here from the source: two opposed pairs of electromagnets in the
differential driving mode (Schweitzer and Maslen, *Magnetic Bearings*, Springer 2009,
sec. 4.3, eq. 4.20: the magnet on the + side of an axis carries i0 + i across the gap g0 - s,
the one on the - side i0 - i across g0 + s; the iron's reluctance neglected):

    f(s, i) = k_m ((i0 + i)^2 / (g0 - s)^2 - (i0 - i)^2 / (g0 + s)^2),
    k_m = mu0 nw^2 ag cos(alpha) / 4,

on the axes v, w, the rotor's x, y turned by theta = sensors_axis_rotation (the unit vectors
e_v = (cos theta, sin theta), e_w = (-sin theta, cos theta)): s_v = q . e_v, s_w = q . e_w,
F = f(s_v, ix) e_v + f(s_w, iy) e_w. The Jacobian outputs (the port convention, K = -dF/dq,
C = -dF/dv): K = -(f_s(s_v, ix) e_v e_v^T + f_s(s_w, iy) e_w e_w^T), f_s = df/ds =
2 k_m ((i0 + i)^2 / (g0 - s)^3 + (i0 - i)^2 / (g0 + s)^3), and C = 0 (no velocity
dependence). Evaluated in numpy's float arithmetic; the FMU evaluates the same law in its own
order, so the check tolerance is a few roundings relative.

The bearing has direct feedthrough: F at time t is the force of the inputs at t. fmpy's
simulate_fmu samples the outputs after a step, before it applies the next input, so its rows
show F of the inputs one communication step earlier; the tests read the FMU at each point
after setting the inputs instead (see README.md).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent / "fmu_src"))

from georotor.host import crosscheck  # noqa: E402

MODEL = "MagneticBearing"
# 100 rows of 0.01 s: within the cross-check's 1000 rows (the FMU's own DefaultExperiment
# step, 1e-4 s, is a co-simulation's, not an algebraic element's)
START, STOP, STEP = 0.0, 1.0, 0.01
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by an algebraic element
# the FMU's start values (ROSS's rotor_amb_example, rotor_assembly.py)
G0, I0, AG, NW, ALPHA, THETA = 1e-3, 1.0, 1e-4, 200.0, 0.392, 0.78539816
MU0 = 4e-7 * math.pi  # ROSS's vacuum permeability, 4 pi 1e-7 H/m
# the stored and the fresh tables are the same arithmetic (numpy's, perhaps another BLAS for
# the matrix products): 1e-13 relative to the table's largest value (some 900 u) bounds a
# reassociation of the law's few operations
CHECK_TOL = 1e-13
# time, x, y, ix, iy [s, m, m, A, A]: in every quadrant, out to 0.6 g0, currents of either
# sign; x, y, ix, iy linearly independent over the grid (rank 4, checked)
INPUT_ROWS = (
    (0.0, 0.0, 0.0, 0.0, 0.0),
    (0.25, 6e-4, -2e-4, 0.5, -0.3),
    (0.5, -3e-4, 5e-4, -0.8, 0.6),
    (0.75, -5e-4, -4e-4, 0.2, 0.8),
    (1.0, 2e-4, 6e-4, -0.4, -0.7),
)
INPUTS = ("x", "y", "ix", "iy")
JACOBIANS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")  # K, C row by row
OUTPUTS = ("Fx", "Fy") + JACOBIANS


def inputs_at(t: np.ndarray) -> dict[str, np.ndarray]:
    rows = np.array(INPUT_ROWS)
    return {name: np.interp(t, rows[:, 0], rows[:, j + 1]) for j, name in enumerate(INPUTS)}


def k_m(nw: float = NW, ag: float = AG, alpha: float = ALPHA) -> float:
    """mu0 nw^2 ag cos(alpha) / 4: the force constant of a magnet pair (eq. 4.20)."""
    return MU0 * nw**2 * ag * np.cos(alpha) / 4.0


def pair(s: np.ndarray, i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(f, df/ds) of an opposed pair at displacement s along its axis and control current i."""
    km = k_m()
    plus, minus = (I0 + i) ** 2, (I0 - i) ** 2
    f = km * (plus / (G0 - s) ** 2 - minus / (G0 + s) ** 2)
    fs = 2.0 * km * (plus / (G0 - s) ** 3 + minus / (G0 + s) ** 3)
    return f, fs


def outputs(u: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """F = f(s_v, ix) e_v + f(s_w, iy) e_w and K = -(f_s e_v e_v^T + f_s e_w e_w^T), C = 0."""
    ev = np.array([np.cos(THETA), np.sin(THETA)])
    ew = np.array([-np.sin(THETA), np.cos(THETA)])
    q = np.vstack([u["x"], u["y"]])
    sv, sw = ev @ q, ew @ q
    if not (np.abs(sv) < G0).all() or not (np.abs(sw) < G0).all():
        raise AssertionError("the orbit must stay within the air gap on both axes")
    fv, fsv = pair(sv, u["ix"])
    fw, fsw = pair(sw, u["iy"])
    F = np.outer(ev, fv) + np.outer(ew, fw)
    K = -(np.einsum("i,j,k->ijk", ev, ev, fsv) + np.einsum("i,j,k->ijk", ew, ew, fsw))
    zero = np.zeros_like(fv)
    return {"Fx": F[0], "Fy": F[1], "kxx": K[0, 0], "kxy": K[0, 1], "kyx": K[1, 0],
            "kyy": K[1, 1], "cxx": zero, "cxy": zero, "cyx": zero, "cyy": zero}


def files() -> crosscheck.Files:
    t = crosscheck.grid(START, STOP, STEP)
    u = inputs_at(t)
    if np.linalg.matrix_rank(np.column_stack([u[n] for n in INPUTS])) != len(INPUTS):
        raise AssertionError("the inputs must be linearly independent over the grid")
    F = outputs(u)
    rows = np.column_stack([t] + [F[c] for c in OUTPUTS])
    return crosscheck.component_files(MODEL, INPUTS, INPUT_ROWS, OUTPUTS, rows, START, STOP,
                                      STEP, REL_TOL)


# how --check compares (georotor.host.crosscheck.differing)
OPTIONS = {"tol": CHECK_TOL, "relative": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
