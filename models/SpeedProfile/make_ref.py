"""Write the cross-check reference of SpeedProfile.fmu from the closed forms.

    python models/SpeedProfile/make_ref.py [--check]

At the FMU's start values (table '0 0.5; 200 1.5', phi0 = 0, epsilon = 0.1 kg.m) on its
DefaultExperiment 0 .. 300 s, output every 0.5 s (the 0.1 s step would triple the file for
nothing: 0.5 s resolves the fastest oscillation, 2 pi / 1.5 = 4.2 s):

    phi'  = np.interp of the table (held outside it),
    phi   = phi0 + integral_0^t phi' (piecewise quadratic: trapezoids at the table points
            plus w_i tau + a_i tau^2 / 2 inside a segment),
    phi'' = the slope of the current segment (0 outside),
    F1 = -eps (phi'^2 cos phi + phi'' sin phi),  F2 = eps (phi'^2 sin phi - phi'' cos phi),

computed here with numpy, never with the FMU. ``--check`` exits non-zero if the stored files
differ from a fresh computation (csv within 1e-12 of the largest value).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent / "fmu_src"))

from georotor.host import crosscheck  # noqa: E402

MODEL = "SpeedProfile"
START, STOP, STEP = 0.0, 300.0, 0.1  # the FMU's DefaultExperiment
OUTPUT_STEP = 0.5
TABLE = ((0.0, 0.5), (200.0, 1.5))  # the FMU's start value "0 0.5; 200 1.5"
PHI0, EPSILON = 0.0, 0.1
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by a closed-form source
CHECK_TOL = 1e-12
COLUMNS = ("time", "phi", "phi_dot", "phi_ddot", "F1", "F2", "Ft1", "Ft2")  # every output


def closed_form(t: np.ndarray, table=TABLE, phi0: float = PHI0,
                epsilon: float = EPSILON) -> dict[str, np.ndarray]:
    tt = np.array([r[0] for r in table], dtype=float)
    ww = np.array([r[1] for r in table], dtype=float)
    slopes = np.append(np.diff(ww) / np.diff(tt), 0.0)  # 0 after the last point
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (ww[1:] + ww[:-1]) * np.diff(tt))])

    def integral(tq: np.ndarray) -> np.ndarray:
        """integral_{t_0}^{tq} phi' (negative before the table)."""
        i = np.clip(np.searchsorted(tt, tq, side="right") - 1, 0, len(tt) - 1)
        tau = tq - tt[i]
        a = np.where(tq > tt[0], slopes[i], 0.0)
        return cum[i] + ww[i] * tau + 0.5 * a * tau**2

    t = np.asarray(t, dtype=float)
    phi = phi0 + integral(t) - integral(np.zeros(1))[0]
    w = np.interp(t, tt, ww)
    i = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, len(tt) - 1)
    a = np.where((t >= tt[0]) & (t < tt[-1]), slopes[i], 0.0)
    c, s = np.cos(phi), np.sin(phi)
    return {"phi": phi, "phi_dot": w, "phi_ddot": a,
            "F1": -epsilon * (w**2 * c + a * s), "F2": epsilon * (w**2 * s - a * c),
            "Ft1": -epsilon * a * s, "Ft2": -epsilon * a * c}


def reference() -> np.ndarray:
    t = START + OUTPUT_STEP * np.arange(int(round((STOP - START) / OUTPUT_STEP)) + 1)
    v = closed_form(t)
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
