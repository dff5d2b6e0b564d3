"""The frequency-domain tools on the bundled rotors: docs/analysis.md's pictures and figures.

``python examples/frequency_domain.py --out docs`` writes

* ``docs/campbell.png``: rotor_example's Campbell diagram over 0..1000 rad/s with the implicit
  midpoint rule's own frequencies at h = 2e-3 s (``georotor campbell --model rotor_example
  --speeds 0:1000:41 --method midpoint --h 2e-3``);
* ``docs/unbalance.png``: rotor_example_with_damping's unbalance response, 1e-3 kg m at node
  12, probe at node 18 (``georotor unbalance --model rotor_example_with_damping --node 12
  --me 1e-3 --probe 18 --speeds 10:1200:400``);

and prints the figures docs/analysis.md quotes: agreement with ROSS 2.3.0
(models/fe/ross_reference.json), with the closed forms of the methods' stability functions,
and (with ``--fmu-dir``, where FERotor.fmu is) with FERotor.fmu's steady state, plus the cost
of a Campbell speed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))

from georotor.analysis import campbell, unbalance_response  # noqa: E402
from georotor.analysis.campbell import ZETA_MAX  # noqa: E402
from georotor.analysis.plot import plot_campbell, plot_unbalance  # noqa: E402
from georotor.host.console import add_run_options, progress, set_blas_threads  # noqa: E402
from georotor.rotor import fedata  # noqa: E402

REF = json.loads((ROOT / "models" / "fe" / "ross_reference.json").read_text())["models"]
SHOW_PROGRESS = [True]  # --no-progress


def bar(total: int, desc: str):
    """A progress bar on a terminal (georotor.host.console.progress), none in a pipe."""
    return progress(total, desc, SHOW_PROGRESS[0])


MIDPOINT = {"midpoint": lambda z: (1 + z / 2) / (1 - z / 2),
            "gauss4": lambda z: (1 + z / 2 + z * z / 12) / (1 - z / 2 + z * z / 12)}


def lam_of(table) -> np.ndarray:
    wd, ld = table["exact_rad_s"], table["log_dec"]
    return -ld * wd / (2 * math.pi) + 1j * wd


def ross_figures() -> None:
    print("against ROSS 2.3.0 (stored references):")
    for name in bar_over(fedata.BUNDLED, "ROSS's eigenvalues and responses"):
        fe = fedata.load(name)
        ref = REF[name]["campbell"]
        worst = 0.0
        for speed, pool in zip(ref["speeds"], ref["pool"]):
            ev = np.array(pool["evalues_real"]) + 1j * np.array(pool["evalues_imag"])
            ev = ev[(ev.imag > 0) & (np.abs(ev) > 0.1) & (-ev.real < ZETA_MAX * np.abs(ev))]
            want = ev[np.argsort(np.abs(ev))][:6]
            got = lam_of(campbell(fe, [speed], modes=6))
            got = got[np.argsort(np.abs(got))]
            worst = max(worst, float(np.max(np.abs(got - want) / np.abs(want))))
        u = REF[name]["unbalance_bode"]
        t = unbalance_response(fe, u["unbalance_node"], u["unbalance_magnitude"], u["speeds"],
                               u["probe_node"], u["unbalance_phase"])
        X = t["amplitude_x_m"] * np.exp(1j * t["phase_x_rad"])
        Xr = np.array(u["x_magnitude"]) * np.exp(1j * np.array(u["x_phase"]))
        err = np.abs(X / Xr - 1)
        major = np.abs(t["major_axis_m"] / np.array(u["major_axis"]) - 1)
        grid = np.array([not fe.has_speed_grid or bool(np.isclose(W, fe.speed_grid,
                                                                  rtol=1e-12, atol=0).any())
                         for W in u["speeds"]])
        line = (f"  {name:28s} eigenvalues {worst:.1e}; unbalance x {err[grid].max():.1e}, "
                f"major axis {major[grid].max():.1e}")
        if not grid.all():
            line += (f"; between the coefficient grid's speeds {err[~grid].max():.1e} "
                     f"(major axis {major[~grid].max():.1e})")
        print(line)


def closed_form_figures() -> None:
    print("numerical frequencies against R(h lambda) (max |w_h - closed| h):")
    for name in bar_over(fedata.BUNDLED, "the closed forms"):
        fe = fedata.load(name)
        speeds = [fe.speed_grid[0], fe.speed] if fe.has_speed_grid else [0.0, fe.speed]
        for method, R in MIDPOINT.items():
            worst = 0.0
            for h in (2e-4, 2e-3):
                t = campbell(fe, speeds, modes=6, method=method, h=h)
                closed = np.abs(np.angle(R(h * lam_of(t)))) / h
                worst = max(worst, float(np.abs(t["numerical_rad_s"] - closed).max() * h))
            print(f"  {name:28s} {method:9s} {worst:.1e}")
    fe = fedata.load("rotor_example")
    t = campbell(fe, [0.0], modes=6, method="verlet", h=1e-3)
    w = t["exact_rad_s"]
    rel = np.abs(t["numerical_rad_s"] / ((2 / 1e-3) * np.arcsin(w * 1e-3 / 2)) - 1).max()
    print(f"  rotor_example at rest, verlet against (2/h) asin(w h/2), h = 1e-3: {rel:.1e}")


def fmu_figures(fmu_dir: Path) -> None:
    from fmpy import simulate_fmu

    print("against FERotor.fmu's steady state (midpoint, h = 2.5e-5, harmonic fitted over 10 "
          "periods after the transient):")
    cases = (("rotor_example_with_damping", 100.0), ("rotor_example_with_damping", 181.0),
             ("rotor_example_with_damping", 700.0), ("compressor_example", 1047.1975511965977))
    for name, W in bar_over(cases, "FERotor.fmu's steady states"):
        fe = fedata.load(name)
        u = REF[name]["unbalance_response"]
        node, probe = u["unbalance_node"], u["probe_node"]
        row = unbalance_response(fe, node, 1e-3, [W], probe).rows[0]
        f = fe.at(W)[0]
        Q = f.harmonic_response(W, fe.unbalance_phasor(node, 1e-3, 0.0, W))
        lam, V = np.linalg.eig(f.rotor(W).A)
        c = np.linalg.solve(V, -np.concatenate([Q.real, (1j * W * (f.M @ Q)).real]))
        a = np.abs(V[[fe.dof(probe, 0), fe.dof(probe, 1)]] * c).sum(axis=0)
        settle = 1e-3
        while (a * np.exp(lam.real * settle)).sum() > 1e-6 * np.abs(Q[fe.dof(probe)]):
            settle *= 1.1
        H = 2 * math.pi / W / 40
        stop = (math.ceil(settle / H) + 400) * H
        res = simulate_fmu(str(fmu_dir / "FERotor.fmu"), stop_time=stop, output_interval=H,
                           output=["probe_x", "probe_y"],
                           start_values={"model": name, "Omega": W, "method": "midpoint",
                                         "h": 2.5e-5,
                                         "probe_node": probe, "unbalance_node": node,
                                         "force_node": probe, "unbalance_me": 1e-3})
        tt = res["time"][-400:]
        A = np.column_stack([np.cos(W * tt), -np.sin(W * tt), np.ones_like(tt)])
        cx = np.linalg.lstsq(A, np.column_stack([res["probe_x"][-400:], res["probe_y"][-400:]]),
                             rcond=None)[0]
        X = cx[0, 0] + 1j * cx[1, 0]
        want = row["amplitude_x_m"] * np.exp(1j * row["phase_x_rad"])
        print(f"  {name:28s} {W:8.2f} rad/s: |X - X_table| / |X_table| = "
              f"{abs(X - want) / abs(want):.1e} (settled after {settle:.3g} s)")


def cost() -> None:
    fe = fedata.load("compressor_example")
    for method in (None, "midpoint"):
        t0 = time.perf_counter()
        campbell(fe, np.linspace(420.0, 1150.0, 5), modes=6, method=method,
                 h=None if method is None else 1e-3)
        print(f"  compressor_example (224 DOF), {method or 'exact only'}: "
              f"{(time.perf_counter() - t0) / 5:.2f} s a speed")


def bar_over(items, desc: str):
    """``items`` with a bar over them; the bar is closed before the caller prints its line
    (tqdm.write would keep it, but a line printed after the loop is enough here)."""
    b = bar(len(items), desc)
    try:
        for item in items:
            yield item
            b.update()
    finally:
        b.close()


def main(argv: list[str] | None = None) -> int:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--out", type=Path, default=ROOT / "docs", help="where the pictures go")
    ap.add_argument("--fmu-dir", type=Path, default=None, help="with FERotor.fmu: also the "
                    "comparison with its steady state")
    add_run_options(ap)
    args = ap.parse_args(argv)
    set_blas_threads(args.blas_threads)
    SHOW_PROGRESS[0] = not args.no_progress
    args.out.mkdir(parents=True, exist_ok=True)
    pictures = bar(41 + 400, "the pictures' speeds")
    t = campbell("rotor_example", np.linspace(0.0, 1000.0, 41), modes=6, method="midpoint",
                 h=2e-3, on_rows=lambda rows: pictures.update())
    plot_campbell(t, args.out / "campbell.png")
    u = unbalance_response("rotor_example_with_damping", 12, 1e-3,
                           np.linspace(10.0, 1200.0, 400), 18,
                           on_rows=lambda rows: pictures.update())
    pictures.close()
    plot_unbalance(u, args.out / "unbalance.png")
    print(f"wrote {args.out / 'campbell.png'} and {args.out / 'unbalance.png'}")
    ross_figures()
    closed_form_figures()
    if args.fmu_dir is not None:
        fmu_figures(args.fmu_dir)
    print("cost of a Campbell speed:")
    cost()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
