"""The cost of one communication step in-process (the slave as the C layer calls it), against
a baseline source tree: what the checks of issue 11 (outputs, time, undo) add to doStep.

Per configuration: fmi2DoStep plus fmi2GetReal of the states/outputs, for JeffcottRotor
(verlet, 1 substep: the hot path of every co-simulation) and FERotor (rotor_example, 28
dofs, midpoint, the dense composed map); and the Jeffcott core's RotorModel.advance alone.
The current tree and the baseline (``--baseline DIR``: another checkout's root, e.g.
``git worktree add /tmp/base main``) run in separate processes, alternately, ``--reps``
times; each repetition times a batch of steps and the minimum over the repetitions is
reported (the least disturbed estimate on a shared machine), with the ratio.

    python benchmarks/step_cost.py [--baseline DIR] [--reps 7]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = {"JeffcottRotor verlet, 1 substep": ("JeffcottRotor", {"method": "verlet"}, 0.01,
                                              ("q1", "q2", "p1", "p2"), 20000),
         "FERotor 28 dofs midpoint dense": ("FERotor", {"method": "midpoint"}, 1e-4,
                                            ("probe_x", "probe_y"), 4000)}


CORE = "RotorModel.advance alone (Jeffcott)"


def measure() -> dict[str, float]:
    """Seconds per doStep + getReal for each case (this process's georotor), one batch."""
    import time

    from georotor.fmi.slave import Slave  # noqa: F401  (the tree under test)

    out = {}
    for label, (model, values, H, names, n) in CASES.items():
        mod = __import__(f"georotor.fmi.slaves.{model}", fromlist=[model])
        s = getattr(mod, model)(instance_name="bench")
        vr = {v.name: v for v in s.fmi_vars}
        s._fmi_setup_experiment(0, 0.0, 0.0, 0, 0.0)
        s._fmi_enter_initialization_mode()
        for k, v in values.items():
            s._fmi_set(vr[k].type, [vr[k].vr], [v])
        s._fmi_exit_initialization_mode()
        refs = [vr[k].vr for k in names]
        t = 0.0
        for _ in range(100):  # warm: the step map is cached
            s._fmi_do_step(t, H, 1)
            t += H
        t0 = time.perf_counter()
        for _ in range(n):
            s._fmi_do_step(t, H, 1)
            s._fmi_get("Real", refs)
            t += H
        out[label] = (time.perf_counter() - t0) / n
        assert not [m for m in s.log_queue if m.status > 1], s.log_queue
    from georotor.rotor.model import jeffcott_model

    core = jeffcott_model(method="verlet")  # the core alone: RotorModel.advance
    F = (0.0, 0.0)
    core.advance(0.01, F)
    t0 = time.perf_counter()
    for _ in range(20000):
        core.advance(0.01, F)
    out[CORE] = (time.perf_counter() - t0) / 20000
    return out


def run_tree(src: Path) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(src / "fmu_src"), OPENBLAS_NUM_THREADS="1")
    res = subprocess.run([sys.executable, __file__, "--child"], capture_output=True, text=True,
                         env=env, check=True)
    return json.loads(res.stdout.splitlines()[-1])


def main() -> None:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--baseline", type=Path, help="root of the tree to compare with")
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(measure()))
        return
    trees = {"current": ROOT} | ({"baseline": args.baseline} if args.baseline else {})
    best: dict[str, dict[str, float]] = {name: {} for name in trees}
    for _ in range(args.reps):
        for name, root in trees.items():
            for label, t in run_tree(root).items():
                best[name][label] = min(best[name].get(label, t), t)
    for label in (*CASES, CORE):
        line = f"{label:38s} current {best['current'][label] * 1e6:7.2f} us"
        if args.baseline:
            b = best["baseline"][label]
            line += f"   baseline {b * 1e6:7.2f} us   ratio {best['current'][label] / b:.3f}"
        print(line)


if __name__ == "__main__":
    main()
