"""Write the cross-check input and reference of LinearBearing.fmu from the closed form.

    python models/LinearBearing/make_ref.py [--check]

``LinearBearing_in.csv``: the journal displacement and velocity x1, x2, v1, v2, piecewise
linear between the rows (the cross-check rule for inputs), chosen to change sign and slope so
that both kb and cb show. ``LinearBearing_ref.csv``: F = -kb x - cb v at the FMU's start
values (kb = 1 N/m, cb = 0.1 N.s/m) with the inputs interpolated linearly, on the
DefaultExperiment 0 .. 10 s every 0.1 s; never from the FMU.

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
KB, CB = 1.0, 0.1  # the FMU's start values
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by an algebraic element
CHECK_TOL = 1e-14
# time, x1, x2, v1, v2 [s, m, m, m/s, m/s]: ramps that cross zero, with kinks at 2.5, 5, 7.5 s
INPUT_ROWS = (
    (0.0, 0.0, 0.5, 1.0, 0.0),
    (2.5, 1.0, 0.0, -0.5, 2.0),
    (5.0, -0.5, -1.0, 0.0, -1.0),
    (7.5, 0.0, 0.25, 2.0, 0.5),
    (10.0, 0.5, 0.0, -1.0, 0.0),
)
INPUTS = ("x1", "x2", "v1", "v2")
OUTPUTS = ("F1", "F2")


def inputs_at(t: np.ndarray) -> dict[str, np.ndarray]:
    rows = np.array(INPUT_ROWS)
    return {name: np.interp(t, rows[:, 0], rows[:, j + 1]) for j, name in enumerate(INPUTS)}


def force(u: dict[str, np.ndarray], kb: float = KB, cb: float = CB) -> dict[str, np.ndarray]:
    return {"F1": -kb * u["x1"] - cb * u["v1"], "F2": -kb * u["x2"] - cb * u["v2"]}


def grid() -> np.ndarray:
    return START + STEP * np.arange(int(round((STOP - START) / STEP)) + 1)


def files() -> crosscheck.Files:
    t = grid()
    F = force(inputs_at(t))
    return {
        f"{MODEL}_in.csv": crosscheck.table(("time",) + INPUTS, np.array(INPUT_ROWS)),
        f"{MODEL}_ref.csv": crosscheck.table(("time",) + OUTPUTS,
                                                np.column_stack([t] + [F[c] for c in OUTPUTS])),
        f"{MODEL}_ref.opt": crosscheck.opt_text(START, STOP, STEP, REL_TOL),
    }


# how --check compares (georotor.host.crosscheck.differing)
OPTIONS = {"tol": CHECK_TOL, "relative": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
