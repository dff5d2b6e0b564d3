"""The FMI 3.0 build (``build_fmu.py --fmi-version 3``): the same slaves over the same C core,
through FMI 3.0's entry layer. Every FMU validates against the FMI 3.0 schema, and fmpy's
simulate_fmu gives its outputs bit for bit as the FMI 2.0 build of the same sources on the same
inputs (one process, one BLAS: the same arithmetic); the FMI 3.0 instance names FMI 3.0's calls
and states in its messages, refuses what it does not do, keeps a refused call without effect,
and restores serialized FMU states exactly."""

from __future__ import annotations

import ctypes
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.util import read_csv
from fmpy.validation import validate_fmu

from georotor.build.fmu import all_models
from georotor.build.systems import variants

ROOT = Path(__file__).resolve().parent.parent
# fmpy's simulate_fmu of FMUs without a models/<Model>/ reference: this many default steps
STEPS = 200


# the ported variants' FMI 3.0 port arrays (tests/test_fmu_ports3.py), after q
PORTED = {v.name for v in variants()}
PORT_ARRAYS = ["port_x", "port_v", "port_F", "port_K", "port_C"]
# FMI 3.0-only scalars (FERotor's early return)
EVENT_INPUTS = {"event_speed", "event_radius"}


def fmus(d: Path) -> list[str]:
    return sorted(p.stem for p in d.glob("*.fmu"))


def run_options(model: str, fmu: Path) -> dict:
    """The cross-check reference's experiment and input where the model has them, else the
    default experiment cut to STEPS steps (inputs at their start values)."""
    here = ROOT / "models" / model
    opt = here / f"{model}_ref.opt"
    if opt.is_file():
        o = dict(line.split(",") for line in opt.read_text().splitlines() if "," in line)
        kw = {"start_time": float(o["StartTime"]), "stop_time": float(o["StopTime"]),
              "step_size": float(o["StepSize"]), "output_interval": float(o["StepSize"])}
        inp = here / f"{model}_in.csv"
        if inp.is_file():
            kw["input"] = read_csv(str(inp))
        return kw
    de = read_model_description(str(fmu)).defaultExperiment
    h = float(de.stepSize)
    start = float(de.startTime or 0.0)
    return {"start_time": start, "stop_time": start + STEPS * h, "step_size": h,
            "output_interval": h}


def test_every_fmu_is_built_as_fmi3(fmu_dir: Path, fmu3_dir: Path) -> None:
    assert fmus(fmu3_dir) == fmus(fmu_dir)
    for name in fmus(fmu3_dir):
        fmu = fmu3_dir / f"{name}.fmu"
        assert validate_fmu(str(fmu)) == []  # the FMI 3.0 schema and fmpy's rules
        md = read_model_description(str(fmu))
        assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == name
        with zipfile.ZipFile(fmu) as z:
            assert f"binaries/x86_64-linux/{name}.so" in z.namelist()
        md2 = read_model_description(str(fmu_dir / f"{name}.fmu"))
        # the same variables: names, value references, causalities, starts (and FMI 3.0's
        # own: time, the array outputs, the early-return events, tests/test_early_return.py)
        same = [(v.name, v.valueReference, v.causality, v.variability, v.start)
                for v in md2.modelVariables]
        assert [(v.name, v.valueReference, v.causality, v.variability, v.start)
                for v in md.modelVariables
                if v.causality != "independent" and not v.dimensions
                and v.name not in EVENT_INPUTS] == same
        arrays = [v.name for v in md.modelVariables if v.dimensions]
        assert arrays == (["q"] if name.startswith("FERotor") else []) + (
            PORT_ARRAYS if name in PORTED else [])
        assert md.guid != md2.guid  # another FMU: its own instantiation token


@pytest.mark.parametrize("model", all_models() + [v.name for v in variants()])
def test_outputs_bit_identical_to_fmi2(fmu_dir: Path, fmu3_dir: Path, model: str) -> None:
    f2, f3 = fmu_dir / f"{model}.fmu", fmu3_dir / f"{model}.fmu"
    kw = run_options(model, f2)
    r2 = simulate_fmu(str(f2), fmi_type="CoSimulation", **kw)
    r3 = simulate_fmu(str(f3), fmi_type="CoSimulation", **kw)
    # the FMI 3.0 build's own outputs besides (FERotor's array q, a variant's port arrays)
    extra = (("q",) if model.startswith("FERotor") else ()) + (
        ("port_x", "port_v") if model in PORTED else ())
    assert r3.dtype.names == r2.dtype.names + extra and len(r2) == len(r3) > 10
    for name in r2.dtype.names:
        assert np.array_equal(r2[name], r3[name]), name
    # and the run did something: some output moved
    assert any(np.ptp(r2[n]) > 0 for n in r2.dtype.names[1:])


# --- one FMI 3.0 instance through fmpy's FMU3Slave --------------------------------------
class Instance:
    def __init__(self, fmu: Path, where: Path) -> None:
        self.md = read_model_description(str(fmu))
        self.dir = extract(str(fmu), unzipdir=str(where))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str]] = []
        self.s = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                           modelIdentifier=self.md.coSimulation.modelIdentifier,
                           instanceName="fmi3")

        def logger(env, status, category, message) -> None:
            self.log.append((status, message.decode()))

        self.s.instantiate(logMessage=logger)

    def status(self, fn, *args) -> int:
        """The status of a raw fmi3 call (fmpy's wrappers raise on an error; here it is the
        result): floats passed as doubles, ints as size_t."""
        conv = [ctypes.c_double(a) if isinstance(a, float) else ctypes.c_size_t(a)
                if isinstance(a, int) and not isinstance(a, bool) else
                ctypes.c_bool(a) if isinstance(a, bool) else a for a in args]
        return getattr(self.s.dll, fn)(self.s.component, *conv)

    def close(self) -> None:
        self.s.freeInstance()
        self.s.freeLibrary()


@pytest.fixture
def rotor(fmu3_dir: Path, tmp_path: Path):
    inst = Instance(fmu3_dir / "JeffcottRotor.fmu", tmp_path)
    yield inst
    inst.close()


def _vrs(*vr: int):
    return (ctypes.c_uint32 * len(vr))(*vr)


def test_messages_name_fmi3_calls_and_states(rotor: Instance) -> None:
    out = (ctypes.c_double * 1)()
    # a step before initialization: refused, in FMI 3.0's names
    assert rotor.status("fmi3DoStep", 0.0, 0.1, False, ctypes.byref(ctypes.c_bool()),
                        ctypes.byref(ctypes.c_bool()), ctypes.byref(ctypes.c_bool()),
                        ctypes.byref(ctypes.c_double())) == 3
    assert rotor.log[-1] == (3, "fmi3DoStep is not allowed in state 'Instantiated' (allowed "
                                "in: Step Mode)")
    # a get of a Float64 in Instantiated
    assert rotor.status("fmi3GetFloat64", _vrs(rotor.vr["q1"]), 1, out, 1) == 3
    assert rotor.log[-1][1].startswith("fmi3GetFloat64 is not allowed in state 'Instantiated'")
    # types no variable has, and what the FMU does not do
    assert rotor.status("fmi3GetInt8", _vrs(0), 1, (ctypes.c_int8 * 1)(), 1) == 3
    assert rotor.log[-1][1] == "fmi3GetInt8: this FMU has no Int8 variables (valueReference 0)"
    assert rotor.status("fmi3EnterEventMode") == 3
    assert "no event mode" in rotor.log[-1][1]
    assert not any("fmi2" in m for _, m in rotor.log)


def test_a_refused_set_has_no_effect_and_names_the_variable(rotor: Instance) -> None:
    s, vr = rotor.s, rotor.vr
    s.enterInitializationMode(startTime=0.0)
    before = s.getFloat64([vr["m"]])
    assert rotor.status("fmi3SetFloat64", _vrs(vr["m"]), 1, (ctypes.c_double * 1)(-1.0), 1) == 3
    msg = rotor.log[-1][1]
    assert msg.startswith("fmi3SetFloat64: m") and "fmi2" not in msg
    assert s.getFloat64([vr["m"]]) == before
    s.exitInitializationMode()
    # a parameter after initialization: FMI 3.0's state names
    assert rotor.status("fmi3SetFloat64", _vrs(vr["m"]), 1, (ctypes.c_double * 1)(2.0), 1) == 3
    assert "cannot be set in state 'Step Mode' (allowed in: Instantiated, Initialization " \
           "Mode)" in rotor.log[-1][1]
    # nValues must be the referenced variables' count of values (here scalars: one each)
    out = (ctypes.c_double * 2)()
    assert rotor.status("fmi3GetFloat64", _vrs(vr["q1"]), 1, out, 2) == 3
    assert rotor.log[-1][1] == ("fmi3GetFloat64: nValues is 2, but the 1 variables referenced "
                                "have 1 values")


def test_serialized_state_restores_the_run_exactly(rotor: Instance) -> None:
    s, vr = rotor.s, rotor.vr
    outs = [vr[n] for n in ("q1", "q2", "p1", "p2")]
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    t, h = 0.0, 0.1
    for _ in range(10):
        s.doStep(t, h)
        t += h
    blob = s.serializeFMUState(s.getFMUState())
    ahead = []
    for k in range(10):
        s.doStep(t + k * h, h)
        ahead.append(s.getFloat64(outs))
    state = s.deserializeFMUState(blob)
    s.setFMUState(state)
    s.freeFMUState(state)
    again = []
    for k in range(10):
        s.doStep(t + k * h, h)
        again.append(s.getFloat64(outs))
    assert again == ahead and ahead[0] != ahead[-1]
    # lastSuccessfulTime is the FMU's time after the step; time is readable as a Float64
    last = ctypes.c_double()
    flags = [ctypes.c_bool(True) for _ in range(3)]
    assert rotor.status("fmi3DoStep", t + 10 * h, h, False, *(ctypes.byref(f) for f in flags),
                        ctypes.byref(last)) == 0
    assert last.value == t + 10 * h + h and not any(f.value for f in flags)
    assert s.getFloat64([vr["q1"], len(rotor.md.modelVariables) - 1]) == [
        s.getFloat64([vr["q1"]])[0], last.value]


# --- the cross-check tree's FMI 3.0 branch -----------------------------------------------
CROSSCHECK = ("DCMotor", "FERotor", "JeffcottRotor", "LinearBearing", "SpeedProfile",
              "UnbalanceForcing")


@pytest.fixture(scope="module")
def vendor3(fmu3_dir: Path, tmp_path_factory) -> Path:
    """fmus/3.0/cs/x86_64-linux/georotor/<version>/<Model>/: the FMI 3.0 FMU beside the same
    reference files and ReadMe.md as the 2.0 branch (tests/test_crosscheck.py)."""
    import shutil

    import georotor

    root = tmp_path_factory.mktemp("crosscheck3")
    tree = root / "fmus" / "3.0" / "cs" / "x86_64-linux" / "georotor" / georotor.__version__
    for m in CROSSCHECK:
        d = tree / m
        d.mkdir(parents=True)
        shutil.copy(fmu3_dir / f"{m}.fmu", d)
        for f in (ROOT / "models" / m).glob(f"{m}_*"):
            shutil.copy(f, d)
        shutil.copy(ROOT / "models" / m / "README.md", d / "ReadMe.md")
    return tree


@pytest.mark.parametrize("model", CROSSCHECK)
def test_the_fmi3_branch_passes_the_cross_check_rules(vendor3: Path, model: str) -> None:
    """fmpy's validate_test_fmu finds no problem, and the run passes as fmpy's cross-check
    runner judges one (validate_result 0: no sample outside the reference's band; the runner
    itself skips FMI 3.0 folders, so its criterion is applied here)."""
    from fmpy.cross_check.validate_vendor_repo import validate_test_fmu
    from fmpy.util import validate_result

    d = vendor3 / model
    assert validate_test_fmu(str(d)) == []
    fmu = d / f"{model}.fmu"
    ref = read_csv(str(d / f"{model}_ref.csv"))
    kw = run_options(model, fmu)
    res = simulate_fmu(str(fmu), output=list(ref.dtype.names[1:]), **kw)
    assert validate_result(result=res, reference=ref) == 0


# --- arrays: FERotor's q -------------------------------------------------------------------
PROBE_NODE = 1


@pytest.mark.parametrize("model", ["FERotor", "FERotor_rotor_example_with_damping"])
def test_q_holds_every_nodal_displacement(fmu_dir: Path, fmu3_dir: Path, model: str,
                                          tmp_path: Path) -> None:
    """FERotor's FMI 3.0 array output q: ndof elements (a Dimension of the model's ndof), the
    state's generalized coordinates: at the probe node, x and y are the probe outputs bit for
    bit (x of node k is dof dpn k, y dof dpn k + 1; dpn 4 or 6 dofs per node); in one call
    with scalars around it; refused as a set and with a wrong nValues; the FMI 2.0 build has
    no q."""
    assert "q" not in {v.name for v in read_model_description(
        str(fmu_dir / f"{model}.fmu")).modelVariables}
    inst = Instance(fmu3_dir / f"{model}.fmu", tmp_path)
    try:
        (q,) = [v for v in inst.md.modelVariables if v.name == "q"]
        (dim,) = q.dimensions
        ndof = int(dim.start)
        (dpn,) = [d for d in (4, 6) if ndof % d == 0]
        s, vr = inst.s, inst.vr
        s.enterInitializationMode(startTime=0.0)
        s.setInt32([vr["probe_node"]], [PROBE_NODE])
        s.exitInitializationMode()
        assert s.getInt32([vr["ndof"]]) == [ndof]
        t, h = 0.0, 0.001
        for _ in range(20):
            s.doStep(t, h)
            t += h
        values = s.getFloat64([q.valueReference], ndof)
        assert len(values) == ndof and max(abs(x) for x in values) > 0
        px, py = s.getFloat64([vr["probe_x"], vr["probe_y"]])
        assert [px, py] == values[dpn * PROBE_NODE:dpn * PROBE_NODE + 2]
        both = s.getFloat64([vr["probe_x"], q.valueReference, vr["probe_y"]], ndof + 2)
        assert both == [px, *values, py]
        out = (ctypes.c_double * (ndof + 1))()
        assert inst.status("fmi3GetFloat64", _vrs(q.valueReference), 1, out, ndof + 1) == 3
        assert inst.log[-1][1] == (f"fmi3GetFloat64: nValues is {ndof + 1}, but the 1 variables "
                                   f"referenced have {ndof} values")
        vals = (ctypes.c_double * ndof)()
        assert inst.status("fmi3SetFloat64", _vrs(q.valueReference), 1, vals, ndof) == 3
        assert inst.log[-1][1] == "fmi3SetFloat64: 'q' cannot be set (an output)"
    finally:
        inst.close()


def test_a_model_of_another_size_is_refused(fmu3_dir: Path, tmp_path: Path) -> None:
    """q's Dimension is fixed at build: FERotor with a model of another ndof is refused at
    exitInitializationMode, naming q and both sizes, and stays in Initialization Mode."""
    inst = Instance(fmu3_dir / "FERotor.fmu", tmp_path)
    try:
        (q,) = [v for v in inst.md.modelVariables if v.name == "q"]
        ndof = int(q.dimensions[0].start)
        s, vr = inst.s, inst.vr
        s.enterInitializationMode(startTime=0.0)
        s.setString([vr["model"]], ["compressor_example"])
        assert inst.status("fmi3ExitInitializationMode") == 3
        msg = inst.log[-1][1]
        assert msg.startswith(f"fmi3ExitInitializationMode: q: this FMU declares {ndof} "
                              "elements") and "the model gives" in msg
        s.setString([vr["model"]], ["rotor_example"])  # still in Initialization Mode
        s.exitInitializationMode()
    finally:
        inst.close()


def test_a_model_of_its_own_has_q_of_its_size(tmp_path: Path) -> None:
    """``georotor build-fmu --model M --fmi-version 3`` (no ports): the FERotor FMU carrying
    M, its q of M's ndof elements (FMI 3.0 sizes an array at build here: see docs/fmi3.md), the
    probe's x and y among them at the model's dof numbering (x of node k is dof dpn k)."""
    from georotor.build import fmu as build
    from georotor.build.variants import variant
    from georotor.rotor.fedata import load

    v = variant("rotor_example_with_damping", None, "RotorOwn")
    build.build(tmp_path, models=[], variants=(v,), fmi_version=3)
    path = tmp_path / "RotorOwn.fmu"
    md = read_model_description(str(path))
    names = {x.name: x for x in md.modelVariables}
    fe = load("rotor_example_with_damping")
    assert "model" not in names and "port1_x" not in names and "event_radius" not in names
    assert int(names["q"].dimensions[0].start) == fe.ndof
    res = simulate_fmu(str(path), stop_time=0.02, output_interval=1e-3, output=[
        "probe_x", "probe_y", "q"])
    dpn, node = fe.dofs_per_node, fe.defaults["probe_node"]
    q = np.asarray(res["q"])
    assert q.shape == (21, fe.ndof)
    assert np.array_equal(q[:, dpn * node], res["probe_x"])
    assert np.array_equal(q[:, dpn * node + 1], res["probe_y"])
    assert np.max(np.abs(res["probe_x"])) > 0
