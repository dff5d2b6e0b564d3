"""The working memory of an FE model by method, against the estimate the memory budget uses.

For a synthetic banded rotor-bearing model of NDOF dofs (a beam-like tridiagonal M and K,
proportional damping, a gyroscopic coupling; written as an .npz like a user's), tracemalloc
measures the peak of numpy's and Python's allocations over what exitInitializationMode and a
first step do: load, build (the core's rotor, omega_max, the stepper) and the first step's
map. Printed per method: the peak less the file's arrays in ndof x ndof float64 matrices, and
georotor.rotor.fedata.work_matrices (the estimate: it must be above).

    python benchmarks/fe_memory.py [--ndof 160 400]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import tracemalloc

import numpy as np

from georotor.rotor.fe import FERotorModel
from georotor.rotor.fedata import load, memory_need, work_matrices

# (method, communication step, h): midpoint twice, for its dense and its sparse path; "runup":
# drive = true (the run-up scheme, georotor.rotor.runup), a step of a speed ramp
RUNUP = "runup"
CASES = [("midpoint", 1e-3, 1e-4), ("midpoint", 1e-4, 1e-4), ("gauss4", 1e-3, 1e-4),
         ("rk4", 1e-4, 1e-6), ("exp-strang", 1e-3, 1e-4), ("verlet", 1e-3, 1e-6),
         ("gyro-strang", 1e-3, 1e-6), ("yoshida4", 1e-4, 1e-6), ("modal-strang", 1e-3, 1e-4),
         ("exact", 1e-4, 1e-4), ("exact", 1e-2, 1e-4), (RUNUP, 1e-4, 1e-4)]


def synthetic_model(ndof: int, path: str, ksdt: bool = False) -> None:
    """A banded model with ndof dofs (4 per node) written to path (.npz); ``ksdt``: with a
    Ksdt (G's pattern) for run-ups that accelerate."""
    off = np.full(ndof - 1, 1.0)
    M = np.eye(ndof) * 2.0 + np.diag(0.5 * off, 1) + np.diag(0.5 * off, -1)
    K = 1e6 * (np.eye(ndof) * 2.0 - np.diag(0.9 * off, 1) - np.diag(0.9 * off, -1))
    G = np.zeros((ndof, ndof))
    i = np.arange(0, ndof - 1, 2)
    G[i, i + 1], G[i + 1, i] = 1.0, -1.0
    extra = {"Ksdt": 0.5 * G} if ksdt else {}
    np.savez_compressed(path, M=M, K=K, C=1e-4 * K, G=G, dofs_per_node=4,
                        node_positions=np.arange(ndof // 4, dtype=float), **extra)


def measure(path: str, method: str, H: float, h: float) -> tuple[float, str]:
    """(peak bytes over load, build and one step, path taken)."""
    drive = method == RUNUP
    tracemalloc.start()
    try:
        fe = load(path, method="midpoint" if drive else method, drive=drive)
        model = FERotorModel(fe, 100.0, "midpoint" if drive else method, h, modes=20,
                             probe_node=0, unbalance_node=1, force_node=1, drive=drive,
                             W0=100.0)
        model.omega_max()
        model.advance(H, phi_dot=100.0, phi_ddot=0.0 if fe.Ksdt is None else 500.0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    paths = getattr(model.core, "paths", {})
    return float(peak), getattr(model.core, "solver", paths.get(H, "composed"))


def main() -> None:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--ndof", type=int, nargs="+", default=[160, 400])
    ap.add_argument("--methods", nargs="+", default=None, help="only these methods")
    args = ap.parse_args()
    for ndof in args.ndof:
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "model.npz")
            synthetic_model(ndof, path)
            arrays = 4 * 8.0 * ndof * ndof  # M, K, C, G as read
            print(f"ndof = {ndof}")
            print(f"  {'method':14s} {'path':9s} {'measured':>9s} {'estimate':>9s}  "
                  "(ndof^2 doubles besides the arrays)   need [MB]  wall [s]")
            for method, H, h in CASES:
                if args.methods and method not in args.methods:
                    continue
                t0 = time.perf_counter()
                peak, way = measure(path, method, H, h)
                wall = time.perf_counter() - t0
                drive = method == RUNUP
                need = memory_need(path, method=method, drive=drive)[0]
                work = (peak - arrays) / (8.0 * ndof**2)
                est = work_matrices(method, ndof, drive)
                print(f"  {method:14s} {way:9s} {work:9.1f} {est:9.1f}"
                      f"  {'':35s} {need / 1e6:8.1f}  {wall:7.2f}")


if __name__ == "__main__":
    main()
