"""Write the cross-check input and reference of DCMotor.fmu from the closed form.

    python models/DCMotor/make_ref.py [--check]

``DCMotor_in.csv``: the terminal voltage V and the shaft speed, piecewise linear between the
rows (the cross-check rule for inputs), changing slope at 0.1, 0.5 and 0.7 s (on the 1 ms
grid): a soft start (V ramped to 100 V in 0.1 s while the shaft begins to turn), the shaft
accelerating to 180 rad/s, V lowered to 60 V while the shaft reaches 200 rad/s (the back-EMF
k_t W = 80 V exceeds V: the current reverses, the motor brakes), then the shaft slowing to
150 rad/s, where k_t W = V again.

``DCMotor_ref.csv``: every output at the FMU's start values (R = 0.5 Ohm, L = 1e-3 H, k_t =
0.4 N.m/A, J_m = 2e-3 kg.m2, i0 = 0) for those inputs, on the DefaultExperiment 0 .. 1 s every
2 ms (501 rows: a cross-check reference has at most 1000; 2 ms resolves the electrical time
constant L / R = 2 ms). The current is the exact solution of L i' = u(t) - R i with the
winding voltage u = V - k_t W affine on each segment, u = u_j + s_j tau (tau = t - t_j):

    i(t) = p(tau) + (i_j - p(0)) e^(-R tau / L),   p(tau) = (u_j + s_j tau) / R - s_j L / R^2

(p is the particular solution of a ramp; i_j the current at the segment's start), computed
here with numpy, never with the FMU or its core (georotor.components.motor); tests/test_motor.py
checks it against scipy's solve_ivp (Radau, rtol 1e-12). :func:`current` takes any segments,
also discontinuous ones (the inputs as a step holds or extrapolates them).

``--check`` exits non-zero if the stored files differ from a fresh computation (csv within
1e-12 of the largest value).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent / "fmu_src"))

from georotor.host import crosscheck  # noqa: E402

MODEL = "DCMotor"
START, STOP, STEP = 0.0, 1.0, 1e-3  # the FMU's DefaultExperiment
OUTPUT_STEP = 2e-3
PARAMS = {"R": 0.5, "L": 1e-3, "k_t": 0.4, "J_m": 2e-3, "i0": 0.0}  # the FMU's start values
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by a closed-form step
CHECK_TOL = 1e-12
# time, V, shaft_speed [s, V, rad/s]
INPUT_ROWS = (
    (0.0, 0.0, 0.0),
    (0.1, 100.0, 10.0),
    (0.5, 100.0, 180.0),
    (0.7, 60.0, 200.0),
    (1.0, 60.0, 150.0),
)
INPUTS = ("V", "shaft_speed")
OUTPUTS = ("torque", "current", "inertia", "back_emf", "power")


def inputs_at(t: np.ndarray) -> dict[str, np.ndarray]:
    rows = np.array(INPUT_ROWS)
    return {name: np.interp(t, rows[:, 0], rows[:, j + 1]) for j, name in enumerate(INPUTS)}


def current(t: np.ndarray, starts: np.ndarray, u0: np.ndarray, slopes: np.ndarray,
            i0: float = PARAMS["i0"], R: float = PARAMS["R"], L: float = PARAMS["L"]
            ) -> np.ndarray:
    """The exact current at times t (>= starts[0]) for the winding voltage u_j + s_j (t -
    t_j) on segment j, [starts[j], starts[j + 1]) (the last one open-ended)."""
    starts, u0, slopes = (np.asarray(a, dtype=float) for a in (starts, u0, slopes))
    lam = R / L

    def on_segment(j: int, tau: np.ndarray, i_j: float) -> np.ndarray:
        p0 = u0[j] / R - slopes[j] * L / R**2
        return p0 + slopes[j] * tau / R + (i_j - p0) * np.exp(-lam * tau)

    at_start = [float(i0)]
    for j in range(len(starts) - 1):
        at_start.append(float(on_segment(j, np.array(starts[j + 1] - starts[j]),
                                         at_start[j])))
    t = np.asarray(t, dtype=float)
    j = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
    out = np.empty_like(t)
    for k in np.unique(j):
        sel = j == k
        out[sel] = on_segment(k, t[sel] - starts[k], at_start[k])
    return out


def winding_voltage(rows=INPUT_ROWS, k_t: float = PARAMS["k_t"]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(starts, u at the starts, slopes) of u = V - k_t W for the input rows."""
    r = np.array(rows, dtype=float)
    u = r[:, 1] - k_t * r[:, 2]
    return r[:-1, 0], u[:-1], np.diff(u) / np.diff(r[:, 0])


def outputs_at(t: np.ndarray, i: np.ndarray, p: dict = PARAMS) -> dict[str, np.ndarray]:
    """Every output at times t with the current i there (the inputs interpolated at t)."""
    inp = inputs_at(t)
    return {"torque": p["k_t"] * i, "current": i, "inertia": np.full_like(i, p["J_m"]),
            "back_emf": p["k_t"] * inp["shaft_speed"], "power": inp["V"] * i}


def grid() -> np.ndarray:
    return START + OUTPUT_STEP * np.arange(int(round((STOP - START) / OUTPUT_STEP)) + 1)


def reference() -> np.ndarray:
    t = grid()
    out = outputs_at(t, current(t, *winding_voltage()))
    return np.column_stack([t] + [out[c] for c in OUTPUTS])


def files() -> crosscheck.Files:
    return {
        f"{MODEL}_in.csv": crosscheck.table(("time",) + INPUTS, np.array(INPUT_ROWS)),
        f"{MODEL}_ref.csv": crosscheck.table(("time",) + OUTPUTS, reference()),
        f"{MODEL}_ref.opt": crosscheck.opt_text(START, STOP, STEP, REL_TOL),
    }


# how --check compares (georotor.host.crosscheck.differing)
OPTIONS = {"tol": CHECK_TOL, "relative": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
