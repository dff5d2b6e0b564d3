"""Write the cross-check reference of UnbalanceForcing.fmu from the closed forms.

    python models/UnbalanceForcing/make_ref.py [--check]

At the FMU's start values (epsilon = 0.1 kg.m, Omega = 1.02 rad/s, alpha = 0, phi0 = 0: the
paper's f(t)) on its DefaultExperiment 0 .. 100 s, every output, every OUTPUT_STEP = 0.2 s
(501 rows: a cross-check reference should have at most 1000; 0.2 s still resolves the 6.2 s
period, and the runs at the 0.1 s step contain the grid):

    phi = phi0 + Omega t + alpha t^2/2,  phi' = Omega + alpha t,
    F1 = -eps (phi'^2 cos phi + phi'' sin phi),  F2 = eps (phi'^2 sin phi - phi'' cos phi),
    Ft1 = -eps phi'' sin phi,  Ft2 = -eps phi'' cos phi,

evaluated here with numpy, never with the FMU. ``--check`` exits non-zero if the stored files
differ from a fresh computation (csv within 1e-14: libm's cos/sin may round differently).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent / "fmu_src"))

from georotor.host import crosscheck  # noqa: E402

MODEL = "UnbalanceForcing"
START, STOP, STEP = 0.0, 100.0, 0.1  # the FMU's DefaultExperiment
OUTPUT_STEP = 0.2
PARAMS = {"epsilon": 0.1, "Omega": 1.02, "alpha": 0.0, "phi0": 0.0}  # the FMU's start values
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by a closed-form source
CHECK_TOL = 1e-14
COLUMNS = ("time", "phi", "phi_dot", "phi_ddot", "F1", "F2", "Ft1", "Ft2")  # every output


def closed_form(t: np.ndarray, epsilon: float, Omega: float, alpha: float,
                phi0: float) -> dict[str, np.ndarray]:
    phi = phi0 + Omega * t + 0.5 * alpha * t**2
    w, a = Omega + alpha * t, np.full_like(t, alpha)
    c, s = np.cos(phi), np.sin(phi)
    return {"phi": phi, "phi_dot": w, "phi_ddot": a,
            "F1": -epsilon * (w**2 * c + a * s), "F2": epsilon * (w**2 * s - a * c),
            "Ft1": -epsilon * a * s, "Ft2": -epsilon * a * c}


def reference() -> np.ndarray:
    t = START + OUTPUT_STEP * np.arange(int(round((STOP - START) / OUTPUT_STEP)) + 1)
    v = closed_form(t, **PARAMS)
    return np.column_stack([t] + [v[c] for c in COLUMNS[1:]])


def files() -> crosscheck.Files:
    return {f"{MODEL}_ref.csv": crosscheck.table(COLUMNS, reference()),
            f"{MODEL}_ref.opt": crosscheck.opt_text(START, STOP, STEP, REL_TOL)}


# how --check compares (georotor.host.crosscheck.differing)
OPTIONS = {"tol": CHECK_TOL, "relative": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
