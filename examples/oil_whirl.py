"""Oil whirl of a Jeffcott rotor on two plain journal bearings: FluidFilmBearing.fmu at both
ports of an FE rotor (georotor.analysis.oil_whirl), co-simulated by georotor.host.cosim at 2 %
below and above the onset speed of the linearized bearings, beside the eigenvalue analysis.

Plotted (oil_whirl.png): the growth rate of the least stable mode against the speed
(eigenvalues with the bearings' K, C at the static equilibrium) with the co-simulation's
measured rates, and that mode's whirl frequency ratio (the classic 1/2 at the onset); the
journal's distance from its equilibrium against time in both runs (decay and growth at the
eigenvalue's rate); the journal's orbit above the onset (forward whirl). Printed: the onset
speeds and the ratio.

    python examples/oil_whirl.py --fmu-dir models [--out docs]

``--fmu-dir``: where FluidFilmBearing.fmu and the rotor's FERotor_oil_whirl.fmu are (python
build_fmu.py builds both: the rotor is the OilWhirl system's variant).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))

from georotor.analysis import oil_whirl as ow  # noqa: E402
from georotor.host.console import add_run_options, first_sentence, set_blas_threads  # noqa: E402
from georotor.host.cosim import simulate  # noqa: E402
from georotor.host.progress import Progress  # noqa: E402

H, T = 5e-4, 1.0  # communication (and midpoint) step, run [s]: as tests/test_oil_whirl.py
LOW, HIGH = 600.0, 1200.0  # the onset lies between [rad/s]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    add_run_options(ap)
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "models",
                    help="where FluidFilmBearing.fmu and FERotor_oil_whirl.fmu are")
    ap.add_argument("--out", type=Path, default=Path("."), help="where oil_whirl.png goes")
    args = ap.parse_args(argv)
    set_blas_threads(args.blas_threads)
    w_lin = ow.onset_speed(LOW, HIGH)
    print(f"linear onset {w_lin:.6g} rad/s, whirl frequency ratio there "
          f"{ow.whirl_ratio(w_lin):.4f}")
    runs = {}
    for f in (0.98, 1.02):
        omega = f * w_lin
        system, q_e = ow.rig_system(args.fmu_dir, omega, H)
        bar = Progress(T, f"{f:.2f} x onset", not args.no_progress, unit="s")
        res = simulate(system, stop_time=T, step=H, outputs=["rotor.port1_x", "rotor.port1_y"],
                       progress=bar)
        bar.close()
        dx, dy = res["rotor.port1_x"] - q_e[0], res["rotor.port1_y"] - q_e[1]
        sigma = ow.envelope_growth(res["time"], np.hypot(dx, dy),
                                   2 * math.pi / (ow.whirl_ratio(omega) * omega))
        runs[f] = (omega, res["time"], dx, dy, sigma)
        print(f"{f:.2f} x onset: growth rate {sigma:+.4f} 1/s co-simulated, "
              f"{ow.growth(omega):+.4f} 1/s eigenvalue")
    (w1, *_, s1), (w2, *_, s2) = runs[0.98], runs[1.02]
    w_td = w1 - s1 * (w2 - w1) / (s2 - s1)
    print(f"time-domain onset {w_td:.6g} rad/s ({w_td / w_lin - 1:+.2e} of the linear one)")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(14, 4.2))
    speeds = np.linspace(LOW, HIGH, 61)
    ax[0].plot(speeds, [ow.growth(w) for w in speeds], "k-", label="eigenvalues (linearized)")
    ax[0].plot([r[0] for r in runs.values()], [r[4] for r in runs.values()], "ro",
               label="co-simulation (FMUs)")
    ax[0].axhline(0, color="0.6", lw=0.8)
    ax[0].axvline(w_lin, color="0.6", ls=":", lw=0.8)
    ax[0].set_xlabel("shaft speed [rad/s]")
    ax[0].set_ylabel("growth rate of the least stable mode [1/s]")
    ax[0].legend(loc="lower right")
    tw = ax[0].twinx()
    tw.plot(speeds, [ow.whirl_ratio(w) for w in speeds], "b--")
    tw.set_ylabel("whirl frequency ratio", color="b")
    tw.set_ylim(0, 1)
    ax[0].set_title(f"onset {w_lin:.1f} rad/s (linear), {w_td:.1f} (co-simulation)")
    for f, (_, t, dx, dy, sigma) in runs.items():
        ax[1].semilogy(t, np.hypot(dx, dy) * 1e9, lw=0.6,
                       label=f"{f:.2f} x onset, {sigma:+.2f} 1/s")
    ax[1].set_xlabel("time [s]")
    ax[1].set_ylabel("journal from its equilibrium [nm]")
    ax[1].legend()
    omega, t, dx, dy, _ = runs[1.02]
    late = t >= T - 0.1
    ax[2].plot(dx[late] * 1e9, dy[late] * 1e9, lw=0.6)
    ax[2].set_aspect("equal")
    ax[2].set_xlabel("x [nm]")
    ax[2].set_ylabel("y [nm]")
    ax[2].set_title("journal orbit, 1.02 x onset, last 0.1 s")
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    out = args.out / "oil_whirl.png"
    fig.savefig(out, dpi=90, metadata={"Software": None})
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
