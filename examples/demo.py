"""The main demo: the paper's unbalanced Jeffcott rotor, co-simulated through fmpy.

Runs JeffcottRotor.fmu with a geometric method (exp-strang, verlet) and a non-geometric one
(heun) at the same communication step, compares q1 with the exact solution and writes
demo/jeffcott.png plus a printed summary. ``python build_fmu.py --demo`` builds the FMUs first.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))


def main(argv: list[str] | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from fmpy import simulate_fmu

    from georotor.exact import exact_solution
    from georotor.forcing import unbalance
    from georotor.systems import PAPER, jeffcott

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "models")
    ap.add_argument("--out", type=Path, default=ROOT / "demo")
    ap.add_argument("--t-end", type=float, default=2000.0)
    args = ap.parse_args(argv)
    fmu = args.fmu_dir / "JeffcottRotor.fmu"
    args.out.mkdir(parents=True, exist_ok=True)
    H = 0.2  # communication step; each method does one substep per H (h = H)
    runs = {}
    for method in ("exp-strang", "verlet", "heun"):
        t0 = time.perf_counter()
        print(f"co-simulating JeffcottRotor.fmu with {method} (H = h = {H} s, "
              f"T = {args.t_end:g} s) ...", flush=True)
        res = simulate_fmu(str(fmu), stop_time=args.t_end, output_interval=H,
                           start_values={"method": method, "h": H}, output=["q1", "energy"])
        runs[method] = (res, time.perf_counter() - t0)
    t = runs["exp-strang"][0]["time"]
    r = jeffcott(PAPER["m"], PAPER["k"], PAPER["c"])
    exact = exact_solution(r, unbalance(4, (2, 3), PAPER["epsilon"], PAPER["Omega"]),
                           np.zeros(4), t)[:, 0]
    fig, axes = plt.subplots(len(runs) + 1, 1, figsize=(10, 8), sharex=True)
    axes[0].plot(t, exact, "k", lw=0.6)
    axes[0].set_ylabel("exact")
    print(f"\n{'method':12s} {'max|q1|':>9s} {'max|q1 - exact|':>16s} {'wall s':>7s}")
    print(f"{'exact':12s} {np.abs(exact).max():9.4f}")
    for ax, (method, (res, wall)) in zip(axes[1:], runs.items()):
        ax.plot(t, res["q1"], lw=0.6)
        ax.set_ylabel(method)
        err = np.abs(res["q1"] - exact).max()
        print(f"{method:12s} {np.abs(res['q1']).max():9.4f} {err:16.3e} {wall:7.2f}")
    for ax in axes:
        ax.set_ylim(-8, 8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"JeffcottRotor.fmu, q1(t) [m]: Omega = {PAPER['Omega']} rad/s, H = h = {H} s")
    fig.tight_layout()
    png = args.out / "jeffcott.png"
    fig.savefig(png, dpi=120)
    print(f"\nwrote {png}")


if __name__ == "__main__":
    main()
