"""Work-precision of the torque shaft's methods: midpoint, torque-4 and torque-6 on a
torque-driven start of a stored model through its first critical speeds, error against wall
time side by side in one run.

    python benchmarks/torque_precision.py [--quick] [--rtol RTOL]

The run: rotor_example_with_damping (136 dofs, models/MotorStart.ssp's rotor) in torque mode
(FERotorModel shaft = "torque", in-process; J its Ip), 1e-3 kg.m of unbalance, from rest under
a constant torque of 12 N.m (the DC motor's starting torque order in MotorStart) to about 238
rad/s in 0.3 s, through its critical speeds 181.8 and 187.6 rad/s; communication steps of 1
ms. Reference: scipy's Radau at RTOL (default 1e-9; 1e-8 and 1e-10 differ by 7e-10 of the
probe's peak) on the monolithic equations (models/fe/torque_reference.py, written apart from
the stepper; DOP853 is out of reach: the model's real eigenvalues reach -1e10 1/s), its own
time printed. Error: max |probe x - reference| / max |reference| and the same for the speed,
at the communication points. Wall: the whole run, pencils (one per stage length) included.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "models" / "fe"))

import torque_reference as TR  # noqa: E402

from georotor.host.console import first_sentence  # noqa: E402
from georotor.rotor.fe import FERotorModel  # noqa: E402
from georotor.rotor.fedata import load  # noqa: E402

MODEL = "rotor_example_with_damping"
NPZ = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / f"{MODEL}.npz"
T, ME, TEND, H = 12.0, 1e-3, 0.3, 1e-3
# (method, substeps h): midpoint's h down to MotorStart's 1.25e-5 s; the higher orders at
# coarser h, where their five (25) stages a substep cost as much
RUNS = [("midpoint", h) for h in (1e-4, 5e-5, 2.5e-5, 1.25e-5)] + \
       [("torque-4", h) for h in (4e-4, 2e-4, 1e-4)] + [("torque-6", h) for h in (1e-3, 5e-4)]
QUICK = [("midpoint", 5e-5), ("torque-4", 2e-4), ("torque-6", 1e-3)]


def reference(rtol: float) -> tuple[dict, float]:
    d = np.load(NPZ, allow_pickle=False)
    t = np.linspace(0.0, TEND, int(round(TEND / H)) + 1)
    t0 = time.perf_counter()
    r = TR.solve(NPZ, t, float(d["Ip"]), ME, int(d["unbalance_node"]), torque=T, rtol=rtol,
                 atol=1e-14)
    wall = time.perf_counter() - t0
    return {"probe": r["q"][:, 4 * int(d["probe_node"])], "W": r["W"]}, wall


def run(method: str, h: float, nsteps: int) -> tuple[np.ndarray, np.ndarray, float]:
    fe = load(MODEL)
    t0 = time.perf_counter()
    m = FERotorModel(fe, 0.0, method, h, shaft="torque", J=-1.0, unbalance_me=ME)
    probe, W = [0.0], [0.0]
    for _ in range(nsteps):
        m.advance(H, torque=T)
        probe.append(m.probe()[0])
        W.append(m.core.W)
    return np.array(probe), np.array(W), time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--quick", action="store_true", help="one h per method")
    ap.add_argument("--rtol", type=float, default=1e-9, help="the reference's Radau rtol")
    args = ap.parse_args()
    ref, wall = reference(args.rtol)
    print(f"{MODEL}, constant torque {T:g} N.m from rest, {TEND:g} s, H = {H:g} s; reference: "
          f"Radau rtol {args.rtol:g} ({wall:.0f} s)")
    print(f"{'method':>9} {'h [s]':>9} | {'probe error':>11} {'speed error':>11} | "
          f"{'wall [s]':>8}")
    nsteps = len(ref["W"]) - 1
    for method, h in (QUICK if args.quick else RUNS):
        p, W, wall = run(method, h, nsteps)
        ep = np.abs(p - ref["probe"]).max() / np.abs(ref["probe"]).max()
        es = np.abs(W - ref["W"]).max() / np.abs(ref["W"]).max()
        print(f"{method:>9} {h:9.3g} | {ep:11.2e} {es:11.2e} | {wall:8.2f}", flush=True)


if __name__ == "__main__":
    main()
