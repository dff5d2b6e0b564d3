"""The cost of one co-simulation step of JeffcottRotor.fmu through fmpy, against a minimal slave.

What a master pays per communication step is ``doStep`` plus ``getReal`` of the outputs it
reads. This measures that through fmpy's ``FMU2Slave`` (the same ctypes path for both FMUs)
for

* **georotor**: ``JeffcottRotor.fmu`` (built fresh by ``build_fmu.py``), method ``verlet``,
  with h = H (1 internal substep) and h = H / 1000 (1000 internal substeps; the FMU applies
  the cached 1000-th power of the extended one-step matrix, so the cost does not grow);
* **minimal**: the slave a user would write with pythonfmu 0.7.0 and its stock binary, stepping
  the same Stormer-Verlet (kick-drift-kick with the unbalance force) in plain scalar Python,
  one loop iteration per substep (source embedded below, built into a temporary folder).

The four configurations are measured side by side in one run, in interleaved repetitions (the
machine is shared and noisy); each repetition times a batch of calls and the minimum over the
repetitions of the per-call mean is reported (the least disturbed estimate of the cost). The
goals of issue 3: at 1 substep at most 1.5 times the minimal slave, at 1000 substeps at most
0.2 times (about 75 ns per substep or less).

    python benchmarks/fmu_overhead.py [--reps 15] [--fmu-dir DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

H = 0.01  # communication step [s]
GOAL_1, GOAL_1000 = 1.5, 0.2

# The minimal slave: pythonfmu's documented pattern, variables as attributes, plain floats.
MINIMAL_SOURCE = '''
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class MinimalRotor(Fmi2Slave):
    """Jeffcott rotor, Stormer-Verlet in scalar Python (one loop iteration per substep)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m, self.k, self.Omega, self.epsilon, self.h = 1.0, 1.0, 1.02, 0.1, 0.01
        self.q1 = self.q2 = self.p1 = self.p2 = 0.0
        for name in ("m", "k", "Omega", "epsilon", "h"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        for name in ("q1", "q2", "p1", "p2"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def do_step(self, t, H):
        n = max(1, math.ceil(H / self.h * (1.0 - 1e-12)))
        dt = H / n
        m, k, Om = self.m, self.k, self.Omega
        a = self.epsilon * Om * Om
        q1, q2, p1, p2 = self.q1, self.q2, self.p1, self.p2
        for _ in range(n):
            c, s = math.cos(Om * t), math.sin(Om * t)
            p1 += 0.5 * dt * (-k * q1 - a * c)
            p2 += 0.5 * dt * (-k * q2 + a * s)
            q1 += dt * p1 / m
            q2 += dt * p2 / m
            t += dt
            c, s = math.cos(Om * t), math.sin(Om * t)
            p1 += 0.5 * dt * (-k * q1 - a * c)
            p2 += 0.5 * dt * (-k * q2 + a * s)
        self.q1, self.q2, self.p1, self.p2 = q1, q2, p1, p2
        return True
'''


def build_minimal(out: Path) -> Path:
    """MinimalRotor.fmu with pythonfmu's stock binary (as a user builds it)."""
    from pythonfmu.builder import FmuBuilder

    src = out / "MinimalRotor.py"
    src.write_text(MINIMAL_SOURCE, encoding="utf-8")
    return Path(FmuBuilder.build_FMU(src, dest=out, needsExecutionTool="false"))


class Runner:
    """One instance stepping with H; ``batch(n)`` times n doStep + getReal([q1]) calls."""

    def __init__(self, fmu: Path, start: dict[str, float | str], tag: str) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(str(fmu))
        self.unzip = extract(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.unzip,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=tag)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in start.items():
            if isinstance(value, str):
                self.fmu.setString([vr[name]], [value])
            else:
                self.fmu.setReal([vr[name]], [value])
        self.fmu.exitInitializationMode()
        self.out = [vr["q1"]]
        self.t = 0.0

    def batch(self, n: int) -> float:
        do_step, get_real, out = self.fmu.doStep, self.fmu.getReal, self.out
        t = self.t
        t0 = time.perf_counter()
        for _ in range(n):
            do_step(t, H)
            get_real(out)
            t += H
        wall = time.perf_counter() - t0
        self.t = t
        return wall / n

    def close(self) -> None:
        import shutil

        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.unzip, ignore_errors=True)


def measure(fmu_dir: Path, reps: int, baseline: Path | None = None) -> dict[str, float]:
    """Seconds per doStep + getReal, min over interleaved repetitions, per configuration
    (``baseline``: a JeffcottRotor.fmu built from another tree, measured alongside)."""
    minimal = build_minimal(fmu_dir)
    ours = fmu_dir / "JeffcottRotor.fmu"
    configs = {  # name: (fmu, start values, calls per batch)
        "georotor, 1 substep": (ours, {"method": "verlet", "h": H}, 2000),
        "minimal, 1 substep": (minimal, {"h": H}, 2000),
        "georotor, 1000 substeps": (ours, {"method": "verlet", "h": H / 1000}, 2000),
        "minimal, 1000 substeps": (minimal, {"h": H / 1000}, 20),
    }
    if baseline is not None:  # (each FMU carries its own runtime: both load side by side)
        configs["baseline, 1 substep"] = (baseline, {"method": "verlet", "h": H}, 2000)
        configs["baseline, 1000 substeps"] = (baseline, {"method": "verlet", "h": H / 1000},
                                              2000)
    runners = {name: Runner(f, start, f"bench{i}")
               for i, (name, (f, start, _)) in enumerate(configs.items())}
    best = {name: float("inf") for name in configs}
    try:
        for r in runners.values():  # warm-up: caches, first-call costs
            r.batch(50)
        for _ in range(reps):
            for name, r in runners.items():
                best[name] = min(best[name], r.batch(configs[name][2]))
    finally:
        for r in runners.values():
            r.close()
    return best


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=15, help="interleaved repetitions")
    ap.add_argument("--fmu-dir", type=Path, default=None,
                    help="folder with a built JeffcottRotor.fmu (default: build one fresh)")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="a JeffcottRotor.fmu built from another tree, to compare with")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="georotor_bench_") as td:
        out = Path(td)
        if args.fmu_dir is None:
            import build_fmu

            build_fmu.build_all(out)
        else:
            import shutil

            shutil.copy(args.fmu_dir / "JeffcottRotor.fmu", out)
        best = measure(out, args.reps, args.baseline)
    print(f"\ndoStep + getReal([q1]) through fmpy FMU2Slave, H = {H} s, verlet, "
          f"min over {args.reps} interleaved repetitions")
    print(f"{'configuration':26s} {'us per step':>12s}")
    for name, sec in best.items():
        print(f"{name:26s} {sec * 1e6:12.2f}")
    r1 = best["georotor, 1 substep"] / best["minimal, 1 substep"]
    r1000 = best["georotor, 1000 substeps"] / best["minimal, 1000 substeps"]
    per_sub = best["georotor, 1000 substeps"] / 1000 * 1e9
    per_sub_min = best["minimal, 1000 substeps"] / 1000 * 1e9
    print(f"\nratio at 1 substep:     {r1:6.3f}  (goal <= {GOAL_1}: "
          f"{'met' if r1 <= GOAL_1 else 'NOT met'})")
    print(f"ratio at 1000 substeps: {r1000:6.3f}  (goal <= {GOAL_1000}: "
          f"{'met' if r1000 <= GOAL_1000 else 'NOT met'})")
    print(f"per substep at 1000:    georotor {per_sub:.1f} ns, minimal {per_sub_min:.1f} ns "
          f"(goal about 75 ns or less)")
    if args.baseline is not None:
        for n in ("1 substep", "1000 substeps"):
            ratio = best[f"georotor, {n}"] / best[f"baseline, {n}"]
            print(f"against the baseline, {n}: {ratio:.3f}")


if __name__ == "__main__":
    main()
