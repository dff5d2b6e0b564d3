"""Write the cross-check reference of the BearingPorts system (models/BearingPorts.ssp).

    python models/BearingPorts/make_ref.py [--check]

The system (georotor.build.systems.BEARING_PORTS: rotor_example_with_damping with its two
bearings taken out of K and C and supplied as LinearBearing FMUs at its ports, each with the
model's own coefficients) is, as a monolithic system, the model file as ROSS exported it: the
bearings inside K and C, at its export speed 400 rad/s, 1e-3 kg.m of unbalance at its default
node, from rest. Its reference is the exact response of that linear system
(models/fe/exact_reference.py: the harmonic particular solution plus the homogeneous one
propagated by expm, from the .npz with numpy and scipy alone), never a co-simulation.

* ``BearingPorts_ref.csv``: "time","rotor.probe_x","rotor.probe_y","rotor.port1_x",
  "rotor.port1_y","rotor.port2_x","rotor.port2_y" every OUTPUT_STEP = 4 ms over 0 .. 2 s
  (communication points of the 1 ms step; 501 rows);
* ``BearingPorts_ref.opt``: StartTime, StopTime, StepSize (the system's communication step),
  RelTol.

``--check`` regenerates in memory and exits non-zero if the stored files differ by more than
1e-9 of their largest value.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))
sys.path.insert(0, str(ROOT / "models" / "fe"))

import exact_reference  # noqa: E402

from georotor.build.systems import BEARING_PORTS as SYSTEM  # noqa: E402
from georotor.host import crosscheck  # noqa: E402

MODEL = "BearingPorts"
NPZ = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / "rotor_example_with_damping.npz"
OUTPUT_STEP = 4e-3
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by an exact solution
# another BLAS rounds expm and its 500 products differently: ~1e-12 of the largest value
CHECK_TOL = 1e-9
COLUMNS = ("time", "rotor.probe_x", "rotor.probe_y", "rotor.port1_x", "rotor.port1_y",
           "rotor.port2_x", "rotor.port2_y")


def reference_table() -> np.ndarray:
    rotor = SYSTEM["components"]["rotor"][1]
    d = np.load(NPZ, allow_pickle=False)
    unb, probe = int(d["unbalance_node"]), int(d["probe_node"])
    ports = [int(n) for n in d["bearing_nodes"]]
    n = int(round((SYSTEM["stop"] - SYSTEM["start"]) / OUTPUT_STEP))
    t = SYSTEM["start"] + OUTPUT_STEP * np.arange(n + 1)
    q, _, _ = exact_reference.response(NPZ, rotor["Omega"], rotor["unbalance_me"], unb, 0.0, t)
    cols = [t] + [q[:, 4 * node + d] for node in (probe, *ports) for d in (0, 1)]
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
