"""Run-ups and coast-downs of FE rotors: FERotor.fmu against ROSS's run-up, side by side in one run.

The run-ups of models/fe/ross_reference.json ("runup" per model: rotor_example 0 -> 150 rad/s
and rotor_example_with_damping 0 -> 300 rad/s and back in 0.6 s from rest, through their first
critical speeds; 6000 steps of dt = 1e-4 s; 1e-3 kg m at the reference unbalance node, the
reference probe), computed by

* **ROSS** 2.3.0 ``rotor4.run_time_response(speed, F, t)`` with a speed array (its Newmark on
  M q'' + (C(W) + W G) q' + (K(W) + W' Ksdt) q = F, one step per dt) on ROSS's own 4-dof rotor
  (``convert_6dof_to_4dof``: the exported matrices), F = ``unbalance_force_over_time`` with the
  speed array; optional: without ``import ross`` the benchmark says so and prints ours alone;
* **FMU**: FERotor.fmu (drive = true, h = dt) through fmpy's FMU2Slave: per step setReal(phi,
  phi_dot, phi_ddot) + doStep + getReal(probe_x, probe_y), a communication point every step
  (what SpeedProfile.fmu -> FERotor.fmu costs a master, less SpeedProfile's own step);
* **core**: georotor.rotor.fe.FERotorModel in-process, the same step and reads;

and then, at ROSS's accuracy (issue 22), FERotor.fmu through fmpy with ``runup-4`` and with
``runup-6``, each at the largest communication step H = h of AT_ROSS_STEPS (our step, a point
every step) whose error is at most ROSS's, against ROSS's time at its dt, the two run in turn
(``--repeats`` pairs, the minimum of each: a shared machine's load drifts, and a pair sees the
same).

Accuracy: each run's probe (x, y) at every 10th step against the stored DOP853 reference (rtol
1e-10, not ROSS, not georotor), max error / max |reference|. Timings: minimum over ``--repeats``
runs; ROSS after a numba warm-up; the FMU's first step (its pencil's eigen-decomposition) is
inside its time, the core's outside. BLAS single-threaded for all (2-core shared machine).

Cost per step against model size: the core's run-up step (drive, one substep a step, a speed
ramp) on the three models and on stacked copies of the compressor (block-banded, 448 to 1792
dofs), by the pencil (two dense products) and by the banded LU, the set-up of one pencil, and
which the operation count chooses.

A drive whose acceleration is new at every step (the run-up's ramp plus a 4 rad/s wobble,
sampled at every 5 ms step: what a master's drivetrain model feeds FERotor): runup-4 and
runup-6 at 5 ms and runup-midpoint at 0.5 ms in-process against the same on the plain ramp,
each against DOP853 at rtol 1e-10 on its own profile (rotor_example; the 136-DOF model's cost
only), with the pencil entries each run made.

    python benchmarks/fe_runup.py [--repeats 5] [--fmu-dir DIR] [--quick] [--json FILE]

Run with a Python that has georotor, fmpy and ROSS for the side-by-side figures (ROSS's venv
with fmpy==0.3.32 installed and this repository's fmu_src on the path, as fe_vs_ross.py).
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # before numpy is imported

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "fmu_src"))
sys.path.insert(0, str(ROOT / "models" / "fe"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import runup_reference  # noqa: E402
from fe_vs_ross import FMU  # noqa: E402  (FERotor.fmu through fmpy's FMU2Slave)
from runup_reference import Ramp  # noqa: E402

from georotor.host.ross import quiet  # noqa: E402
from georotor.rotor import fedata  # noqa: E402
from georotor.rotor.fe import FERotorModel  # noqa: E402
from georotor.rotor.runup import RunupModel, SpeedPieces, choose_solver  # noqa: E402

REF = json.loads((ROOT / "models" / "fe" / "ross_reference.json").read_text())["models"]


def cases() -> list[tuple[str, str, dict]]:
    return [(name, label, r) for name, m in REF.items() for label, r in m.get("runup", {}).items()]


def ramp_of(r: dict) -> Ramp:
    pts = r["speed_points"]
    return Ramp(tuple(p[0] for p in pts), tuple(p[1] for p in pts))


def inputs(r: dict) -> list[tuple[float, float, float]]:
    ramp = ramp_of(r)
    return [ramp.state(k * r["dt"]) for k in range(r["n_steps"])]


def rel_error(y: np.ndarray, r: dict, H: float | None = None) -> float:
    """max |y - reference| / max |reference| at the stored samples (y: the probe every H,
    default every step of dt; H a multiple of the samples' spacing: at the common times)."""
    ref = np.column_stack([r["reference"]["x"], r["reference"]["y"]])
    d = r["decimation"]
    if H is None:
        return float(np.abs(y[::d] - ref).max() / np.abs(ref).max())
    every = round(H / (d * r["dt"]))
    return float(np.abs(y - ref[::every][:len(y)]).max() / np.abs(ref).max())


# Communication steps tried for "at ROSS's accuracy": multiples of the stored samples' spacing
# (1 ms) that divide the run-ups' corners (0.3 s), up to 0.1 s, largest first
AT_ROSS_STEPS = tuple(k / 1000 for k in range(100, 0, -1) if 300 % k == 0)
# the rows compared there (each at its own largest step)
AT_ROSS_METHODS = ("runup-4", "runup-6")


# --- ours --------------------------------------------------------------------------------------
def core_run(name: str, r: dict, method: str = "midpoint", H: float | None = None,
             ramp: Ramp | None = None, setup_inside: bool = False, h: float | None = None
             ) -> tuple[float, np.ndarray, FERotorModel]:
    """FERotorModel in-process over the run-up, communication step H (default: ROSS's dt) of
    substeps h (default H) on ``ramp`` (default: the stored one): (stepping s, the probe at
    every communication point, the model). The first step's set-up (the pencils) is outside
    the clock unless ``setup_inside``."""
    H = r["dt"] if H is None else H
    ramp = ramp_of(r) if ramp is None else ramp
    ins = [ramp.state(k * H) for k in range(round(r["n_steps"] * r["dt"] / H))]
    mod = FERotorModel(fedata.load(name), 0.0, method, H if h is None else h,
                       probe_node=r["probe_node"],
                       unbalance_node=r["unbalance_node"],
                       unbalance_me=r["unbalance_magnitude"], drive=True, W0=ins[0][1])
    if not setup_inside:
        mod.advance(H, None, *ins[0])  # the pencil's decomposition, outside the clock
        mod.reset()
    y = np.empty((len(ins) + 1, 2))
    y[0] = mod.probe()
    adv, probe, F = mod.advance_valid, mod.probe, [0.0, 0.0]
    t0 = time.perf_counter()
    for k, (phi, W, a) in enumerate(ins, start=1):
        adv(H, F, phi, W, a)
        y[k] = probe()
    return time.perf_counter() - t0, y, mod


def fmu_run(fmu: FMU, name: str, r: dict, method: str = "midpoint", H: float | None = None
            ) -> tuple[float, np.ndarray]:
    """FERotor.fmu over the run-up with communication step H = h (default: ROSS's dt), a
    point every step: (stepping s, the probe at every communication point)."""
    H = r["dt"] if H is None else H
    ramp = ramp_of(r)
    ins = [ramp.state(k * H) for k in range(round(r["n_steps"] * r["dt"] / H))]
    s = fmu.instance(model=name, method=method, drive=True, h=H,
                     probe_node=r["probe_node"], unbalance_node=r["unbalance_node"],
                     unbalance_me=r["unbalance_magnitude"], phi_dot=ins[0][1])
    vin = [fmu.vr["phi"], fmu.vr["phi_dot"], fmu.vr["phi_ddot"]]
    vout = [fmu.vr["probe_x"], fmu.vr["probe_y"]]
    y = np.empty((len(ins) + 1, 2))
    y[0] = s.getReal(vout)
    do, get, setr = s.doStep, s.getReal, s.setReal
    t0 = time.perf_counter()
    for k, inp in enumerate(ins):
        setr(vin, inp)
        do(k * H, H)
        y[k + 1] = get(vout)
    wall = time.perf_counter() - t0
    s.terminate()
    s.freeInstance()
    return wall, y


# --- ROSS ------------------------------------------------------------------------------------
def ross_runner(name: str, r: dict):
    """ROSS's run-up of the case, set up and warmed up: a function giving (wall time of one
    run, the probe at every step)."""
    with quiet():
        import ross
        from ross.utils import convert_6dof_to_4dof

        rotor = convert_6dof_to_4dof(getattr(ross, name)())
    ramp = ramp_of(r)
    t = np.arange(r["n_steps"] + 1) * r["dt"]
    speed = np.array([ramp.state(tk)[1] for tk in t])
    with quiet():
        F = rotor.unbalance_force_over_time([r["unbalance_node"]], [r["unbalance_magnitude"]],
                                            [r["unbalance_phase"]], speed, t).T
        rotor.run_time_response(speed[:5], F[:5], t[:5])  # numba warm-up (not timed)
    p = 4 * r["probe_node"]

    def run() -> tuple[float, np.ndarray]:
        with quiet():
            t0 = time.perf_counter()
            res = rotor.run_time_response(speed, F, t)
            wall = time.perf_counter() - t0
        return wall, np.asarray(res.yout)[:, p:p + 2]
    return run


def ross_run(name: str, r: dict, repeats: int) -> tuple[float, np.ndarray]:
    """(min wall time over ``repeats`` runs, the probe) of ROSS's run-up of the case."""
    run = ross_runner(name, r)
    runs = [run() for _ in range(repeats)]
    return min(w for w, _ in runs), runs[-1][1]


def at_ross_accuracy(fmu: FMU, rows: list[dict], repeats: int, method: str = "runup-4"
                     ) -> list[dict]:
    """Issue 22's comparison: ``method`` through fmpy at the largest communication step (our
    step, a point every step) whose error is at most ROSS's at dt (measured, else stored),
    against ROSS's time at dt."""
    out = []
    for (name, label, r), row in zip(cases(), rows):
        target = row.get("ross_err", row["ross_stored_err"])
        for H in AT_ROSS_STEPS:
            y = fmu_run(fmu, name, r, method, H)[1]
            err = rel_error(y, r, H)
            if err > target:
                continue
            # ours and ROSS's in turn (a shared machine's load drifts: both runs of a pair see
            # the same), the minimum of each over the pairs
            ross = ross_runner(name, r) if "ross_s" in row else None
            ours, theirs = [], []
            for _ in range(repeats):
                ours.append(fmu_run(fmu, name, r, method, H)[0])
                if ross is not None:
                    theirs.append(ross()[0])
            res = {"model": name, "case": label, "H": H, "err": err, "ross_err": target,
                   "fmu_s": min(ours)}
            if theirs:
                res["ross_s"] = min(theirs)
                res["speedup"] = res["ross_s"] / res["fmu_s"]
            out.append(res)
            ratio = (f", {res['speedup']:.1f}x faster than ROSS's {res['ross_s']:.3f} s (in "
                     f"turn)" if "speedup" in res else " (ROSS not here: its stored error)")
            res["method"], res["points"] = method, len(y) - 1
            print(f"  {name:27s} {label:9s} {method} H = h = {1e3 * H:g} ms "
                  f"({res['points']} points): error {err:.3e} <= ROSS's {target:.3e}, "
                  f"{res['fmu_s']:.4f} s{ratio}", flush=True)
            break
        else:
            print(f"  {name:27s} {label:9s} {method}: no step in {AT_ROSS_STEPS} reaches "
                  f"ROSS's {target:.3e}")
    return out


# --- the parts -------------------------------------------------------------------------------
def side_by_side(fmu: FMU | None, ross_ok: bool, repeats: int) -> list[dict]:
    rows = []
    for name, label, r in cases():
        row: dict = {"model": name, "case": label, "ndof": fedata.load(name).ndof,
                     "steps": r["n_steps"]}
        row["ross_stored_err"] = r["ross_rel_error"]
        if ross_ok:
            row["ross_s"], y = ross_run(name, r, repeats)
            row["ross_err"] = rel_error(y, r)
        runs = [core_run(name, r) for _ in range(repeats)]
        row["core_s"], row["core_err"] = min(w for w, _, _ in runs), rel_error(runs[0][1], r)
        if fmu is not None:
            runs = [fmu_run(fmu, name, r) for _ in range(repeats)]
            row["fmu_s"], row["fmu_err"] = min(w for w, _ in runs), rel_error(runs[0][1], r)
        rows.append(row)
        print(f"{name:27s} {label:9s} {row['ndof']:4d} dof | " + " | ".join(
            [_cell(row, "ross", "ROSS"), _cell(row, "fmu", "FMU"), _cell(row, "core", "core")]))
    return rows


def _cell(row: dict, key: str, what: str) -> str:
    if f"{key}_s" not in row:
        return f"{what} -"
    return (f"{what} {row[key + '_s']:7.3f} s {1e6 * row[key + '_s'] / row['steps']:6.1f} "
            f"us/step err {row[key + '_err']:.3e}")


def stacked(m: fedata.FEModel, copies: int) -> fedata.FEModel:
    """fe_vs_ross.py's stacked copies, with their Ksdt stacked too."""
    import dataclasses

    from fe_vs_ross import stacked as stack
    from scipy.sparse import block_diag

    return dataclasses.replace(stack(m, copies),
                               Ksdt=block_diag([m.Ksdt] * copies).toarray())


def scaling(quick: bool, repeats: int) -> list[dict]:
    """The core's run-up step against model size, pencil and banded."""
    base = fedata.load("compressor_example")
    sizes = [(n, fedata.load(n)) for n in fedata.BUNDLED]
    for k in (2, 4) if quick else (2, 4, 8):
        sizes.append((f"compressor x{k} (stacked)", stacked(base, k)))
    rows = []
    ramp = Ramp((0.0, 0.01), (900.0, 1000.0))  # inside the compressor's grid, one interval
    for label, m in sizes:
        row: dict = {"model": label, "ndof": m.ndof}
        pc = SpeedPieces(m)
        sysm = FERotorModel(m, 950.0, probe_node=0, unbalance_node=1).system
        for solver in ("pencil", "banded"):
            if solver == "pencil" and m.ndof > 1000:
                continue  # its eigen-decomposition: O(n^3) and 2 n^2 doubles a plan
            Ks = m.Ksdt
            mod = RunupModel(sysm, pc, Ks, 1e-4, (0, 1), (4, 5), 1e-3, 0.0, W0=900.0,
                             solver=solver)
            t0 = time.perf_counter()
            mod.advance(1e-4, None, *ramp.state(0.0))  # the plan
            row[f"{solver}_setup_s"] = time.perf_counter() - t0
            best = np.inf
            for _ in range(repeats):
                t0 = time.perf_counter()
                for k in range(1, 101):
                    mod.advance_valid(1e-4, [0.0, 0.0], *ramp.state(k * 1e-4))
                best = min(best, (time.perf_counter() - t0) / 100)
            row[f"{solver}_us"] = 1e6 * best
        row["chosen"] = choose_solver(m.ndof, mod.kl)
        rows.append(row)
        pen = f"{row['pencil_us']:7.1f} us (set-up {row['pencil_setup_s']:.3f} s)" \
            if "pencil_us" in row else "      - (not built)       "
        print(f"  {label:28s} {m.ndof:5d} dof: pencil {pen}, banded {row['banded_us']:7.1f} us;"
              f" the operation count chooses {row['chosen']}")
    return rows


# --- a drive whose acceleration is new at every step ------------------------------------------
WOBBLE_H = 0.005  # [s]: runup-4's step at ROSS's accuracy on rotor_example (above)


def wobbly(r: dict, H: float = WOBBLE_H) -> Ramp:
    """The stored run-up's ramp plus 4 rad/s at a period of 70 ms, sampled every H and linear
    in between: its acceleration changes at every step of H (a drive from a master's
    drivetrain model), over the same speeds."""
    pts = r["speed_points"]
    t = np.arange(round(pts[-1][0] / H) + 1) * H
    W = np.interp(t, [p[0] for p in pts], [p[1] for p in pts]) + 4.0 * np.sin(
        2 * np.pi * t / 0.07)
    return Ramp(tuple(t), tuple(W))


def varying_acceleration(repeats: int) -> list[dict]:
    """rotor_example's run-up on :func:`wobbly`'s profile against its plain ramp, the core
    in-process (a point every step), each against DOP853 at rtol 1e-10 on its own profile:
    runup-4 and runup-6 at WOBBLE_H (iterating on the acceleration's change from the pencils
    they keep), runup-midpoint at a tenth of it; and the 136-DOF model's cost a step there."""
    rows = []
    for name, label, r in cases():
        if label != "runup":
            continue
        path = fedata.bundled_path(name)
        fe = fedata.load(name)
        dofs = [fe.dof(r["probe_node"], 0), fe.dof(r["probe_node"], 1)]
        t = np.arange(round(r["speed_points"][-1][0] / WOBBLE_H) + 1) * WOBBLE_H
        for what, ramp in (("ramp", ramp_of(r)), ("wobble", wobbly(r))):
            ref = None
            if fe.ndof <= 40:  # (the 136-DOF model's DOP853 takes minutes: its cost only)
                ref = runup_reference.reference(path, ramp, t, unbalance=r["unbalance_node"],
                                                me=r["unbalance_magnitude"],
                                                rtol=1e-10)["q"][:, dofs]
            for method, h in (("runup-4", WOBBLE_H), ("runup-6", WOBBLE_H),
                              ("midpoint", WOBBLE_H / 10)):
                runs = [core_run(name, r, method, WOBBLE_H, ramp, setup_inside=True, h=h)
                        for _ in range(repeats)]
                best, y, mod = min(w for w, _, _ in runs), runs[-1][1], runs[-1][2]
                row = {"model": name, "profile": what, "method": method, "h": h,
                       "wall_s": best, "us_per_step": 1e6 * best / (len(y) - 1)}
                if ref is not None:
                    row["err"] = float(np.abs(y - ref).max() / np.abs(ref).max())
                pencils = getattr(mod.core, "_factors", None)
                if pencils is not None:
                    row["pencils"] = len(pencils)
                rows.append(row)
                err = f"error {row['err']:.2e}, " if "err" in row else ""
                made = (f"; {row['pencils']} pencil entries made" if "pencils" in row else "")
                print(f"  {name:27s} {what:6s} {method:8s} h = {1e3 * h:g} ms: {err}"
                      f"{1e3 * best:7.2f} ms ({row['us_per_step']:.0f} us a step){made}",
                      flush=True)
    return rows


def ross_version() -> str | None:
    with quiet():
        try:
            import ross
        except ImportError:  # ROSS is optional
            return None
    return ross.__version__


def ferotor_fmu(fmu_dir: Path | None) -> FMU | None:
    """FERotor.fmu through fmpy (built now into a temporary folder without --fmu-dir)."""
    import importlib.util

    if importlib.util.find_spec("fmpy") is None:
        print("fmpy not importable: the core only")
        return None
    if fmu_dir is None:
        import build_fmu

        fmu_dir = Path(tempfile.mkdtemp(prefix="fe_runup_"))
        with quiet():
            build_fmu.build_all(fmu_dir)
    return FMU(fmu_dir / "FERotor.fmu")


def main(argv: list[str] | None = None) -> int:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--repeats", type=int, default=5, help="runs of each (the minimum counts)")
    ap.add_argument("--fmu-dir", type=Path, default=None,
                    help="where FERotor.fmu is (default: built now into a temporary folder)")
    ap.add_argument("--quick", action="store_true", help="no 1792-dof model in the cost part")
    ap.add_argument("--json", type=Path, default=None, help="the figures also as JSON")
    args = ap.parse_args(argv)
    if not cases():
        print("models/fe/ross_reference.json has no run-up references: run "
              "models/fe/export_ross.py --runup-only (with ROSS)", file=sys.stderr)
        return 2
    ross = ross_version()
    print(f"ROSS {ross} found: measured side by side" if ross else
          "ROSS is not importable here: ours only (ROSS's stored errors are printed); for the "
          "comparison run this with a Python that has ross-rotordynamics 2.3.0")
    ross_ok = ross is not None
    fmu = ferotor_fmu(args.fmu_dir)
    print(f"\nload average {os.getloadavg()[0]:.2f}; BLAS threads "
          f"{os.environ['OPENBLAS_NUM_THREADS']}; min of {args.repeats} runs; a communication "
          "point every step; error = max |probe - DOP853| / max |DOP853| (every 10th step)")
    rows = side_by_side(fmu, ross_ok, args.repeats)
    print("\nROSS's error against the reference (stored): " + ", ".join(
        f"{r['model']} {r['case']} {r['ross_stored_err']:.3e}" for r in rows))
    if ross_ok:
        print("\nspeed-up over ROSS (ROSS time / ours), and accuracy (ours / ROSS's error):")
        for r in rows:
            parts = [f"{k} {r['ross_s'] / r[k + '_s']:6.1f}x (error ratio "
                     f"{r[k + '_err'] / r['ross_err']:.3f})" for k in ("fmu", "core")
                     if k + "_s" in r]
            print(f"  {r['model']:27s} {r['case']:9s} " + ", ".join(parts))
    at_ross = []
    if fmu is not None:
        print(f"\nat ROSS's accuracy through fmpy (issue 22): {', '.join(AT_ROSS_METHODS)} "
              "each at its largest communication step H = h (a point every step) with an "
              "error at most ROSS's:")
        for method in AT_ROSS_METHODS:
            at_ross += at_ross_accuracy(fmu, rows, args.repeats, method)
        for name, label, _ in cases():
            got = [r for r in at_ross if (r["model"], r["case"]) == (name, label)]
            if got and all("speedup" in r for r in got):
                b = max(got, key=lambda r: r["speedup"])
                print(f"  best: {name} {label} {b['method']} at {1e3 * b['H']:g} ms, "
                      f"{b['speedup']:.1f}x faster than ROSS")
    print(f"\ncost of a run-up step against model size (load average "
          f"{os.getloadavg()[0]:.2f}):")
    scale = scaling(args.quick, args.repeats)
    print(f"\na drive whose acceleration is new at every step of {1e3 * WOBBLE_H:g} ms (the "
          "run-up's ramp plus a 4 rad/s wobble sampled every step) against the plain ramp; the "
          "core in-process, a point every step, error against DOP853 (rtol 1e-10) on each "
          "profile, minimum of the runs:")
    vary = varying_acceleration(args.repeats)
    if args.json:
        args.json.write_text(json.dumps({"runs": rows, "at_ross_accuracy": at_ross,
                                         "scaling": scale, "varying_acceleration": vary},
                                        indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
