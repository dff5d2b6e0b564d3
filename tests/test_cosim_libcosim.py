"""Other masters on the same FMUs: libcosim (libcosimpy 0.0.6, the Open Simulation Platform's
engine) from a programmatic setup and from models/RotorRig.ssp, and fmpy's own fmpy.ssp,
against georotor.host.cosim.

What libcosim's fixed-step algorithm does (libcosim src/cosim/algorithm/fixed_step_algorithm.cpp
and slave_simulator.cpp), and why our Jacobi master reproduces it bit for bit:

* initialization: start values in the instantiated state, setupExperiment, then N sweeps
  (N = number of slaves) of "set inputs, get outputs, transfer" in initialization mode, then
  exitInitializationMode and one more transfer: the first step already sees the sources'
  outputs at the start time (our ``init_exchange=True``);
* a step: all slaves step in parallel from the values transferred after the previous step,
  then all outputs are read and transferred: Jacobi (outputs read right after the step, before
  the new inputs are set: a feedthrough element such as LinearBearing gives the rotor the force
  of its previous state, as our Jacobi does);
* time: an integer-nanosecond clock; a slave gets t_k = k H as a double and the step size as
  the difference of consecutive doubles (``to_double_duration``), so its own t + h lands on the
  grid. Our master computes t_k exactly (rationals) and steps by the same differences: for an H
  that is a whole number of nanoseconds the FMUs see identical doubles;
* decimation: a slave with a step size hint d H (osp:StepSizeHint) steps every d base steps by
  d H; a connection is transferred only at multiples of lcm(d_source, d_target); the time
  series observer samples a slave only when it has stepped. So a rotor at 2 H fed by a forcing
  at H sees the forcing at t = 2 k H: the same as our master at 2 H for a closed-form source.

fmpy.ssp.simulate_ssp (fmpy 0.3.32) is also fixed-step Jacobi, but: (1) it does not exchange
the initial outputs: the first step runs on zero inputs (our ``init_exchange=False``); (2) each
row is stamped with the time at the start of the step whose end values it holds (one step
early) and there is no row for the start time; (3) it does not apply the SSD's parameter
bindings (pass them as ``parameter_set`` with "component.variable" names), cannot set String
parameters, and reads a Boolean ``"false"`` as true (``value != 0.0``) unless given typed
values; (4) it accumulates ``time += step_size`` and steps the FMUs by exactly step_size, so
the FMUs' own times drift from an exact grid by a few ulps (results differ from ours by
3e-13 relative).
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from georotor.build import ssp as sspmod
from georotor.build.systems import ROTOR_RIG
from georotor.host.cosim import System, simulate

libcosim = pytest.importorskip("libcosimpy")
from libcosimpy.CosimEnums import CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RIG_DIR = ROOT / "models" / "RotorRig"
NS = 1_000_000_000  # libcosim's clock: nanoseconds

log_output_level(CosimLogLevel.WARNING)  # libcosim logs every FMI call at debug level


RIG = ROTOR_RIG


@pytest.fixture(scope="module")
def ssp(fmu_dir: Path, tmp_path_factory) -> Path:
    return sspmod.build(fmu_dir, tmp_path_factory.mktemp("ssp") / "RotorRig.ssp", RIG)


def ours(fmu_dir: Path, rig: dict, T: float, H: float, outputs: list[str], **kw) -> np.ndarray:
    s = System()
    for name, (model, params) in rig["components"].items():
        s.add(name, fmu_dir / f"{model}.fmu", params)
    s.connect_all(rig["connections"])
    return simulate(s, T, H, outputs=outputs, **kw)


# --- libcosim drivers -------------------------------------------------------------------
def _variables(ex: CosimExecution, index: int) -> dict:
    return {v.name.decode(): v for v in ex.slave_variables(index)}


def _observe(ex: CosimExecution, outputs: list[str]) -> tuple[CosimObserver, dict]:
    obs = CosimObserver.create_time_series()
    ex.add_observer(obs)
    refs = {}
    for o in outputs:
        inst, var = o.split(".")
        i = ex.slave_index_from_instance_name(inst)
        vr = _variables(ex, i)[var].reference
        assert obs.start_time_series(i, vr, CosimVariableType.REAL)
        refs[o] = (i, vr)
    return obs, refs


def _series(obs: CosimObserver, index: int, vr: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """All samples of one variable (n base steps). libcosimpy 0.0.6 trims a result by the
    number of zero step numbers (its marker of unfilled slots), which also drops one real
    sample whenever step 0 is among them: so step 0 is taken from a read from step 0 (which
    loses its last sample instead) and steps 1.. are read separately."""
    t0, _, v0 = obs.time_series_real_samples(index, vr, 0, n + 2)
    t1, _, v1 = obs.time_series_real_samples(index, vr, 1, n + 2)
    return np.array(t0[:1] + t1, dtype=np.int64), np.array(v0[:1] + v1)


def _run(ex: CosimExecution, outputs: list[str], T: float, n: int) -> dict:
    obs, refs = _observe(ex, outputs)
    assert ex.simulate_until(round(T * NS))
    return {o: _series(obs, i, vr, n) for o, (i, vr) in refs.items()}


def libcosim_programmatic(fmu_dir: Path, rig: dict, T: float, H: float,
                          outputs: list[str]) -> dict:
    ex = CosimExecution.from_step_size(round(H * NS))
    index = {}
    setters = {CosimVariableType.REAL: ex.real_initial_value,
               CosimVariableType.BOOLEAN: ex.boolean_initial_value,
               CosimVariableType.INTEGER: ex.integer_initial_value,
               CosimVariableType.STRING: ex.string_initial_value}
    for name, (model, params) in rig["components"].items():
        i = ex.add_local_slave(CosimLocalSlave(str(fmu_dir / f"{model}.fmu"), name))
        index[name] = i
        table = _variables(ex, i)
        for p, value in params.items():
            v = table[p]
            assert setters[CosimVariableType(v.type)](i, v.reference, value), p
    for src, dst in rig["connections"]:
        (si, sv), (di, dv) = src.split("."), dst.split(".")
        assert ex.connect_real_variables(index[si], _variables(ex, index[si])[sv].reference,
                                         index[di], _variables(ex, index[di])[dv].reference) == 0
    return _run(ex, outputs, T, round(T / H))


def _compare(lc: dict, res: np.ndarray, outputs: list[str], every: int = 1) -> float:
    """Max difference relative to the signal, after checking the time stamps."""
    worst = 0.0
    for o in outputs:
        t_ns, v = lc[o]
        mine = res[::every]
        assert len(v) == len(mine), o
        # libcosim's stamps are exact nanoseconds; ours the correctly rounded k H
        assert np.array_equal(t_ns / NS, mine["time"]), o
        worst = max(worst, float(np.abs(v - mine[o]).max() / max(np.abs(mine[o]).max(), 1e-300)))
    return worst


# --- the cases -------------------------------------------------------------------------
def _force_rig() -> dict:
    rig = copy.deepcopy(RIG)
    rig["components"]["rotor"][1].update(epsilon=0.0, drive=False, input_mode="extrapolate")
    rig["connections"] = [("forcing.F1", "rotor.F1"), ("forcing.F2", "rotor.F2")]
    return rig


def _bearing_rig() -> dict:
    rig = copy.deepcopy(RIG)
    rig["components"]["forcing"][1].update(Omega=1.3)
    rig["components"]["rotor"][1].update(c=0.02, input_mode="extrapolate")
    rig["components"]["bearing"] = ("LinearBearing", {"Kxx": 1.0, "Kyy": 1.0, "Cxx": 0.2,
                                                      "Cyy": 0.2})
    rig["connections"] = [
        ("forcing.phi", "rotor.phi"), ("forcing.phi_dot", "rotor.phi_dot"),
        ("rotor.q1", "bearing.x"), ("rotor.q2", "bearing.y"), ("rotor.v1", "bearing.vx"),
        ("rotor.v2", "bearing.vy"), ("bearing.Fx", "rotor.F1"), ("bearing.Fy", "rotor.F2")]
    return rig


CASES = {"drive": lambda: copy.deepcopy(RIG), "force": _force_rig, "bearing": _bearing_rig}
OUTS = ["rotor.q1", "rotor.q2", "rotor.p1", "forcing.phi"]


@pytest.mark.parametrize("case", sorted(CASES))
def test_libcosim_programmatic_equals_our_jacobi(fmu_dir: Path, case: str) -> None:
    """Same FMUs, same connections, H = 0.2 s over 200 s: libcosim and georotor.host.cosim
    (Jacobi) agree to 1e-12 relative, with equal time stamps (seen: bit-identical)."""
    rig = CASES[case]()
    outs = OUTS + (["bearing.Fx"] if "bearing" in rig["components"] else [])
    T, H = 200.0, 0.2
    lc = libcosim_programmatic(fmu_dir, rig, T, H, outs)
    assert _compare(lc, ours(fmu_dir, rig, T, H, outs), outs) <= 1e-12


def test_libcosim_runs_the_ssp_file(fmu_dir: Path, ssp: Path) -> None:
    """RotorRig.ssp loaded by libcosim (step from the OSP annotation, parameters from the SSD's
    bindings) equals our master running georotor.build.systems.ROTOR_RIG over 400 s."""
    ex = CosimExecution.from_ssp_file(str(ssp))
    T, H = 400.0, RIG["step"]
    lc = _run(ex, OUTS, T, round(T / H))
    assert _compare(lc, ours(fmu_dir, RIG, T, H, OUTS), OUTS) <= 1e-12


def test_libcosim_ssp_with_overridden_parameters(fmu_dir: Path, ssp: Path) -> None:
    """Initial values set on the loaded SSP override its bindings, in libcosim as in ours."""
    ex = CosimExecution.from_ssp_file(str(ssp))
    for inst, var, value in (("forcing", "Omega", 1.3), ("rotor", "c", 0.05)):
        i = ex.slave_index_from_instance_name(inst)
        assert ex.real_initial_value(i, _variables(ex, i)[var].reference, value)
    rig = copy.deepcopy(RIG)
    rig["components"]["forcing"][1]["Omega"] = 1.3
    rig["components"]["rotor"][1]["c"] = 0.05
    T, H = 100.0, RIG["step"]
    lc = _run(ex, OUTS, T, round(T / H))
    assert _compare(lc, ours(fmu_dir, rig, T, H, OUTS), OUTS) <= 1e-12


def test_libcosim_decimation(fmu_dir: Path, tmp_path: Path) -> None:
    """The rotor with osp:StepSizeHint 2 H steps every other base step by 2 H, sampled at those
    points only; fed by the closed-form forcing it equals our master at 2 H."""
    rig = copy.deepcopy(RIG)
    rig["step_size_hints"] = {"rotor": 2 * rig["step"]}
    ex = CosimExecution.from_ssp_file(str(sspmod.build(fmu_dir, tmp_path / "decimated.ssp", rig)))
    T = 100.0
    lc = _run(ex, ["rotor.q1", "forcing.phi"], T, round(T / rig["step"]))
    assert len(lc["rotor.q1"][1]) == round(T / (2 * rig["step"])) + 1
    assert len(lc["forcing.phi"][1]) == round(T / rig["step"]) + 1
    mine = ours(fmu_dir, rig, T, 2 * rig["step"], ["rotor.q1"])
    assert _compare({"rotor.q1": lc["rotor.q1"]}, mine, ["rotor.q1"]) <= 1e-12


# --- fmpy.ssp -------------------------------------------------------------------------
def test_fmpy_reads_the_ssp_file(fmu_dir: Path, ssp: Path) -> None:
    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(ssp))  # validates against the SSP 1.0 schema
    comps = {c.name: c for c in ssd.system.elements}
    assert {n: c.source for n, c in comps.items()} == {
        n: f"resources/{model}.fmu" for n, (model, _) in RIG["components"].items()}
    assert sorted((f"{c.startElement}.{c.startConnector}", f"{c.endElement}.{c.endConnector}")
                  for c in ssd.system.connections) == sorted(RIG["connections"])
    for name, (model, params) in RIG["components"].items():
        (values,) = comps[name].parameterBindings[0].parameterValues
        assert values.name == RIG["name"]  # one name for every component's set (ecos)
        got = {p.name: p.value for p in values.parameters}
        starts = {v.name: v.start for v in read_model_description(
            str(fmu_dir / f"{model}.fmu")).modelVariables}
        # every parameter but the Strings equal to the FMU's start (no binding needed)
        expected = {p: sspmod.literal(v) for p, v in params.items()
                    if not (isinstance(v, str) and v == starts[p])}
        assert got == expected and len(expected) >= len(params) - 2


def _fmpy_parameter_set(ssp: Path, fmu_dir: Path):
    """The SSD's bindings as the typed, prefixed parameter_set simulate_ssp needs; String
    parameters (unsupported by fmpy.ssp) must equal the FMU defaults, so dropping them is
    harmless here."""
    from fmpy import read_model_description
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

    ps = ParameterSet(name="RotorRig")
    for comp in read_ssd(str(ssp)).system.elements:
        model = RIG["components"][comp.name][0]
        starts = {v.name: v.start for v in
                  read_model_description(str(fmu_dir / f"{model}.fmu")).modelVariables}
        for p in comp.parameterBindings[0].parameterValues[0].parameters:
            if p.type == "String":
                assert p.value == starts[p.name], (comp.name, p.name)
                continue
            q = Parameter(name=f"{comp.name}.{p.name}")
            q.type = p.type
            q.value = {"Real": float, "Integer": int,
                       "Boolean": lambda s: s.strip().lower() in ("true", "1")}[p.type](p.value)
            ps.parameters.append(q)
    return ps


def test_fmpy_simulates_the_ssp_file(fmu_dir: Path, ssp: Path) -> None:
    """fmpy.ssp on RotorRig.ssp equals our master with init_exchange=False once its rows are
    stamped at the end of their step: to 1e-12 (seen 2.8e-13: its FMUs accumulate time)."""
    from fmpy.ssp.simulation import simulate_ssp

    T, H = 100.0, RIG["step"]
    fm = simulate_ssp(str(ssp), stop_time=T, step_size=H,
                      parameter_set=_fmpy_parameter_set(ssp, fmu_dir))
    # outputs only: fmpy records an input connector with the value exchanged after the step
    # (for the next one), our master the value the FMU stepped with
    outs = ["rotor.q1", "rotor.q2", "rotor.energy", "forcing.phi"]
    mine = ours(fmu_dir, RIG, T, H, outs, init_exchange=False)
    assert len(fm) in (len(mine) - 1, len(mine))  # time += H may add one step at the end
    n = len(mine) - 1
    fm = fm[:n]
    assert np.allclose(fm["time"] + H, mine["time"][1:], rtol=0, atol=1e-9)
    for o in outs:
        scale = np.abs(mine[o]).max()
        assert np.abs(fm[o] - mine[o][1:]).max() <= 1e-12 * scale, o
    # and the difference the missing initial exchange makes (the first step without forcing)
    full = ours(fmu_dir, RIG, T, H, ["rotor.q1"])
    assert np.abs(full["rotor.q1"][1:] - fm["rotor.q1"]).max() > 1e-3
