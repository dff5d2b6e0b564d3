"""The commands' workloads on one BLAS thread against the BLAS library's default (one thread a
core), side by side: why georotor.host.console.BLAS_THREADS is 1.

Each workload runs in this process under threadpoolctl's limit (the commands' own mechanism),
best of ``--repeats``: a Campbell diagram of the 224-DOF compressor with the midpoint rule's
frequencies (``georotor campbell``), an unbalance response of the 136-DOF
rotor_example_with_damping (``georotor unbalance``), and a resonance sweep's runs of the
Jeffcott rotor (``python -m georotor.paper --sweep``, 4x4 matrices). The load average is
printed beside: on a machine that other processes share the threads' cost grows with it.

    python benchmarks/blas_threads.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))


def workloads() -> dict[str, Callable[[], object]]:
    import numpy as np

    from georotor.analysis import campbell, unbalance_response
    from georotor.paper.resonance import peak_abs_q1
    from georotor.rotor import fedata

    comp = fedata.load("compressor_example")
    damped = fedata.load("rotor_example_with_damping")
    return {
        "campbell, compressor_example, 4 speeds, midpoint":
            lambda: campbell(comp, np.linspace(420.0, 1150.0, 4), modes=6, method="midpoint",
                             h=1e-3),
        "unbalance, rotor_example_with_damping, 60 speeds":
            lambda: unbalance_response(damped, 12, 1e-3, np.linspace(10.0, 1200.0, 60), 18),
        "resonance sweep, Jeffcott, 10 runs (midpoint, h 0.25 s, T 2000 s)":
            lambda: [peak_abs_q1("midpoint", 0.25, 2000.0, w) for w in
                     np.linspace(0.98, 1.02, 10)],
    }


def best(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv: list[str] | None = None) -> int:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--repeats", type=int, default=3, help="runs of each; the best is shown")
    args = ap.parse_args(argv)
    from threadpoolctl import threadpool_info, threadpool_limits

    default = max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")
    print(f"{os.cpu_count()} cores; BLAS default {default} threads; load average "
          f"{os.getloadavg()[0]:.2f}; best of {args.repeats}")
    print(f"{'workload':66s} {'1 thread':>9s} {f'{default} threads':>10s} {'ratio':>6s}")
    for name, fn in workloads().items():
        fn()  # warm-up (imports, caches)
        with threadpool_limits(limits=1, user_api="blas"):
            one = best(fn, args.repeats)
        many = best(fn, args.repeats)
        print(f"{name:66s} {one:8.3f}s {many:9.3f}s {many / one:5.2f}x")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
