"""Write the cross-check input and reference of Rub.fmu from ROSS's rubbing force law.

    python models/Rub/make_ref.py [--check]

``Rub_in.csv``: the journal displacement x, y and velocity vx, vy and the shaft speed,
piecewise linear between the rows (the cross-check rule for inputs): an orbit that goes into
contact with the stator (|q| >= distance) and out of it three times, velocities and a shaft
speed of either sign, so that the friction takes both of its directions and none. ``Rub_ref.csv``:
the force on the shaft and its Jacobians at the FMU's start values (the example of ROSS 2.3.0's
Rubbing: distance 7.95e-5 m, contact_stiffness 1.1e6 N/m, contact_damping 40 N.s/m,
friction_coeff 0.3, the shaft's radius 0.0095 m) with the inputs interpolated linearly, on
0 .. 1 s every 2 ms; never from the FMU or its core.

The force: ROSS 2.3.0's Rubbing.compute_rubbing_force (ross/faults/rubbing.py, torque=False),
transcribed line by line in :func:`ross_force`: in contact (y_r = |q| >= delta)
F_k = -k q (y_r - delta) / |y_r|, F_c = -c v |v| / ||v||, phi = arctan2(y, x), velc = vx cos
phi - vy sin phi + Omega r, F_f = f |F_k + F_c| with the x component negated if velc > 0, the y
component if velc < 0, 0 if velc = 0; F = F_k + F_c + F_f; out of contact 0. (ROSS's F_c is 0/0
at v = 0: no grid point in contact has v = 0, checked.)

The Jacobians (the port convention, K = -dF/dq, C = -dF/dv), derived here in the contact's own
frame: with n = q / |q| and t the unit tangent, the spring k (|q| - delta) n has the radial
stiffness k and the tangential k (1 - delta / |q|) (the spring's force turning with q):
-dF_k/dq = k n n^T + k (1 - delta / |q|) t t^T; -dF_c/dv = c I; F_f's component i is
f s_i |S_i| (S = F_k + F_c, s_i the fixed sign), so F_i = S_i (1 + f s_i sgn S_i) and row i of
-dF/d. is row i of -dS/d. times g_i = 1 + f s_i sgn S_i (the velc switch is a jump, not a
derivative). Out of contact all 0. Checked here against central differences of
:func:`ross_force` in contact.

The rub has direct feedthrough: F at time t is the force of the inputs at t. fmpy's
simulate_fmu samples the outputs after a step, before it applies the next input, so its rows
show F of the inputs one communication step earlier (see README.md).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent / "fmu_src"))

from georotor.host import crosscheck  # noqa: E402

MODEL = "Rub"
START, STOP, STEP = 0.0, 1.0, 2e-3  # 501 rows: within the cross-check's 1000
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by an algebraic element
# the FMU's start values: ROSS's rubbing example (faults/rubbing.py, rubbing_example:
# rotor_example_with_damping at shaft element 12, od 0.019 m)
DELTA, K, C, F, R = 7.95e-5, 1.1e6, 40.0, 0.3, 0.0095
# --check: the stored and the fresh tables are this script's arithmetic (numpy's, perhaps
# another libm for arctan2, cos, sin): 1e-13 relative to the table's largest value (the
# stiffness k, 1.1e6; some 900 u) bounds a few roundings
CHECK_TOL = 1e-13
# central differences of ross_force: step 1e-7 of the scale (q ~ 1e-4 m, v ~ 0.3 m/s), the
# truncation error ~ (1e-7)^2 and the rounding ~ u / 1e-7 = 1e-9 relative, so 1e-6 relative
FD_STEP, FD_TOL = 1e-7, 1e-6
# time, x, y, vx, vy, shaft_speed [s, m, m, m/s, m/s, rad/s]
INPUT_ROWS = (
    (0.0, 0.0, 0.0, 0.1, -0.2, 100.0),
    (0.2, 1.2e-4, 0.0, -0.3, 0.25, 100.0),
    (0.4, 0.0, -1.0e-4, 0.2, 0.3, -20.0),
    (0.6, -1.1e-4, 5e-5, 0.35, -0.15, 50.0),
    (0.8, 3e-5, 2e-5, -0.25, -0.3, -80.0),
    (1.0, -6e-5, 1.1e-4, 0.15, 0.2, 30.0),
)
INPUTS = ("x", "y", "vx", "vy", "shaft_speed")
JACOBIANS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")  # K, C row by row
OUTPUTS = ("Fx", "Fy") + JACOBIANS


def inputs_at(t: np.ndarray) -> dict[str, np.ndarray]:
    rows = np.array(INPUT_ROWS)
    return {name: np.interp(t, rows[:, 0], rows[:, j + 1]) for j, name in enumerate(INPUTS)}


def ross_force(y: np.ndarray, ydot: np.ndarray, ang_speed: float) -> np.ndarray:
    """ROSS 2.3.0's Rubbing.compute_rubbing_force, torque=False, on (x, y) only."""
    F_k = np.zeros(2)
    F_c = np.zeros(2)
    F_f = np.zeros(2)
    r, c, k, f = R, C, K, F
    y_r = np.sqrt(y[0] ** 2 + y[1] ** 2)
    ydot_r = np.sqrt(ydot[0] ** 2 + ydot[1] ** 2)
    if y_r >= DELTA:
        F_k[0:2] = -k * y[0:2] * (y_r - DELTA) / abs(y_r)
        F_c[0:2] = -c * ydot[0:2] * ydot_r / abs(ydot_r)
        phi = np.arctan2(y[1], y[0])
        velc_t = ydot[0] * np.cos(phi) - ydot[1] * np.sin(phi)
        velc = velc_t + ang_speed * r
        if velc > 0:
            F_f[0:2] = f * abs(F_k[0:2] + F_c[0:2])
            F_f[0] = -F_f[0]
        elif velc < 0:
            F_f[0:2] = f * abs(F_k[0:2] + F_c[0:2])
            F_f[1] = -F_f[1]
    return F_k + F_c + F_f


def ross_jacobians(y: np.ndarray, ydot: np.ndarray, ang_speed: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(K, C) = (-dF/dq, -dF/dv) in the contact's frame (module docstring)."""
    y_r = np.hypot(y[0], y[1])
    if y_r < DELTA:
        return np.zeros((2, 2)), np.zeros((2, 2))
    n = y / y_r
    t = np.array([-n[1], n[0]])
    Ks = K * np.outer(n, n) + K * (1.0 - DELTA / y_r) * np.outer(t, t)
    S = -K * (y_r - DELTA) * n - C * ydot
    velc = ydot[0] * n[0] - ydot[1] * n[1] + ang_speed * R  # cos phi = n_x, sin phi = n_y
    s = np.array([-1.0, 1.0]) if velc > 0 else np.array([1.0, -1.0]) if velc < 0 else 0.0 * S
    g = 1.0 + F * s * np.sign(S)
    return g[:, None] * Ks, g[:, None] * (C * np.eye(2))


def _central_differences(y: np.ndarray, ydot: np.ndarray, W: float) -> None:
    """ross_jacobians against central differences of ross_force (in contact, away from the
    switches: the contact's edge, velc = 0, S_i = 0)."""
    K_, C_ = ross_jacobians(y, ydot, W)
    for j, scale in ((0, 1e-4), (1, 1e-4)):
        h = FD_STEP * scale
        e = np.eye(2)[j] * h
        col = -(ross_force(y + e, ydot, W) - ross_force(y - e, ydot, W)) / (2 * h)
        if np.abs(col - K_[:, j]).max() > FD_TOL * np.abs(K_).max():
            raise AssertionError(f"K column {j} at {y}, {ydot}, {W}: {col} != {K_[:, j]}")
        h = FD_STEP * 0.3
        e = np.eye(2)[j] * h
        col = -(ross_force(y, ydot + e, W) - ross_force(y, ydot - e, W)) / (2 * h)
        if np.abs(col - C_[:, j]).max() > FD_TOL * np.abs(C_).max():
            raise AssertionError(f"C column {j} at {y}, {ydot}, {W}: {col} != {C_[:, j]}")


def outputs(u: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    rows = []
    for q, v, W in zip(np.column_stack([u["x"], u["y"]]), np.column_stack([u["vx"], u["vy"]]),
                       u["shaft_speed"]):
        if np.hypot(*q) >= DELTA and not np.hypot(*v) > 0:
            raise AssertionError("ROSS's damping is 0/0 at v = 0 in contact")
        K_, C_ = ross_jacobians(q, v, W)
        rows.append(np.concatenate([ross_force(q, v, W), K_.ravel(), C_.ravel()]))
    a = np.array(rows)
    return {name: a[:, j] for j, name in enumerate(OUTPUTS)}


def files() -> crosscheck.Files:
    t = crosscheck.grid(START, STOP, STEP)
    u = inputs_at(t)
    q = np.column_stack([u["x"], u["y"]])
    contact = np.hypot(q[:, 0], q[:, 1]) >= DELTA
    # into contact and out of it three times (and starting out of it)
    if contact[0] or np.count_nonzero(np.diff(contact.astype(int)) == -1) < 3:
        raise AssertionError("the orbit must go into contact and out of it three times")
    v = np.column_stack([u["vx"], u["vy"]])
    velc = (v[:, 0] * q[:, 0] - v[:, 1] * q[:, 1]) / np.maximum(np.hypot(*q.T), 1e-300) \
        + u["shaft_speed"] * R
    if not ((velc[contact] > 0).any() and (velc[contact] < 0).any()):
        raise AssertionError("the friction must take both of its directions in contact")
    out = outputs(u)
    for k in np.flatnonzero(contact)[::25]:
        S = out["Fx"][k], out["Fy"][k]
        if min(abs(S[0]), abs(S[1])) > 1e-3 * np.hypot(*S):  # away from S_i = 0
            _central_differences(q[k], v[k], u["shaft_speed"][k])
    rows = np.column_stack([t] + [out[c] for c in OUTPUTS])
    return crosscheck.component_files(MODEL, INPUTS, INPUT_ROWS, OUTPUTS, rows, START, STOP,
                                      STEP, REL_TOL)


# how --check compares (georotor.host.crosscheck.differing)
OPTIONS = {"tol": CHECK_TOL, "relative": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
