"""Write the cross-check reference of the MotorStart system (models/MotorStart.ssp).

    python models/MotorStart/make_ref.py [--check]

The system (georotor.build.systems.MOTOR_START: DCMotor starting rotor_example_with_damping
in torque mode, from rest) is, as one monolithic system, the torque-driven rotor's equations
with the motor's winding as one more state (models/fe/torque_reference.py, written from the
Lagrangian of georotor/rotor/torque.py's docstring, apart from the stepper):

    M q'' + (C + W G) q' + (K + W' G/2) q = -me (W' U(th) + W^2 U'(th))
    (Ip + J_m) W' + ((G/2) q + me U(th))^T q'' = k_t i,    th' = W
    L i' = V - R i - k_t W

solved by scipy's Radau at rtol RTOL in (q, p = M q', phi, W, i) with its exact Jacobian,
never a co-simulation.

* ``MotorStart_ref.csv``: "time","rotor.shaft_speed","rotor.probe_x","rotor.probe_y",
  "motor.current","motor.torque" every OUTPUT_STEP = 1 ms over 0 .. 0.6 s (communication
  points of the 0.1 ms step; 601 rows);
* ``MotorStart_ref.opt``: StartTime, StopTime, StepSize (the system's communication step),
  RelTol.

``--check`` regenerates in memory (several minutes) and exits non-zero if the stored files
differ by more than 1e-8 of their largest value.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))
sys.path.insert(0, str(ROOT / "models" / "fe"))

import torque_reference as TR  # noqa: E402

from georotor.build.systems import MOTOR_START as SYSTEM  # noqa: E402
from georotor.host import crosscheck  # noqa: E402

MODEL = "MotorStart"
NPZ = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / "rotor_example_with_damping.npz"
OUTPUT_STEP = 1e-3
RTOL = 1e-10  # the issue's; rtol 1e-8 and 1e-9 differ from it by about 1e-11 of the peak
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by fixed-step co-simulation
# a regeneration with another BLAS or LAPACK: Radau's step sequence may differ, each run
# within its tolerance of the exact solution
CHECK_TOL = 1e-8
COLUMNS = ("time", "rotor.shaft_speed", "rotor.probe_x", "rotor.probe_y", "motor.current",
           "motor.torque")


def reference_table() -> np.ndarray:
    mp = SYSTEM["components"]["motor"][1]
    rp = SYSTEM["components"]["rotor"][1]
    d = np.load(NPZ, allow_pickle=False)
    unb, probe, Ip = int(d["unbalance_node"]), int(d["probe_node"]), float(d["Ip"])
    motor = TR.Motor(mp["R"], mp["L"], mp["k_t"], mp["J_m"], mp["V"], mp["i0"])
    n = int(round((SYSTEM["stop"] - SYSTEM["start"]) / OUTPUT_STEP))
    t = SYSTEM["start"] + OUTPUT_STEP * np.arange(n + 1)
    r = TR.solve(NPZ, t, Ip, rp["unbalance_me"], unb, motor=motor, W0=rp["Omega"], rtol=RTOL,
                 atol=1e-14)
    q = r["q"][:, 4 * probe: 4 * probe + 2]
    return np.column_stack([t, r["W"], q, r["i"], motor.k_t * r["i"]])


def files() -> crosscheck.Files:
    return {f"{MODEL}_ref.csv": crosscheck.table(COLUMNS, reference_table()),
            f"{MODEL}_ref.opt": crosscheck.opt_text(SYSTEM["start"], SYSTEM["stop"],
                                                    SYSTEM["step"], REL_TOL)}


OPTIONS = {"tol": CHECK_TOL, "relative": True, "exact_time": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
