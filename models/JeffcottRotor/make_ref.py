"""Write the cross-check reference of JeffcottRotor.fmu from the core's exact solution.

    python models/JeffcottRotor/make_ref.py [--check]

The reference is the exact solution of the paper's rotor at the FMU's start values (m = k = 1,
c = 0, Omega = 1.02, epsilon = 0.1, x0 = 0; no external force), computed by
:func:`georotor.core.exact.exact_solution` (phasor particular solution plus e^{At} by
eigen-decomposition, accurate to ~1e-12 here): never from the FMU. Files, in the FMI
cross-check layout (build_fmu.py copies them into the FMU under extra/):

* ``JeffcottRotor_ref.csv``: every output, "time","q1","q2","p1","p2","energy","v1","v2", on
  [0, STOP = 400] s, more than one beat period 2 pi / (Omega - 1) = 314 s (the peak |q| =
  5.15 m is at 157 s), every OUTPUT_STEP = 0.5 s: 801 rows (a cross-check reference should have
  at most 1000; 0.5 s still resolves the 6.2 s oscillation), 17 significant digits (round-trip
  exact). The project's tests compare the FMU over the whole DefaultExperiment (2000 s) with
  :func:`reference` computed for that span;
* ``JeffcottRotor_ref.opt``: StartTime, StopTime (the reference's span), StepSize (the
  communication step to run with: the DefaultExperiment's 0.1 s, its grid contains the
  reference's), RelTol;
* ``JeffcottRotor_in.csv``: the inputs (F1, F2, phi, phi_dot, phi_ddot) as the reference has
  them: zero (the cross-check runner needs a value for every input).

``--check`` regenerates in memory and exits non-zero if the stored files differ (the .opt
file as text, the csv numerically: another BLAS may round the last digit differently).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent / "fmu_src"))

from georotor.core.exact import exact_solution  # noqa: E402
from georotor.core.forcing import unbalance  # noqa: E402
from georotor.core.systems import jeffcott  # noqa: E402
from georotor.host import crosscheck  # noqa: E402

MODEL = "JeffcottRotor"
START, STEP = 0.0, 0.1  # the FMU's DefaultExperiment (which ends at 2000 s)
STOP = 400.0  # the reference's span (see the module docstring)
OUTPUT_STEP = 0.5  # the reference's output grid
# RelTol is the cross-check's solver tolerance for Model Exchange; a co-simulation FMU with a
# fixed-step method does not use it. 1e-6 is the cross-check default, kept for the layout.
REL_TOL = 1e-6
PARAMS = {"m": 1.0, "k": 1.0, "c": 0.0, "Omega": 1.02, "epsilon": 0.1}  # the FMU's starts
# exact_solution is accurate to ~1e-12 on amplitudes ~5 m; a regeneration elsewhere (other
# BLAS, other eigen-solver rounding) agrees to that, far below any tolerance the tests use.
CHECK_TOL = 1e-10
COLUMNS = ("time", "q1", "q2", "p1", "p2", "energy", "v1", "v2")  # every output
INPUTS = ("F1", "F2", "phi", "phi_dot", "phi_ddot")


def reference(stop: float = STOP, step: float = OUTPUT_STEP) -> np.ndarray:
    """The exact solution on [START, stop] every ``step``, as a table with COLUMNS."""
    t = START + step * np.arange(int(round((stop - START) / step)) + 1)
    r = jeffcott(PARAMS["m"], PARAMS["k"], PARAMS["c"])
    f = unbalance(4, (2, 3), PARAMS["epsilon"], PARAMS["Omega"])  # on the p-equations
    x = exact_solution(r, f, np.zeros(4), t)
    v = x[:, 2:] / PARAMS["m"]  # q' = p / m
    return crosscheck.table(COLUMNS, np.column_stack([t, x, r.energy(x.T), v]))


def files() -> crosscheck.Files:
    return {f"{MODEL}_ref.csv": reference(),
            f"{MODEL}_ref.opt": crosscheck.opt_text(START, STOP, STEP, REL_TOL),
            f"{MODEL}_in.csv": crosscheck.constant_inputs(INPUTS, START, STOP)}


# how --check compares (georotor.host.crosscheck.differing)
OPTIONS = {"tol": CHECK_TOL, "exact_time": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)

if __name__ == "__main__":
    main()
