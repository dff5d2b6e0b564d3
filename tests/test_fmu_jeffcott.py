"""JeffcottRotor.fmu as a user gets it, through fmpy only: results, accuracy, structure.

Reference comparison (cross-check files and the exact solution computed here), several methods
and parameter sets, convergence order and symplecticity read through the FMU, the omega_h and
energy outputs, variable communication steps, and the FMU's files and model description.
"""

from __future__ import annotations

import importlib.util
import math
import zipfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.util import read_csv, read_ref_opt_file, validate_result
from fmpy.validation import validate_fmu
from fmuhelp import InProcess, Unzipped, in_process_session, unzip_session

from georotor.core.bea import symplecticity_defect
from georotor.core.exact import exact_solution
from georotor.core.forcing import ExoForcing, drive_block, held, ramp
from georotor.core.methods import METHODS
from georotor.core.systems import jeffcott
from georotor.host import crosscheck
from georotor.rotor.model import EXACT_WORK, jeffcott_model

ROOT = Path(__file__).resolve().parent.parent
REF_DIR = ROOT / "models" / "JeffcottRotor"
STATES = ("q1", "q2", "p1", "p2")
PAPER = {"m": 1.0, "k": 1.0, "c": 0.0, "Omega": 1.02, "epsilon": 0.1}  # the FMU's defaults
# the paper's free-vibration amplitude |C| = eps Om^2 / (Om^2 - omega^2) (x0 = 0, omega = 1)
C_FREE = 0.1 * 1.02**2 / (1.02**2 - 1.0)


@pytest.fixture(scope="module")
def rotor(fmu_dir: Path) -> Iterator[Unzipped]:
    yield from unzip_session(fmu_dir)


@pytest.fixture(scope="module")
def slave() -> Iterator[InProcess]:
    yield from in_process_session()


def _make_ref():
    spec = importlib.util.spec_from_file_location("make_ref", REF_DIR / "make_ref.py")
    make_ref = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_ref)
    return make_ref


@pytest.fixture(scope="module")
def reference() -> np.ndarray:
    return read_csv(str(REF_DIR / "JeffcottRotor_ref.csv"))


@pytest.fixture(scope="module")
def long_reference() -> np.ndarray:
    """The same exact solution over the whole DefaultExperiment, [0, 2000] s every 0.5 s (the
    stored reference covers [0, 400] s: a cross-check reference has at most 1000 rows)."""
    return _make_ref().reference(2000.0, 0.5)


def exact(t: np.ndarray, m: float = 1.0, k: float = 1.0, c: float = 0.0, Omega: float = 1.02,
          epsilon: float = 0.1, x0=(0.0, 0.0, 0.0, 0.0), F=(0.0, 0.0)) -> np.ndarray:
    """The exact solution (held force F plus the internal unbalance), x0 at t[0]."""
    f = ExoForcing(4, (2, 3), (held(F), drive_block(epsilon, 0.0, Omega)))
    return exact_solution(jeffcott(m, k, c), f, np.asarray(x0, float), t)


def states_of(res: np.ndarray) -> np.ndarray:
    return np.column_stack([res[n] for n in STATES])


def phase_bound(omega_h: float, omega: float, T: float) -> float:
    """The error of a (near-)symplectic method near resonance: the free vibration (amplitude
    |C|) drifts in phase by |omega_h - omega| T; the forced response's amplitude changes by
    the relative 2 omega d_omega / (Om^2 - omega^2) ~ 5 % of that here: factor 1.1."""
    return 1.1 * C_FREE * abs(omega_h - omega) * T


# --- the cross-check reference ----------------------------------------------------------
def test_reference_files_follow_the_cross_check_layout(rotor: Unzipped,
                                                       reference: np.ndarray) -> None:
    csv = REF_DIR / "JeffcottRotor_ref.csv"
    header = csv.read_text(encoding="utf-8").splitlines()[0]
    # quoted, as in modelDescription; every output
    assert header == '"time","q1","q2","p1","p2","energy","v1","v2"'
    assert set(reference.dtype.names[1:]) == {n for n, v in rotor.vars.items()
                                              if v.causality == "output"}
    assert len(reference) <= 1000 and csv.stat().st_size < 2_000_000
    t = reference["time"]
    de = rotor.md.defaultExperiment
    opt = read_ref_opt_file(str(REF_DIR / "JeffcottRotor_ref.opt"))
    assert t[0] == float(de.startTime) == opt["StartTime"] and t[-1] == opt["StopTime"]
    assert opt["StopTime"] <= float(de.stopTime) and opt["StepSize"] == float(de.stepSize)
    assert np.all(np.diff(t) > 0)
    assert (REF_DIR / "README.md").is_file()


def test_reference_is_the_exact_solution(reference: np.ndarray) -> None:
    """make_ref.py reproduces the stored files, and they are the exact solution (checked
    here against the paper's closed form for m = k = 1, x0 = 0)."""
    make_ref = _make_ref()
    assert crosscheck.differing(make_ref.files(), REF_DIR, **make_ref.OPTIONS) == []
    t = reference["time"]
    Om, a = 1.02, 0.1 * 1.02**2
    C = a / (Om**2 - 1.0)
    q1 = C * (np.cos(Om * t) - np.cos(t))
    q2 = -C * (np.sin(Om * t) - Om * np.sin(t))
    # the closed form's own rounding (phase eps * t ~ 4e-13 on amplitude 2.6) is below 1e-11
    assert np.abs(reference["q1"] - q1).max() <= 1e-11
    assert np.abs(reference["q2"] - q2).max() <= 1e-11
    energy = 0.5 * (reference["p1"] ** 2 + reference["p2"] ** 2 + reference["q1"] ** 2
                    + reference["q2"] ** 2)
    assert np.abs(reference["energy"] - energy).max() <= 1e-12 * energy.max()


def test_reference_files_are_inside_the_fmu(rotor: Unzipped) -> None:
    with zipfile.ZipFile(rotor.path) as z:
        for name in ("JeffcottRotor_ref.csv", "JeffcottRotor_ref.opt", "JeffcottRotor_in.csv"):
            assert z.read(f"extra/{name}") == (REF_DIR / name).read_bytes()


def test_exp_strang_matches_the_reference_tightly(rotor: Unzipped,
                                                  long_reference: np.ndarray) -> None:
    """The issue's check: validate_result == 0 and max |q1 - exact| <= 2e-6 (exp-strang,
    h = 0.01, [0, 2000], the DefaultExperiment's communication step 0.1)."""
    reference = long_reference
    de = rotor.md.defaultExperiment
    opt = {"StartTime": float(de.startTime), "StopTime": float(de.stopTime),
           "StepSize": float(de.stepSize)}
    res = simulate_fmu(str(rotor.path), start_time=opt["StartTime"], stop_time=opt["StopTime"],
                       output_interval=opt["StepSize"],
                       start_values={"method": "exp-strang", "h": 0.01},
                       output=[*STATES, "energy"])
    assert validate_result(res, reference) == 0
    every = int(round(0.5 / opt["StepSize"]))  # the reference's rows are every 0.5 s
    sub = res[::every]
    assert len(sub) == len(reference)
    assert np.abs(sub["time"] - reference["time"]).max() <= 1e-9
    # exp-strang's only error is the forcing quadrature: 8.7e-7 on this run
    assert np.abs(sub["q1"] - reference["q1"]).max() <= 2e-6
    assert np.abs(states_of(sub) - states_of(reference)).max() <= 2e-6
    # energy ~ 22 J, its error is first order in the state error: 1.8e-7 on this run
    assert np.abs(sub["energy"] - reference["energy"]).max() <= 2e-6


def test_exact_is_the_reference_to_round_off(rotor: Unzipped,
                                             long_reference: np.ndarray) -> None:
    """method = exact through fmpy over the DefaultExperiment (20 000 communication steps of
    0.1 s): the reference (the closed form, make_ref.py) to round-off: 2 W eps of the largest
    state, W = 20 000 EXACT_WORK max(1, 0.1 rho) the run's rounding work (rotor.model), plus
    the closed form's own 1e-11 (test_reference_is_the_exact_solution)."""
    reference = long_reference
    res = simulate_fmu(str(rotor.path), stop_time=2000.0, output_interval=0.1,
                       start_values={"method": "exact"}, output=list(STATES))
    sub = res[::5]
    assert len(sub) == len(reference)
    ref = states_of(reference)
    W = 20_000 * EXACT_WORK * max(1.0, 0.1 * 1.02)
    bound = 2 * W * np.finfo(float).eps * np.abs(ref).max() + 1e-11
    assert np.abs(states_of(sub) - ref).max() <= bound


@pytest.mark.parametrize("method,h", [("verlet", 0.01), ("gauss4", 0.05),
                                      ("exp-kahan-li8", 0.1), ("heun", 0.01)])
def test_other_methods_against_the_reference(rotor: Unzipped, long_reference: np.ndarray,
                                             method: str, h: float) -> None:
    """validate_result passes for every method (its +-10 % band is coarse: heun passes too),
    and the tight norm obeys the phase-drift bound from the FMU's own omega_h output."""
    reference = long_reference
    res = simulate_fmu(str(rotor.path), stop_time=2000.0, output_interval=0.5,
                       start_values={"method": method, "h": h}, output=[*STATES, "omega_h"])
    assert validate_result(res, reference) == 0
    err = np.abs(res["q1"] - reference["q1"]).max()
    # + 2e-6: the forcing-quadrature floor of the exact-flow methods (exp-strang's above)
    assert err <= phase_bound(res["omega_h"][-1], 1.0, 2000.0) + 2e-6


# --- other parameters, against the exact solution computed here ----------------------------
PARAMETER_SETS = {
    "m2-k3-Om1.3": dict(m=2.0, k=3.0, Omega=1.3, epsilon=0.05),
    "damped": dict(c=0.05),
    "m0.5-k2-damped-Om3": dict(m=0.5, k=2.0, c=0.1, Omega=3.0, epsilon=0.2),
    "free-vibration": dict(epsilon=0.0, x0=(1.0, 0.0, 0.0, 0.5)),
    "held-force": dict(c=0.02, F=(0.3, -0.2)),
}
# max |x - exact| / max |exact| over [0, 200] allowed per method: 3 times the largest seen
# over these sets with the core at the same h (exp-strang 2.1e-5 at Omega = 3, where the
# forcing-quadrature error ~ (Omega h)^2 is largest; verlet 8.3e-4, the free vibration's
# phase drift ~ (omega h)^2 / 24 omega T; gauss4 2.3e-6): a wrong unbalance phase, a lost
# substep or m and k mixed up give errors of order one.
REL_TOL = {"exp-strang": (0.01, 6e-5), "verlet": (0.01, 2.5e-3), "gauss4": (0.05, 7e-6)}


@pytest.mark.parametrize("method", sorted(REL_TOL))
@pytest.mark.parametrize("case", sorted(PARAMETER_SETS))
def test_parameter_sets_against_exact(rotor: Unzipped, case: str, method: str) -> None:
    p = dict(PARAMETER_SETS[case])
    x0 = p.pop("x0", (0.0, 0.0, 0.0, 0.0))
    F = p.pop("F", (0.0, 0.0))
    h, tol = REL_TOL[method]
    T = 200.0
    start = {**p, "method": method, "h": h, **dict(zip(STATES, x0))}
    inputs = np.array([(0.0, *F), (T, *F)],
                      dtype=[("time", float), ("F1", float), ("F2", float)])
    res = simulate_fmu(str(rotor.path), stop_time=T, output_interval=0.1, start_values=start,
                       input=inputs, output=list(STATES))
    ref = exact(res["time"], x0=x0, F=F, **p)
    assert np.abs(states_of(res) - ref).max() <= tol * np.abs(ref).max()


# --- convergence order and symplecticity through the FMU ----------------------------------
@pytest.mark.parametrize("method", ["verlet", "exp-strang"])
def test_convergence_order_through_the_fmu(rotor: Unzipped, method: str) -> None:
    """Halving h quarters the error (order 2): H = 0.2, h = H/2, H/4, H/8 over [0, 100]."""
    T, H = 100.0, 0.2
    errs = []
    for N in (2, 4, 8):
        res = simulate_fmu(str(rotor.path), stop_time=T, output_interval=H,
                           start_values={"method": method, "h": H / N}, output=list(STATES))
        errs.append(np.abs(states_of(res) - exact(res["time"])).max())
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    # omega h <= 0.1: the next error term changes the ratio by O((omega h)^2) ~ 1 %;
    # +-10 % leaves room for the forcing phase's own contribution
    assert all(3.6 <= r <= 4.4 for r in ratios), (errs, ratios)


GEOMETRIC = ["verlet", "gyro-strang", "exp-strang", "midpoint", "gauss4", "yoshida4",
             "exp-kahan-li8", "blanes-moan4", "exact"]
NON_GEOMETRIC = ["heun", "rk4", "extrapolation", "sdirk2"]


def one_step_matrix_through_fmu(rotor: Unzipped | InProcess, method: str, H: float, h: float,
                                m: float, k: float) -> np.ndarray:
    """R with x(H) = R x(0), column by column from the four unit start states (epsilon = 0,
    no force): one communication step each, in one instance reset between them."""
    cols = []
    with rotor.instance() as inst:
        for i, name in enumerate(STATES):
            if i:
                inst.slave.reset()
            inst.init(m=m, k=k, epsilon=0.0, method=method, h=h, **{name: 1.0})
            inst.slave.doStep(0.0, H)
            cols.append(inst.states())
    return np.array(cols).T


@pytest.mark.parametrize("method", GEOMETRIC + NON_GEOMETRIC)
def test_one_step_map_is_symplectic_for_geometric_methods(slave: InProcess, method: str) -> None:
    """|R^T J R - J| for one communication step (5 substeps, omega h = 0.12): rounding level
    (<= 2.2e-15 seen) for the geometric methods, clearly not for the others (rk4, the
    closest, 2.3e-7; heun 2.8e-4)."""
    R = one_step_matrix_through_fmu(slave, method, H=0.5, h=0.1, m=2.0, k=3.0)
    defect = symplecticity_defect(R)
    assert (METHODS[method].geometric) == (method in GEOMETRIC)
    if method in GEOMETRIC:
        assert defect <= 1e-12, defect  # ~500 roundings of 1e-16 on entries of order one
    else:
        assert defect >= 1e-9, defect
    # and it is the core's map for the same settings (the FMU adds nothing)
    core = jeffcott_model(2.0, 3.0, 0.0, 1.02, 0.0, method, 0.1)
    cols = []
    for i in range(4):
        core.reset(0.0, np.eye(4)[i])
        cols.append(core.advance(0.5))
    assert np.array_equal(R, np.array(cols).T)


# --- outputs ------------------------------------------------------------------------------
@pytest.mark.parametrize("m,k,h", [(1.0, 1.0, 0.01), (2.0, 3.0, 0.3), (0.5, 8.0, 0.4)])
def test_omega_h_output(slave: InProcess, m: float, k: float, h: float) -> None:
    """omega_h is the backward-error natural frequency: verlet (2/h) asin(omega h / 2),
    midpoint (2/h) atan(omega h / 2), exp-strang (exact linear flow) omega itself."""
    omega = math.sqrt(k / m)
    expected = {"verlet": 2.0 / h * math.asin(omega * h / 2.0),
                "midpoint": 2.0 / h * math.atan(omega * h / 2.0), "exp-strang": omega,
                "exact": omega}
    for method, value in expected.items():
        with slave.instance() as inst:
            inst.init(m=m, k=k, method=method, h=h)
            # read off eigenvalue angles of R: relative rounding ~ 1e-16 / (omega h) <= 1e-14
            assert inst.real("omega_h") == pytest.approx(value, rel=1e-12, abs=0.0)
            inst.slave.doStep(0.0, 0.1)
            assert inst.real("omega_h") == pytest.approx(value, rel=1e-12, abs=0.0)


def test_energy_output(slave: InProcess) -> None:
    """energy = p^2 / 2m + k q^2 / 2 of the state outputs; without forcing and damping it is
    conserved to rounding by exp-strang (exact flow), bounded by verlet (no drift: it
    oscillates by O((omega h)^2)), and grows under heun."""
    m, k = 2.0, 3.0
    omega = math.sqrt(k / m)
    runs = {}
    for method, h in (("exp-strang", 0.1), ("verlet", 0.1), ("heun", 0.1)):
        with slave.instance() as inst:
            inst.init(m=m, k=k, epsilon=0.0, method=method, h=h, q1=1.0, p2=0.5)
            rows = np.array(inst.run(0.5, 2000, names=(*STATES, "energy")))
        q1, q2, p1, p2, E = rows.T
        own = (p1**2 + p2**2) / (2 * m) + k * (q1**2 + q2**2) / 2
        assert np.abs(E - own).max() <= 1e-14 * own.max()  # the same formula, reordered
        runs[method] = E
    E0 = 0.5**2 / (2 * m) + k / 2
    # exact flow: only rounding, but systematic (the rounded step matrix's determinant is a
    # few ulps off 1): <= 10 eps per step (1.5e-12 seen after 2000 steps)
    assert np.abs(runs["exp-strang"] / E0 - 1).max() <= 2000 * 10 * 2.2e-16
    dev = np.abs(runs["verlet"] / E0 - 1)
    assert dev.max() <= (omega * 0.1) ** 2 / 2  # the modified energy is O(h^2) away
    assert dev[1000:].max() <= 1.01 * dev[:1000].max()  # bounded: no drift over 1000 s
    assert runs["heun"][-1] > E0 * (1 + 1e-3)  # Heun's one-step map has radius > 1


def test_drive_inputs_reproduce_the_internal_unbalance(slave: InProcess) -> None:
    """drive = true with the inputs phi = Omega t, phi_dot = Omega is the internal unbalance
    (drive = false): the same exosystem over every step, so the same numbers."""
    H, n, Om = 0.1, 500, 1.02
    with slave.instance() as a, slave.instance() as b:
        a.init(method="verlet", h=0.05)
        b.init(method="verlet", h=0.05, drive=True)
        t = 0.0
        for _ in range(n):
            b.set(phi=Om * t, phi_dot=Om)
            a.slave.doStep(t, H)
            b.slave.doStep(t, H)
            t += H  # summed as the FMU's core sums its time: Omega t is the same product
            assert a.states() == b.states()


def test_extrapolated_force_inputs(slave: InProcess) -> None:
    """A force ramp F1 = r t sampled at the communication points: "hold" lags it by r H / 2
    on average, suddenly from t = 0: the undamped rotor's step response to that peaks at twice
    the static r H / 2 (k = 1), r H; "extrapolate" follows the ramp after the first step (no
    slope yet there: an error ~ r H^2 / 2)."""
    H, n, r = 0.1, 1000, 0.01
    t = H * np.arange(n + 1)
    f = ExoForcing(4, (2, 3), (ramp([0.0, 0.0], [r, 0.0]),))
    ref = exact_solution(jeffcott(), f, np.zeros(4), t)
    errs = {}
    for mode in ("hold", "extrapolate"):
        with slave.instance() as inst:
            inst.init(method="exp-strang", h=0.01, epsilon=0.0, input_mode=mode)
            rows = []
            for i in range(n):
                inst.set(F1=r * t[i])
                inst.slave.doStep(t[i], H)
                rows.append(inst.states())
        errs[mode] = np.abs(np.array(rows) - ref[1:]).max()
    assert errs["hold"] == pytest.approx(r * H, rel=0.05)  # the held input's lag
    assert errs["extrapolate"] <= r * H**2  # the first step's r H^2 / 2 (5.4e-5 seen) + quadrature


def test_variable_communication_steps(slave: InProcess) -> None:
    """H varying from step to step (each divided into ceil(H/h) substeps) gives exactly the
    core's result for the same H sequence, and the accuracy of a run at the fixed step h."""
    rng = np.random.default_rng(3)
    Hs = rng.uniform(0.003, 0.37, size=600)
    h = 0.05
    for method in ("verlet", "exp-strang"):
        core = jeffcott_model(method=method, h=h)
        with slave.instance() as inst:
            inst.init(method=method, h=h)
            t, ts, rows, core_rows = 0.0, [0.0], [], []
            for H in Hs:
                inst.slave.doStep(t, H)
                t += H
                ts.append(t)
                rows.append(inst.states())
                core_rows.append(core.advance(H).tolist())
        assert rows == core_rows  # bit-identical: the FMU is the core
        err = np.abs(np.array(rows) - exact(np.array(ts))[1:]).max()
        n = int(t // h)
        with slave.instance() as inst:
            inst.init(method=method, h=h)
            fixed = np.array(inst.run(h, n))
        err_fixed = np.abs(fixed - exact(h * np.arange(n + 1))[1:]).max()
        # every substep is <= h, so the error is of the fixed-step run's size (factor 3: the
        # substeps differ); wrong time bookkeeping would show as an O(epsilon) = 0.1 error
        assert err <= 3 * err_fixed, (err, err_fixed)


# --- files and model description ----------------------------------------------------------
def test_fmu_contents(rotor: Unzipped) -> None:
    """The FMU carries only what runs inside it: its runtime under a content-derived package
    name (its own slave module included, no other slave, no host tool), the C layer, the
    requirements, the documentation and its reference results."""
    with zipfile.ZipFile(rotor.path) as z:
        names = set(z.namelist())
        req = z.read("resources/requirements.txt").decode()
        doc = z.read("documentation/index.html").decode()
        module = z.read("resources/slavemodule.txt").decode().strip()
    alias = module.split(".")[0]
    assert module == f"{alias}.fmi.slaves.JeffcottRotor" and alias.startswith("georotor_")
    assert {"modelDescription.xml", "binaries/linux64/JeffcottRotor.so",
            f"resources/{alias}/fmi/slaves/JeffcottRotor.py", f"resources/{alias}/rotor/model.py",
            f"resources/{alias}/core/methods.py", "resources/slaveclass.txt",
            "extra/JeffcottRotor_ref.csv", "extra/JeffcottRotor_ref.opt"} <= names
    bundled = {n.split("/", 2)[2] for n in names if n.startswith(f"resources/{alias}/")}
    assert not {n for n in bundled if n.split("/")[0] in ("host", "sweeps", "paper")
                or n == "cli.py"}
    assert {n for n in bundled if n.startswith("fmi/slaves/")} == {
        "fmi/slaves/__init__.py", "fmi/slaves/JeffcottRotor.py"}
    assert not any(n.startswith(("resources/georotor/", "resources/pythonfmu/")) for n in names)
    assert not any("__pycache__" in n or n.endswith(".pyc") for n in names)
    assert "numpy" in req and "scipy" in req
    for text in ("Host requirements", "requirements.txt", "stability limit", "GEOROTOR_PYTHON"):
        assert text in doc
    for name in METHODS:
        assert f"<code>{name}</code>" in doc


UNITS = {"m": "kg", "k": "N/m", "c": "N.s/m", "Omega": "rad/s", "epsilon": "kg.m", "h": "s",
         "q1": "m", "q2": "m", "p1": "kg.m/s", "p2": "kg.m/s", "F1": "N", "F2": "N",
         "phi": "rad", "phi_dot": "rad/s", "phi_ddot": "rad/s2", "energy": "J",
         "omega_h": "rad/s", "v1": "m/s", "v2": "m/s"}


def test_model_description(rotor: Unzipped) -> None:
    assert validate_fmu(str(rotor.path)) == []
    md = read_model_description(str(rotor.path), validate=True)
    cs = md.coSimulation
    assert md.fmiVersion == "2.0" and md.modelExchange is None
    assert cs.needsExecutionTool is False
    assert cs.canHandleVariableCommunicationStepSize is True
    assert cs.canGetAndSetFMUstate is True and cs.canSerializeFMUstate is True
    assert cs.canInterpolateInputs is False  # pythonfmu's input derivatives do not work
    de = md.defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 2000.0, 0.1)
    v = {x.name: x for x in md.modelVariables}
    for name, unit in UNITS.items():
        assert v[name].unit == unit, name
    assert {u.name for u in md.unitDefinitions} == set(UNITS.values())
    expected = {  # name: (causality, variability, start)
        "m": ("parameter", "fixed", "1.0"), "k": ("parameter", "fixed", "1.0"),
        "c": ("parameter", "fixed", "0.0"), "Omega": ("parameter", "fixed", "1.02"),
        "epsilon": ("parameter", "fixed", "0.1"), "method": ("parameter", "fixed", "exp-strang"),
        "h": ("parameter", "fixed", "0.01"), "drive": ("parameter", "fixed", "false"),
        "F1": ("input", "continuous", "0.0"), "F2": ("input", "continuous", "0.0"),
        "phi": ("input", "continuous", "0.0"), "phi_dot": ("input", "continuous", "0.0"),
        "energy": ("output", "continuous", None), "omega_h": ("calculatedParameter", "fixed",
                                                              None),
    }
    for name, (causality, variability, start) in expected.items():
        assert (v[name].causality, v[name].variability, v[name].start) == (
            causality, variability, start), name
    for name in STATES:  # states as outputs, start settable before initialization
        assert (v[name].causality, v[name].initial, v[name].start) == ("output", "exact", "0.0")
    assert v["method"].type == "String" and v["drive"].type == "Boolean"
    outputs = {u.variable.name for u in md.outputs}
    assert outputs == {*STATES, "energy", "v1", "v2"}
    assert {u.variable.name for u in md.initialUnknowns} == {"energy", "v1", "v2", "omega_h"}
