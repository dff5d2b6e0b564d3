"""RubRig co-simulated against ROSS 2.3.0's own run_rubbing of the same case: the peak orbit
and the time of each, side by side, over a sequence of steps (ROSS needs pip install
'georotor[ross]'; without it ours alone).

    python benchmarks/rub_vs_ross.py [--fmu-dir DIR] [--steps H ...] [--until T] [--no-reference]

The case (georotor.build.systems.RUB_RIG): ROSS's rotor_example, a rub at node 3 (shaft
element 3: distance 1e-5 m, contact stiffness 1.1e6 N/m, damping 40 N.s/m, friction 0.3),
1e-3 kg.m of unbalance at node 2, 500 rad/s, from rest. Printed, the peak of the rub node's
orbit |q| = (x^2 + y^2)^(1/2) in the early window [0, 0.2] s (the first contacts, where the
shaft still follows the unbalance) and in the late window [0.8, 1.0] s, and the wall time:

* ROSS's run_rubbing (its Newmark integrator with the rub force added to the right-hand side,
  in-process, after one short warm-up run) at dt = 1e-4, 5e-5, 2.5e-5, 1.25e-5 s over 1 s,
  with the change of each peak from the previous dt (its convergence);
* RubRig in our master (Jacobi, the rotor's midpoint at h = H) at the communication steps
  ``--steps`` (default 4e-5, 2e-5, 1e-5 s) up to ``--until`` (default 0.2 s: the early window;
  1 s also gives the late one, at five times the cost);
* the monolithic reference (models/RubRig/make_ref.py's solver: scipy Radau at rtol 1e-10 with
  the contact's switches as events) over the same span, and each early peak's error against it.

The model has no damping but the rub's: its free vibration, excited at every contact, never
decays, so errors of the integration accumulate over the run; the late peaks' changes from one
step to the next show whether a run has converged there.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))

from georotor.build.systems import RUB, RUB_NODE, RUB_RIG  # noqa: E402

ROSS_STEPS = (1e-4, 5e-5, 2.5e-5, 1.25e-5)
STEPS = (4e-5, 2e-5, 1e-5)
EARLY, LATE = (0.0, 0.2), (0.8, 1.0)
ROSS_SPAN = 1.0
REF_OUTPUT = 1e-5  # the reference's output step: at every communication point of H = 1e-5
ROTOR = RUB_RIG["components"]["rotor"][1]


def peak(t: np.ndarray, x: np.ndarray, y: np.ndarray, window: tuple[float, float]) -> float:
    """The largest |q| at the samples in the window (nan if the run does not reach its end)."""
    if t[-1] < window[1] - 1e-9:
        return float("nan")
    m = (t >= window[0] - 1e-12) & (t <= window[1] + 1e-12)
    return float(np.hypot(x[m], y[m]).max())


def ross(dt: float, T: float = ROSS_SPAN) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """ROSS's run_rubbing of the case at the step dt over [0, T]: (t, x, y of the rub node,
    the wall time)."""
    import ross as rs

    from georotor.host.ross import quiet

    with quiet():
        rotor = rs.rotor_example()
        t = np.arange(0.0, T + dt / 2, dt)
        t0 = time.perf_counter()
        res = rotor.run_rubbing(
            n=RUB_NODE, distance=RUB["distance"], contact_stiffness=RUB["contact_stiffness"],
            contact_damping=RUB["contact_damping"], friction_coeff=RUB["friction_coeff"],
            node=[ROTOR["unbalance_node"]], unbalance_magnitude=[ROTOR["unbalance_me"]],
            unbalance_phase=[ROTOR["unbalance_phase"]], speed=ROTOR["Omega"], t=t)
        el = time.perf_counter() - t0
    y = np.asarray(res.yout)
    dpn = rotor.ndof // len(rotor.nodes)  # ROSS's dofs per node (6: x, y, z and rotations)
    return t, y[:, dpn * RUB_NODE], y[:, dpn * RUB_NODE + 1], el


def ours(fmu_dir: Path, H: float, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """RubRig in our master at the communication step H (the rotor's h = H) over [0, T]."""
    from georotor.host.cosim import simulate
    from georotor.host.rig import described_system

    s = described_system(RUB_RIG, fmu_dir, {"rotor": {"h": H}})
    t0 = time.perf_counter()
    res = simulate(s, T, H, 0.0, outputs=["rotor.port1_x", "rotor.port1_y"])
    el = time.perf_counter() - t0
    return np.asarray(res["time"]), res["rotor.port1_x"], res["rotor.port1_y"], el


def reference(T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The monolithic reference over [0, T] (models/RubRig/make_ref.py's solve)."""
    spec = importlib.util.spec_from_file_location("make_ref_RubRig",
                                                  ROOT / "models" / "RubRig" / "make_ref.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    t0 = time.perf_counter()
    rows, _ = mod.solve(T, REF_OUTPUT)
    return rows[:, 0], rows[:, 1], rows[:, 2], time.perf_counter() - t0


def main() -> None:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "models",
                    help="the built FMUs (python build_fmu.py)")
    ap.add_argument("--steps", type=float, nargs="+", default=list(STEPS), metavar="H",
                    help="our communication steps [s]")
    ap.add_argument("--until", type=float, default=EARLY[1], metavar="T",
                    help="our runs' and the reference's span [s] (1 for the late window)")
    ap.add_argument("--no-reference", action="store_true",
                    help="skip the monolithic reference (minutes over 0.2 s)")
    a = ap.parse_args()
    def head(what: str) -> str:
        return (f"{'':26s} {'wall [s]':>9s}  {'early peak [m]':>14s} {what:>9s}  "
                f"{'late peak [m]':>13s} {'change':>9s}")

    def row(name: str, el: float, p: tuple, first: str, late: str) -> str:
        return f"  {name:<24s} {el:9.2f}  {p[0]:14.4e} {first:>9s}  {p[1]:13.4e} {late:>9s}"

    def change(v: float, w: float | None) -> str:
        return "" if w is None or np.isnan(v) or np.isnan(w) else f"{v / w - 1:+.2e}"

    ross_early = None
    if importlib.util.find_spec("ross") is None:
        print("ROSS (ross-rotordynamics 2.3.0) is not installed: ours alone "
              "(pip install 'georotor[ross]' for ROSS)")
    else:
        ross(1e-4, 0.01)  # warm-up: ROSS's first run pays its imports and caches
        print(f"ROSS run_rubbing over {ROSS_SPAN:g} s (change: from the previous dt)")
        print(head("change"))
        last = (None, None)
        for dt in ROSS_STEPS:
            t, x, y, el = ross(dt)
            p = (peak(t, x, y, EARLY), peak(t, x, y, LATE))
            print(row(f"dt = {dt:g}", el, p, change(p[0], last[0]), change(p[1], last[1])))
            last = p
        ross_early = last[0]
    ref = None
    if not a.no_reference:
        rt, rx, ry, rel = reference(a.until)
        ref = peak(rt, rx, ry, EARLY)
        vs = "" if ross_early is None else f" (ROSS's finest dt: {change(ross_early, ref)})"
        print(f"\nmonolithic reference (Radau, rtol 1e-10) over {a.until:g} s: {rel:.1f} s, "
              f"early peak {ref:.4e} m{vs}")
    print(f"\nRubRig co-simulated over {a.until:g} s (" + ("error: against the reference's "
          "early peak; " if ref is not None else "") + "change: from the previous H)")
    print(head("error" if ref is not None else "change"))
    last = (None, None)
    for H in sorted(a.steps, reverse=True):
        t, x, y, el = ours(a.fmu_dir, H, a.until)
        p = (peak(t, x, y, EARLY), peak(t, x, y, LATE))
        first = change(p[0], ref if ref is not None else last[0])
        print(row(f"H = {H:g}", el, p, first, change(p[1], last[1])))
        last = p


if __name__ == "__main__":
    main()
