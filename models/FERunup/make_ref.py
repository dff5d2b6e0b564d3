"""Write the cross-check reference of the FERunup system (models/FERunup.ssp).

    python models/FERunup/make_ref.py [--check]

The system (georotor.build.systems.FE_RUNUP: SpeedProfile drive-coupled to FERotor,
rotor_example_with_damping 0 -> 300 -> 0 rad/s from rest) is, as a monolithic system, the
run-up equation

    M q'' + (C + W G) q' + (K + W' Ksdt) q = me (W^2 cos phi + W' sin phi, W^2 sin phi - W' cos phi)

with W(t) the table's piecewise-linear speed and phi its exact integral, so its reference is a
tight-tolerance solution of that equation from the .npz (models/fe/runup_reference.py: scipy's
Radau with the exact Jacobian at rtol 1e-8, segment by segment; the model's overdamped modes
make an explicit method take 2.5e7 steps), never a co-simulation. Its first half is ROSS's
run-up reference case, whose DOP853 solution (rtol 1e-10) is stored in
models/fe/ross_reference.json: tests/test_cosim_runup.py checks the two agree. Files, in the
FMI cross-check layout:

* ``FERunup_ref.csv``: "time","drive.phi_dot","rotor.probe_x","rotor.probe_y" every
  OUTPUT_STEP = 2 ms over 0 .. 1.2 s (communication points);
* ``FERunup_ref.opt``: StartTime, StopTime, StepSize (the system's communication step), RelTol.

``--check`` regenerates in memory (about a minute) and exits non-zero if the stored files
differ by more than 1e-9 of the peak.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))
sys.path.insert(0, str(ROOT / "models" / "fe"))

from runup_reference import Ramp, load_npz, reference  # noqa: E402

from georotor.host import crosscheck  # noqa: E402


def _rig() -> dict:
    from georotor.build.systems import FE_RUNUP

    return FE_RUNUP


MODEL = "FERunup"
OUTPUT_STEP = 2e-3
RTOL = 1e-8  # against DOP853 at 1e-11 over the first 0.1 s: 6.8e-11 of the peak
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by fixed-step co-simulation
CHECK_TOL = 1e-9
COLUMNS = ("time", "drive.phi_dot", "rotor.probe_x", "rotor.probe_y")


def reference_table(rig: dict | None = None) -> np.ndarray:
    rig = _rig() if rig is None else rig
    d = rig["components"]["drive"][1]
    r = rig["components"]["rotor"][1]
    rows = [row.split() for row in d["table"].split(";")]
    ramp = Ramp(tuple(float(a) for a, _ in rows), tuple(float(b) for _, b in rows), d["phi0"])
    path = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / f"{r['model']}.npz"
    f = load_npz(path)
    unb, probe = int(f["unbalance_node"]), int(f["probe_node"])
    n = int(round((rig["stop"] - rig["start"]) / OUTPUT_STEP))
    t = rig["start"] + OUTPUT_STEP * np.arange(n + 1)
    res = reference(path, ramp, t, unb, r["unbalance_me"], r["unbalance_phase"], rtol=RTOL,
                    method="Radau")
    q = res["q"][:, 4 * probe: 4 * probe + 2]
    W = np.array([ramp.state(tk)[1] for tk in t])
    return np.column_stack([t, W, q])


def files() -> crosscheck.Files:
    rig = _rig()
    return {f"{MODEL}_ref.csv": crosscheck.table(COLUMNS, reference_table(rig)),
            f"{MODEL}_ref.opt": crosscheck.opt_text(rig["start"], rig["stop"], rig["step"],
                                                    REL_TOL)}


OPTIONS = {"tol": CHECK_TOL, "relative": True, "exact_time": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
