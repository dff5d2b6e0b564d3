"""The main demo: the paper's rotor rig co-simulated, drive coupling against force coupling.

UnbalanceForcing.fmu drives JeffcottRotor.fmu (the paper's Table 1: m = k = 1, c = 0,
Omega = 1.02 rad/s, epsilon = 0.1 kg.m, from rest, T = 2000 s), through georotor's master
(georotor.host.cosim, fixed communication step H = 0.2 s, exp-strang with h = 1e-3 s in the
rotor):

* drive coupling (the RotorRig.ssp wiring): the forcing's shaft angle and speed go to the
  rotor, which keeps the unbalance in the paper's finite sub-algebra over every step: the run
  equals the monolithic one up to the integrator's error, whatever H;
* force coupling: the forcing's unbalance force goes to the rotor's force inputs, held over
  each step (first-order coupling error) or extrapolated from the last two points (second);
* for reference, the rotor alone with its internal unbalance (no co-simulation at all).

Writes demo/rig.png (q1 against the exact solution) and prints max |q1 - exact| per run.
``python build_fmu.py --demo`` builds the FMUs and runs this with ``--fmu-dir``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))

# The paper's Table 1 and the rig's numerics (georotor.build.systems.ROTOR_RIG uses the same).
PAPER = {"m": 1.0, "k": 1.0, "c": 0.0, "Omega": 1.02, "epsilon": 0.1}
H = 0.2  # communication step [s]: 31 steps per revolution at 1.02 rad/s
H_INT = 1e-3  # the rotor's internal step [s] (exp-strang; its own error ~1e-8 m here)
# around the 6th beat's peak: the beat period is 2 pi / (Omega - 1) = 314 s, peaks at
# 157 s + k 314 s, so 1727 s
ZOOM = (1724.0, 1732.0)  # 1.3 periods: long enough to follow, short enough to see the lag


def runs(fmu_dir: Path) -> dict[str, tuple[str, dict, dict, dict]]:
    """name -> (label, forcing start values, rotor start values, connections)."""
    rotor = {"m": PAPER["m"], "k": PAPER["k"], "c": PAPER["c"], "h": H_INT,
             "method": "exp-strang"}
    forcing = {"epsilon": PAPER["epsilon"], "Omega": PAPER["Omega"]}
    drive = {"forcing.phi": "rotor.phi", "forcing.phi_dot": "rotor.phi_dot",
             "forcing.phi_ddot": "rotor.phi_ddot"}
    force = {"forcing.F1": "rotor.F1", "forcing.F2": "rotor.F2"}
    return {
        "drive": ("drive coupling (phi, phi_dot, phi_ddot)", forcing,
                  {**rotor, "epsilon": PAPER["epsilon"], "drive": True}, drive),
        "hold": ("force coupling, held", forcing,
                 {**rotor, "epsilon": 0.0, "input_mode": "hold"}, force),
        "extrapolate": ("force coupling, extrapolated", forcing,
                        {**rotor, "epsilon": 0.0, "input_mode": "extrapolate"}, force),
        "internal": ("rotor alone, internal unbalance", {},
                     {**rotor, "epsilon": PAPER["epsilon"], "Omega": PAPER["Omega"]}, {}),
    }


def main(argv: list[str] | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from georotor.core.exact import exact_solution
    from georotor.core.forcing import unbalance
    from georotor.core.systems import jeffcott
    from georotor.host.console import add_run_options, first_sentence, set_blas_threads
    from georotor.host.cosim import System, simulate
    from georotor.host.progress import Progress

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "models",
                    help="where the built FMUs are (python build_fmu.py)")
    ap.add_argument("--out", type=Path, default=ROOT / "demo")
    ap.add_argument("--t-end", type=float, default=2000.0)
    add_run_options(ap)
    args = ap.parse_args(argv)
    set_blas_threads(args.blas_threads)
    args.out.mkdir(parents=True, exist_ok=True)

    results, walls = {}, {}
    for name, (label, forcing, rotor, connections) in runs(args.fmu_dir).items():
        s = System()
        if forcing:
            s.add("forcing", args.fmu_dir / "UnbalanceForcing.fmu", forcing)
        s.add("rotor", args.fmu_dir / "JeffcottRotor.fmu", rotor)
        s.connect_all(connections)
        print(f"co-simulating: {label} (H = {H} s, h = {H_INT} s, T = {args.t_end:g} s)",
              flush=True)
        t0 = time.perf_counter()
        bar = Progress(args.t_end, label=f"  {name}", enabled=not args.no_progress, unit="s")
        results[name] = simulate(s, args.t_end, H, outputs=["rotor.q1"], progress=bar)
        bar.close()
        walls[name] = time.perf_counter() - t0

    t = results["drive"]["time"]
    exact = exact_solution(jeffcott(PAPER["m"], PAPER["k"], PAPER["c"]),
                           unbalance(4, (2, 3), PAPER["epsilon"], PAPER["Omega"]),
                           np.zeros(4), t)[:, 0]
    errors = {n: np.abs(r["rotor.q1"] - exact) for n, r in results.items()}

    print(f"\nmax |q1 - exact| over [0, {args.t_end:g}] s at H = {H} s "
          f"(max |q1 exact| = {np.abs(exact).max():.3f} m):")
    for name, (label, *_) in runs(args.fmu_dir).items():
        print(f"  {label:40s} {errors[name].max():10.2e} m   ({walls[name]:.1f} s wall)")

    fig, axes = plt.subplots(3, 1, figsize=(11, 9.5), height_ratios=(1.2, 1.0, 1.0))
    colors = {"drive": "tab:blue", "hold": "tab:red", "extrapolate": "tab:orange",
              "internal": "tab:green"}
    labels = {n: v[0] for n, v in runs(args.fmu_dir).items()}
    ax = axes[0]
    ax.plot(t, exact, color="0.6", lw=2.5, label="exact solution")
    ax.plot(t, results["drive"]["rotor.q1"], color=colors["drive"], lw=0.4,
            label=labels["drive"])
    ax.axvspan(*ZOOM, color="gold", alpha=0.4, zorder=3)
    ax.set_xlim(0, args.t_end)
    ax.set_ylabel("q1 [m]")
    ax.set_title("whole run: the resonant beat (zoomed window shaded)")
    ax.legend(loc="lower left", fontsize=8, ncol=2)

    ax = axes[1]
    w = (t >= ZOOM[0]) & (t <= ZOOM[1])
    ax.plot(t[w], exact[w], color="0.6", lw=4, label="exact solution")
    for name in ("drive", "hold", "extrapolate"):
        ax.plot(t[w], results[name]["rotor.q1"][w], color=colors[name],
                lw=1.2 if name != "drive" else 1.5,
                ls="-" if name == "drive" else "--", label=labels[name])
    ax.set_xlim(*ZOOM)
    ax.set_ylabel("q1 [m]")
    ax.set_title(f"zoom t = {ZOOM[0]:g} .. {ZOOM[1]:g} s: drive coupling lies on the exact "
                 "solution, force coupling lags")
    ax.legend(loc="lower right", fontsize=8, ncol=2)

    ax = axes[2]
    for name, lw, ls in (("hold", 0.6, "-"), ("extrapolate", 0.6, "-"), ("drive", 1.4, "-"),
                         ("internal", 0.6, ":")):
        ax.semilogy(t[1:], np.maximum(errors[name][1:], 1e-16), color=colors[name], lw=lw,
                    ls=ls, label=f"{labels[name]}: max {errors[name].max():.1e} m")
    ax.set_xlim(0, args.t_end)
    ax.set_ylim(1e-12, 1e5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|q1 - exact| [m]")
    ax.set_title("error against the exact solution (drive coupling and the rotor alone "
                 "coincide: only the integrator's error is left)")
    ax.legend(loc="upper center", fontsize=8, ncol=2)
    fig.suptitle(f"UnbalanceForcing.fmu -> JeffcottRotor.fmu (Modin's rig: Omega = "
                 f"{PAPER['Omega']} rad/s, epsilon = {PAPER['epsilon']} kg m), H = {H} s, "
                 f"exp-strang h = {H_INT} s", fontsize=11)
    fig.tight_layout()
    png = args.out / "rig.png"
    fig.savefig(png, dpi=110)
    print(f"\nwrote {png}")


if __name__ == "__main__":
    main()
