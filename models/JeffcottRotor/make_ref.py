"""Write the cross-check reference of JeffcottRotor.fmu from the core's exact solution.

    python models/JeffcottRotor/make_ref.py [--check]

The reference is the exact solution of the paper's rotor at the FMU's start values (m = k = 1,
c = 0, Omega = 1.02, epsilon = 0.1, x0 = 0; no external force), computed by
:func:`georotor.core.exact.exact_solution` (phasor particular solution plus e^{At} by
eigen-decomposition, accurate to ~1e-12 here): never from the FMU. Files, in the FMI
cross-check layout (build_fmu.py copies them into the FMU under extra/):

* ``JeffcottRotor_ref.csv``: "time","q1","q2","p1","p2","energy" on [StartTime, StopTime] of
  the DefaultExperiment (0 .. 2000 s), every OUTPUT_STEP = 0.5 s (the DefaultExperiment's 0.1 s
  would make the file ~2.5 MB at full precision; 0.5 s still resolves the 6.2 s oscillation
  for fmpy.util.validate_result, which resamples to 1000 points anyway), values with 17
  significant digits (round-trip exact);
* ``JeffcottRotor_ref.opt``: StartTime, StopTime, StepSize (the communication step to run
  with: the DefaultExperiment's 0.1 s, its grid contains the reference's), RelTol.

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
START, STOP, STEP = 0.0, 2000.0, 0.1  # the FMU's DefaultExperiment
OUTPUT_STEP = 0.5  # the reference's output grid (see the module docstring)
# RelTol is the cross-check's solver tolerance for Model Exchange; a co-simulation FMU with a
# fixed-step method does not use it. 1e-6 is the cross-check default, kept for the layout.
REL_TOL = 1e-6
PARAMS = {"m": 1.0, "k": 1.0, "c": 0.0, "Omega": 1.02, "epsilon": 0.1}  # the FMU's starts
# exact_solution is accurate to ~1e-12 on amplitudes ~5 m; a regeneration elsewhere (other
# BLAS, other eigen-solver rounding) agrees to that, far below any tolerance the tests use.
CHECK_TOL = 1e-10
COLUMNS = ("time", "q1", "q2", "p1", "p2", "energy")


def reference() -> np.ndarray:
    """(rows, 6): time, q1, q2, p1, p2, energy of the exact solution on the output grid."""
    n_out = int(round((STOP - START) / OUTPUT_STEP))
    t = START + OUTPUT_STEP * np.arange(n_out + 1)
    r = jeffcott(PARAMS["m"], PARAMS["k"], PARAMS["c"])
    f = unbalance(4, (2, 3), PARAMS["epsilon"], PARAMS["Omega"])  # on the p-equations
    x = exact_solution(r, f, np.zeros(4), t)
    return np.column_stack([t, x, r.energy(x.T)])


def files() -> crosscheck.Files:
    return {f"{MODEL}_ref.csv": crosscheck.table(COLUMNS, reference()),
            f"{MODEL}_ref.opt": crosscheck.opt_text(START, STOP, STEP, REL_TOL)}


# how --check compares (georotor.host.crosscheck.differing)
OPTIONS = {"tol": CHECK_TOL, "exact_time": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)

if __name__ == "__main__":
    main()
