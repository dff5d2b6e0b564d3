"""Write the cross-check input and reference of AMBController.fmu from the sampled PID.

    python models/AMBController/make_ref.py [--check]

``AMBController_in.csv``: the sensed displacement x, y, piecewise linear between the rows (the
cross-check rule for inputs): out to 1.3e-3 m, so that the current limit is reached on both
axes, kinks every 12.5 ms. ``AMBController_ref.csv``: the control currents ix, iy at the
FMU's start values (ROSS 2.3.0's rotor_amb_example: kp = 1000, ki = 0, kd = 5, k_amp = k_sense
= 1, n_f = 10000 rad/s, sensors_axis_rotation = 0.78539816 rad; i_max = 1 A) on 0 .. 0.05 s
every 1e-4 s (the FMU's DefaultExperiment step: the controller's sampling period is the
communication step, so the reference is of this step only); never from the FMU or its core.

How: ROSS's analog controller C(s) = kp + ki / s + kd s / (1 + s / n_f) (MagneticBearingElement.
get_analog_controller), discretized by Tustin's rule as ROSS's build_controller does
(control.sample_system(C, dt, method="tustin")), here by scipy.signal.cont2discrete(...,
method="bilinear") of its two parts, each a first-order transfer function: the proportional
and filtered derivative part kp + kd n_f s / (s + n_f) and the integral ki / s, run as
difference equations y_k = -a_1 y_(k-1) + b_0 e_k + b_1 e_(k-1) on the sampled error
e_k = -k_sense (v, w)(t_k) (set point 0; v, w the sensor axes, x, y turned by theta); the
current k_amp (y_PD + y_I) clipped to [-i_max, i_max], the integral's update dropped while
the output is clipped and the update drives it further (clamping anti-windup). Before the
first sample the controller is at rest at the first error (the difference equations' steady
state at e_0: y_PD = kp e_0, y_I = 0).

Hold semantics: the current at t_k is the sample of the inputs at t_k, held over [t_k,
t_(k+1)) (zero-order hold); the reference's row t_k is that sample. fmpy's simulate_fmu (as a
Jacobi master) reads the outputs after each step and applies the next input only then, so its
row t_k (k >= 1) shows the held sample of t_(k-1): one communication step late, like a
direct-feedthrough output (see README.md).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from scipy.signal import cont2discrete

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent / "fmu_src"))

from georotor.host import crosscheck  # noqa: E402

MODEL = "AMBController"
START, STOP, STEP = 0.0, 0.05, 1e-4  # 500 samples: within the cross-check's 1000 rows
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by a sampled controller
# the FMU's start values (ROSS's rotor_amb_example and the element's defaults)
KP, KI, KD, K_AMP, K_SENSE, N_F, THETA, I_MAX = 1000.0, 0.0, 5.0, 1.0, 1.0, 1e4, 0.78539816, 1.0
# --check: the stored and the fresh tables are this script's arithmetic (scipy's bilinear
# coefficients, perhaps of another scipy version, a few roundings apart); the derivative's
# pole -a_1 = (2 - n_f T) / (2 + n_f T) = 1/3 at this T does not amplify a difference over the
# steps: 1e-12 relative to the table's largest value (1 A, the limit)
CHECK_TOL = 1e-12
# time, x, y [s, m, m]: the axis v = (x + y) / sqrt 2 beyond 1e-3 m (|kp k_sense v| > i_max)
# near 37.5 ms, w beyond it near 25 ms
INPUT_ROWS = (
    (0.0, 0.0, 0.0),
    (0.0125, 8e-4, -3e-4),
    (0.025, -1.2e-3, 6e-4),
    (0.0375, 3e-4, 1.3e-3),
    (0.05, -5e-4, -2e-4),
)
INPUTS = ("x", "y")
OUTPUTS = ("ix", "iy")


def inputs_at(t: np.ndarray) -> dict[str, np.ndarray]:
    rows = np.array(INPUT_ROWS)
    return {name: np.interp(t, rows[:, 0], rows[:, j + 1]) for j, name in enumerate(INPUTS)}


def first_order(num: list[float], den: list[float], T: float) -> tuple[float, float, float]:
    """(b_0, b_1, a_1) of the Tustin (bilinear) discretization of num(s) / den(s), both of
    degree <= 1: y_k = -a_1 y_(k-1) + b_0 e_k + b_1 e_(k-1)."""
    bz, az, _ = cont2discrete((num, den), T, method="bilinear")
    bz = np.ravel(bz)
    return float(bz[0] / az[0]), float(bz[1] / az[0]), float(az[1] / az[0])


def currents(e: np.ndarray, T: float) -> np.ndarray:
    """The clipped currents of one axis's sampled errors e_0, e_1, ..."""
    # kp + kd n_f s / (s + n_f) = ((kp + kd n_f) s + kp n_f) / (s + n_f)
    pd = first_order([KP + KD * N_F, KP * N_F], [1.0, N_F], T)
    # ki / s as ki times 1 / s (scipy warns of a zero numerator at ki = 0)
    it = tuple(KI * c for c in first_order([1.0], [1.0, 0.0], T)[:2]) + (-1.0,)
    out = np.empty_like(e)
    y_pd, y_i, prev = KP * e[0], 0.0, e[0]  # at rest at the first error
    for k, ek in enumerate(e):
        y_pd = -pd[2] * y_pd + pd[0] * ek + pd[1] * prev
        new_i = -it[2] * y_i + it[0] * ek + it[1] * prev
        raw = K_AMP * (y_pd + new_i)
        out[k] = min(max(raw, -I_MAX), I_MAX)
        if out[k] == raw or (new_i - y_i) * raw <= 0.0:
            y_i = new_i  # clamping anti-windup: kept only while it does not drive into the limit
        prev = ek
    return out


def outputs(u: dict[str, np.ndarray], T: float = STEP) -> dict[str, np.ndarray]:
    v = math.cos(THETA) * u["x"] + math.sin(THETA) * u["y"]
    w = -math.sin(THETA) * u["x"] + math.cos(THETA) * u["y"]
    return {"ix": currents(-K_SENSE * v, T), "iy": currents(-K_SENSE * w, T)}


def files() -> crosscheck.Files:
    t = crosscheck.grid(START, STOP, STEP)
    i = outputs(inputs_at(t))
    for name in OUTPUTS:  # the limit is reached on both axes, and left again
        if not (np.abs(i[name]) == I_MAX).any() or (np.abs(i[name]) == I_MAX).all():
            raise AssertionError(f"{name} must reach the current limit and leave it")
    rows = np.column_stack([t] + [i[c] for c in OUTPUTS])
    return crosscheck.component_files(MODEL, INPUTS, INPUT_ROWS, OUTPUTS, rows, START, STOP,
                                      STEP, REL_TOL)


# how --check compares (georotor.host.crosscheck.differing)
OPTIONS = {"tol": CHECK_TOL, "relative": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
