"""Write the cross-check input and reference of LinearBearing.fmu from the closed form.

    python models/LinearBearing/make_ref.py [--check]

``LinearBearing_in.csv``: the journal displacement and velocity x, y, vx, vy, piecewise
linear between the rows (the cross-check rule for inputs), chosen to change sign and slope and
to be linearly independent over the grid (rank 4, checked here): every coefficient of K and C
multiplies an input of its own shape, so a wrong entry (a cross term not 0, two entries
swapped, a sign) changes F. ``LinearBearing_ref.csv``: F = -(K [x, y] + C [vx, vy]) at the
FMU's start values (K = diag(1, 1) N/m, C = diag(0.1, 0.1) N.s/m: isotropic, no
cross-coupling) with the inputs interpolated linearly, and the Jacobian outputs kxx ... cyy
(-dF/d[x, y] = K and -dF/d[vx, vy] = C, constant), on the DefaultExperiment 0 .. 10 s every
0.1 s; never from the FMU.

The bearing has direct feedthrough: F at time t is the force of the inputs at t. fmpy's
simulate_fmu samples the outputs after a step, before it applies the next input, so its rows
show F of the inputs one communication step earlier; the tests read the FMU at each point
after setting the inputs instead (see README.md).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent / "fmu_src"))

from georotor.host import crosscheck  # noqa: E402

MODEL = "LinearBearing"
START, STOP, STEP = 0.0, 10.0, 0.1  # the FMU's DefaultExperiment
K = np.array([[1.0, 0.0], [0.0, 1.0]])  # the FMU's start values Kxx, Kxy; Kyx, Kyy [N/m]
C = np.array([[0.1, 0.0], [0.0, 0.1]])  # and Cxx, Cxy; Cyx, Cyy [N.s/m]
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by an algebraic element
CHECK_TOL = 1e-14
# time, x, y, vx, vy [s, m, m, m/s, m/s]: ramps that cross zero, with kinks at 2.5, 5, 7.5 s
INPUT_ROWS = (
    (0.0, 0.0, 0.5, 1.0, 0.0),
    (2.5, 1.0, 0.0, -0.5, 2.0),
    (5.0, -0.5, -1.0, 0.0, -1.0),
    (7.5, 0.0, 0.25, 2.0, 0.5),
    (10.0, 0.5, 0.0, -1.0, 0.0),
)
INPUTS = ("x", "y", "vx", "vy")
JACOBIANS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")  # K, C row by row
OUTPUTS = ("Fx", "Fy") + JACOBIANS


def inputs_at(t: np.ndarray) -> dict[str, np.ndarray]:
    rows = np.array(INPUT_ROWS)
    return {name: np.interp(t, rows[:, 0], rows[:, j + 1]) for j, name in enumerate(INPUTS)}


def outputs(u: dict[str, np.ndarray], K: np.ndarray = K, C: np.ndarray = C
            ) -> dict[str, np.ndarray]:
    """F = -(K q + C v) for q = (x, y), v = (vx, vy) (rows of the same length), and the
    Jacobians, the entries of K and C repeated on every row."""
    q, v = np.vstack([u["x"], u["y"]]), np.vstack([u["vx"], u["vy"]])
    F = -(K @ q + C @ v)
    ones = np.ones(q.shape[1])
    return {"Fx": F[0], "Fy": F[1],
            **{name: c * ones for name, c in zip(JACOBIANS, np.concatenate([K.ravel(),
                                                                              C.ravel()]))}}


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
