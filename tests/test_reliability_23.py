"""What the second attack found (issue 23): the time check at the top of the double range,
state blobs whose numbers are not numbers, a speed table's work, memory over many
instantiate/free cycles. Each case as it was reported, then its class as a property or a
parametrized test (hypothesis with the project's derandomized profile, tests/conftest.py).
In-process (the slaves as the C layer drives them) unless the C layer is the subject.
(The earlier attack: tests/test_reliability.py.)"""

from __future__ import annotations

import json
import math
import sys
from fractions import Fraction

import pytest
from fmpy.fmi1 import FMICallException
from fmuhelp import ERROR, InProcess
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from georotor.build.fmu import all_models
from georotor.errors import GeorotorError
from georotor.fmi.slave import TIME_ULPS
from georotor.rotor.sources import SpeedTable, parse_table

MODELS = tuple(all_models())  # every FMU the build makes (a new one is covered at once)
PORTED = "FERotor_rotor_example_with_damping"  # the variant with ports (build.systems)
ALL = (*MODELS, PORTED)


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


def _no_shaft_angle_overflow(model: str) -> dict:
    """Parameters whose outputs stay finite at any time: a shaft angle Omega t (+ alpha
    t^2 / 2) is 0 with Omega = 0 (and alpha = 0); a table's, 0.5 t (its last speed)."""
    return {"JeffcottRotor": {"Omega": 0.0}, "UnbalanceForcing": {"Omega": 0.0},
            "SpeedProfile": {"table": "0 0.5"}}.get(model, {"Omega": 0.0} if model.startswith(
                "FERotor") else {})


# --- item 1: the time check at the top of the double range ------------------------------
@pytest.mark.parametrize("model", ALL)
@pytest.mark.parametrize("start", [1e308, -1e308, 1.7976931348623157e308])
def test_a_point_far_from_the_time_is_refused_near_the_largest_double(fmus, model: str,
                                                                      start: float) -> None:
    """(The issue: at FMU time 1e308, |t| + |startTime| overflowed to inf, so the tolerance
    was inf and UnbalanceForcing, SpeedProfile and LinearBearing took doStep(0, 1e300) with
    fmi2OK: the time went back to 1e300.) Refused by every FMU, naming
    currentCommunicationPoint; a step whose end t + H overflows is refused naming
    communicationStepSize; the instance keeps its time and outputs."""
    fmu = fmus[model]
    with fmu.instance() as inst:
        inst.init(start_time=start, **_no_shaft_angle_overflow(model))
        before = inst.get(*outputs(fmu))
        text = inst.refused(inst.slave.doStep, 0.0, 1e300,
                            match=("currentCommunicationPoint", "differs from the FMU's time"))
        assert "inf" not in text.split("by more than")[1].split("s,")[0], text
        if start > 0:  # t + H beyond the largest double
            inst.refused(inst.slave.doStep, start, 1.7976931348623157e308,
                         match=("communicationStepSize", "must be finite"))
        assert inst.slave.getRealStatus(2) == start and inst.get(*outputs(fmu)) == before


def test_a_step_at_the_largest_times_still_advances(fmus) -> None:
    """The tolerance there is finite, not zero: the FMU's own time is taken, a step above
    the time resolution (2 TIME_ULPS ulps of |t| + |startTime|) is accepted and ends at
    t + H."""
    t = 1e308
    with fmus["UnbalanceForcing"].instance() as inst:
        inst.init(start_time=t)
        H = 1e295  # above 8 ulps of 2e308 (2^975 ~ 6.4e293)
        inst.slave.doStep(t, H)
        assert inst.slave.getRealStatus(2) == t + H > t
        inst.refused(inst.slave.doStep, t + H, 2.0 ** 970, match="above the time resolution")


def _ulp_exact(a: float, b: float) -> Fraction:
    """The ulp of the exact |a| + |b| (no rounding, no overflow): 2^(e - 52) for 2^e <= the
    sum < 2^(e + 1), at least the smallest subnormal 2^-1074."""
    s = abs(Fraction(a)) + abs(Fraction(b))
    if s == 0:
        return Fraction(2) ** -1074
    e = s.numerator.bit_length() - s.denominator.bit_length()
    e = e - 1 if Fraction(2) ** e > s else e
    return Fraction(2) ** max(e - 52, -1074)


TIMES = st.one_of(st.sampled_from([0.0, -0.0, 5e-324, -5e-324, 1e-300, 1.0, -1.0, 1e9, -1e9,
                                   1e300, -1e300, 1e308, -1e308, 1.7976931348623157e308,
                                   -1.7976931348623157e308]),
                  st.floats(allow_nan=False, allow_infinity=False))
POINTS = st.one_of(st.sampled_from(["now", "now", "now", "next", "previous"]),
                   st.floats(allow_nan=True, allow_infinity=True))
STEPS = st.one_of(st.sampled_from([1e-3, 1.0, 1e295, 1e300, 1e308, 1.7976931348623157e308,
                                   5e-324, 0.0, -1.0, math.inf, math.nan]),
                  st.floats(min_value=0.0, allow_infinity=True))


# hypothesis examples per model (fewer where a step costs more); 80 otherwise
TIME_EXAMPLES = {"UnbalanceForcing": 120, "JeffcottRotor": 60, "FERotor": 25, PORTED: 15}


@pytest.mark.parametrize("model,examples", [(m, TIME_EXAMPLES.get(m, 80)) for m in ALL])
def test_an_accepted_step_starts_at_the_fmus_time_and_moves_it_forward(fmus, model: str,
                                                                       examples: int) -> None:
    """Any start time, any currentCommunicationPoint (the FMU's time, an ulp off, any number,
    inf, NaN), any step size: an accepted doStep starts within TIME_ULPS ulps of the exact
    |t| + |startTime| (twice that: the FMU rounds the sum once) of the FMU's time and ends at
    t + H, finite and later; a refused one names currentCommunicationPoint or
    communicationStepSize (or what the model refuses) and keeps the time."""
    fmu = fmus[model]

    @settings(max_examples=examples, deadline=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(TIMES, st.lists(st.tuples(POINTS, STEPS), min_size=1, max_size=4))
    def check(start: float, calls: list) -> None:
        with fmu.instance() as inst:
            try:
                inst.init(start_time=start, **_no_shaft_angle_overflow(model))
            except FMICallException:  # outputs not finite at that time (Omega t overflows)
                assert all("internal error" not in m for m in inst.errors())
                return
            for point, H in calls:
                now = inst.slave.getRealStatus(2)
                t = {"now": now, "next": math.nextafter(now, math.inf),
                     "previous": math.nextafter(now, -math.inf)}.get(point, point)
                try:
                    inst.slave.doStep(t, H)
                except FMICallException as e:
                    assert e.status == ERROR
                    assert inst.slave.getRealStatus(2) == now
                    continue
                after = inst.slave.getRealStatus(2)
                assert abs(Fraction(t) - Fraction(now)) <= 2 * TIME_ULPS * _ulp_exact(now, start)
                assert after == t + H and math.isfinite(after) and after > now
            for text in inst.errors():
                assert "internal error" not in text, text

    check()


# --- item 2: a state blob's numbers are numbers -------------------------------------------
# Every core of every FMU: (FMU, parameters) making it; the blob is taken after two steps
CORES = {
    "JeffcottRotor": ("JeffcottRotor", {}),
    "JeffcottRotor extrapolate": ("JeffcottRotor", {"input_mode": "extrapolate"}),
    "FERotor prescribed": ("FERotor", {"method": "midpoint", "input_mode": "extrapolate"}),
    "FERotor exact": ("FERotor", {}),  # the default at constant speed
    "FERotor drive": ("FERotor", {"method": "midpoint", "drive": True}),
    "FERotor drive runup-4": ("FERotor", {"drive": True}),  # the default in drive mode
    "FERotor torque": ("FERotor", {"shaft": "torque"}),
    "ported": (PORTED, {"method": "midpoint"}),
    "ported exact": (PORTED, {}),
    "ported drive": (PORTED, {"method": "midpoint", "drive": True}),
    "UnbalanceForcing": ("UnbalanceForcing", {}),
    "SpeedProfile": ("SpeedProfile", {}),
    "LinearBearing": ("LinearBearing", {}),
    "DCMotor": ("DCMotor", {}),
}
CORES.update({m: (m, {}) for m in MODELS if m not in CORES})  # every other FMU at its start
# the FMUs whose core has no state (a state blob carries only the FMU's own variables)
STATELESS = {"LinearBearing", "FluidFilmBearing", "MagneticBearing", "Rub"}
# what a forger may write instead of a number
BAD_NUMBERS = {"a string": lambda v: repr(v), "a boolean": lambda v: True,
               "an integer beyond the double range": lambda v: 10 ** 400}


def _blob(inst) -> bytes:
    state = inst.slave.getFMUstate()
    blob = inst.slave.serializeFMUstate(state)
    inst.slave.freeFMUstate(state)
    return blob


def _started(inst, params: dict) -> None:
    inst.init(**params)
    inst.slave.doStep(0.0, 1e-3)
    inst.slave.doStep(1e-3, 1e-3)


def _fields(core: dict) -> list[tuple[str, int | None]]:
    """(field, index) of every number of a core state; a field that is None is one too."""
    out: list[tuple[str, int | None]] = []
    for key, v in core.items():
        out += [(key, i) for i in (0, len(v) - 1)] if isinstance(v, list) else [(key, None)]
    return out


def _replace(core: dict, key: str, i: int | None, fn) -> None:
    if i is None:
        core[key] = fn(0.0 if core.get(key) is None else core[key])
    else:
        core[key][i] = fn(core[key][i])


def _refused_unchanged(other, names: list[str], match: tuple[str, ...], fn, *args) -> str:
    before = other.get(*names), other.slave.getRealStatus(2)
    text = other.refused(fn, *args, match=match)
    assert "internal error" not in text, text
    assert (other.get(*names), other.slave.getRealStatus(2)) == before
    return text


@pytest.mark.parametrize("kind", sorted(BAD_NUMBERS))
@pytest.mark.parametrize("case", sorted(CORES))
def test_a_core_states_numbers_must_be_numbers(fmus, case: str, kind: str) -> None:
    """(The issue: core.x as JSON strings, F_prev = ["0", "0"] were taken by JeffcottRotor and
    FERotor, set and the next doStep fmi2OK; core.t = 10**400 and t_prev passed deserialize
    and failed in set with "internal error OverflowError".) Every number of every core state,
    made a string, a boolean or an integer beyond the double range: refused by
    fmi2DeSerializeFMUstate (the blob) and by fmi2SetFMUstate (the state object) with a
    message naming the field; the instance keeps its state."""
    model, params = CORES[case]
    fmu = fmus[model]
    names = outputs(fmu)
    with fmu.instance() as inst, fmu.instance() as other:
        _started(inst, params)
        blob = json.loads(_blob(inst))
        other.init(**params)
        fields = _fields(blob["core"])
        assert fields or model in STATELESS, model
        for key, i in fields + [("t", None)] * (not fields):
            bad = json.loads(json.dumps(blob))
            _replace(bad["core"], key, i, BAD_NUMBERS[kind])
            where = f"core.{key}" + ("" if i is None else f"[{i}]")
            _refused_unchanged(other, names, ("fmi2DeSerializeFMUstate", where),
                               other.slave.deSerializeFMUstate, json.dumps(bad).encode())
            state = inst.slave.getFMUstate()
            _replace(state["core"], key, i, BAD_NUMBERS[kind])
            _refused_unchanged(other, names, ("fmi2SetFMUstate", where),
                               other.slave.setFMUstate, state)
        other.slave.setFMUstate(other.slave.deSerializeFMUstate(json.dumps(blob).encode()))
        assert other.get(*names) == inst.get(*names)  # the true blob: accepted


def _json_values() -> st.SearchStrategy:
    """What a forged JSON value may be, numbers that are not (strings, booleans, integers
    beyond the double range) first."""
    return st.one_of(
        st.sampled_from(["0", "-0.0005", "1e300", "nan", "", True, False, 10 ** 400,
                         -(10 ** 400), 2 ** 1024, None, [], {}, [["0"]], math.nan, math.inf]),
        st.text(max_size=8), st.booleans(), st.integers(), st.floats(),
        st.lists(st.one_of(st.floats(), st.text(max_size=3), st.booleans()), max_size=3),
        st.dictionaries(st.text(max_size=3), st.floats(), max_size=2))


@pytest.mark.parametrize("case,examples", [("JeffcottRotor extrapolate", 80),
                                           ("FERotor torque", 25), ("ported drive", 15),
                                           ("DCMotor", 60), ("SpeedProfile", 40)])
def test_no_forged_core_value_reaches_an_internal_error(fmus, case: str, examples: int) -> None:
    """Any JSON value in place of any field (or an element of it) of a core state: refused
    with a message (never an internal error), or accepted with finite outputs and a next step
    that is accepted or refused by name."""
    model, params = CORES[case]
    fmu = fmus[model]
    names = outputs(fmu)
    with fmu.instance() as inst:
        _started(inst, params)
        blob = json.loads(_blob(inst))

    @settings(max_examples=examples, deadline=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(st.sampled_from(sorted(_fields(blob["core"]), key=str)), _json_values())
    def check(where: tuple[str, int | None], value) -> None:
        bad = json.loads(json.dumps(blob))
        _replace(bad["core"], *where, lambda v: value)
        with fmu.instance() as other:
            other.init(**params)
            try:
                other.slave.setFMUstate(other.slave.deSerializeFMUstate(
                    json.dumps(bad).encode()))
                assert all(math.isfinite(v) for v in other.get(*names))
                other.slave.doStep(2e-3, 1e-3)
            except FMICallException as e:
                assert e.status == ERROR
            for text in other.errors():
                assert "internal error" not in text, text

    check()


# --- item 3a: a speed table's work is done in C, not per row in Python -------------------
def _table(rows: int) -> str:
    return "; ".join(f"{k} {0.5 + 1e-6 * k}" for k in range(rows))


def _python_calls(fn, *args, **kw) -> tuple[int, object]:
    """(The Python-level calls fn(*args) makes (functions, and builtins called from Python
    code), what it returns)."""
    count = 0

    def profile(frame, event, arg) -> None:
        nonlocal count
        count += event in ("call", "c_call")

    sys.setprofile(profile)
    try:
        out = fn(*args, **kw)
    finally:
        sys.setprofile(None)
    return count, out


def test_a_speed_tables_calls_do_not_grow_with_its_rows(fmus) -> None:
    """(The issue: a 15 MB table took 7 s in fmi2SetString and in fmi2DeSerializeFMUstate,
    18 s in fmi2SetFMUstate: several Python calls per row, three parses.) Counted, not
    timed: setString, deSerialize and setFMUstate of a table of 4 N rows make fewer than one
    Python call per thousand rows more than of N rows (the rows are split, converted and
    checked in C and numpy)."""
    fmu = fmus["SpeedProfile"]
    n = 50_000
    counts = []
    for rows in (n, 4 * n):
        table = _table(rows)
        with fmu.instance() as a, fmu.instance() as b:
            a.slave.setupExperiment(startTime=0.0)
            a.slave.enterInitializationMode()
            calls = [_python_calls(a.set, table=table)[0]]
            a.slave.exitInitializationMode()
            a.slave.doStep(0.0, 0.5)
            count, state = _python_calls(b.slave.deSerializeFMUstate, _blob(a))
            calls += [count, _python_calls(b.slave.setFMUstate, state)[0]]
            assert b.run(0.5, 3, t0=0.5, names=("phi",)) == a.run(0.5, 3, t0=0.5,
                                                                  names=("phi",))
        counts.append(calls)
    for what, few, many in zip(("setString", "deSerialize", "setFMUstate"), *counts):
        assert many - few < 3 * n / 1000, (what, few, many)


_SEP = st.sampled_from([" ", "  ", ",", ", ", "\t", " ,\t", "\r", "\u00a0"])
_ROW_SEP = st.sampled_from([";", "\n", "; ", " ;\n", "\r\n", ";\n\n", ";;"])
_TOKEN = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**6, 10**6).map(str),
    st.sampled_from(["0", "1e-300", "1e308", "-1.7e308", "nan", "inf", "-inf", "1_000", "0x10",
                     "1e", "", "a", "1.5.2", "\u0661\u0662", "+.5", "1E5", "infinity"]))


@st.composite
def _tables(draw) -> str:
    """Rows of time and speed (mostly increasing times), separated in every way the table
    allows, with blank rows, a stray value or token here and there."""
    rows = []
    t = draw(st.floats(-1e3, 1e3))
    for _ in range(draw(st.integers(0, 12))):
        t += draw(st.sampled_from([1.0, 0.5, 1e-9, 1e300, 0.0, -1.0]))
        row = [repr(t), draw(st.one_of(st.floats(-10, 10).map(repr), _TOKEN))]
        if draw(st.integers(0, 9)) == 0:
            row = draw(st.lists(_TOKEN, max_size=3))
        sep = [draw(_SEP) for _ in row]
        lead, trail = draw(st.sampled_from(["", " ", ",", "\t"])), draw(
            st.sampled_from(["", " ", ","]))
        rows.append(lead + "".join(v + s for v, s in zip(row, sep)).rstrip() + trail)
    return "".join(r + draw(_ROW_SEP) for r in rows)


def _reference_parse(text: str) -> tuple[list[float], list[float]] | None:
    """The table's rules, one row at a time (the former implementation): rows split by ';' or
    newlines, values by ',' or blanks; two finite numbers a row, times strictly increasing;
    each segment's dt, slope and angle increment finite. None: refused."""
    import re

    ts: list[float] = []
    ws: list[float] = []
    for row in (r for r in re.split(r"[;\n]", text) if r.strip()):
        parts = [p for p in re.split(r"[,\s]+", row.strip()) if p]
        if len(parts) != 2:
            return None
        try:
            t, w = float(parts[0]), float(parts[1])
        except ValueError:
            return None
        if not (math.isfinite(t) and math.isfinite(w)) or (ts and not t > ts[-1]):
            return None
        ts.append(t)
        ws.append(w)
    if not ts:
        return None
    for i in range(len(ts) - 1):
        dt = ts[i + 1] - ts[i]
        slope, dphi = (ws[i + 1] - ws[i]) / dt, 0.5 * (ws[i] + ws[i + 1]) * dt
        if not (math.isfinite(dt) and math.isfinite(slope) and math.isfinite(dphi)):
            return None
    return ts, ws


@settings(max_examples=400, deadline=None)
@given(_tables())
def test_the_table_parser_keeps_the_tables_rules(text: str) -> None:
    """The parser (in C and numpy, CHUNK characters at a time) accepts what the rules accept,
    with the same numbers bit for bit, and refuses the rest by name."""
    want = _reference_parse(text)
    try:
        got = parse_table(text)
    except GeorotorError as e:
        assert want is None, (text, str(e))
        assert e.variable == "table" and "internal error" not in str(e)
        return
    assert want is not None, text
    assert [list(got[0]), list(got[1])] == [want[0], want[1]]
    # and the table's slopes and angles are the running sums they were, bit for bit
    ts, ws = want
    rel = [0.0]
    for i in range(len(ts) - 1):
        rel.append(rel[-1] + 0.5 * (ws[i] + ws[i + 1]) * (ts[i + 1] - ts[i]))
    if not math.isfinite(rel[-1]):  # the angle over the table overflows: refused by name
        with pytest.raises(GeorotorError, match="shaft angle over the table"):
            SpeedTable(*got)
        return
    table = SpeedTable(*got)
    assert [x.hex() for x in table.slopes] == [((ws[i + 1] - ws[i]) / (ts[i + 1] - ts[i])).hex()
                                               for i in range(len(ts) - 1)]
    assert [x.hex() for x in table._rel] == [x.hex() for x in rel]


def test_a_table_across_chunks_is_the_same_table(monkeypatch) -> None:
    """Rows split across the parser's chunks: the same table, the same refusals by row."""
    from georotor.rotor import sources

    text = _table(3000)
    whole = parse_table(text)
    bad = text.replace("; 2500 ", "; 2500 x", 1)
    monkeypatch.setattr(sources, "CHUNK", 97)  # a chunk ends inside a row, every few rows
    assert [list(a) for a in parse_table(text)] == [list(a) for a in whole]
    with pytest.raises(GeorotorError, match="row 2501 .*not two numbers"):
        parse_table(bad)
    st_ = SpeedTable.parse(text, 0.25)
    assert st_.angle(1234.5) == SpeedTable(*whole, phi0=0.25).angle(1234.5)


# --- item 3b: memory over many instantiate / free cycles ----------------------------------
def _cycle(fmu, params: dict) -> None:
    """What a sweep does with one instance: initialize, step, take a state, free."""
    with fmu.instance() as inst:
        inst.init(**params)
        for k in range(5):
            inst.slave.doStep(k * 1e-3, 1e-3)
        state = inst.slave.getFMUstate()
        inst.slave.serializeFMUstate(state)
        inst.slave.freeFMUstate(state)
        inst.slave.terminate()


def _growth(fmu, cycles: int) -> tuple[int, int]:
    """(Objects the garbage collector tracks, bytes of Python memory allocated) more after
    ``cycles`` cycles than before them, after a warm-up (first-call caches, imports, lazily
    loaded modules). tracemalloc counts what is allocated and not freed, not the RSS, which
    the allocators' pools and a heap kept by glibc move by megabytes."""
    import gc
    import tracemalloc

    for _ in range(10):
        _cycle(fmu, {})
    gc.collect()
    tracemalloc.start()
    try:
        objects, base = len(gc.get_objects()), tracemalloc.get_traced_memory()[0]
        for _ in range(cycles):
            _cycle(fmu, {})
        gc.collect()
        return len(gc.get_objects()) - objects, tracemalloc.get_traced_memory()[0] - base
    finally:
        tracemalloc.stop()


# Bytes a cycle may leave allocated: an eighth of the 16.8 kB. What stays is the
# interpreter's and numpy's bounded caches of small blocks (freelists of tuples, dicts and
# floats, numpy's small buffers), which fill over the first few hundred cycles.
CYCLE_BYTES = 2048


@pytest.mark.parametrize("model", ALL)
def test_instantiate_free_cycles_keep_memory_bounded_in_process(fmus, model: str) -> None:
    """(The issue: FERotor's RSS grew by 15 MB over 1000 cycles, 16.8 kB a cycle;
    JeffcottRotor's by 0.5 MB.) Over 100 cycles: fewer objects more than one per cycle (an
    instance is thousands: none outlives its free), fewer bytes more than CYCLE_BYTES a
    cycle."""
    objects, growth = _growth(fmus[model], 100)
    assert objects < 100 and growth < 100 * CYCLE_BYTES, (objects, growth)


@pytest.fixture(scope="module")
def built(fmu_dir) -> dict:
    from fmuhelp import Unzipped

    out = {m: Unzipped(fmu_dir / f"{m}.fmu") for m in ("JeffcottRotor", "FERotor", PORTED)}
    yield out
    for u in out.values():
        u.cleanup()


@pytest.mark.parametrize("model", ["JeffcottRotor", "FERotor", PORTED])
def test_instantiate_free_cycles_keep_memory_bounded_through_the_fmu(built, model: str) -> None:
    """The same through the built FMU (fmpy, the loader, the C layer and its registry of live
    pointers): the Python objects the C layer makes and holds are freed with the instance."""
    objects, growth = _growth(built[model], 100)
    assert objects < 100 and growth < 100 * CYCLE_BYTES, (objects, growth)


def test_the_c_layers_registry_is_sized_by_its_live_pointers(built) -> None:
    """The registry of live instances and FMU states (fmi/c/fmi2_python.c) marks a freed
    pointer with a tombstone; its table doubled at every rehash whatever it held, so pointers
    freed and never seen again (a master's states at ever new addresses) made it grow without
    bound (and fmi2FreeInstance, which scans it, slower). Rounds of K states made and freed at
    new addresses (the freed ones are taken by this test's own small allocations): the heap
    grows by less than twice the largest table for K + 1 live pointers (4 slots of 16 bytes
    each, rounded up to a power of two: below 8 (K + 1) slots)."""
    import ctypes
    import gc

    libc = ctypes.CDLL(None)
    if not hasattr(libc, "mallinfo2"):
        pytest.skip("glibc's mallinfo2 is needed to read the heap in use")

    class Mallinfo2(ctypes.Structure):
        _fields_ = [(name, ctypes.c_size_t) for name in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks",
            "fordblks", "keepcost")]

    libc.mallinfo2.restype = Mallinfo2
    libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]

    def in_use() -> int:
        m = libc.mallinfo2()
        return m.uordblks + m.hblkhd

    def churn(rounds: int) -> None:
        pins: list[int] = []
        try:
            for _ in range(rounds):
                states = [inst.slave.getFMUstate() for _ in range(k)]
                for s in states:
                    inst.slave.freeFMUstate(s)
                pins.extend(libc.malloc(24) for _ in range(k))  # (a state is 24 bytes)
        finally:
            for p in pins:
                libc.free(p)

    k = 500
    with built["JeffcottRotor"].instance() as inst:
        inst.init()
        churn(2)  # (the heap's own first growth)
        gc.collect()
        before = in_use()
        churn(100)
        gc.collect()
        growth = in_use() - before
    assert growth < 2 * 8 * (k + 1) * 16, growth
