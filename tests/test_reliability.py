"""Bad input and bounds (issue 11): no non-finite output with fmi2OK, a refused call has no
effect, bounded memory, state blobs checked for consistency (and valid ones accepted), and
no value of any variable of any FMU reaching an "internal error". In-process (the slaves as
the C layer drives them); each case of the issue is reproduced first, as it was reported.
(Long steps: tests/test_long_steps.py; the time tolerance: tests/test_fmi_slave.py.)"""

from __future__ import annotations

import io
import json
import math
import struct
import tracemalloc
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmuhelp import ERROR, InProcess
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.lib import format as npformat

from georotor.build.fmu import all_models
from georotor.core.cache import LRU, MEMORY_FRACTION, available_memory, memory_budget
from georotor.errors import GeorotorError
from georotor.rotor import fedata
from georotor.rotor.fe import FERotorModel
from georotor.rotor.model import STEP_MAP_SHARE, jeffcott_model

MODELS = tuple(all_models())  # every FMU the build makes (a new one is covered at once)


# the FERotor variant with ports that the systems use (georotor.build.systems)
PORTED = "FERotor_rotor_example_with_damping"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, InProcess]:
    from georotor.build.systems import variants

    where = tmp_path_factory.mktemp("md")
    out = {m: InProcess(m, where) for m in MODELS}
    (v,) = [v for v in variants() if v.name == PORTED]
    out[PORTED] = InProcess(v.slave_class(), where)
    return out


def outputs(fmu: InProcess) -> list[str]:
    return [v.name for v in fmu.md.modelVariables
            if v.causality == "output" and v.type == "Real"]


# --- item 2: no inf or NaN with fmi2OK --------------------------------------------------
# (FMU, values set before initialization, inputs set after it, the call that must be refused,
#  what its message must name: the outputs and the cause)
NON_FINITE = {
    "UnbalanceForcing Omega = 1e160": ("UnbalanceForcing", {"Omega": 1e160}, {}, "init",
                                       ("F1 = -inf", "Omega = 1e+160")),
    "UnbalanceForcing Omega = 1e308": ("UnbalanceForcing", {"Omega": 1e308}, {}, "init",
                                       ("F1 = -inf", "Omega = 1e+308")),
    "SpeedProfile table 0 0; 1e-300 1e10": ("SpeedProfile", {"table": "0 0; 1e-300 1e10"}, {},
                                            "param", ("table", "acceleration", "inf")),
    "LinearBearing Kxx = 1e308, x = 10": ("LinearBearing", {"Kxx": 1e308}, {"x": 10.0}, "input",
                                          ("Fx = -inf", "Kxx = 1e+308")),
    "JeffcottRotor q1 = 1e160": ("JeffcottRotor", {"q1": 1e160}, {}, "init",
                                 ("energy = inf", "q1 = 1e+160")),
    "FERotor Fx = 1e160": ("FERotor", {"method": "midpoint"}, {"Fx": 1e160}, "step",
                           ("energy = nan", "Fx = 1e+160")),
    "FERotor exact Fx = 1e160": ("FERotor", {"method": "exact"}, {"Fx": 1e160}, "step",
                                 ("energy = nan", "Fx = 1e+160")),
    "JeffcottRotor exact q1 = 1e160": ("JeffcottRotor", {"q1": 1e160, "method": "exact"}, {},
                                       "init", ("energy = inf", "q1 = 1e+160")),
    "DCMotor k_t = 1e300, shaft_speed = 1e10": ("DCMotor", {"k_t": 1e300},
                                                {"shaft_speed": 1e10}, "input",
                                                ("back_emf = inf", "k_t = 1e+300")),
    "DCMotor L = 1e-300, V = 1e308": ("DCMotor", {"L": 1e-300}, {"V": 1e308}, "step",
                                      ("current", "double range", "L = 1e-300")),
}


@pytest.mark.parametrize("case", sorted(NON_FINITE))
def test_non_finite_results_are_refused_naming_outputs_and_cause(fmus, case: str) -> None:
    """Each case of the issue's table (all returned fmi2OK with an inf or NaN output): now
    fmi2Error naming the outputs and the parameter or input that caused them; the instance
    stays as it was (its outputs, its time) and goes on like a clean one."""
    model, params, inputs, where, match = NON_FINITE[case]
    fmu = fmus[model]
    names = outputs(fmu)
    with fmu.instance() as inst, fmu.instance() as clean:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        if where == "param":  # a parameter refused when it is set
            name, value = next(iter(params.items()))
            inst.refused(lambda: inst.set(**{name: value}), match=match)
            params = {}
        inst.set(**params)
        if where == "init":
            inst.refused(inst.slave.exitInitializationMode, match=match)
            return  # still in initialization mode: test_a_refused_initialization_...
        inst.slave.exitInitializationMode()
        clean.init(**params)
        before = inst.get(*names)
        if where == "input":
            name, value = next(iter(inputs.items()))
            inst.refused(lambda: inst.set(**{name: value}), match=match)
        elif where == "step":
            inst.set(**inputs)
            inst.refused(inst.slave.doStep, 0.0, 1e-3, match=match)
            inst.set(**{k: 0.0 for k in inputs})
        assert inst.get(*names) == before and inst.slave.getRealStatus(2) == 0.0
        for k in range(3):
            inst.slave.doStep(k * 1e-3, 1e-3)
            clean.slave.doStep(k * 1e-3, 1e-3)
        assert inst.get(*names) == clean.get(*names)
        assert all(math.isfinite(v) for v in inst.get(*names))


def test_a_refused_initialization_stays_in_initialization_mode(fmus) -> None:
    """JeffcottRotor q1 = 1e160: exitInitializationMode refused; correct q1 and go on."""
    fmu = fmus["JeffcottRotor"]
    with fmu.instance() as inst, fmu.instance() as clean:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(q1=1e160)
        inst.refused(inst.slave.exitInitializationMode, match="energy = inf")
        inst.refused(lambda: inst.get("energy"), match="energy = inf")
        inst.set(q1=0.5)
        inst.slave.exitInitializationMode()
        clean.init(q1=0.5)
        assert inst.run(0.1, 20) == clean.run(0.1, 20)


# --- item 4: a refused call has no effect -----------------------------------------------
def test_the_issues_refused_step_now_refused_at_initialization(fmus) -> None:
    """(The issue: UnbalanceForcing Omega = 1e308, doStep(0, 10) gave "math domain error"
    with the FMU's time already 10.) Its outputs are not finite at t = 0 already: refused at
    exitInitializationMode, in initialization mode still."""
    fmu = fmus["UnbalanceForcing"]
    with fmu.instance() as inst:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(Omega=1e308)
        inst.refused(inst.slave.exitInitializationMode, match=("F1", "Omega = 1e+308"))
        inst.set(Omega=1.0)
        inst.slave.exitInitializationMode()
        inst.slave.doStep(0.0, 10.0)
        assert inst.slave.getRealStatus(2) == 10.0


def test_a_step_refused_by_its_outputs_has_no_effect(fmus) -> None:
    """UnbalanceForcing at rest with alpha = 1e300: finite outputs at t = 0, phi_dot^2
    overflows at t = 10. doStep(0, 10) is refused naming F1 and alpha; the time stays 0, the
    outputs are those at 0, and a retry at t = 0 is accepted."""
    fmu = fmus["UnbalanceForcing"]
    names = outputs(fmu)
    with fmu.instance() as inst:
        inst.init(Omega=0.0, alpha=1e300)
        before = inst.get(*names)
        assert all(math.isfinite(v) for v in before)
        inst.refused(inst.slave.doStep, 0.0, 10.0, match=("F1", "alpha = 1e+300"))
        assert inst.slave.getRealStatus(2) == 0.0 and inst.get(*names) == before
        inst.slave.doStep(0.0, 1e-160)
        assert inst.real("phi_dot") == 1e300 * 1e-160 and inst.slave.getRealStatus(2) == 1e-160


@pytest.mark.parametrize("method", ["midpoint", "exact"])
def test_a_rotor_step_refused_by_its_state_has_no_effect(fmus, method: str) -> None:
    """JeffcottRotor, a force input of 1e300 over a step of 1e10 s: the state overflows; the
    step is refused naming F1; the state and time are those before."""
    fmu = fmus["JeffcottRotor"]
    with fmu.instance() as inst:
        inst.init(method=method, h=1.0)
        inst.run(0.5, 4)
        before = inst.get(*outputs(fmu))
        inst.set(F1=1e300)
        inst.refused(inst.slave.doStep, 2.0, 1e10, match=("energy = inf", "F1 = 1e+300"))
        assert inst.get(*outputs(fmu)) == before and inst.slave.getRealStatus(2) == 2.0


# --- item 5: bounded memory ---------------------------------------------------------------
def _sparse_model(path: Path, ndof: int) -> None:
    """A large model that compresses to almost nothing (diagonal matrices)."""
    eye = np.eye(ndof)
    np.savez_compressed(path, M=eye, K=1e6 * eye, C=np.zeros((ndof, ndof)),
                        G=np.zeros((ndof, ndof)), dofs_per_node=4,
                        node_positions=np.arange(ndof // 4, dtype=float))


def _declared_model(path: Path, ndof: int) -> None:
    """An .npz whose M declares ndof x ndof doubles in its header but holds no data: a file
    that would be read until memory runs out if its header were believed."""
    header = {"descr": "<f8", "fortran_order": False, "shape": (ndof, ndof)}
    with zipfile.ZipFile(path, "w") as zf:
        for key in ("M", "K", "C", "G"):
            with zf.open(f"{key}.npy", "w") as f:
                np.lib.format.write_array_header_1_0(f, header)
                f.write(b"\0" * 64)


def test_a_model_beyond_the_memory_budget_is_refused_before_it_is_read(fmus,
                                                                       tmp_path: Path) -> None:
    """(The issue: a 520 KB file of 4000 dofs took 1.7 GB in exitInitializationMode, one
    declaring tens of GB was read until the OOM killer.) The need is read from the .npy
    headers and compared with the budget first: refused naming both, with nothing read
    (tracemalloc: far less than one of its matrices, 128 MB at 4000 dofs)."""
    small, huge = tmp_path / "small_big.npz", tmp_path / "declared.npz"
    _sparse_model(small, 4000)
    _declared_model(huge, 100_000)  # 80 GB a matrix
    fmu = fmus["FERotor"]
    for path, budget in ((small, 1e8), (huge, 0.0)):
        with fmu.instance() as inst:
            inst.slave.setupExperiment(startTime=0.0)
            inst.slave.enterInitializationMode()
            inst.set(model=str(path), memory_budget=budget)
            tracemalloc.start()
            try:
                text = inst.refused(inst.slave.exitInitializationMode,
                                    match=("needs about", "more than the memory budget"))
                peak = tracemalloc.get_traced_memory()[1]
            finally:
                tracemalloc.stop()
            assert peak < 20e6, peak
            assert ("of the available memory" in text) == (budget == 0)
    need, n = fedata.memory_need(huge)
    assert n == 100_000 and need > 4 * 8e10


def test_the_memory_budget_is_half_the_available_memory_and_a_parameter_raises_it(
        fmus, tmp_path: Path) -> None:
    """Default: MEMORY_FRACTION of /proc/meminfo's MemAvailable. A 400-dof model within the
    default is refused under a 1 MB budget and accepted when the parameter raises it."""
    with open("/proc/meminfo") as f:
        avail = next(int(line.split()[1]) * 1024 for line in f if line.startswith("MemAvail"))
    assert abs(available_memory() - avail) < 0.1 * avail  # (other processes run meanwhile)
    assert memory_budget() == pytest.approx(MEMORY_FRACTION * available_memory(), rel=0.1)
    assert memory_budget(5e9) == 5e9
    path = tmp_path / "m400.npz"
    _sparse_model(path, 400)
    need = fedata.memory_need(path, method="auto")[0]  # the default method's
    fmu = fmus["FERotor"]
    for budget, ok in ((1e6, False), (2 * need, True)):
        with fmu.instance() as inst:
            inst.slave.setupExperiment(startTime=0.0)
            inst.slave.enterInitializationMode()
            inst.set(model=str(path), memory_budget=budget, probe_node=0, unbalance_node=0,
                     force_node=0, h=1e-3)
            if ok:
                inst.slave.exitInitializationMode()
                inst.slave.doStep(0.0, 1e-3)
            else:
                inst.refused(inst.slave.exitInitializationMode, match="memory_budget")


@pytest.mark.parametrize("method,H,h", [("midpoint", 1e-3, 1e-4), ("midpoint", 1e-4, 1e-4),
                                        ("gauss4", 1e-3, 1e-4), ("exp-strang", 1e-3, 1e-4),
                                        ("gyro-strang", 1e-3, 1e-6), ("exact", 1e-2, 1e-4),
                                        ("runup", 1e-4, 1e-4)])
def test_the_memory_estimate_is_above_what_a_model_takes(tmp_path: Path, method: str,
                                                         H: float, h: float) -> None:
    """The estimate (arrays from the headers plus fedata.work_matrices) against tracemalloc's
    peak over load, build and a first step (dense and sparse midpoint, RK, splittings, the
    exact flow, a run-up's first step: drive = true)."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from fe_memory import measure, synthetic_model

    path = tmp_path / "m.npz"
    synthetic_model(160, str(path))
    peak, _ = measure(str(path), method, H, h)
    need = fedata.memory_need(path, method=method, drive=method == "runup")[0]
    assert peak <= need


def test_the_lru_is_bounded_by_bytes() -> None:
    """The step-map cache: evicts the least recently used beyond max_bytes (keeping at least
    the one just put); RotorModel's is bounded by STEP_MAP_SHARE of the budget."""
    c = LRU(64, max_bytes=3000)
    for k in range(5):
        c.put(k, np.zeros(100))  # 800 bytes each
    assert len(c) == 3 and c.bytes == 2400 and 0 not in c and 4 in c
    c.get(2)
    c.put(5, np.zeros(100))
    assert 2 in c and 3 not in c
    c.put(6, np.zeros(1000))  # larger than the budget alone: kept, alone
    assert len(c) == 1 and 6 in c and c.bytes == 8000
    model = jeffcott_model()
    assert model.cache.max_bytes == pytest.approx(STEP_MAP_SHARE * memory_budget(), rel=0.1)


# --- issue 23: FE model files cannot bypass the memory budget -------------------------------
# Each class of hostile model file the issue found, and the like of them, built here small on
# disk (a matrix of zeros and ones and a header of spaces deflate to almost nothing).
BIG = 2000  # dofs of the hostile files' large matrix: 8 BIG^2 bytes = 32 MB, its need with the
#             working matrices far above BUDGET, and small enough for the unchanged code,
#             which read it, to run the tests
BUDGET = 1e7  # [bytes] far below BIG's need, far above a 4-dof model's
# A refusal must come before the large matrix is read: a quarter of it is more than the
# checks and the files' small members take.
PEAK = 2 * BIG * BIG
BOMB = 50_000_000  # spaces in the header bomb: read whole, it alone is beyond PEAK and BUDGET


def _small(n: int = 4) -> list[tuple[str, np.ndarray]]:
    """The members of a valid model of n dofs (diagonal: any n deflates to almost nothing)."""
    eye = np.eye(n)
    return [("M.npy", eye), ("K.npy", 1e6 * eye), ("C.npy", 0 * eye), ("G.npy", 0 * eye),
            ("dofs_per_node.npy", np.int64(4)),
            ("node_positions.npy", np.arange(n // 4, dtype=float))]


def _head(shape, descr: str = "<f8", version: tuple[int, int] = (1, 0)) -> bytes:
    """A .npy header declaring ``shape`` with no data after it."""
    buf = io.BytesIO()
    d = {"descr": descr, "fortran_order": False, "shape": shape}
    write = {(1, 0): npformat.write_array_header_1_0, (2, 0): npformat.write_array_header_2_0}
    write[version](buf, d)
    return buf.getvalue()


def _bomb(version: tuple[int, int], length: int):
    """A .npy member whose header length field declares ``length`` bytes, all spaces."""
    def write(f) -> None:
        f.write(npformat.magic(*version) + struct.pack("<H" if version == (1, 0) else "<I",
                                                       length))
        chunk = b" " * (1 << 20)
        for k in range(0, length, len(chunk)):
            f.write(chunk[:length - k])
    return write


def _text(header: str) -> bytes:
    """A v1 .npy member whose header is ``header``, as it is."""
    raw = header.encode("latin1")
    return npformat.magic(1, 0) + struct.pack("<H", len(raw)) + raw


def _commented(name: str) -> zipfile.ZipInfo:
    """A member whose central directory record carries the longest comment zip allows."""
    info = zipfile.ZipInfo(name)
    info.comment = b"c" * 65535
    return info


def _zip(path: Path, members: list, compression: int = zipfile.ZIP_DEFLATED) -> Path:
    """An .npz of these (name, array, bytes or writer) members, in this order, duplicates
    kept."""
    with warnings.catch_warnings(), zipfile.ZipFile(path, "w", compression) as zf:
        warnings.simplefilter("ignore")  # zipfile warns of a duplicate name; it is the point
        for name, data in members:
            with zf.open(name, "w") as f:
                if isinstance(data, np.ndarray | np.generic):
                    npformat.write_array(f, np.asanyarray(data), allow_pickle=False)
                elif isinstance(data, bytes):
                    f.write(data)
                else:
                    data(f)
    return path


def _without(members: list, name: str) -> list:
    return [(k, v) for k, v in members if k != name]


def _zero() -> list:
    z = np.zeros((0, 0))
    return [("M.npy", z), ("K.npy", z), ("C.npy", z), ("G.npy", z),
            ("dofs_per_node.npy", np.int64(4)), ("node_positions.npy", np.zeros(0))]


# name: (the members, what the refusal must say). The issue's cases first.
HOSTILE = {
    "duplicate M.npy, the large one last": (
        lambda: _small() + [("M.npy", np.eye(BIG))],
        ("model['M']", "2 members", "'M.npy', 'M.npy'")),
    "M.npy and M": (lambda: _small() + [("M", np.eye(BIG))],
                    ("model['M']", "2 members", "'M.npy', 'M'")),
    "a negative size in a never-read key": (
        lambda: _small(BIG) + [("bearing_tags.npy", _head((-10**13,)))],
        ("model['bearing_tags']", "negative")),
    "a v2 header bomb": (lambda: _without(_small(), "M.npy") + [("M.npy", _bomb((2, 0), BOMB))],
                         ("model['M']", "header of 50000000 bytes", "at most")),
    "0x0 matrices": (_zero, ("model['M']", "at least one dof")),
    "M of shape (10^200, 10^200)": (
        lambda: _without(_small(), "M.npy") + [("M.npy", _head((10**200, 10**200)))],
        ("model['M']", "at most")),
    # the like of them
    "a negative size in an unknown key": (
        lambda: _small(BIG) + [("modes.npy", _head((-10**13,)))], ("model['modes']", "negative")),
    "M of shape (-4, -4)": (
        lambda: _without(_small(), "M.npy") + [("M.npy", _head((-4, -4)) + bytes(128))],
        ("model['M']", "negative")),
    "a large unknown member": (lambda: _small() + [("modes.npy", _head((BIG, BIG)))],
                               ("needs about", "more than the memory budget")),
    "duplicate K.npy": (lambda: _small() + [("K.npy", np.eye(BIG))], ("model['K']", "2 members")),
    "duplicate unknown members": (lambda: _small() + [("x.npy", np.eye(4)), ("x", np.eye(4))],
                                  ("model['x']", "2 members")),
    "a v1 header beyond the cap": (
        lambda: _without(_small(), "M.npy") + [("M.npy", _bomb((1, 0), 65535))],
        ("model['M']", "header of 65535 bytes", "at most")),
    "a v3 header bomb": (lambda: _without(_small(), "M.npy") + [("M.npy", _bomb((3, 0), BOMB))],
                         ("model['M']", "version 3.0")),
    "a member that is not a .npy array": (lambda: _small() + [("notes", b"x" * 100)],
                                          ("model['notes']", "not a .npy array")),
    "a header nested beyond numpy's parser": (
        lambda: _without(_small(), "M.npy") + [("M.npy", _text("-" * 5000 + "1"))],
        ("model['M']", "not a .npy array")),
    "an unclosed header": (lambda: _without(_small(), "M.npy") + [("M.npy", _text("{"))],
                           ("model['M']", "not a .npy array")),
    "1500 members": (lambda: _small() + [(f"x{k}.npy", np.zeros(1)) for k in range(1500)],
                     ("model: the archive has 1506 members", "at most 1000")),
    "a central directory of long comments": (
        lambda: _small() + [(_commented(f"x{k}.npy"), np.zeros(1)) for k in range(5)],
        ("central directory", "at most")),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_model_files_are_refused_before_their_data_is_read(tmp_path: Path,
                                                                   case: str) -> None:
    """fedata.load with a budget: a GeorotorError naming the key and what is allowed, with
    nothing large read first (tracemalloc's peak below a quarter of the large matrix)."""
    members, match = HOSTILE[case]
    path = _zip(tmp_path / "hostile.npz", members())
    assert path.stat().st_size < 1e6
    tracemalloc.start()
    try:
        with pytest.raises(GeorotorError) as info:
            fedata.load(path, memory_budget=BUDGET)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    for m in match:
        assert m in str(info.value), str(info.value)
    assert peak < PEAK, peak


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_the_fmu_refuses_hostile_model_files(fmus, tmp_path: Path, case: str) -> None:
    """FERotor's model parameter with the path: fmi2Error with the message, never an internal
    error, nothing large read (tracemalloc)."""
    members, match = HOSTILE[case]
    path = _zip(tmp_path / "hostile.npz", members())
    with fmus["FERotor"].instance() as inst:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(model=str(path), memory_budget=BUDGET)
        tracemalloc.start()
        try:
            text = inst.refused(inst.slave.exitInitializationMode, match=match)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    assert "internal error" not in text and len(text) < 2000, text
    assert peak < PEAK, peak


def test_a_compression_np_savez_never_writes_is_refused(tmp_path: Path) -> None:
    """bzip2 and LZMA members: zipfile decompresses whatever a read gives them, unbounded by
    the bytes asked for; np.savez writes stored or deflated members only."""
    for method in (zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA):
        path = _zip(tmp_path / f"c{method}.npz", _small(), method)
        with pytest.raises(GeorotorError, match=r"model\['M'\].*compress"):
            fedata.load(path)
    fedata.load(_zip(tmp_path / "stored.npz", _small(), zipfile.ZIP_STORED))
    fedata.load(_zip(tmp_path / "deflated.npz", _small()))


# A crafted header: any version, any length field, any dict text (or none), data or not.
DIMS = st.one_of(st.sampled_from([0, 1, 4, -1, -4, 2**31, 2**63, 10**200, -10**13]),
                 st.integers(-2**70, 2**70))
DESCRS = st.sampled_from(["<f8", ">f8", "<i8", "|b1", "<U8", "|O", "|V8", "<c16", "<f4",
                          [("a", "<f8")], [("a", "<f8", (10**12,))], "<U2000000000", "x", 7])


@st.composite
def _crafted(draw) -> bytes:
    version = draw(st.sampled_from([(1, 0), (2, 0), (3, 0), (0, 9)]))
    if draw(st.booleans()):
        shape = draw(st.one_of(st.lists(DIMS, max_size=3).map(tuple), st.just([4, 4]),
                               st.just("(4, 4)")))
        d = {"descr": draw(DESCRS), "fortran_order": draw(st.sampled_from([False, True, 0])),
             "shape": shape}
        if draw(st.booleans()):
            d["extra"] = 1
        text = repr(d)
    else:
        text = draw(st.one_of(st.text(max_size=80), st.sampled_from(
            ["{", "-" * 5000 + "1", "(" * 300, "1" + "+1" * 3000, "{'shape': (4, 4)}"])))
    header = (text + " " * draw(st.integers(0, 64)) + "\n").encode("utf-8")
    wide = version != (1, 0)
    length = draw(st.one_of(st.just(len(header)),
                            st.integers(0, 2**32 - 1 if wide else 2**16 - 1)))
    return (npformat.MAGIC_PREFIX + bytes(version) + struct.pack("<I" if wide else "<H", length)
            + header + draw(st.binary(max_size=256)))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(["M", "K", "bearing_tags", "modes"]), member=_crafted())
def test_crafted_headers_give_a_model_or_a_named_refusal_within_the_budget(
        tmp_path_factory, key: str, member: bytes) -> None:
    """Any header in place of a member of a valid model: the model, or a GeorotorError naming
    the model or a key; never another exception, never more memory than the budget."""
    path = tmp_path_factory.mktemp("crafted") / "m.npz"
    _zip(path, _without(_small(), f"{key}.npy") + [(f"{key}.npy", member)])
    tracemalloc.start()
    try:
        try:
            fedata.load(path, memory_budget=BUDGET)
        except GeorotorError as e:
            assert str(e).startswith("model"), str(e)
            assert len(str(e)) < 2000
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < BUDGET, peak


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(changes=st.lists(st.tuples(st.integers(0, 1 << 20), st.integers(0, 255)), max_size=6),
       cut=st.one_of(st.none(), st.integers(0, 1 << 20)), deflated=st.booleans())
def test_corrupted_archives_give_a_model_or_a_named_refusal_within_the_budget(
        tmp_path_factory, changes: list, cut: int | None, deflated: bool) -> None:
    """A valid model's .npz with bytes changed anywhere (zip records, headers, data) or cut
    short: the model, or a GeorotorError naming the model or a key; never more memory than
    the budget."""
    where = tmp_path_factory.mktemp("corrupt")
    method = zipfile.ZIP_DEFLATED if deflated else zipfile.ZIP_STORED
    raw = bytearray(_zip(where / "good.npz", _small(), method).read_bytes())
    for at, value in changes:
        raw[at % len(raw)] = value
    path = where / "m.npz"
    path.write_bytes(bytes(raw[:None if cut is None else cut % len(raw)]))
    tracemalloc.start()
    try:
        try:
            fedata.load(path, memory_budget=BUDGET)
        except GeorotorError as e:
            assert str(e).startswith("model"), str(e)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < BUDGET, peak


# --- item 7: state blobs checked for consistency; valid ones accepted ---------------------
def _blob(inst) -> bytes:
    state = inst.slave.getFMUstate()
    blob = inst.slave.serializeFMUstate(state)
    inst.slave.freeFMUstate(state)
    return blob


def _mutate(blob: bytes, fn) -> bytes:
    d = json.loads(blob)
    fn(d)
    return json.dumps(d).encode()  # allow_nan: a NaN is written as NaN, as a forger may


INCONSISTENT = {  # the issue's three, then the like of them
    "core time 1e6, FMU time 1": (lambda d: d["core"].update(t=1e6), "core's time"),
    "F_prev NaN": (lambda d: d["core"].update(F_prev=[math.nan, 0.0]), "F_prev"),
    "stepComplete without a core": (lambda d: d.update(core=None), "must have a core state"),
    "time 10**400": (lambda d: d.update(time=10**400), "time must be a finite number"),
    "t_prev after t": (lambda d: d["core"].update(t_prev=5.0), "t_prev"),
    "time before the start": (lambda d: d.update(start_time=2.0, time=1.0),
                              "before the start time"),
    "instantiated with a core": (lambda d: d.update(mode="instantiated"), "no core state"),
    "state beyond its outputs": (lambda d: d["core"].update(x=[1e160, 0.0, 0.0, 0.0]),
                                 "energy = inf"),
    "Integer beyond 32 bits": (None, "32 bits"),
}


@pytest.mark.parametrize("case", sorted(INCONSISTENT))
def test_inconsistent_blobs_are_refused_without_effect(fmus, case: str) -> None:
    change, match = INCONSISTENT[case]
    fmu = fmus["JeffcottRotor" if change is not None else "FERotor"]
    with fmu.instance() as inst, fmu.instance() as other:
        inst.init(**({"input_mode": "extrapolate"} if change is not None else {}))
        inst.run(0.1, 10, names=(outputs(fmu)[0],))
        blob = _blob(inst)
        if change is None:
            blob = _mutate(blob, lambda d: d["values"].update(probe_node=2**40))
        else:
            blob = _mutate(blob, change)
        other.init()
        before = other.get(*outputs(fmu))
        try:
            state = other.slave.deSerializeFMUstate(blob)
        except FMICallException:
            text = " | ".join(other.errors())
        else:
            text = other.refused(other.slave.setFMUstate, state)
        assert match in text, text
        assert "internal error" not in text
        assert other.get(*outputs(fmu)) == before and other.slave.getRealStatus(2) == 0.0


def test_a_large_speed_table_round_trips_through_its_blob(fmus) -> None:
    """(The issue: a 200 000-row table serialized to 1.9 MB and its own deSerialize refused
    it, a 1 MB cap.) The cap is the model's own largest state: accepted in a fresh instance,
    which goes on bit-identically."""
    fmu = fmus["SpeedProfile"]
    table = "; ".join(f"{k} {0.5 + 1e-6 * k}" for k in range(200_000))
    with fmu.instance() as a, fmu.instance() as b:
        a.init(table=table)
        a.run(0.5, 4, names=("phi",))
        blob = _blob(a)
        assert len(blob) > 1 << 20
        b.slave.setFMUstate(b.slave.deSerializeFMUstate(blob))
        assert b.run(0.5, 6, t0=2.0, names=tuple(outputs(fmu))) == a.run(
            0.5, 6, t0=2.0, names=tuple(outputs(fmu)))


# --- item 9: messages that name the variable and the range; no internal error -------------
ISSUE_9 = {  # (FMU, values, where refused, what the message names) as the issue lists them
    "m = 1e-300": ("JeffcottRotor", {"m": 1e-300}, ("h", "fastest rate", "m, k, c")),
    "k = 1e160": ("JeffcottRotor", {"k": 1e160}, ("h", "must be below")),
    "c = 1e160": ("JeffcottRotor", {"c": 1e160}, ("h", "must be below")),
    "h = 1e160": ("JeffcottRotor", {"h": 1e160}, ("h = 1e+160", "must be below")),
    "Omega = 1e200": ("JeffcottRotor", {"Omega": 1e200}, ("Omega", "must be below")),
    "unbalance_me = 1e300": ("FERotor", {"unbalance_me": 1e300}, ("unbalance_me = 1e+300",)),
}


@pytest.mark.parametrize("case", sorted(ISSUE_9))
def test_issue_9_values_name_the_variable(fmus, case: str) -> None:
    """Each gave "internal error LinAlgError", "OverflowError" or blamed h."""
    model, values, match = ISSUE_9[case]
    with fmus[model].instance() as inst:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(**values)
        try:
            inst.slave.exitInitializationMode()
            inst.slave.doStep(0.0, 1e-3)
            raise AssertionError("accepted")
        except FMICallException:
            text = " | ".join(inst.errors())
        for m in match:
            assert m in text, text
        assert "internal error" not in text


@pytest.mark.parametrize("method,h,H,match", [
    ("exp-strang", 5e-324, 0.1, "substeps"), ("exp-strang", 0.01, 1.7e308, "substeps"),
    ("exp-strang", 0.01, 1e-3, None),
    # the exact flow takes no substeps: h = 5e-324 is harmless, a huge step is one exponential
    ("exact", 0.01, 1.7e308, "exact step"), ("exact", 0.01, 1e-3, None)])
def test_tiny_h_and_huge_steps_name_the_limit(fmus, method: str, h: float, H: float,
                                              match) -> None:
    with fmus["JeffcottRotor"].instance() as inst:
        inst.init(h=h, method=method)
        if match is None:  # phi_dot = 1e200 in drive mode: names phi_dot and its limit
            inst.slave.reset()
            inst.init(drive=True, method=method)
            inst.set(phi_dot=1e200)
            inst.refused(inst.slave.doStep, 0.0, H, match=("phi_dot", "must be below"))
        else:
            inst.refused(inst.slave.doStep, 0.0, H, match=("communicationStepSize", match))


def test_bad_model_files_and_strings_name_the_variable(fmus, tmp_path: Path) -> None:
    """An empty .npz, a complex speed, a 1 MB model name: named, never internal errors."""
    empty = tmp_path / "empty.npz"
    np.savez(empty)
    m = fedata.load("rotor_example")
    cplx = tmp_path / "cplx.npz"
    np.savez(cplx, M=m.M, K=m.K, C=m.C, G=m.G, dofs_per_node=4,
             node_positions=m.node_positions, speed=np.array(1 + 2j))
    zero = tmp_path / "zero.npz"
    zero.write_bytes(b"")
    fmu = fmus["FERotor"]
    for value, match in ((str(empty), "lacks the key(s) M"), (str(cplx), "model['speed']"),
                         (str(zero), "not a readable .npz"), ("x" * (1 << 20), "at most 4096"),
                         ("/" + "y" * 4000, "not found"), ("a\0b.npz", "not found")):
        with fmu.instance() as inst:
            inst.slave.setupExperiment(startTime=0.0)
            inst.slave.enterInitializationMode()
            try:
                inst.set(model=value)
                inst.slave.exitInitializationMode()
                raise AssertionError(f"accepted {value[:40]!r}")
            except FMICallException:
                text = " | ".join(inst.errors())
            assert match in text and "internal error" not in text, text
            assert len(text) < 2000


# Every variable of every FMU, extremes included.
EXTREME_REALS = [0.0, -0.0, 5e-324, -5e-324, 1e-300, 1e-160, 1e-9, 1.0, -1.0, 1e9, 1e160,
                 -1e160, 1e300, 1.7e308, -1.7e308, math.inf, -math.inf, math.nan]
REALS = st.one_of(st.sampled_from(EXTREME_REALS), st.floats(allow_nan=True,
                                                            allow_infinity=True))
INTS = st.one_of(st.sampled_from([0, 1, -1, 2, 7, 27, 28, 2**31 - 1, -(2**31)]),
                 st.integers(-(2**31), 2**31 - 1))
STRINGS = st.one_of(st.sampled_from(["", "verlet", "midpoint", "modal-strang", "exact", "hold",
                                     "extrapolate", "0 0; 1e-300 1e10", "0 1; 1 nan",
                                     "rotor_example", "compressor_example", "/etc/passwd",
                                     "x" * 5000, "~nosuchuser/m.npz", "0 0.5; 200 1.5"]),
                    st.text(max_size=40))
STEPS = st.sampled_from([1e-3, 0.1, 1.0, 5e-324, 1e-300, 1e10, 1e15, 1.7e308])


def _value(var) -> st.SearchStrategy:
    return {"Real": REALS, "Integer": INTS, "Boolean": st.booleans(),
            "String": STRINGS}[var.type]


@st.composite
def _settings(draw, fmu: InProcess) -> tuple[dict, dict, list]:
    before = [v for v in fmu.md.modelVariables
              if v.causality in ("parameter", "input") or v.initial == "exact"]
    inputs = [v for v in fmu.md.modelVariables if v.causality == "input"]
    pick = draw(st.lists(st.sampled_from(before), min_size=1, max_size=3, unique_by=id))
    after = draw(st.lists(st.sampled_from(inputs), max_size=2, unique_by=id)) if inputs else []
    return ({v.name: draw(_value(v)) for v in pick}, {v.name: draw(_value(v)) for v in after},
            draw(st.lists(STEPS, min_size=1, max_size=3)))


def _no_internal_error(fmu: InProcess, values: dict, inputs: dict, steps: list) -> None:
    """Set, initialize, set inputs, step: every refusal is an fmi2Error with a message that
    names a variable (never an internal error), every accepted output finite."""
    with fmu.instance() as inst:
        def call(fn, *args):
            try:
                fn(*args)
                return True
            except FMICallException as e:
                assert e.status == ERROR
                return False

        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        for name, value in values.items():
            call(lambda n=name, v=value: inst.set(**{n: v}))
        if call(inst.slave.exitInitializationMode):
            t = 0.0
            for name, value in inputs.items():
                call(lambda n=name, v=value: inst.set(**{n: v}))
            for H in steps:
                if call(inst.slave.doStep, t, H):
                    t = inst.slave.getRealStatus(2)
                names = outputs(fmu)
                assert all(math.isfinite(v) for v in inst.get(*names)), inst.get(*names)
        for text in inst.errors():
            assert "internal error" not in text, text


# hypothesis examples per model (fewer where a build of the core costs more); 80 otherwise
EXAMPLES = {"JeffcottRotor": 150, "UnbalanceForcing": 100, "SpeedProfile": 100, "FERotor": 40,
            "DCMotor": 100, PORTED: 30}


@pytest.mark.parametrize("model,examples", [(m, EXAMPLES.get(m, 80)) for m in (*MODELS, PORTED)])
def test_no_value_of_any_variable_reaches_an_internal_error(fmus, model: str,
                                                            examples: int) -> None:
    fmu = fmus[model]

    @settings(max_examples=examples, deadline=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(_settings(fmu))
    def check(s) -> None:
        _no_internal_error(fmu, *s)

    check()


def test_ferotor_model_rejects_a_nonfinite_system(tmp_path: Path) -> None:
    """A nearly singular M with a huge gyroscopic speed: (C + Omega G) M^-1 overflows; named."""
    fe = fedata.load("rotor_example")
    with pytest.raises(GeorotorError, match="double range"):
        FERotorModel(fe, 1e308)


# --- end to end: the same through the built FMUs (the C layer, fmpy) ------------------------
@pytest.mark.parametrize("model,values,call,match", [
    ("UnbalanceForcing", {"Omega": 0.0, "alpha": 1e300}, (0.0, 10.0), ("F1", "alpha = 1e+300")),
    ("JeffcottRotor", {}, (0.0, 1e15), ("communicationStepSize", "at most 1e+12")),
    ("JeffcottRotor", {}, (0.6, 0.1), ("differs from the FMU's time",)),
])
def test_refusals_through_the_built_fmu(fmu_dir: Path, model: str, values: dict, call: tuple,
                                        match: tuple) -> None:
    """A refused step through fmpy and the C layer: fmi2Error, the message, no effect."""
    from fmuhelp import unzip_session

    for fmu in unzip_session(fmu_dir, model):
        with fmu.instance() as inst:
            inst.init(**values)
            names = outputs(fmu)
            before = inst.get(*names)
            inst.refused(inst.slave.doStep, *call, match=match)
            assert inst.get(*names) == before and inst.slave.getRealStatus(2) == 0.0
            inst.slave.doStep(0.0, 1e-3 if model == "JeffcottRotor" else 1e-160)
