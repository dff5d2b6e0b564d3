"""A DC motor starts a rotor through its first critical speeds: the system MotorStart
(models/MotorStart.ssp: DCMotor.fmu -> FERotor.fmu in torque mode, the shaft's speed back to the
motor) co-simulated by georotor.host.cosim, beside its reference (Radau on the monolithic
motor, shaft and FE equations, models/MotorStart/MotorStart_ref.csv).

Plotted (motor_start.png): the shaft speed against time, and the probe's displacement with its
amplitude (the largest |(x, y)| over each revolution) through the passage of the critical
speeds; printed: the largest differences from the reference.

    python examples/motor_start.py --fmu-dir models [--out docs]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))

from georotor.build.systems import MOTOR_START  # noqa: E402
from georotor.host.cosim import System, simulate  # noqa: E402

OUTPUTS = ["rotor.shaft_speed", "rotor.shaft_angle", "rotor.probe_x", "rotor.probe_y",
           "motor.current"]


def envelope(angle: np.ndarray, r: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mid time, largest r) of each revolution of the shaft."""
    rev = np.floor(angle / (2 * np.pi)).astype(int)
    cuts = np.flatnonzero(np.diff(rev)) + 1
    parts = np.split(np.arange(len(t)), cuts)
    return (np.array([t[p].mean() for p in parts]), np.array([r[p].max() for p in parts]))


def main(argv: list[str] | None = None) -> None:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "models",
                    help="where the built FMUs are (python build_fmu.py)")
    ap.add_argument("--out", type=Path, default=Path("."), help="where motor_start.png goes")
    args = ap.parse_args(argv)
    from fmpy.util import read_csv

    s = System()
    for name, (model, params) in MOTOR_START["components"].items():
        s.add(name, args.fmu_dir / f"{model}.fmu", params)
    s.connect_all(MOTOR_START["connections"])
    res = simulate(s, MOTOR_START["stop"], MOTOR_START["step"], outputs=OUTPUTS)
    ref = read_csv(str(ROOT / "models" / "MotorStart" / "MotorStart_ref.csv"))
    idx = np.searchsorted(res["time"], ref["time"] - 1e-12)
    for name in ("rotor.shaft_speed", "rotor.probe_x", "rotor.probe_y", "motor.current"):
        err = np.abs(res[name][idx] - ref[name]).max() / np.abs(ref[name]).max()
        print(f"{name}: largest difference from the reference {err:.2e} of its peak")
    t = res["time"]
    r = np.hypot(res["rotor.probe_x"], res["rotor.probe_y"])
    te, re = envelope(res["rotor.shaft_angle"], r, t)
    # the reference's shaft angle: the integral of its speed (trapezoidal on its 1 ms rows:
    # only to cut revolutions)
    ra = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(ref["time"]) * (
        ref["rotor.shaft_speed"][1:] + ref["rotor.shaft_speed"][:-1]))])
    tr, rr = envelope(ra, np.hypot(ref["rotor.probe_x"], ref["rotor.probe_y"]), ref["time"])
    print(f"amplitude peak {re.max():.4g} m at {te[re.argmax()]:.3f} s, speed "
          f"{np.interp(te[re.argmax()], t, res['rotor.shaft_speed']):.1f} rad/s")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    a1.plot(t, res["rotor.shaft_speed"], lw=2, label="co-simulation (DCMotor -> FERotor, H = "
            f"{MOTOR_START['step']:g} s)")
    a1.plot(ref["time"][::10], ref["rotor.shaft_speed"][::10], "k.", ms=4,
            label="reference (Radau, monolithic)")
    for w in (181.8, 187.6):
        a1.axhline(w, color="0.6", lw=0.8, ls="--")
    a1.text(0.005, 190, "first critical speeds 181.8, 187.6 rad/s", color="0.4", fontsize=8)
    a1.set_ylabel("shaft speed [rad/s]")
    a1.legend(loc="lower right", fontsize=8)
    a1.grid(alpha=0.3)
    a2.plot(t, res["rotor.probe_x"], color="C0", lw=0.4, alpha=0.5, label="probe x")
    a2.plot(te, re, color="C1", lw=2, label="amplitude (per revolution)")
    a2.plot(tr, rr, "k.", ms=5, label="reference amplitude (its 1 ms rows)")
    a2.set_xlabel("time [s]")
    a2.set_ylabel("probe displacement [m]")
    a2.legend(loc="lower left", fontsize=8)
    a2.grid(alpha=0.3)
    fig.suptitle("A DC motor starts rotor_example_with_damping through its first criticals")
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    out = args.out / "motor_start.png"
    fig.savefig(out, dpi=90, metadata={"Software": None})
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
