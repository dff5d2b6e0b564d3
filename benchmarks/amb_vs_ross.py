"""AMBRig's rotor against ROSS 2.3.0's run_unbalance_response of rotor_amb_example at every
speed, the nonlinear actuator at large unbalance, and the closed loop's ISO 14839-3 margin
(ROSS optional: pip install 'georotor[ross]').

    python benchmarks/amb_vs_ross.py [--me 1e-6] [--cosim all | W ...] [--fmu-dir DIR]
                                     [--large] [--sensitivity] [--ross-sensitivity] [--out DIR]

Prints, at 10 speeds from 10 to 1000 rad/s (through the first bending pair, near 664 rad/s)
and 664 rad/s, the unbalance response amplitude (x) at the AMB nodes 12, 43 and the largest
disk 29:

* ROSS's run_unbalance_response (its time, in-process);
* georotor.analysis.amb's harmonic solution of the bundled rotor_amb_example.npz (what
  FERotor_rotor_amb_example carries) with each AMB the actuator's centre linearization and
  the continuous PID, ks + ki k_amp k_sense C(jw): the linear model ROSS solves, from the
  model file and the components' formulas;
* the same with the digital controller's first harmonic (Tustin, hold, the chain's delay of
  d samples: Jacobi AMBRig d = 2, Gauss-Seidel rotor, controllers, actuators d = 0), the size
  of the discrete controller's deviation from ROSS's continuous one.

``--cosim all`` (or speeds W ...; the built FMUs in ``--fmu-dir``, ``python build_fmu.py``):
AMBRig co-simulated at each speed in our master from rest, Jacobi at H = 1e-4 s (the SSD's
masters), and where that is predicted more than 1 % from ROSS also Gauss-Seidel (rotor,
controllers, actuators: a sample acts at once, port_delay = 0) at H = 1e-4 s, and at 5e-5 s
where that is predicted within a tenth of 1 %. The
steady amplitude: a least-squares fit of a constant, a drift, the synchronous harmonic and the
free bending vibration (its frequency and decay fitted too) over the run's last part; the run
long enough for several periods and for the lightly damped bending pair to settle
(:func:`run_length`). Table: ROSS, the co-simulation, co-sim / ROSS - 1, the predicted
digital deviation, co-sim / prediction - 1.

``--large``: at 664 rad/s, Jacobi H = 1e-4 s, unbalances 1e-6 .. 1e-4 kg.m (LARGE): the fitted
amplitude per unbalance against ROSS's linear value, the rotor's offset (its mean position at
the bearings), the orbit about it over g0 and the largest current over i_max in the last part,
or when the actuator refused the displacement (at or beyond the gap); with ``--out DIR`` the
figure amb_large_unbalance.png (matplotlib).

``--sensitivity``: the closed loop's sensitivity S = 1 / (1 + L) on each control axis at
314.16 rad/s (the continuous PID and the digital controller, d = 0, 1, 2), its peak and ISO
14839-3 zone, also for ROSS's time-domain AMB model (what its run_amb_sensitivity measures);
``--ross-sensitivity`` runs that (t_max 2 s, dt 1e-4 s: minutes) beside it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))

from georotor.analysis.amb import AMBRotor, iso_zone, peak, pid, pid_sampled  # noqa: E402
from georotor.build.systems import AMB_ACTUATOR, AMB_PID, AMB_RIG  # noqa: E402
from georotor.host.ross import quiet  # noqa: E402

NPZ = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / "rotor_amb_example.npz"
SPEEDS = np.sort(np.concatenate([np.linspace(10.0, 1000.0, 10), [664.0]]))
PROBES = (12, 43, 29)
UNBALANCE_NODE = 29
RESONANCE = 664.0
LARGE = (1e-6, 2e-6, 5e-6, 1e-5, 1e-4)
SENSITIVITY_SPEED = 314.16  # ROSS's docstring example of run_amb_sensitivity
GS_ORDER = ["rotor", "ctrl1", "ctrl2", "amb1", "amb2"]
# (name, ordering, H, delay of the chain in samples: make_ref.py's DELAY for Jacobi)
JACOBI = ("Jacobi H = 1e-4", "jacobi", 1e-4, 2)
GAUSS_SEIDEL = (("Gauss-Seidel H = 1e-4", "gauss-seidel", 1e-4, 0),
                ("Gauss-Seidel H = 5e-5", "gauss-seidel", 5e-5, 0))


def rotor() -> AMBRotor:
    return AMBRotor(NPZ, AMB_ACTUATOR, AMB_PID)


def harmonic(me: float, controller, speeds=SPEEDS) -> np.ndarray:
    """|x| at PROBES, one row a speed."""
    return np.abs(rotor().unbalance_response(speeds, me, UNBALANCE_NODE, PROBES, controller))


def ross(me: float, speeds=SPEEDS) -> tuple[np.ndarray, float]:
    with quiet():
        import ross as rs

        r = rs.rotor_amb_example()
        t = time.perf_counter()
        res = r.run_unbalance_response(node=UNBALANCE_NODE, unbalance_magnitude=me,
                                       unbalance_phase=0.0, frequency=np.asarray(speeds))
        el = time.perf_counter() - t
    fr = np.asarray(res.forced_resp)
    return np.array([[abs(fr[6 * p, k]) for p in PROBES] for k in range(len(speeds))]), el


def run_length(W: float) -> tuple[float, float]:
    """(T, fit_from) [s]: 0.8 s of start-up (the rigid modes, whose decay is the derivative
    action's ki kd / m, a few 1/s), then a fit window of 3 periods or 0.7 s, the longer; near
    the bending pair (600 .. 700 rad/s) 3 s of start-up and 3 s of fit (its decay is slow and
    its frequency within a few rad/s of W: the window must resolve them)."""
    if 600.0 <= W <= 700.0:
        return 6.0, 3.0
    return 0.8 + max(0.7, 3 * 2 * np.pi / W), 0.8


def system(fmu_dir: Path, W: float, me: float, ordering: str):
    from georotor.host.cosim import System

    s = System()
    for name, (model, params) in AMB_RIG["components"].items():
        p = params
        if name == "rotor":
            p = dict(params, Omega=W, unbalance_me=me,
                     port_delay=1 if ordering == "jacobi" else 0)
        s.add(name, fmu_dir / f"{model}.fmu", p)
    s.connect_all(AMB_RIG["connections"])
    return s


OUTPUTS = ["rotor.port1_x", "rotor.port2_x", "rotor.probe_x", "rotor.port1_y", "rotor.port2_y",
           "ctrl1.ix", "ctrl1.iy", "ctrl2.ix", "ctrl2.iy"]


def simulate(fmu_dir: Path, W: float, me: float, ordering: str = "jacobi", H: float = 1e-4,
             T: float | None = None, fit_from: float | None = None, progress=None):
    """AMBRig at W from rest over T s in georotor.host.cosim (defaults :func:`run_length`):
    (the result, fit_from, the run's time)."""
    from georotor.host.cosim import simulate as cosimulate

    T0, f0 = run_length(W)
    T, fit_from = T or T0, fit_from or f0
    opts = {"ordering": ordering, "order": GS_ORDER} if ordering != "jacobi" else {}
    t0 = time.perf_counter()
    res = cosimulate(system(fmu_dir, W, me, ordering), T, H, 0.0, outputs=OUTPUTS,
                     progress=progress, **opts)
    return res, fit_from, time.perf_counter() - t0


def fit(res, W: float, fit_from: float, names=OUTPUTS[:3]) -> list[float]:
    """The synchronous amplitude of each named output over [fit_from, end] (module
    docstring): least squares, the free vibration's frequency and decay by Nelder-Mead."""
    from scipy.optimize import minimize

    m = res["time"] >= fit_from
    tt = res["time"][m]
    tc = tt - tt.mean()

    def design(w2: float, sig: float) -> np.ndarray:
        e = np.exp(-sig * tc)
        return np.column_stack([np.ones_like(tt), tc, np.cos(W * tt), np.sin(W * tt),
                                e * np.cos(w2 * tt), e * np.sin(w2 * tt)])

    amps = []
    for n in names:
        x = res[n][m]

        def cost(p: np.ndarray, x: np.ndarray = x) -> float:
            A = design(*p)
            c = np.linalg.lstsq(A, x, rcond=None)[0]
            return float(np.sum((x - A @ c) ** 2))

        start = min(((w2, sg) for w2 in np.arange(640.0, 690.0, 0.5) for sg in (0.0, 2.0, 4.0)
                     if abs(w2 - W) > 0.25), key=cost)
        p = minimize(cost, start, method="Nelder-Mead", options={"xatol": 1e-4}).x
        c = np.linalg.lstsq(design(*p), x, rcond=None)[0]
        amps.append(float(np.hypot(c[2], c[3])))
    return amps


def cosim(fmu_dir: Path, W: float, me: float, ordering: str = "jacobi", H: float = 1e-4,
          T: float | None = None, fit_from: float | None = None) -> tuple[list[float], float]:
    """The steady amplitudes at PROBES and the run's time."""
    res, f0, el = simulate(fmu_dir, W, me, ordering, H, T, fit_from)
    return fit(res, W, f0), el


def rel(a, b) -> str:
    return " ".join(f"{x / y - 1:+.2e}" for x, y in zip(a, b))


def table_cosim(fmu_dir: Path, speeds, me: float, R: np.ndarray, who: str) -> None:
    print(f"\nAMBRig co-simulated (our master) against {who}, |x| at nodes 12, 43, 29 [um]; "
          "the prediction: the digital controller's first harmonic")
    print(f"{'speed':>7} {'config':<22} {who + ' [um]':>30} {'co-sim [um]':>30}  "
          f"{'co-sim/' + who + ' - 1':>29}  {'predicted':>29}  {'co-sim/predicted - 1':>29}  "
          "T, run")
    for W in speeds:
        k = int(np.argmin(np.abs(SPEEDS - W)))
        configs = [JACOBI]
        pj = harmonic(me, pid_sampled(AMB_PID, 1e-4, 2), SPEEDS[k:k + 1])[0]
        if np.max(np.abs(pj / R[k] - 1)) > 1e-2:
            # Gauss-Seidel at H = 1e-4, and at H = 5e-5 where that is predicted near 1 %
            configs.append(GAUSS_SEIDEL[0])
            pg = harmonic(me, pid_sampled(AMB_PID, 1e-4, 0), SPEEDS[k:k + 1])[0]
            if np.max(np.abs(pg / R[k] - 1)) > 0.9e-2:
                configs.append(GAUSS_SEIDEL[1])
        for name, ordering, H, d in configs:
            pred = harmonic(me, pid_sampled(AMB_PID, H, d), SPEEDS[k:k + 1])[0]
            amps, el = cosim(fmu_dir, float(SPEEDS[k]), me, ordering, H)
            T = run_length(float(SPEEDS[k]))[0]
            print(f"{SPEEDS[k]:7.1f} {name:<22} " + " ".join(f"{v * 1e6:9.4f}" for v in R[k])
                  + "  " + " ".join(f"{v * 1e6:9.4f}" for v in amps) + "   " + rel(amps, R[k])
                  + "   " + rel(pred, R[k]) + "   " + rel(amps, pred)
                  + f"   {T:.1f} s, {el:.0f} s", flush=True)


def table_large(fmu_dir: Path, out: Path | None) -> None:
    from georotor.components.amb import MagneticActuatorModel

    act = MagneticActuatorModel(**AMB_ACTUATOR)
    W = RESONANCE
    k = int(np.argmin(np.abs(SPEEDS - W)))
    try:
        R1 = ross(1.0)[0][k]
        who = "ROSS"
    except ImportError:
        R1, who = harmonic(1.0, pid(AMB_PID))[k], "ours (continuous PID)"
    pred1 = harmonic(1.0, pid_sampled(AMB_PID, 1e-4, 2))[k]
    print(f"\nLarge unbalance at {W:g} rad/s (Jacobi H = 1e-4 s): |x| / me [m / kg.m] at 12, 43, "
          f"29 against {who}'s linear value and the linear digital prediction; the orbit's and "
          "the current's largest over the fit window")
    print(f"  {who} linear:       " + " ".join(f"{v:9.4g}" for v in R1))
    print("  digital (linear):  " + " ".join(f"{v:9.4g}" for v in pred1))
    rows, series = [], []
    for me in LARGE:
        last = [0.0]

        def seen(t: float, stop: float, last: list = last) -> None:
            last[0] = t

        try:
            res, f0, el = simulate(fmu_dir, W, me, progress=seen)
        except Exception as e:  # the actuator refuses a displacement at the gap (by name)
            msg = " ".join(str(e).split())
            print(f"  me = {me:7.1e}: refused after t = {last[0]:.4f} s: {msg[:260]}", flush=True)
            rows.append((me, None, None, None))
            if out is not None and last[0] > 0.01:  # the run again up to just before it
                series.append((me, simulate(fmu_dir, W, me, T=last[0] - 1e-3, fit_from=0.0)[0]))
            continue
        series.append((me, res))
        amps = np.array(fit(res, W, f0))
        m = res["time"] >= f0
        # the floating rotor's offset (ks + ki kp = 0: no static force at any position) and
        # the orbit about it, at the bearings
        offset, orbit = 0.0, 0.0
        for j in (1, 2):
            x, y = res[f"rotor.port{j}_x"][m], res[f"rotor.port{j}_y"][m]
            offset = max(offset, float(np.hypot(x.mean(), y.mean())))
            orbit = max(orbit, float(np.max(np.hypot(x - x.mean(), y - y.mean()))))
        cur = max(float(np.max(np.abs(res[c][m]))) for c in OUTPUTS[5:])
        rows.append((me, amps / me, orbit / act.g0, cur / AMB_PID["i_max"]))
        print(f"  me = {me:7.1e}: " + " ".join(f"{v:9.4g}" for v in amps / me)
              + f"   / {who} - 1: {rel(amps / me, R1)}   / digital - 1: {rel(amps / me, pred1)}"
              + f"   offset {offset / act.g0:.3f} g0, orbit {orbit / act.g0:.3f} g0, |i| "
              f"{cur / AMB_PID['i_max']:.3f} i_max  ({el:.0f} s)", flush=True)
    if out is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        # the bearing at node 43 (port 2), where the orbit is largest: |(x, y)| / g0 and its
        # mean over each revolution (the floating rotor's drift)
        fig, ax = plt.subplots(figsize=(7.5, 4.2))
        rev = round(2 * np.pi / W / 1e-4)
        for me, res in series:
            t = res["time"]
            r = np.hypot(res["rotor.port2_x"], res["rotor.port2_y"]) / act.g0
            line, = ax.plot(t, r, lw=0.4, alpha=0.5)
            mean = np.convolve(r, np.ones(rev) / rev, mode="valid")
            ax.plot(t[rev // 2:rev // 2 + len(mean)], mean, color=line.get_color(), lw=1.5,
                    label=f"me = {me:g} kg m" + ("" if any(q[0] == me and q[1] is not None
                                                          for q in rows) else ": refused"))
        ax.axhline(1.0, color="k", lw=0.8, ls="--", label="air gap g0")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("|(x, y)| / g0 at node 43")
        ax.set_title(f"AMBRig at {W:g} rad/s from rest: the floating rotor drifts to the poles")
        ax.legend(fontsize=8)
        fig.tight_layout()
        out.mkdir(parents=True, exist_ok=True)
        fig.savefig(out / "amb_large_unbalance.png", dpi=110)
        print(f"  wrote {out / 'amb_large_unbalance.png'}")


def table_sensitivity(run_ross: bool) -> None:
    r = rotor()
    # up to a third of the Nyquist frequency pi / H (31416 rad/s), where the first harmonic
    # describes the digital loop; ROSS's chirp reaches 150 Hz (942 rad/s)
    w = np.geomspace(1.0, 1e4, 3000)  # the delayed loop's peak near 4900 rad/s is sharp
    print(f"\nSensitivity |S| = |1 / (1 + L)| at {SENSITIVITY_SPEED} rad/s, each control axis "
          "(node 12, 43; v and w alike): the peak over 1 .. 1e4 rad/s [at rad/s], its ISO "
          "14839-3 zone, and the peak above 100 rad/s")
    ctrls = [("continuous PID", pid(AMB_PID))] + [
        (f"digital H = 1e-4, d = {d}", pid_sampled(AMB_PID, 1e-4, d)) for d in (0, 1, 2)]
    for model, label in (("iso", "the actuator's physics (ks < 0 destabilizing)"),
                         ("ross-time", "ROSS's time-domain AMB (run_amb_sensitivity)")):
        print(f" {label}:")
        for name, C in ctrls:
            S = r.sensitivity(w, SENSITIVITY_SPEED, C, model)
            cells = []
            for n in (12, 43):
                pk, at = peak(w, S[(n, "v")])
                hi, hat = peak(w, S[(n, "v")], above=100.0)
                cells.append(f"{n}: {pk:7.3f} [{at:7.1f}] {iso_zone(pk)}, >100: {hi:.3f} "
                             f"[{hat:.0f}]")
            print(f"   {name:<22} " + "   ".join(cells))
    S1 = r.sensitivity(np.array([1.0, 10.0]), SENSITIVITY_SPEED, pid(AMB_PID))[(12, "v")]
    print(f" |S| at 1 and 10 rad/s (node 12, continuous): {abs(S1[0]):.1f}, {abs(S1[1]):.2f} "
          "(1 / w: the zero static stiffness ks + ki kp = 0)")
    if run_ross:
        with quiet():
            import ross as rs

            t = time.perf_counter()
            res = rs.rotor_amb_example().run_amb_sensitivity(speed=SENSITIVITY_SPEED, t_max=2.0,
                                                             dt=1e-4, verbose=0)
            el = time.perf_counter() - t
        print(f" ROSS run_amb_sensitivity (t_max 2 s, dt 1e-4 s, {el:.0f} s): " + ", ".join(
            f"{tag} {ax} {v:.3f} ({iso_zone(v)})" for tag, axs in
            res.max_abs_sensitivities.items() for ax, v in axs.items()))


def main() -> None:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--me", type=float, default=1e-6, help="unbalance [kg.m]")
    ap.add_argument("--cosim", nargs="*", default=[], metavar="W",
                    help="co-simulate AMBRig at these speeds (of SPEEDS), or 'all'")
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "models")
    ap.add_argument("--large", action="store_true",
                    help="the unbalance sweep at 664 rad/s (co-simulated)")
    ap.add_argument("--sensitivity", action="store_true",
                    help="the sensitivity function's peak and ISO 14839-3 zone")
    ap.add_argument("--ross-sensitivity", action="store_true",
                    help="also ROSS's run_amb_sensitivity (minutes)")
    ap.add_argument("--out", type=Path, default=None, help="write the figure here")
    a = ap.parse_args()
    lin = harmonic(a.me, pid(AMB_PID))
    try:
        R, el = ross(a.me)
    except ImportError:  # ROSS is optional: ours alone, the deviations against our linear model
        print("ROSS (ross-rotordynamics 2.3.0) is not installed: ours alone, the digital "
              "controller against our continuous PID (pip install 'georotor[ross]' for ROSS)")
        R, who = lin, "ours"
    else:
        who = "ROSS"
        print(f"ROSS run_unbalance_response, {len(SPEEDS)} speeds: {el:.2f} s in-process")
        print("\n|x| [um] at nodes 12, 43, 29; ours (continuous PID) / ROSS - 1")
        for w, r, m in zip(SPEEDS, R, lin):
            print(f"{w:7.1f}  ROSS {r[0]*1e6:9.4f} {r[1]*1e6:9.4f} {r[2]*1e6:9.4f}   "
                  + rel(m, r))
    for H, d in ((1e-4, 2), (1e-4, 0), (5e-5, 0), (1e-5, 2), (1e-6, 2)):
        m = harmonic(a.me, pid_sampled(AMB_PID, H, d))
        print(f"\ndigital controller H = {H:g} s, delay {d} samples: |x| / {who} - 1 at 12, 43, "
              "29")
        for w, r, row in zip(SPEEDS, R, m):
            print(f"{w:7.1f}  " + rel(row, r))
    speeds = SPEEDS if a.cosim == ["all"] else [float(v) for v in a.cosim]
    if len(speeds):
        table_cosim(a.fmu_dir, speeds, a.me, R, who)
    if a.large:
        table_large(a.fmu_dir, a.out)
    if a.sensitivity or a.ross_sensitivity:
        table_sensitivity(a.ross_sensitivity)


if __name__ == "__main__":
    main()
