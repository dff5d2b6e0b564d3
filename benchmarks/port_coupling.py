"""What the coupling linearization buys: the error against the communication step H, and the
largest stable H, of a rotor connected to its bearings at ports, with the bearings' Jacobians
passed to the ports (linear-implicit coupling) and without them (the force held over a step),
side by side; and, for the torque-driven shaft, holding its inputs against extrapolating them.

    python benchmarks/port_coupling.py [--quick]

Ports: rotor_example_with_damping (136 dofs) with its two bearings (4.4e5 .. 1.09e8 N/m) taken
out of K and C and supplied at its ports, the system of models/BearingPorts.ssp, in a master
loop over the core (FERotorModel, method exact, in-process: the FMUs add their per-call cost
only, benchmarks/fmu_overhead.py), the bearing's force of the port's current outputs (a
Gauss-Seidel master, port_delay 0), 0.2 s from rest at 400 rad/s. Error: max |probe - exact|
/ max |exact| against the exact response of the monolithic model (the bearings inside K and C,
models/fe/exact_reference.py). A run is unstable when it overflows or its probe exceeds 10
times the exact peak.

Torque shaft: models/MotorStart.ssp's DC motor and rotor, in-process (FERotorModel shaft =
"torque" and georotor.components.motor.MotorModel in a Jacobi loop), 0.6 s, against
models/MotorStart/MotorStart_ref.csv (Radau on the monolithic equations); the rotor's substep
the system's (1.25e-5 s); inputs held or extrapolated on both sides.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "models" / "fe"))

import exact_reference  # noqa: E402

from georotor.build.systems import MOTOR_START  # noqa: E402
from georotor.components.motor import MotorModel  # noqa: E402
from georotor.errors import GeorotorError  # noqa: E402
from georotor.rotor.fe import FERotorModel  # noqa: E402
from georotor.rotor.fedata import load  # noqa: E402

NPZ = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / "rotor_example_with_damping.npz"
W, ME, T_END = 400.0, 1e-3, 0.2


def ports_run(fe, H: float, linearize: bool) -> tuple[np.ndarray, float]:
    """(probe x at every communication point, wall time) of one run; NaN rows if it
    diverged."""
    ports = tuple(int(n) for n in fe.bearing_nodes)
    Kb, Cb = fe.bearing_K, fe.bearing_C
    m = FERotorModel(fe, W, "exact", 1e-4, unbalance_me=ME, ports=ports, detach=True,
                     port_K=Kb if linearize else None, port_C=Cb if linearize else None)
    zero = np.zeros_like(Kb)
    K, C = (Kb, Cb) if linearize else (zero, zero)
    coef = np.concatenate([K.reshape(-1, 4), C.reshape(-1, 4)], axis=1)
    n = round(T_END / H)
    out = np.full(n + 1, np.nan)
    out[0] = 0.0
    t0 = time.perf_counter()
    try:
        with np.errstate(all="ignore"):
            for k in range(n):
                y = np.array(m.port_values()).reshape(-1, 4)
                F = -np.einsum("pij,pj->pi", Kb, y[:, :2]) - np.einsum("pij,pj->pi", Cb,
                                                                       y[:, 2:])
                m.advance(H, port=np.concatenate([F, coef], axis=1).ravel().tolist())
                out[k + 1] = m.probe()[0]
    except GeorotorError:  # the state overflowed: refused
        pass
    return out, time.perf_counter() - t0


def ports_table(quick: bool) -> None:
    fe = load(NPZ)
    probe = fe.defaults["probe_node"]
    steps = [1e-3, 3e-4, 1e-4, 3e-5, 1e-5] if quick else [
        1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 3e-5, 2e-5, 1e-5, 5e-6]
    print(f"Ports: rotor_example_with_damping, its bearings at ports, exact, {T_END} s from "
          f"rest at {W:g} rad/s; error max |probe - exact| / max |exact|")
    print(f"{'H [s]':>8} | {'linearized: error':>18} {'time [s]':>9} | "
          f"{'force held: error':>18} {'time [s]':>9}")
    largest = {True: None, False: None}
    for H in steps:
        n = round(T_END / H)
        t = H * np.arange(n + 1)
        q, _, _ = exact_reference.response(NPZ, W, ME, fe.defaults["unbalance_node"], 0.0, t)
        exact = q[:, 4 * probe]
        peak = np.abs(exact).max()
        row = []
        for lin in (True, False):
            got, wall = ports_run(fe, H, lin)
            err = float(np.abs(got - exact).max() / peak)
            stable = np.isfinite(err) and np.abs(got).max() < 10 * peak
            if stable and largest[lin] is None:
                largest[lin] = H
            row.append(f"{err:18.3e} {wall:9.3f}" if stable else f"{'unstable':>18} {wall:9.3f}")
        print(f"{H:8.0e} | {row[0]} | {row[1]}")
    print(f"largest stable H of those tried: linearized {largest[True]:g} s, force held "
          f"{largest[False]:g} s")


def motor_run(H: float, mode: str) -> tuple[np.ndarray, np.ndarray, float]:
    mp = dict(MOTOR_START["components"]["motor"][1])
    rp = MOTOR_START["components"]["rotor"][1]
    V = mp.pop("V")
    mp["input_mode"] = mode
    motor = MotorModel(mp["R"], mp["L"], mp["k_t"], mp["J_m"], mp["i0"], mode)
    rotor = FERotorModel(load(rp["model"]), rp["Omega"], "midpoint", rp["h"],
                         unbalance_me=rp["unbalance_me"], shaft="torque", J=rp["J"],
                         input_mode=mode)
    n = round(MOTOR_START["stop"] / H)
    every = round(1e-3 / H)
    probe, speed = [0.0], [0.0]
    t0 = time.perf_counter()
    for k in range(n):
        T, J_m = motor.torque, motor.J_m
        Wk = rotor.shaft_state()[1]
        rotor.advance(H, torque=T, torque_inertia=J_m)
        motor.advance(H, V, Wk)
        if (k + 1) % every == 0:
            probe.append(rotor.probe()[0])
            speed.append(rotor.shaft_state()[1])
    return np.array(probe), np.array(speed), time.perf_counter() - t0


def motor_table(quick: bool) -> None:
    from fmpy.util import read_csv

    ref = read_csv(str(ROOT / "models" / "MotorStart" / "MotorStart_ref.csv"))
    print("\nTorque shaft: MotorStart (DC motor starting rotor_example_with_damping), "
          "in-process; error max |x - reference| / max |reference|")
    print(f"{'H [s]':>8} | {'inputs':>11} | {'probe error':>11} {'speed error':>11} "
          f"{'time [s]':>9}")
    for H in ([1e-4] if quick else [2e-4, 1e-4]):
        for mode in ("hold", "extrapolate"):
            p, s, wall = motor_run(H, mode)
            ep = np.abs(p - ref["rotor.probe_x"]).max() / np.abs(ref["rotor.probe_x"]).max()
            es = np.abs(s - ref["rotor.shaft_speed"]).max() / ref["rotor.shaft_speed"].max()
            print(f"{H:8.0e} | {mode:>11} | {ep:11.3e} {es:11.3e} {wall:9.2f}")


def main(argv: list[str] | None = None) -> None:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--quick", action="store_true", help="fewer step sizes")
    args = ap.parse_args(argv)
    ports_table(args.quick)
    motor_table(args.quick)


if __name__ == "__main__":
    main()
