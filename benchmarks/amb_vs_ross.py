"""AMBRig's rotor against ROSS 2.3.0's run_unbalance_response of rotor_amb_example, and the size
of what a digital controller changes (needs ROSS: pip install 'georotor[ross]').

    python benchmarks/amb_vs_ross.py [--me 1e-6]

Prints, at 10 speeds from 10 to 1000 rad/s (through the first bending pair, near 664 rad/s)
and 664 rad/s, the unbalance response amplitude (x) at the AMB nodes 12, 43 and the largest
disk 29:

* ROSS's run_unbalance_response (its time, in-process);
* the harmonic solution of the bundled rotor_amb_example.npz (K_shaft, C_shaft, G, M: what
  FERotor_rotor_amb_example carries) with each AMB as the actuator's centre linearization and
  the continuous PID, ks + ki k_amp k_sense C(jw) (georotor.components.amb's ki, ks): the
  linear model ROSS solves, from the model file and the components' formulas;
* the same with the digital controller's first harmonic: C(jw) replaced by the Tustin
  recurrence's response C(e^(jwH)) times the zero-order hold (1 - e^(-jwH)) / (jwH) and the
  samples of delay d of the master's chain, e^(-jw d H) (Jacobi masters: d = 2, AMBRig's
  make_ref.py; Gauss-Seidel rotor, controllers, actuators: d = 0). The sidebands of the
  sampling (at w +- 2 pi k / H) are left out: the rotor filters them. This is the size of the
  discrete controller's deviation from ROSS's continuous one;
* the nonlinear share of the actuator at ROSS's linear orbit, 3 (s/g0)^2 + (i/i0)^2 (the
  Taylor expansion of dF/ds about the centre): where it reaches a few percent the nonlinear
  actuator departs from the linear model (at 1e-4 kg.m ROSS's orbit exceeds the gap g0).

With ``--cosim W --fmu-dir DIR`` (the built FMUs, ``python build_fmu.py``) also the AMBRig
co-simulation itself at the speed W in our master (Jacobi, H = 1e-4 s, 1.5 s from rest) and its
steady amplitude: a least-squares fit over the last 0.7 s of a constant, a drift, the
synchronous harmonic and the free bending vibration (its frequency and decay fitted too), the
harmonic's amplitude against ROSS's and against the first-harmonic prediction. The fit's own
scatter (the slower rigid modes are not in it) is a few 1e-4 of the amplitude.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))

from georotor.build.systems import AMB_ACTUATOR, AMB_PID  # noqa: E402
from georotor.components.amb import MagneticActuatorModel  # noqa: E402
from georotor.host.ross import quiet  # noqa: E402

NPZ = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / "rotor_amb_example.npz"
SPEEDS = np.sort(np.concatenate([np.linspace(10.0, 1000.0, 10), [664.0]]))
PROBES = (12, 43, 29)


def pid(w: np.ndarray) -> np.ndarray:
    p = AMB_PID
    s = 1j * w
    return p["kp_pid"] + p["ki_pid"] / s + p["kd_pid"] * s / (1 + s / p["n_f"])


def pid_sampled(w: np.ndarray, H: float, delay: int) -> np.ndarray:
    """Tustin's C(z) at z = e^(jwH), the hold and the chain's delay."""
    p = AMB_PID
    z = np.exp(1j * w * H)
    s = 2.0 / H * (z - 1) / (z + 1)
    C = p["kp_pid"] + p["ki_pid"] / s + p["kd_pid"] * s / (1 + s / p["n_f"])
    hold = (1 - np.exp(-1j * w * H)) / (1j * w * H)
    return C * hold * np.exp(-1j * w * delay * H)


def harmonic(me: float, controller) -> np.ndarray:
    """|x| at PROBES for each speed: (K - w^2 M + jw(C + wG) + AMBs) X = F."""
    d = np.load(NPZ, allow_pickle=False)
    M, K, C, G = (np.asarray(d[k], float) for k in ("M", "K_shaft", "C_shaft", "G"))
    nodes = [int(v) for v in d["bearing_nodes"]]
    unb = int(d["unbalance_node"])
    act = MagneticActuatorModel(**AMB_ACTUATOR)
    gain = act.ki * AMB_PID["k_amp"] * AMB_PID["k_sense"]
    out = []
    for w, Cw in zip(SPEEDS, controller(SPEEDS)):
        Z = K - w**2 * M + 1j * w * (C + w * G)
        Z = Z.astype(complex)
        for n in nodes:  # isotropic: the axes' rotation drops out
            for j in (0, 1):
                Z[4 * n + j, 4 * n + j] += act.ks + gain * Cw
        F = np.zeros(M.shape[0], complex)
        F[4 * unb], F[4 * unb + 1] = me * w**2, -1j * me * w**2
        X = np.linalg.solve(Z, F)
        out.append([abs(X[4 * p]) for p in PROBES] + [X[4 * p] for p in nodes])
    return np.array(out)


def ross(me: float) -> tuple[np.ndarray, float]:
    with quiet():
        import ross as rs

        r = rs.rotor_amb_example()
        t = time.perf_counter()
        res = r.run_unbalance_response(node=29, unbalance_magnitude=me, unbalance_phase=0.0,
                                       frequency=SPEEDS)
        el = time.perf_counter() - t
    fr = np.asarray(res.forced_resp)
    return np.array([[abs(fr[6 * p, k]) for p in PROBES] for k in range(len(SPEEDS))]), el


def cosim(fmu_dir: Path, W: float, me: float, T: float = 1.5, fit_from: float = 0.8
          ) -> tuple[list[float], float]:
    """AMBRig at W from rest over T s in georotor.host.cosim; the synchronous amplitudes at
    PROBES fitted over [fit_from, T] (module docstring) and the run's time."""
    from scipy.optimize import minimize

    from georotor.build.systems import AMB_RIG
    from georotor.host.cosim import System, simulate

    s = System()
    for name, (model, params) in AMB_RIG["components"].items():
        p = dict(params, Omega=W, unbalance_me=me) if name == "rotor" else params
        s.add(name, fmu_dir / f"{model}.fmu", p)
    s.connect_all(AMB_RIG["connections"])
    names = ["rotor.port1_x", "rotor.port2_x", "rotor.probe_x"]  # nodes 12, 43, 29
    t0 = time.perf_counter()
    res = simulate(s, T, AMB_RIG["step"], 0.0, outputs=names)
    el = time.perf_counter() - t0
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

        start = min(((w2, sg) for w2 in np.arange(640.0, 690.0, 0.5) for sg in (0.0, 2.0, 4.0)),
                    key=cost)
        p = minimize(cost, start, method="Nelder-Mead", options={"xatol": 1e-4}).x
        c = np.linalg.lstsq(design(*p), x, rcond=None)[0]
        amps.append(float(np.hypot(c[2], c[3])))
    return amps, el


def main() -> None:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--me", type=float, default=1e-6, help="unbalance [kg.m]")
    ap.add_argument("--cosim", type=float, nargs="*", default=[], metavar="W",
                    help="also co-simulate AMBRig at these speeds (of SPEEDS)")
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "models")
    a = ap.parse_args()
    lin = harmonic(a.me, pid)
    try:
        R, el = ross(a.me)
    except ImportError:  # ROSS is optional: ours alone, the deviations against our linear model
        print("ROSS (ross-rotordynamics 2.3.0) is not installed: ours alone, the digital "
              "controller against our continuous PID (pip install 'georotor[ross]' for ROSS)")
        R, who = np.abs(lin[:, :3]), "ours (continuous PID)"
        print("\n|x| [um] at nodes 12, 43, 29, ours (continuous PID)")
        for w, r in zip(SPEEDS, R):
            print(f"{w:7.1f}  {r[0]*1e6:9.4f} {r[1]*1e6:9.4f} {r[2]*1e6:9.4f}")
    else:
        who = "ROSS"
        print(f"ROSS run_unbalance_response, {len(SPEEDS)} speeds: {el:.2f} s in-process")
        print("\n|x| [um] at nodes 12, 43, 29; ours (continuous PID) / ROSS - 1")
        for w, r, m in zip(SPEEDS, R, lin):
            dev = [f"{(abs(x) / y - 1):+.2e}" for x, y in zip(m[:3], r)]
            print(f"{w:7.1f}  ROSS {r[0]*1e6:9.4f} {r[1]*1e6:9.4f} {r[2]*1e6:9.4f}   "
                  + " ".join(dev))
    act = MagneticActuatorModel(**AMB_ACTUATOR)
    for H, d in ((1e-4, 2), (1e-4, 0), (1e-5, 2), (1e-6, 2)):
        m = harmonic(a.me, lambda w, H=H, d=d: pid_sampled(w, H, d))
        print(f"\ndigital controller H = {H:g} s, delay {d} samples: |x| / {who} - 1 at 12, 43, "
              "29")
        for w, r, row in zip(SPEEDS, R, m):
            print(f"{w:7.1f}  " + " ".join(f"{(abs(x) / y - 1):+.2e}" for x, y in
                                             zip(row[:3], r)))
    for W in a.cosim:
        k = int(np.argmin(np.abs(SPEEDS - W)))
        pred = harmonic(a.me, lambda w: pid_sampled(w, 1e-4, 2))[k, :3]
        amps, el = cosim(a.fmu_dir, float(SPEEDS[k]), a.me)
        print(f"\nAMBRig co-simulated at {SPEEDS[k]:g} rad/s (1.5 s, {el:.1f} s): |x| / {who} - 1 "
              "at 12, 43, 29, and the first-harmonic prediction (H = 1e-4 s, Jacobi)")
        print("  co-simulation " + " ".join(f"{v / r - 1:+.2e}" for v, r in zip(amps, R[k])))
        print("  prediction    " + " ".join(f"{abs(v) / r - 1:+.2e}" for v, r in zip(pred,
                                                                                      R[k])))
    print("\nnonlinear share 3 (s/g0)^2 + (i/i0)^2 of the actuator at the linear model's orbit "
          "(bearings)")
    for me in (a.me, 1e-5, 1e-4):
        m = harmonic(me, pid)
        gain = AMB_PID["k_amp"] * AMB_PID["k_sense"] * np.abs(pid(SPEEDS))
        s = np.abs(m[:, 3:]).max(axis=1)
        share = 3 * (s / act.g0) ** 2 + (gain * s / act.i0) ** 2
        print(f"me = {me:g}: max orbit/g0 {s.max() / act.g0:.3g}, share " +
              " ".join(f"{v:.1e}" for v in share))


if __name__ == "__main__":
    main()
