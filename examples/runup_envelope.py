"""Run-ups through the first critical speeds: the response envelope against speed (the
peak-hold curve of a run-up test) at two ramp rates, beside the steady unbalance response.

rotor_example_with_damping (ROSS's, 136 dofs), 1e-3 kg m at its default unbalance node, probe at
its default probe node; from rest, the speed ramped linearly 0 -> 300 rad/s at 100 and at 500
rad/s^2, stepped by FERotor.fmu's run-up scheme (georotor.rotor.fe.FERotorModel, drive = true,
h = 1e-4 s). Peak hold: the largest |(x, y)| at the probe over each revolution, against the
revolution's mean speed. Steady response: the orbit's semi-major axis of the harmonic solution
at each speed (georotor.analysis.unbalance_response). A faster run-up passes the critical
speed in less time than its resonance needs to build up: it peaks lower and at a higher
speed. Printed: each curve's peak and where it is.

    python examples/runup_envelope.py [--out docs]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))

from georotor.analysis import unbalance_response  # noqa: E402
from georotor.rotor import fedata  # noqa: E402
from georotor.rotor.fe import FERotorModel  # noqa: E402

MODEL, ME, H, W_END = "rotor_example_with_damping", 1e-3, 1e-4, 300.0
RATES = (100.0, 500.0)  # rad/s^2


def peak_hold(rate: float) -> tuple[np.ndarray, np.ndarray]:
    """(mean speed of each revolution [rad/s], largest probe radius in it [m])."""
    fe = fedata.load(MODEL)
    m = FERotorModel(fe, 0.0, "midpoint", H, unbalance_me=ME, drive=True, W0=0.0)
    n = int(round(W_END / rate / H))
    r = np.empty(n)
    phi = np.empty(n)
    F = [0.0, 0.0]
    for k in range(n):
        t = k * H
        m.advance_valid(H, F, 0.5 * rate * t * t, rate * t, rate)
        x, y = m.probe()
        r[k] = math.hypot(x, y)
        phi[k] = 0.5 * rate * ((k + 1) * H) ** 2
    rev = np.floor(phi / (2 * math.pi)).astype(int)
    speeds, peaks = [], []
    for i in range(rev.max()):
        sel = rev == i
        if sel.any():
            speeds.append(rate * H * (np.flatnonzero(sel).mean() + 1))
            peaks.append(r[sel].max())
    return np.asarray(speeds), np.asarray(peaks)


def main(argv: list[str] | None = None) -> int:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--out", type=Path, default=ROOT / "docs")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fe = fedata.load(MODEL)
    speeds = np.linspace(20.0, W_END, 561)
    steady = unbalance_response(fe, fe.defaults["unbalance_node"], ME, speeds,
                                fe.defaults["probe_node"])
    a = np.asarray(steady["major_axis_m"])
    k = int(np.nanargmax(a))
    print(f"steady unbalance response: peak {a[k]:.4g} m at {speeds[k]:.1f} rad/s")
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    ax.plot(speeds, 1e6 * a, "k-", lw=1.2, label="steady unbalance response (semi-major axis)")
    for rate, style in zip(RATES, ("C0-", "C3-")):
        w, p = peak_hold(rate)
        i = int(np.argmax(p))
        print(f"run-up at {rate:g} rad/s^2: peak {p[i]:.4g} m at {w[i]:.1f} rad/s")
        ax.plot(w, 1e6 * p, style, lw=1.0, label=f"run-up at {rate:g} rad/s$^2$ (peak hold)")
    ax.set_xlabel("shaft speed [rad/s]")
    ax.set_ylabel("probe amplitude [µm]")
    ax.set_title(f"{MODEL}: run-ups through the first critical speeds", fontsize=10)
    ax.set_xlim(speeds[0], W_END)
    ax.set_yscale("log")  # the steady peak is 4 to 8 times the run-ups'
    ax.set_ylim(1.0, 5e4)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "runup.png"
    fig.savefig(path, dpi=90)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
