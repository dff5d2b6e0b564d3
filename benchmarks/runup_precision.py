"""Work-precision of the run-up methods (issue 22): error against wall time, side by side.

The run-ups of models/fe/ross_reference.json (rotor_example 0 -> 150 rad/s in 0.6 s from rest
through its first critical speeds; with --damped also rotor_example_with_damping 0 -> 300
rad/s, 136 dofs), the probe (x, y) every 1 ms against the stored DOP853 reference (rtol 1e-10
from the .npz, neither ROSS nor georotor), max error / max |reference|, computed by

* **runup-midpoint** (today's kick o midpoint o kick, order 2), **runup-4** (commutator-free
  Magnus CF4 with Pade (2,2) factors, order 4) and **runup-6** (runup-4 composed as Suzuki's
  five substeps, order 6): georotor.rotor.runup_methods in-process, the
  drive inputs of each communication step as SpeedProfile.fmu hands them over (outputs every
  1 ms: for h <= 1 ms communication steps H = 1 ms of 1 ms / h substeps, else H = h, one
  substep a communication step, and the reference sampled at the multiples of h);
* **scipy DOP853 / Radau** in-process on the same equation (models/fe/runup_reference.py,
  Radau with the exact Jacobian) at several rtol (DOP853 on rotor_example only: the damped
  model's overdamped modes hold it to steps of 1e-7 s);
* **ROSS** 2.3.0's Newmark at dt = 1e-4: its error and time as stored in ross_reference.json
  (measured when the file was made, on this machine kind, 2 cores); with --ross and ROSS
  installed also live at dt = 2e-4 .. 2.5e-5 (benchmarks/fe_runup.py's run, its probe every
  1 ms), else printed as stored.

Timings: minimum over --repeats runs, the pencils' set-up (once per substep length) outside;
BLAS single-threaded (2-core shared machine). The ratios printed: runup-4 against ROSS at
ROSS's accuracy and against DOP853 and Radau at 1e-6 (the fastest run of each at or below that
error); then the front: at each error 1e-2 .. 1e-10, the fastest run at or below it of ours
(the best of the runup rows), of DOP853, of Radau and of ROSS, side by side. Beyond h = 1 ms
our outputs are every h, not every 1 ms (one substep a communication step): the error is then
over fewer samples, and a master wanting outputs every 1 ms pays the h = 1 ms run; the front
is printed twice, with every h and with h <= 1 ms only (outputs every 1 ms, as the others').

The stored reference is DOP853 at rtol 1e-10 (runup_reference.reference, through M^-1). On
rotor_example it is good far below the front's 1e-10 (DOP853 at rtol 1e-13 is 1.7e-13 of the
peak off it); --tight measures there against DOP853 at rtol 1e-12 (TIGHT, half a minute). On
rotor_example_with_damping it is good to 1.5e-10 only: cond(M) = 9.3e6, and M^-1's rounding
(|M^-1 M - I| = 6.5e-11) perturbs the equation by about that; the decades below are then not
measured (STORED_GOOD_TO). --tight measures there against the 4-stage Radau IIA collocation
(order 7) at a fixed h = 25 us in the mass-matrix form, without M^-1
(runup_reference.collocation_reference; half an hour, so keep its cache): at 50 us it is
2.1e-11 of the peak off that, and the same method through M^-1 at 50 us is 2.7e-11 off the
stored DOP853, so the two solvers agree on the same equation. Nothing else finished there:
DOP853 at rtol 1e-12 not in 50 CPU minutes (the overdamped modes hold it to steps of 1e-7 s),
scipy's Radau at rtol 1e-10 not in 36 and at rtol 1e-9 not in 10 (rtol 1e-8: 1.0e-9 in 25 s
to 47 s), VODE's BDF not at rtol 1e-8 in 10; a sixth-order Magnus method with exact
exponentials fails (its commutators grow with the stiff modes: 1e-1 off at h = 0.2 ms).

--tight keeps what it computed in --tight-cache (default out/runup_tight/, one .npz per model,
solver and rtol: the whole q every 1 ms, its wall time and evaluations) and reads it from
there on the next run. --modal says where an error comes from: the largest errors of runup-4 and
runup-6 in the undamped modes (V^T M (q - q_ref), V the mass-normalized modes of (K, M)), at
each h with h omega of each mode, against the tight reference.

    python benchmarks/runup_precision.py [--repeats 3] [--damped | --models M ...] [--quick]
        [--ross] [--tight [--tight-cache DIR]] [--modal] [--json F] [--out DIR]
    python benchmarks/runup_precision.py --replot F.json [F.json ...] --out DIR

--out DIR writes DIR/runup_precision.png (error against wall time, a panel per model) and
DIR/runup_precision.csv (a row per run: model, method, h or rtol or dt, error, time).

Runs in about 5 minutes for rotor_example on the shared machine (Radau at rtol 1e-6 and DOP853
at 1e-8 are most of it; --quick: fewer points; --ross adds a few seconds a dt).
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # before numpy is imported

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))
sys.path.insert(0, str(ROOT / "models" / "fe"))

from runup_reference import Ramp, collocation_reference, reference  # noqa: E402

from georotor.rotor import fedata  # noqa: E402
from georotor.rotor.fe import FERotorModel  # noqa: E402
from georotor.rotor.runup import SpeedPieces  # noqa: E402
from georotor.rotor.runup_methods import make_runup  # noqa: E402

REF = json.loads((ROOT / "models" / "fe" / "ross_reference.json").read_text())["models"]
FE_DIR = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models"
MIN_TIMED = 0.5  # [s]


def case(name: str) -> dict:
    r = REF[name]["runup"]["runup"]
    pts = r["speed_points"]
    ramp = Ramp(tuple(p[0] for p in pts), tuple(p[1] for p in pts))
    want = np.column_stack([r["reference"]["x"], r["reference"]["y"]])
    ross = np.column_stack([r["ross"]["x"], r["ross"]["y"]])
    peak = float(np.abs(want).max())
    return dict(name=name, r=r, ramp=ramp, want=want, peak=peak,
                ross=ross, ross_err=float(np.abs(ross - want).max() / peak),
                ross_time=float(r["ross"]["wall_time_s_min"]),
                dt_out=r["dt"] * r["decimation"], T=pts[-1][0], good_to=STORED_GOOD_TO[name])


def run_ours(c: dict, method: str, h: float, repeats: int) -> tuple[float, float]:
    """(error, min wall time) of ``method`` with substep h (module doc: H and sampling)."""
    fe = fedata.load(c["name"])
    r = c["r"]
    u, p = r["unbalance_node"], r["probe_node"]
    dofs = [fe.dof(p, 0), fe.dof(p, 1)]
    system = FERotorModel(fe, 0.0, probe_node=p, unbalance_node=u).system
    H = c["dt_out"] if h <= c["dt_out"] * (1 + 1e-12) else h
    every = int(round(H / c["dt_out"]))
    nsteps = int(round(c["T"] / H))
    ramp = c["ramp"]
    inputs = [ramp.state(k * H) for k in range(nsteps)]
    best, y, spent, runs = np.inf, None, 0.0, 0
    core = make_runup(method, system, SpeedPieces(fe), fe.Ksdt, h, (fe.dof(u, 0),
                      fe.dof(u, 1)), tuple(dofs), r["unbalance_magnitude"])
    for _ in range(2):  # the set-up (runup-4: the pencils at the second step) outside the timing
        core.advance(H, None, *inputs[0])
    # at least ``repeats`` runs and MIN_TIMED seconds of them (short runs: a shared machine's
    # interruptions are then not in the minimum)
    while runs < repeats or (spent < MIN_TIMED and runs < 50):
        runs += 1
        core.reset(0.0)
        rows = np.zeros((nsteps, 2))
        adv = core.advance
        t0 = time.perf_counter()
        for k in range(nsteps):
            x = adv(H, None, *inputs[k])
            rows[k] = x[dofs]
        dt = time.perf_counter() - t0
        best, spent, y = min(best, dt), spent + dt, rows
    want = c["want"][every::every][:nsteps]
    return float(np.abs(y - want).max() / c["peak"]), best


def trajectory(c: dict, method: str, h: float) -> tuple[np.ndarray, int]:
    """The whole q of ``method`` at substep h after each communication step (as run_ours: H
    = 1 ms for h <= 1 ms, else H = h), and H in samples of the reference."""
    fe = fedata.load(c["name"])
    r = c["r"]
    u = r["unbalance_node"]
    system = FERotorModel(fe, 0.0, probe_node=r["probe_node"], unbalance_node=u).system
    core = make_runup(method, system, SpeedPieces(fe), fe.Ksdt, h, (fe.dof(u, 0),
                      fe.dof(u, 1)), (), r["unbalance_magnitude"])
    H = c["dt_out"] if h <= c["dt_out"] * (1 + 1e-12) else h
    n = system.ndof
    return np.array([core.advance(H, None, *c["ramp"].state(k * H))[:n].copy()
                     for k in range(int(round(c["T"] / H)))]), int(round(H / c["dt_out"]))


def modal(c: dict, hs: dict[str, list[float]], top: int = 3) -> None:
    """--modal: the largest errors in the undamped modes (module doc), ``top`` of them, of
    each method at each h, against the tight reference c["q_ref"]."""
    import scipy.linalg as sla

    fe = fedata.load(c["name"])
    M, K = fe.M, fe.K
    lam, V = sla.eigh(0.5 * (K + K.T), M)
    omega = np.sqrt(np.abs(lam))
    MV = M @ V
    p = 4 * c["r"]["probe_node"]
    print(f"\n{c['name']}: where the error is, the largest errors in the undamped modes "
          f"(V^T M (q - q_ref), max over time; h omega of each)")
    for method, hl in hs.items():
        for h in hl:
            q, every = trajectory(c, method, h)
            dq = q - c["q_ref"][every::every][: len(q)]
            amp = np.abs(dq @ MV).max(axis=0)
            e = float(np.abs(dq[:, p: p + 2]).max() / c["peak"])
            big = np.argsort(amp)[::-1][:top]
            print(f"  {method:9s} h = {h:.3e}: probe error {e:.2e}; " + ", ".join(
                f"{omega[k] / (2 * np.pi):.0f} Hz (h omega {h * omega[k]:.2f}) {amp[k]:.1e}"
                for k in big), flush=True)


def run_scipy(c: dict, method: str, rtol: float) -> tuple[float, float, int]:
    r = c["r"]
    t = np.arange(len(c["want"])) * c["dt_out"]
    out = reference(FE_DIR / f"{c['name']}.npz", c["ramp"], t, unbalance=r["unbalance_node"],
                    me=r["unbalance_magnitude"], rtol=rtol, method=method)
    p = r["probe_node"]
    y = out["q"][:, 4 * p: 4 * p + 2]
    return float(np.abs(y - c["want"]).max() / c["peak"]), out["wall"], out["nfev"]


MODELS = ("rotor_example", "rotor_example_with_damping")  # the stored run-ups
# how far the stored reference can be trusted (module doc): the front's decades below it are
# not measured without --tight
STORED_GOOD_TO = {"rotor_example": 0.0, "rotor_example_with_damping": 1.5e-10}
DECADES = [10.0 ** -k for k in range(2, 11)]  # the front's error levels 1e-2 .. 1e-10


# --tight: the reference's solver per model (solver, rtol or fixed step, the displacements'
# atol: None for runup_reference's default, rtol 1e-6 m). DOP853 at rtol 1e-12 on
# rotor_example; on the damped model the 4-stage Radau IIA collocation at a fixed step
# (runup_reference.collocation_reference, order 7, in the mass-matrix form): DOP853 and scipy's
# Radau go through M^-1, whose rounding (cond(M) = 9e6) perturbs that model's equation by
# about 1e-10, and at tighter tolerances neither finishes in useful time (the module doc)
TIGHT = {"rotor_example": ("DOP853", 1e-12, 1e-22),
         "rotor_example_with_damping": ("RadauIIA4", 2.5e-5, None)}


def tight_reference(c: dict, cache: Path) -> tuple[np.ndarray, float, str]:
    """The TIGHT solver on the case, every 1 ms: (q, its wall time, where it came from),
    read from ``cache`` if computed before, else computed (minutes) and kept there."""
    method, tol, atol_q = TIGHT[c["name"]]
    fixed = method.startswith("RadauIIA")
    f = cache / f"{c['name']}_{method}_{'h' if fixed else 'rtol'}{tol:g}.npz"
    t = np.arange(len(c["want"])) * c["dt_out"]
    if f.is_file():
        with np.load(f) as z:
            if z["t"].shape == t.shape and np.array_equal(z["t"], t):
                return z["q"], float(z["wall"]), f"read from {f}"
    r = c["r"]
    path, u, me = FE_DIR / f"{c['name']}.npz", r["unbalance_node"], r["unbalance_magnitude"]
    if fixed:
        out = collocation_reference(path, c["ramp"], t, unbalance=u, me=me, h=tol,
                                    stages=int(method[len("RadauIIA"):]))
        out["nfev"] = out["nsteps"]
    else:
        out = reference(path, c["ramp"], t, unbalance=u, me=me, rtol=tol, atol_q=atol_q,
                        method=method)
    cache.mkdir(parents=True, exist_ok=True)
    np.savez(f, t=t, q=out["q"], wall=out["wall"], nfev=out["nfev"])
    return out["q"], float(out["wall"]), f"computed, kept in {f}"


def tighten(c: dict, cache: Path) -> float:
    """Measure against the TIGHT reference instead of the stored one (its stored
    figures re-measured too); say how far apart the two are and return that."""
    q, wall, where = tight_reference(c, cache)
    p = c["r"]["probe_node"]
    y = q[:, 4 * p: 4 * p + 2]
    c["peak"] = float(np.abs(y).max())
    c["q_ref"] = q
    method, tol, _ = TIGHT[c["name"]]
    at = f"h = {tol:g} s" if method.startswith("RadauIIA") else f"rtol {tol:g}"
    stored = float(np.abs(c["want"] - y).max() / c["peak"])
    print(f"reference: {method} at {at} ({wall:.0f} s, {where}); the stored one is "
          f"{stored:.2e} of the peak off it")
    c["want"] = y
    c["good_to"] = 0.0  # (the tight references' own errors: the module doc)
    c["ross_err"] = float(np.abs(c["ross"] - y).max() / c["peak"])
    return stored


def run_ross(c: dict, dt: float, repeats: int) -> tuple[float, float]:
    """(error, min wall time) of ROSS's run-up at step dt (benchmarks/fe_runup.py's run)."""
    from fe_runup import ross_run

    r = {**c["r"], "dt": dt, "n_steps": int(round(c["T"] / dt))}
    wall, y = ross_run(c["name"], r, repeats)
    every = int(round(c["dt_out"] / dt))
    y = y[::every][: len(c["want"])]
    return float(np.abs(y - c["want"][: len(y)]).max() / c["peak"]), wall


def front(rows: list[dict], name: str, good_to: float = 0.0, hmax: float = np.inf) -> None:
    """The fastest run at or below each error of DECADES, ours (any runup row, h <= hmax)
    against each other family, side by side; none below ``good_to``, the reference's own
    error."""
    rows = [r for r in rows if not r["method"].startswith("runup-") or r["param"] <= hmax]
    fams = {"ours": lambda m: m.startswith("runup-"), "DOP853": lambda m: m == "scipy DOP853",
            "Radau": lambda m: m == "scipy Radau", "ROSS": lambda m: m.startswith("ROSS")}
    which = "" if hmax == np.inf else f", ours at h <= {hmax:g} s"
    print(f"\nfront of {name}: the fastest run at or below each error [s] (ours: which row, "
          f"h{which})")
    print(f"{'error <=':>9s} {'ours':>34s} {'DOP853':>9s} {'Radau':>9s} {'ROSS':>9s}  ours faster")
    for err in DECADES:
        if err < good_to:
            print(f"{err:9.0e} (not measured: the reference is good to about {good_to:.1e})")
            continue
        best = {}
        for fam, pick in fams.items():
            ok = [r for r in rows if pick(r["method"]) and r["error"] <= err]
            best[fam] = min(ok, key=lambda r: r["time"]) if ok else None
        o = best["ours"]
        cell = (f"{o['time']:.4f} ({o['method']}, {o['param']:.1e})" if o else "-")
        others = [f"{best[f]['time']:9.4f}" if best[f] else f"{'-':>9s}"
                  for f in ("DOP853", "Radau", "ROSS")]
        ratios = ", ".join(f"{f} {best[f]['time'] / o['time']:.1f}x" for f in
                           ("DOP853", "Radau", "ROSS") if o and best[f])
        print(f"{err:9.0e} {cell:>34s} {' '.join(others)}  {ratios}")


def main(argv: list[str] | None = None) -> None:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--damped", action="store_true", help="also rotor_example_with_damping")
    ap.add_argument("--models", nargs="+", choices=MODELS,
                    help="these stored run-ups only (instead of --damped)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--ross", action="store_true", help="ROSS live at several dt (needs ROSS)")
    ap.add_argument("--tight", action="store_true",
                    help="against a tighter reference than the stored one (rotor_example: "
                    "DOP853 at rtol 1e-12, half a minute; the damped model: Radau IIA at a "
                    "fixed step, half an hour; kept in --tight-cache)")
    ap.add_argument("--tight-cache", type=Path, default=ROOT / "out" / "runup_tight",
                    help="where --tight keeps its reference (default out/runup_tight)")
    ap.add_argument("--modal", action="store_true",
                    help="the errors in the undamped modes (with --tight's reference)")
    ap.add_argument("--json", help="the rows as JSON")
    ap.add_argument("--out", type=Path,
                    help="write runup_precision.png and runup_precision.csv there")
    ap.add_argument("--replot", nargs="+", type=Path, metavar="JSON",
                    help="no runs: --out's PNG and CSV from the rows of earlier --json files")
    args = ap.parse_args(argv)
    if args.replot:
        rows = [r for f in args.replot for r in json.loads(f.read_text())]
        write_out(rows, list(dict.fromkeys(r["model"] for r in rows)), args.out or Path("."))
        return
    names = args.models or ["rotor_example"] + (["rotor_example_with_damping"] if args.damped
                                                else [])
    hs = {"runup-midpoint": [1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5],
          "runup-4": [1e-2, 8e-3, 6e-3, 5e-3, 4e-3, 3e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1e-4],
          "runup-6": [2e-2, 1.5e-2, 1e-2, 8e-3, 6e-3, 5e-3, 4e-3, 3e-3, 2e-3, 1e-3, 5e-4,
                      1e-3 / 3, 2.5e-4, 2e-4, 1.25e-4]}  # (beyond 1 ms: multiples of 1 ms)
    # (DOP853 is stiffness-limited on these models: rtol 1e-4 is already within 1e-10 on
    # rotor_example; Radau there at rtol 1e-6 takes a minute, beyond it several; on the damped
    # model Radau's steps are accuracy-limited: down to rtol 1e-8 within a minute; at rtol
    # 1e-9 its Newton iterations slow it by far more than the decade)
    tols = {"DOP853": [1e-4, 1e-6, 1e-8], "Radau": [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8]}
    ross_dts = [2e-4, 1e-4, 5e-5, 2.5e-5]
    if args.quick:
        hs = {"runup-midpoint": [1e-3, 1e-4], "runup-4": [6e-3, 1e-3, 1e-4],
              "runup-6": [1e-2, 2e-3, 5e-4]}
        tols = {"DOP853": [1e-6], "Radau": []}
        ross_dts = [1e-4]
    try:
        import ross  # noqa: F401
        have_ross = True
    except ImportError:
        have_ross = False
    results = []
    for name in names:
        c = case(name)
        print(f"\n{name}: run-up {c['ramp'].speeds[0]:g} -> {c['ramp'].speeds[-1]:g} rad/s in "
              f"{c['T']:g} s, probe error vs the reference, max over x, y / peak")
        print(f"{'method':16s} {'h or rtol':>10s} {'error':>10s} {'time [s]':>10s}")
        rows = []
        if args.tight or args.modal:
            # the stored reference is then a DOP853 point too, at its stored time
            ref = c["r"]["reference"]
            e = tighten(c, args.tight_cache)
            rows.append(dict(model=name, method="scipy DOP853", param=ref["rtol"], error=e,
                             time=ref["wall_time_s"], nfev=ref["nfev"]))
            print(f"{'scipy DOP853':16s} {ref['rtol']:10.1e} {e:10.2e} "
                  f"{ref['wall_time_s']:10.4f}  (the stored reference, its stored time)")
        for method, hl in hs.items():
            for h in hl:
                e, w = run_ours(c, method, h, args.repeats)
                rows.append(dict(model=name, method=method, param=h, error=e, time=w))
                print(f"{method:16s} {h:10.1e} {e:10.2e} {w:10.4f}", flush=True)
        for method, tl in tols.items():
            if method == "DOP853" and name != "rotor_example":
                # its overdamped modes (to -7.3e6 1/s) hold an explicit method to steps of
                # 1e-7 s whatever rtol: the stored reference took 1.3e7 evaluations
                print(f"{'scipy ' + method:16s} (skipped: stiff; the stored reference is it)")
                continue
            for tol in (tl[:4] if name == "rotor_example" else tl):
                e, w, nfev = run_scipy(c, method, tol)
                rows.append(dict(model=name, method=f"scipy {method}", param=tol, error=e,
                                 time=w, nfev=nfev))
                print(f"{'scipy ' + method:16s} {tol:10.1e} {e:10.2e} {w:10.4f}  (nfev {nfev})",
                      flush=True)
        print(f"{'ROSS Newmark':16s} {c['r']['dt']:10.1e} {c['ross_err']:10.2e} "
              f"{c['ross_time']:10.4f}  (stored)")
        rows.append(dict(model=name, method="ROSS (stored)", param=c["r"]["dt"],
                         error=c["ross_err"], time=c["ross_time"]))
        if args.ross and have_ross:
            for dt in ross_dts:
                e, w = run_ross(c, dt, args.repeats)
                rows.append(dict(model=name, method="ROSS (live)", param=dt, error=e, time=w))
                print(f"{'ROSS Newmark':16s} {dt:10.1e} {e:10.2e} {w:10.4f}  (live)", flush=True)
        elif args.ross:
            print("ROSS absent: its stored figure only")

        def fastest(method: str, err: float, rows: list = rows) -> float:
            ok = [r["time"] for r in rows if r["method"] == method and r["error"] <= err]
            return min(ok) if ok else np.nan

        t4 = fastest("runup-4", c["ross_err"])
        print(f"at ROSS's accuracy ({c['ross_err']:.2e}): runup-4 {t4:.4f} s, ROSS "
              f"{c['ross_time']:.4f} s (stored): {c['ross_time'] / t4:.1f}x faster; "
              f"runup-midpoint {fastest('runup-midpoint', c['ross_err']):.4f} s")
        t4 = fastest("runup-4", 1e-6)
        for other in ("scipy DOP853", "scipy Radau"):
            td = fastest(other, 1e-6)
            what = (f"{td:.4f} s: {td / t4:.1f}x faster" if np.isfinite(td) else
                    "no run at or below 1e-6")
            print(f"at 1e-6: runup-4 {t4:.4f} s, {other} {what}")
        front(rows, name, c["good_to"])
        front(rows, name, c["good_to"], c["dt_out"] * (1 + 1e-12))
        if args.modal:
            modal(c, {m: hl for m, hl in hs.items() if m != "runup-midpoint"})
        results += rows
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    if args.out:
        write_out(results, names, args.out)


# one color per method in every panel
COLORS = {"runup-midpoint": "tab:orange", "runup-4": "tab:green", "runup-6": "tab:red",
          "scipy DOP853": "tab:blue", "scipy Radau": "tab:purple", "ROSS (stored)": "tab:brown",
          "ROSS (live)": "tab:pink"}


def write_out(results: list[dict], names: list[str], out: Path) -> None:
    """--out: runup_precision.csv (every row) and runup_precision.png (a panel per model)."""
    import csv

    out.mkdir(parents=True, exist_ok=True)
    with open(out / "runup_precision.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["model", "method", "h_or_rtol_or_dt", "error", "time_s"])
        for r in results:
            w.writerow([r["model"], r["method"], f"{r['param']:.6g}", f"{r['error']:.6e}",
                        f"{r['time']:.6g}"])
    print(f"wrote {out / 'runup_precision.csv'}")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib absent: no PNG")
        return
    fig, axes = plt.subplots(1, len(names), figsize=(6 * len(names), 4.5), squeeze=False)
    for ax, name in zip(axes[0], names):
        for method in dict.fromkeys(r["method"] for r in results if r["model"] == name):
            # in the order of the step or tolerance (largest first): a method's curve
            pts = [(r["time"], r["error"]) for r in sorted(
                (r for r in results if r["model"] == name and r["method"] == method),
                key=lambda r: -r["param"])]
            ours = method.startswith("runup-")
            ax.loglog(*zip(*pts), "o-" if ours else "s--", label=method,
                      lw=2 if ours else 1, ms=5 if ours else 4, color=COLORS.get(method))
        ax.axhspan(1e-10, 1e-2, color="0.93", zorder=0)
        ax.set(xlabel="wall time [s] (the minimum of repeated runs)",
               ylabel="max |probe - reference| / peak", title=name)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    fig.tight_layout()
    fig.savefig(out / "runup_precision.png", dpi=120)
    print(f"wrote {out / 'runup_precision.png'}")


if __name__ == "__main__":
    main()
