"""Write the cross-check reference of the RotorRig system (models/RotorRig.ssp).

    python models/RotorRig/make_ref.py [--check]

The rig (georotor.build.systems.ROTOR_RIG: UnbalanceForcing drive-coupled to JeffcottRotor at
the paper's Table 1 values, constant speed) is, as a monolithic system, the paper's problem

    m q'' + c q' + k q = epsilon Omega^2 (-cos(Omega t), sin(Omega t)),   q(0) = q'(0) = 0,

so its reference is the core's exact solution (georotor.core.exact.exact_solution), never a
co-simulation. Files, in the FMI cross-check layout:

* ``RotorRig_ref.csv``: "time","rotor.q1","rotor.q2","rotor.p1","rotor.p2" (instance.variable
  as masters name them) on the SSD's DefaultExperiment 0 .. 2000 s, every OUTPUT_STEP = 1 s
  (a multiple of the 0.2 s communication step, so every row is a communication point; 0.2 s
  would make the file 1.3 MB), 17 significant digits;
* ``RotorRig_ref.opt``: StartTime, StopTime, StepSize (the rig's communication step 0.2 s),
  RelTol.

``--check`` regenerates in memory and exits non-zero if the stored files differ (the csv
within 1e-10: another BLAS may round the eigen-decomposition differently).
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


def _rig() -> dict:
    from georotor.build.systems import ROTOR_RIG

    return ROTOR_RIG


MODEL = "RotorRig"
OUTPUT_STEP = 1.0
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by fixed-step co-simulation
CHECK_TOL = 1e-10
COLUMNS = ("time", "rotor.q1", "rotor.q2", "rotor.p1", "rotor.p2")


def reference(rig: dict | None = None) -> np.ndarray:
    rig = _rig() if rig is None else rig
    f = rig["components"]["forcing"][1]
    r = rig["components"]["rotor"][1]
    # the monolithic system is the paper's only for this wiring and a constant speed
    assert r["drive"] and f["alpha"] == 0.0 and r["epsilon"] == f["epsilon"]
    t = rig["start"] + OUTPUT_STEP * np.arange(int(round((rig["stop"] - rig["start"])
                                                         / OUTPUT_STEP)) + 1)
    system = jeffcott(r["m"], r["k"], r["c"])
    x = exact_solution(system, unbalance(4, (2, 3), f["epsilon"], f["Omega"], f["phi0"]),
                       np.zeros(4), t)
    return np.column_stack([t, x])


def files() -> crosscheck.Files:
    rig = _rig()
    return {f"{MODEL}_ref.csv": crosscheck.table(COLUMNS, reference(rig)),
            f"{MODEL}_ref.opt": crosscheck.opt_text(rig["start"], rig["stop"], rig["step"],
                                                    REL_TOL)}


# how --check compares (georotor.host.crosscheck.differing)
OPTIONS = {"tol": CHECK_TOL, "exact_time": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
