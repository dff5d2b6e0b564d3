"""The systems that connect the rotor (issue 19, part 4), built by build_fmu.py with the FMUs:
BearingPorts (rotor_example_with_damping with its bearings as LinearBearing FMUs at its
ports) and MotorStart (DCMotor starting rotor_example_with_damping in torque mode), in our
master, libcosim, fmpy.ssp and ecos (under env -i), against their references in the
cross-check layout (models/BearingPorts, models/MotorStart: the exact response of the
monolithic linear system, and Radau at rtol 1e-10 on the monolithic motor, shaft and FE
equations; never a co-simulation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from fmuhelp import fmpy_ssp_parameters, fmpy_ssp_with_strings

from georotor.build import ssp as sspmod
from georotor.build.systems import BEARING_PORTS, BEARINGS, MOTOR_START
from georotor.host.cosim import CosimError, System, simulate
from georotor.rotor.fe import FERotorModel
from georotor.rotor.fedata import load
from georotor.rotor.model import EXACT_WORK, fastest_rate

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
NS = 1_000_000_000  # libcosim's clock


EPS = float(np.finfo(float).eps)


def rounding_bound(steps: int, substeps: int, theta: float) -> float:
    """How far two runs of the same system may differ (relative to the largest output) when
    their masters step by times that differ in the last bits (fmpy.ssp's accumulated
    ``time += H`` against our exact grid): their maps round differently, each run within
    2 W eps of the exact maps, W = steps substeps max(1, theta) its rounding work
    (docs/reliability.md; theta = h times a bound on the rates, for the exact flow
    EXACT_WORK H rho)."""
    return 4.0 * steps * substeps * max(1.0, theta) * EPS


def reference(name: str) -> np.ndarray:
    return read_csv(str(MODELS / name / f"{name}_ref.csv"))


def ours(fmu_dir: Path, system: dict, outputs: list[str], overrides: dict | None = None,
         **kw) -> np.ndarray:
    """The system in georotor.host.cosim over its experiment (``overrides``: parameters
    changed per component)."""
    s = System()
    for name, (model, params) in system["components"].items():
        s.add(name, fmu_dir / f"{model}.fmu", {**params, **(overrides or {}).get(name, {})})
    s.connect_all(system["connections"])
    return simulate(s, system["stop"], system["step"], system["start"], outputs=outputs, **kw)


def error(time: np.ndarray, values: dict[str, np.ndarray], ref: np.ndarray,
          names: list[str]) -> float:
    """max |run - reference| / max |reference| over the named columns, at the reference's
    times (every one a communication point of the run)."""
    idx = np.searchsorted(time, ref["time"] - 1e-12)
    assert np.allclose(time[idx], ref["time"], rtol=0, atol=1e-9)
    return max(float(np.abs(values[n][idx] - ref[n]).max() / np.abs(ref[n]).max())
               for n in names)


@pytest.mark.parametrize("system", [BEARING_PORTS, MOTOR_START], ids=lambda s: s["name"])
def test_the_committed_ssd_is_what_the_build_writes(fmu_dir: Path, system: dict) -> None:
    committed = MODELS / system["name"] / "SystemStructure.ssd"
    assert committed.read_text(encoding="utf-8") == sspmod.ssd_text(fmu_dir, system)
    assert (fmu_dir / f"{system['name']}.ssp").is_file()


def test_the_bearings_are_the_model_files() -> None:
    """BEARING_PORTS' LinearBearing coefficients are rotor_example_with_damping's own."""
    fe = load("rotor_example_with_damping")
    for b, params in enumerate(BEARINGS):
        K = np.array([[params["Kxx"], params["Kxy"]], [params["Kyx"], params["Kyy"]]])
        C = np.array([[params["Cxx"], params["Cxy"]], [params["Cyx"], params["Cyy"]]])
        assert np.array_equal(K, fe.bearing_K[b]) and np.array_equal(C, fe.bearing_C[b])


# --- BearingPorts --------------------------------------------------------------------------
BP_REF = reference("BearingPorts")
BP_OUT = [n for n in BP_REF.dtype.names if n != "time"]
# the bound: 1e-8 of the peak (exact coupling of linear bearings: what remains is the
# round-off of the augmented matrices against the file's and of the exact maps)
BP_BOUND = 1e-8


@pytest.mark.parametrize("ordering, delay", [("jacobi", 1), ("gauss-seidel", 0)])
def test_bearing_ports_in_our_master(fmu_dir: Path, ordering: str, delay: int) -> None:
    """Exact, H = 1e-3 s over 2 s: the monolithic rotor to 1e-8 of the peak, Jacobi (the
    bearings' force of the rotor's previous outputs: port_delay = 1, the SSD's) or
    Gauss-Seidel rotor first (the force of its current outputs: port_delay = 0)."""
    order = {"order": ["rotor", "bearing1", "bearing2"]} if ordering != "jacobi" else {}
    res = ours(fmu_dir, BEARING_PORTS, BP_OUT, {"rotor": {"port_delay": delay}},
               ordering=ordering, **order)
    assert error(res["time"], res, BP_REF, BP_OUT) < BP_BOUND


def test_a_jacobi_master_with_the_wrong_delay_diverges(fmu_dir: Path) -> None:
    """What port_delay is for: in a Jacobi master the bearings' force is of the rotor's
    previous outputs; linearized at the current ones (port_delay = 0) the held part is
    Kp (x_k - x_k-1), a negative damping of the stiff bearing, and the run blows up (refused
    with fmi2Error, never inf)."""
    with pytest.raises(CosimError, match="not a finite number"):
        ours(fmu_dir, BEARING_PORTS, BP_OUT, {"rotor": {"port_delay": 0}})


@pytest.fixture(scope="module")
def libcosim():
    pytest.importorskip("libcosimpy")
    import test_cosim_libcosim as lc  # its drivers of libcosimpy 0.0.6

    return lc


def run_libcosim(lc, ssp: Path, system: dict, outputs: list[str]) -> tuple[np.ndarray, dict]:
    from libcosimpy.CosimExecution import CosimExecution

    ex = CosimExecution.from_ssp_file(str(ssp))
    n = round((system["stop"] - system["start"]) / system["step"])
    got = lc._run(ex, outputs, system["stop"], n)
    t = got[outputs[0]][0] / NS
    return t, {o: got[o][1] for o in outputs}


def test_bearing_ports_in_libcosim(fmu_dir: Path, libcosim) -> None:
    """libcosim from the SSP (its bindings, its step): the reference to 1e-8 of the peak."""
    t, vals = run_libcosim(libcosim, fmu_dir / "BearingPorts.ssp", BEARING_PORTS, BP_OUT)
    assert error(t, vals, BP_REF, BP_OUT) < BP_BOUND


def test_bearing_ports_in_fmpy_ssp(fmu_dir: Path, monkeypatch) -> None:
    """fmpy.ssp (parameters passed, Strings set: tests/fmuhelp.py) equals our master with its
    conventions, no initial exchange and rows stamped one step early (within the rounding of
    maps of steps that differ in the last bits), and so the reference except for its first
    step, which runs on zero inputs: the bearings' force and Jacobians of 0, the rotor free
    for 1 ms (a bounded start-up error)."""
    import fmpy.ssp.simulation as sim

    fmpy_ssp_with_strings(monkeypatch)
    s = BEARING_PORTS
    fm = sim.simulate_ssp(str(fmu_dir / "BearingPorts.ssp"), stop_time=s["stop"],
                          step_size=s["step"], parameter_set=fmpy_ssp_parameters(s))
    mine = ours(fmu_dir, s, BP_OUT, init_exchange=False)
    n = len(mine) - 1
    fm = fm[:n]
    rate = fastest_rate(load("rotor_example_with_damping").rotor(400.0))
    bound = rounding_bound(n, 1, EXACT_WORK * s["step"] * rate)
    for o in BP_OUT:
        assert np.abs(fm[o] - mine[o][1:]).max() <= bound * np.abs(mine[o]).max(), o
    t = np.concatenate([[0.0], fm["time"] + s["step"]])
    vals = {o: np.concatenate([[0.0], fm[o]]) for o in BP_OUT}
    assert error(t, vals, BP_REF, BP_OUT) < 1e-2


@pytest.fixture(scope="module")
def ecos() -> Path:
    import test_cosim_ecos as te

    return te.ecos_binary()


def test_bearing_ports_in_ecos(fmu_dir: Path, tmp_path: Path, ecos: Path) -> None:
    """ecos under env -i with the SSD's parameter set: the reference within its CSV's
    6-decimal rounding (its probe and port displacements are below 1e-3 m: the CSV shows 3
    digits of them)."""
    import test_cosim_ecos as te

    s = BEARING_PORTS
    cols = te.simulate(ecos, fmu_dir / "BearingPorts.ssp", tmp_path / "bp", s["stop"],
                       s["step"], "--parameterSet", s["name"])
    n, worst = te.deviation(cols, BP_REF, {o: o for o in BP_OUT})
    assert n >= len(BP_REF) - 2
    assert worst <= te.CSV_ROUNDING + BP_BOUND * max(np.abs(BP_REF[o]).max() for o in BP_OUT)


# --- MotorStart ----------------------------------------------------------------------------
MS_REF = reference("MotorStart")
MS_OUT = ["rotor.shaft_speed", "rotor.probe_x", "rotor.probe_y", "motor.current",
          "motor.torque"]
# the issue's bound: 1e-4 of the peak at H = 1e-4 s (the couplings' error, second order in
# H with both sides extrapolating, and the rotor's midpoint at h = 1.25e-5 s)
MS_BOUND = 1e-4


def test_motor_start_in_our_master(fmu_dir: Path) -> None:
    """Jacobi (the SSD's masters' ordering), H = 1e-4 s over 0.6 s through the first critical
    speeds: the monolithic Radau reference to 1e-4 of the peak, every output."""
    res = ours(fmu_dir, MOTOR_START, MS_OUT)
    assert error(res["time"], res, MS_REF, MS_OUT) < MS_BOUND
    assert res["rotor.shaft_speed"][-1] > 250.0  # through the criticals (181.8, 187.6 rad/s)


def test_motor_start_in_libcosim(fmu_dir: Path, libcosim) -> None:
    t, vals = run_libcosim(libcosim, fmu_dir / "MotorStart.ssp", MOTOR_START, MS_OUT)
    assert error(t, vals, MS_REF, MS_OUT) < MS_BOUND


def test_motor_start_in_fmpy_ssp(fmu_dir: Path, monkeypatch) -> None:
    """fmpy.ssp equals our master with its conventions (within the rounding of steps that
    differ in the last bits); without the initial exchange
    its first step has no motor inertia on the shaft and no torque (both 0 at rest anyway
    but the inertia), a small start-up error (bounded here)."""
    import fmpy.ssp.simulation as sim

    fmpy_ssp_with_strings(monkeypatch)
    s = MOTOR_START
    fm = sim.simulate_ssp(str(fmu_dir / "MotorStart.ssp"), stop_time=s["stop"],
                          step_size=s["step"], parameter_set=fmpy_ssp_parameters(s))
    mine = ours(fmu_dir, s, MS_OUT, init_exchange=False)
    n = len(mine) - 1
    fm = fm[:n]
    r = s["components"]["rotor"][1]
    core = FERotorModel(load(r["model"]), 0.0, "midpoint", r["h"], shaft="torque").core
    N = round(s["step"] / r["h"])
    W = float(np.abs(mine["rotor.shaft_speed"]).max())
    bound = rounding_bound(n, N, r["h"] * core.rate(W, 0.0))
    for o in MS_OUT:
        assert np.abs(fm[o] - mine[o][1:]).max() <= bound * np.abs(mine[o]).max(), o
    t = np.concatenate([[0.0], fm["time"] + s["step"]])
    vals = {o: np.concatenate([[0.0], fm[o]]) for o in MS_OUT}
    assert error(t, vals, MS_REF, MS_OUT) < 1e-2


def test_motor_start_in_ecos(fmu_dir: Path, tmp_path: Path, ecos: Path) -> None:
    """ecos under env -i with the SSD's parameter set: the reference within its CSV's
    rounding (6 decimals: 5e-7 absolute) and the bound."""
    import test_cosim_ecos as te

    s = MOTOR_START
    cols = te.simulate(ecos, fmu_dir / "MotorStart.ssp", tmp_path / "ms", s["stop"], s["step"],
                       "--parameterSet", s["name"])
    for o in MS_OUT:
        n, worst = te.deviation(cols, MS_REF, {o: o})
        assert n >= len(MS_REF) - 2
        assert worst <= te.CSV_ROUNDING + MS_BOUND * np.abs(MS_REF[o]).max(), o
