"""FERotor against ROSS: unbalance responses of the finite-element rotors, side by side in one run.

For each bundled model (ROSS 2.3.0's rotor_example 28 dof, rotor_example_with_damping 136 dof,
compressor_example 224 dof; 4 dofs per node, see models/fe/README.md) at its export speed, the
response from rest to ROSS's unbalance force (1e-3 kg m at the reference unbalance node, T = 1 s,
dt = 1e-4 s, 10 000 steps) at the reference probe node, computed by what a user would otherwise
pick,

* **ROSS newmark**: ``rotor.run_time_response(W, F, t, method="newmark")`` on ROSS's own 4-dof
  rotor (``convert_6dof_to_4dof``: the exported matrices), F from ``unbalance_force_over_time``;
* **ROSS lsim**: the same call with ROSS's default method, which at constant speed is
  ``time_response``'s ``scipy.signal.lsim`` on the state space (the input linearly
  interpolated between samples); both optional: when ``import ross`` fails the benchmark says
  so and prints ours alone;

and by ours:

* **FMU H = dt**: FERotor.fmu (h = dt) through fmpy's FMU2Slave, 10 000 doStep +
  getReal(probe_x, probe_y): one communication step per time step, like ROSS; method
  ``midpoint`` (the default) and ``exact`` (the exact flow: one cached exponential
  exp(dt [[A, E], [0, S]]) on (x, u));
* **FMU H = 10 dt**: the same FMU with communication step 10 dt (1000 doSteps: midpoint's
  composed map of 10 steps, exact's exponential at 10 dt; outputs every 1 ms);
* **core H = dt / 10 dt**: georotor.rotor.fe.FERotorModel in-process, the FMU's numbers;
* **core midpoint bulk**: midpoint's run as one matrix product per step in the extended space
  (x, u) (the unbalance at constant speed is an exosystem), without per-step bookkeeping;
* **core exact bulk**: what an in-process user of the exact flow runs: from the loaded model,
  FERotorModel (the FMU's step map, the same function of the same matrices) and
  ``georotor.simulate(..., outputs=C)``, which evaluates the probe rows of the map's
  powers, b steps at a time, and forms the state every b steps only (the same map, other
  rounding); everything on the clock, its model set-up printed apart.

Accuracy: each run's probe (x, y) against the exact solution (harmonic particular solution plus
the homogeneous part propagated by the eigen-decomposition of A, at every t directly:
:func:`exact_response`), as max error / max |exact|, every dt (every 10 dt for H = 10 dt).
Timings: the minimum over ``--repeats`` runs. The FMU's instantiate + initialization (loading
and checking the model) is reported separately; its stepping time includes the one-time
composition of the step map at the first doStep, the core's per-step runs do not (composed
before the clock starts), the exact bulk run does (and its model set-up). ROSS is timed after a
numba warm-up; its times include its own set-up (lsim: the exponential of its state space).
BLAS runs single-threaded for all (2-core shared machine).

Peak memory per model: each of ROSS newmark, ROSS lsim, FMU midpoint and exact (H = dt) and the
core exact bulk run once more in a fresh process; after the imports, the model loaded and the
inputs built, the peak resident set is reset (/proc/self/clear_refs) and the growth of the peak
(VmHWM) over the run is printed: everything the run allocates (numpy, numba, BLAS, the FMU's
C layer), not only what tracemalloc sees.

Energy (C = 0, rotor_example): the unbalance acts for t < 0.1 s, then stops (FMU: ROSS's
unbalance force as the inputs Fx, Fy at its node, held over each step, 0 afterwards; ROSS: F = 0
afterwards); from then on the energy of the free undamped rotor must stay constant. ROSS's
velocities are read through its ``add_to_RHS`` hook.

Cost per step against model size: the core's midpoint communication step on the three models
and on stacked copies of the compressor (block-banded, 448 to 1792 dof), dense composed map
against sparse looped substeps, at N = 1 and N = 10 substeps per communication step, and which
path the operation count chooses.

    python benchmarks/fe_vs_ross.py [--repeats 3] [--fmu-dir DIR] [--quick] [--models ...]
        [--no-memory] [--only-speed]

Run with a Python that has ROSS for the side-by-side figures: the benchmark imports georotor
from this tree; e.g. ROSS's venv with ``pip install fmpy==0.3.32 pythonfmu==0.7.0``.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # before numpy is imported

import argparse  # noqa: E402
import contextlib  # noqa: E402
import dataclasses  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.linalg import matrix_balance  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "fmu_src"))

from georotor.core.simulate import simulate  # noqa: E402
from georotor.rotor import fe, fedata  # noqa: E402
from georotor.rotor.sparse import MidpointModel  # noqa: E402

DT, NSTEPS, ME = 1e-4, 10_000, 1e-3
T_END = DT * NSTEPS
T_OFF = 0.1  # energy run: the unbalance stops here [s]
REF = json.loads((ROOT / "models" / "fe" / "ross_reference.json").read_text())["models"]


def case(name: str) -> dict:
    tr = REF[name]["time_response"]
    return {"W": tr["speed"], "unb": tr["unbalance_node"], "probe": tr["probe_node"]}


# --- the reference --------------------------------------------------------------------------
class Modes:
    """The eigen-decomposition of A = [[0, I], [-M^-1 K, -M^-1 (C + W G)]] in z = (q, v),
    balanced (a diagonal similarity of powers of 2: q [m] next to v [m/s], K ~ 1e9 next to
    M ~ 1): e^{A t} z0 = V e^{Lambda t} V^-1 z0 at any t directly, so nothing accumulates over
    steps; its relative error is about cond(V) eps (refused above 1e8)."""

    def __init__(self, m: fedata.FEModel, W: float) -> None:
        n = m.ndof
        Minv = np.linalg.inv(m.M)
        self.A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ m.K, -Minv @ (m.C + W * m.G)]])
        Ab, (self.d, _) = matrix_balance(self.A, permute=False, separate=True)
        self.lam, self.V = np.linalg.eig(Ab)
        self.cond = float(np.linalg.cond(self.V))
        if not self.cond < 1e8:
            raise ValueError(f"eigenvectors too ill-conditioned for a reference: {self.cond:.3g}")

    def propagate(self, z0: np.ndarray, t: np.ndarray, rows: list[int]) -> np.ndarray:
        """(e^{A t_k} z0)[rows] for every t_k: shape (len(t), len(rows))."""
        c = np.linalg.solve(self.V, z0 / self.d)
        Vr = self.V[rows] * self.d[rows][:, None]
        return (np.exp(np.multiply.outer(t, self.lam)) * c[None, :]) @ Vr.T


def exact_response(m: fedata.FEModel, W: float, unb: int, t: np.ndarray, rows: list[int],
                   modes: Modes | None = None) -> np.ndarray:
    """z = (q, v) at rows (indices into z) and times t from rest: the harmonic particular
    solution Re(Z e^{iWt}), (K - W^2 M + i W (C + W G)) X = F, Z = (X, i W X), plus the
    homogeneous solution from minus its initial state, propagated by :class:`Modes`."""
    modes = Modes(m, W) if modes is None else modes
    X = m.harmonic_response(W, m.unbalance_phasor(unb, ME, 0.0, W))
    Z = np.concatenate([X, 1j * W * X])
    hom = modes.propagate(-Z.real, np.asarray(t, float), rows)
    return (Z[rows][None, :] * np.exp(1j * W * np.asarray(t))[:, None]).real + hom.real


def exact_probe(m: fedata.FEModel, W: float, unb: int, probe: int, t: np.ndarray) -> np.ndarray:
    """Probe (x, y) at t from rest (:func:`exact_response`)."""
    return exact_response(m, W, unb, t, [m.dof(probe, 0), m.dof(probe, 1)])


def rel_error(y: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(y - ref).max() / np.abs(ref).max())


# --- ours: the core in-process and the FMU through fmpy --------------------------------------
def fe_model(m: fedata.FEModel, c: dict, method: str) -> fe.FERotorModel:
    return fe.FERotorModel(m, c["W"], method, DT, probe_node=c["probe"], unbalance_node=c["unb"],
                           unbalance_me=ME, force_node=c["probe"])


def core_run(m: fedata.FEModel, c: dict, H: float, method: str = "midpoint"
             ) -> tuple[float, np.ndarray]:
    mod = fe_model(m, c, method)
    n = int(round(T_END / H))
    out = np.empty((n + 1, 2))
    out[0] = mod.outputs()[:2]
    rows = mod._outputs[:2]  # the probe rows of the output map (what the FMU reads per step)
    mod.advance(H)  # compose/factorize once outside the timing, as the FMU does at its 1st step
    mod.reset()
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        x = mod.advance(H)
        out[k] = rows @ x
    return time.perf_counter() - t0, out


def core_bulk_run(m: fedata.FEModel, c: dict) -> tuple[float, np.ndarray]:
    """midpoint's whole run in the extended space at once (constant speed: the unbalance is
    an exosystem, so every step is the same matrix on Z = (x, u)): one product per output
    step, no per-step Python bookkeeping; the matrix built before the clock starts."""
    mod = fe_model(m, c, "midpoint")
    core = mod.core
    fz = core.forcing()
    S = core.stepper(DT).extended_matrix(fz)
    n = core.system.n
    rows = mod._outputs[:2]
    z = np.concatenate([core.x, fz.u0()])
    out = np.empty((NSTEPS + 1, 2))
    out[0] = rows @ z[:n]
    t0 = time.perf_counter()
    for k in range(1, NSTEPS + 1):
        z = S @ z
        out[k] = rows @ z[:n]
    return time.perf_counter() - t0, out


def exact_bulk_run(m: fedata.FEModel, c: dict) -> tuple[float, float, np.ndarray]:
    """(set-up s, total s, probe rows): the exact flow in-process, everything on the clock:
    the model built from the loaded matrices (FERotorModel), the step map exp(dt L) (the
    FMU's, the same function of the same matrices) and the probe every dt by
    georotor.simulate with outputs (the probe rows of its powers, b points at a time)."""
    t0 = time.perf_counter()
    mod = fe_model(m, c, "exact")
    t1 = time.perf_counter()
    run = simulate(mod.system, "exact", DT, mod.core.x, mod.core.forcing(), T_END,
                   outputs=mod._outputs[:2])
    t2 = time.perf_counter()
    return t1 - t0, t2 - t0, run.x


class FMU:
    """FERotor.fmu extracted once; runs through fmpy's FMU2Slave."""

    def __init__(self, path: Path) -> None:
        from fmpy import extract, read_model_description

        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}

    def instance(self, **values):
        from fmpy.fmi2 import FMU2Slave

        s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                      modelIdentifier=self.md.coSimulation.modelIdentifier,
                      instanceName="bench")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        for k, v in values.items():
            fn = {"Real": s.setReal, "Integer": s.setInteger, "Boolean": s.setBoolean,
                  "String": s.setString}[self.types[k]]
            fn([self.vr[k]], [v])
        s.exitInitializationMode()
        return s


def fmu_run(fmu: FMU, name: str, c: dict, H: float, method: str = "midpoint"
            ) -> tuple[float, float, np.ndarray]:
    """(setup s, stepping s, probe rows) for one run of T_END with communication step H."""
    t0 = time.perf_counter()
    s = fmu.instance(model=name, Omega=c["W"], method=method, h=DT, probe_node=c["probe"],
                     unbalance_node=c["unb"], force_node=c["probe"], unbalance_me=ME)
    vrs = [fmu.vr["probe_x"], fmu.vr["probe_y"]]
    n = int(round(T_END / H))
    out = [s.getReal(vrs)]
    t1 = time.perf_counter()
    do, get, keep = s.doStep, s.getReal, out.append
    for k in range(n):
        do(k * H, H)
        keep(get(vrs))
    t2 = time.perf_counter()
    s.terminate()
    s.freeInstance()
    return t1 - t0, t2 - t1, np.asarray(out)


# --- ROSS ---------------------------------------------------------------------------------
def ross_rotor(name: str):
    import ross
    from ross.utils import convert_6dof_to_4dof

    with contextlib.redirect_stdout(io.StringIO()):
        return convert_6dof_to_4dof(getattr(ross, name)())


def ross_run(rotor, c: dict, F: np.ndarray, t: np.ndarray, method: str = "newmark", **kw):
    """ROSS's run_time_response: method "newmark", or "default", which at constant speed is
    scipy.signal.lsim on the state space (time_response, what a ROSS user gets)."""
    with contextlib.redirect_stdout(io.StringIO()):
        t0 = time.perf_counter()
        res = rotor.run_time_response(c["W"], F, t, method=method, **kw)
        return time.perf_counter() - t0, np.asarray(res.yout)


def ross_force(rotor, c: dict, t: np.ndarray) -> np.ndarray:
    return rotor.unbalance_force_over_time([c["unb"]], [ME], [0.0], c["W"], t).T


# --- peak memory: each run once more in a fresh process -------------------------------------
def _status(key: str) -> int:
    """A field of /proc/self/status in bytes (VmRSS: resident now; VmHWM: its peak)."""
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith(key + ":"):
                return 1024 * int(line.split()[1])  # the file's unit is kB
    raise KeyError(key)


def memory_child(kind: str, name: str, fmu_path: str) -> None:
    """Print the peak growth of the resident set [bytes] over one run: after the imports, the
    model loaded, ROSS's rotor and its force array built (and numba compiled by a 5-step run),
    the peak is reset to the resident set (Linux: 5 into /proc/self/clear_refs); after the run
    VmHWM - VmRSS before is what the run itself added at its peak (every allocation: numpy,
    numba, BLAS, the FMU's C layer)."""
    m, c = fedata.load(name), case(name)
    t = np.arange(NSTEPS + 1) * DT
    if kind.startswith("ross"):
        rotor = ross_rotor(name)
        F = ross_force(rotor, c, t)
        method = "newmark" if kind == "ross_newmark" else "default"
        ross_run(rotor, c, F[:5], t[:5], method)
        run = lambda: ross_run(rotor, c, F, t, method)  # noqa: E731
    elif kind.startswith("fmu"):
        fmu = FMU(Path(fmu_path))
        method = kind.split("_", 1)[1]
        run = lambda: fmu_run(fmu, name, c, DT, method)  # noqa: E731
    elif kind == "core_exact_bulk":
        run = lambda: exact_bulk_run(m, c)  # noqa: E731
    else:
        raise ValueError(kind)
    with open("/proc/self/clear_refs", "w", encoding="ascii") as f:
        f.write("5")  # reset the peak resident set to the current one
    before = _status("VmRSS")
    run()
    print(json.dumps({"bytes": _status("VmHWM") - before}))


MEMORY_RUNS = {"ross_newmark": "ROSS newmark", "ross_lsim": "ROSS lsim",
               "fmu_midpoint": "FMU midpoint H=dt", "fmu_exact": "FMU exact H=dt",
               "core_exact_bulk": "core exact bulk"}


def peak_memory(name: str, ross_ok: bool, fmu: FMU | None, fmu_path: Path | None) -> dict:
    out = {}
    for kind in MEMORY_RUNS:
        if kind.startswith("ross") and not ross_ok or kind.startswith("fmu") and fmu is None:
            continue
        res = subprocess.run([sys.executable, __file__, "--memory-child", kind, name,
                              str(fmu_path)], capture_output=True, text=True, check=True)
        out[kind] = json.loads(res.stdout.strip().splitlines()[-1])["bytes"]
    return out


# --- the parts --------------------------------------------------------------------------------
RUNS = {  # key: label, what a user would otherwise pick comes first
    "newmark": "ROSS newmark", "lsim": "ROSS lsim (default)",
    "fmu1": "FMU midpoint H=dt", "fmu10": "FMU midpoint H=10dt",
    "fmu_exact1": "FMU exact H=dt", "fmu_exact10": "FMU exact H=10dt",
    "core1": "core midpoint H=dt", "core10": "core midpoint H=10dt",
    "bulk": "core midpoint bulk", "core_exact1": "core exact H=dt",
    "bulk_exact": "core exact bulk", "gauss4": "core gauss4 H=dt"}


def speed_and_accuracy(fmu: FMU | None, ross_ok: bool, repeats: int, names,
                       fmu_path: Path | None = None, memory: bool = True) -> list[dict]:
    t = np.arange(NSTEPS + 1) * DT
    rows = []
    for name in names:
        m, c = fedata.load(name), case(name)
        ref = exact_probe(m, c["W"], c["unb"], c["probe"], t)
        r: dict = {"model": name, "ndof": m.ndof}

        def err(y: np.ndarray, every: int = 1, ref: np.ndarray = ref) -> float:
            return rel_error(y, ref[::every])

        if ross_ok:
            rotor = ross_rotor(name)
            F = ross_force(rotor, c, t)
            p = [m.dof(c["probe"], 0), m.dof(c["probe"], 1)]
            for key, method in (("newmark", "newmark"), ("lsim", "default")):
                ross_run(rotor, c, F[:5], t[:5], method)  # numba warm-up (not timed)
                runs = [ross_run(rotor, c, F, t, method) for _ in range(repeats)]
                r[f"{key}_s"] = min(tt for tt, _ in runs)
                r[f"{key}_err"] = err(runs[0][1][:, p])
        for H, key in ((DT, "1"), (10 * DT, "10")):
            every = int(round(H / DT))
            times = [core_run(m, c, H) for _ in range(repeats)]
            r[f"core{key}_s"] = min(tt for tt, _ in times)
            r[f"core{key}_err"] = err(times[0][1], every)
            if fmu is not None:
                for method, k in (("midpoint", f"fmu{key}"), ("exact", f"fmu_exact{key}")):
                    runs = [fmu_run(fmu, name, c, H, method) for _ in range(repeats)]
                    r[f"{k}_setup_s"] = min(su for su, _, _ in runs)
                    r[f"{k}_s"] = min(st for _, st, _ in runs)
                    r[f"{k}_err"] = err(runs[0][2], every)
        bulk = [core_bulk_run(m, c) for _ in range(repeats)]
        r["bulk_s"] = min(tt for tt, _ in bulk)
        r["bulk_err"] = err(bulk[0][1])
        ce = [core_run(m, c, DT, "exact") for _ in range(repeats)]
        r["core_exact1_s"], r["core_exact1_err"] = min(tt for tt, _ in ce), err(ce[0][1])
        be = [exact_bulk_run(m, c) for _ in range(repeats)]
        r["bulk_exact_setup_s"] = min(su for su, _, _ in be)
        r["bulk_exact_s"] = min(tt for _, tt, _ in be)
        r["bulk_exact_err"] = err(be[0][2])
        g = core_run(m, c, DT, "gauss4")
        r["gauss4_s"], r["gauss4_err"] = g[0], err(g[1])
        if memory:
            r["memory"] = peak_memory(name, ross_ok, fmu, fmu_path)
        rows.append(r)
        print_row(r)
    return rows


def print_row(r: dict) -> None:
    print(f"\n{r['model']} ({r['ndof']} dof)    time [s]  error/peak   x lsim  x newmark")
    for key, label in RUNS.items():
        if f"{key}_s" not in r:
            continue
        line = f"  {label:22s} {r[key + '_s']:8.4f}  {r[key + '_err']:10.2e}"
        for base in ("lsim", "newmark"):
            line += (f"  {r[base + '_s'] / r[key + '_s']:7.1f}" if base + "_s" in r
                     else "        -")
        print(line)
    setup = [f"FMU exact instantiate + initialization {r['fmu_exact1_setup_s']:.4f} s"
             if "fmu_exact1_setup_s" in r else "",
             f"core exact bulk: the model built in {r['bulk_exact_setup_s']:.4f} s of its "
             f"{r['bulk_exact_s']:.4f} s"]
    print("  (" + "; ".join(x for x in setup if x) + ")")
    if "memory" in r:
        print("  peak memory (resident set growth over the run, fresh process) [MB]: " + ", ".join(
            f"{MEMORY_RUNS[k]} {v / 1e6:.1f}" for k, v in r["memory"].items()))


def goals(rows: list[dict]) -> None:
    """The issue's goals, as measured here."""
    print("\nissue 14 goals (measured in this run):")
    for r in rows:
        line = f"  {r['model']:27s} exact error {r['bulk_exact_err']:.1e} (FMU "
        line += f"{r['fmu_exact1_err']:.1e})" if "fmu_exact1_err" in r else "-)"
        line += " [goal <= 1e-6]"
        if "lsim_s" in r:
            if "fmu_exact1_s" in r:
                line += f"; FMU exact H=dt {r['lsim_s'] / r['fmu_exact1_s']:.2f}x lsim [>= 2]"
            line += f"; core exact bulk {r['lsim_s'] / r['bulk_exact_s']:.1f}x lsim [>= 10]"
        print(line)


def energy(fmu: FMU | None, ross_ok: bool) -> dict:
    """Energy drift of the free undamped rotor_example after the unbalance stops at T_OFF."""
    name = "rotor_example"
    m, c = fedata.load(name), case(name)
    assert not np.any(m.C)
    W = c["W"]
    K = m.K_sym
    n_off = int(round(T_OFF / DT))
    out: dict = {}

    def drift(E: np.ndarray) -> float:
        E = E[n_off + 1:]
        return float(np.abs(E / E[0] - 1).max())

    if fmu is not None:
        # the unbalance as force inputs at its node (drive = true is the run-up scheme, for
        # midpoint only): ROSS's force at the start of each step, held over it, 0 from T_OFF
        a = ME * W * W
        for method, h in (("midpoint", DT), ("gyro-strang", DT / 4), ("modal-strang", DT),
                          ("exact", DT)):
            s = fmu.instance(model=name, Omega=W, method=method, h=h, modes=12,
                             probe_node=c["probe"], unbalance_me=0.0, force_node=c["unb"])
            vr, vf = [fmu.vr["energy"]], [fmu.vr["Fx"], fmu.vr["Fy"]]
            Es = [s.getReal(vr)[0]]
            for k in range(NSTEPS):
                tk = k * DT
                on = tk < T_OFF - 1e-12
                s.setReal(vf, [a * math.cos(W * tk), a * math.sin(W * tk)] if on else [0.0, 0.0])
                s.doStep(tk, DT)
                Es.append(s.getReal(vr)[0])
            s.terminate()
            s.freeInstance()
            out[f"FMU {method} (h = {h:g})"] = drift(np.asarray(Es))
    if ross_ok:
        rotor = ross_rotor(name)
        t = np.arange(NSTEPS + 1) * DT
        F = ross_force(rotor, c, t)
        F[t >= T_OFF - 1e-12] = 0.0
        states = []

        def spy(step, time_step=None, disp_resp=None, velc_resp=None, accl_resp=None):
            states.append((np.array(disp_resp), np.array(velc_resp)))
            return np.zeros(m.ndof)

        ross_run(rotor, c, F, t, add_to_RHS=spy)
        # the hook sees the state at the start of each step: states[k] is at t[k]
        E = np.array([0.5 * v @ m.M @ v + 0.5 * q @ K @ q for q, v in states])
        out["ROSS newmark"] = drift(np.concatenate([E, E[-1:]]))
    return out


def scaling(quick: bool) -> list[dict]:
    """Cost of one midpoint communication step against size, dense vs sparse."""
    base = fedata.load("compressor_example")
    sizes = [("rotor_example", fedata.load("rotor_example")),
             ("rotor_example_with_damping", fedata.load("rotor_example_with_damping")),
             ("compressor_example", base)]
    for k in (2, 4) if quick else (2, 4, 8):
        sizes.append((f"compressor x{k} (stacked)", stacked(base, k)))
    rows = []
    for label, m in sizes:
        r = m.rotor(m.speed)
        row: dict = {"model": label, "ndof": m.ndof}
        for N in (1, 10):
            for path in ("dense", "sparse"):
                if path == "dense" and r.n > 1800:
                    continue  # a 3584-state dense map: O(n^3) build, 100 MB; not measured
                mod = MidpointModel(r, DT, force=path, epsilon=ME, Omega=m.speed,
                                    unbalance_B=unbalance_B(m, r))
                H = N * DT
                t0 = time.perf_counter()
                mod.advance(H)
                build = time.perf_counter() - t0
                reps = max(20, int(0.3 / max(build / 10, 1e-6)))
                reps = min(reps, 2000)
                t0 = time.perf_counter()
                for _ in range(reps):
                    mod.advance(H)
                row[f"{path}{N}_us"] = (time.perf_counter() - t0) / reps * 1e6
                row[f"{path}{N}_build_s"] = build
            auto = MidpointModel(r, DT, epsilon=ME, Omega=m.speed, unbalance_B=unbalance_B(m, r))
            row[f"auto{N}"] = auto.choose(N * DT, 6)
        rows.append(row)
        print(f"{label:30s} {m.ndof:5d} dof | " + " | ".join(
            f"N={N}: dense {row.get(f'dense{N}_us', float('nan')):9.1f} us, sparse "
            f"{row[f'sparse{N}_us']:8.1f} us, chosen {row[f'auto{N}']}" for N in (1, 10)))
    return rows


def unbalance_B(m: fedata.FEModel, r) -> np.ndarray:
    B = np.zeros((r.n, 2))
    B[m.ndof + m.dof(2, 0), 0] = -1.0
    B[m.ndof + m.dof(2, 1), 1] = 1.0
    return B


def stacked(m: fedata.FEModel, copies: int) -> fedata.FEModel:
    """``copies`` uncoupled copies of a model: a larger block-banded rotor (same sparsity per
    row)."""
    def bd(A):
        from scipy.sparse import block_diag

        return block_diag([A] * copies).toarray()

    return dataclasses.replace(m, name=f"{m.name}x{copies}", M=bd(m.M), K=bd(m.K), C=bd(m.C),
                               G=bd(m.G),
                               node_positions=np.arange(m.n_nodes * copies, dtype=float),
                               bearing_nodes=np.zeros(0, int), bearing_tags=(), bearing_types=(),
                               bearing_K=np.zeros((0, 2, 2)), bearing_C=np.zeros((0, 2, 2)))


def main(argv: list[str] | None = None) -> int:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fmu-dir", type=Path, default=None, help="built FMUs (default: build now)")
    ap.add_argument("--quick", action="store_true", help="fewer sizes in the scaling part")
    ap.add_argument("--models", nargs="+", default=list(fedata.BUNDLED), choices=fedata.BUNDLED)
    ap.add_argument("--no-memory", action="store_true", help="skip the peak-memory runs")
    ap.add_argument("--only-speed", action="store_true", help="skip the energy and scaling parts")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    ap.add_argument("--memory-child", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.memory_child:
        memory_child(*args.memory_child)
        return 0
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            import ross  # noqa: F401
        ross_ok = True
        print(f"ROSS {ross.__version__} found: measured side by side")
    except Exception as e:  # ROSS is optional
        ross_ok = False
        print(f"ROSS is not importable here ({type(e).__name__}: {e}); ours only. For the "
              "comparison run this with a Python that has ross-rotordynamics 2.3.0.")
    fmu, fmu_path = None, None
    try:
        import fmpy  # noqa: F401

        fmu_dir = args.fmu_dir
        if fmu_dir is None:
            import build_fmu

            fmu_dir = Path(tempfile.mkdtemp(prefix="fe_bench_"))
            with contextlib.redirect_stdout(io.StringIO()):
                build_fmu.build_all(fmu_dir)
        fmu_path = fmu_dir / "FERotor.fmu"
        fmu = FMU(fmu_path)
    except ImportError as e:
        print(f"fmpy not importable ({e}): core only")
    load = os.getloadavg()
    print(f"\nload average {load[0]:.2f} (5 min {load[1]:.2f}) on {os.cpu_count()} cores; BLAS "
          f"threads {os.environ['OPENBLAS_NUM_THREADS']}; min of {args.repeats} runs; {NSTEPS} "
          f"steps of dt = {DT:g} s; error = max |probe - exact| / max |exact| (every dt; every "
          "10 dt for H = 10 dt)")
    rows = speed_and_accuracy(fmu, ross_ok, args.repeats, args.models, fmu_path,
                              not args.no_memory)
    goals(rows)
    print(f"\nload average at the end {os.getloadavg()[0]:.2f}")
    en, sc = {}, []
    if not args.only_speed:
        print(f"\nenergy drift of the free undamped rotor_example after the unbalance stops at "
              f"t = {T_OFF} s, max |E/E(t_off) - 1| over the remaining {T_END - T_OFF:g} s:")
        en = energy(fmu, ross_ok)
        for k, v in en.items():
            print(f"  {k:34s} {v:.2e}")
        print("\ncost of one midpoint communication step (H = N dt) against model size:")
        sc = scaling(args.quick)
    if args.json:
        args.json.write_text(json.dumps({"runs": rows, "energy": en, "scaling": sc}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
