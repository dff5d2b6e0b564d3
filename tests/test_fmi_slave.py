"""The FMI behaviour of the JeffcottRotor slave, driven in-process (georotor.fmi.Slave through
fmuhelp.SlaveDriver, as the C layer calls it: no build, no compiler): state save/restore and
serialization, reset, several instances, bad input and illegal call sequences (always
fmi2Error with a message, never a crash or NaN, and no effect). tests/test_fmu_lifecycle.py
runs a part of the same through the built FMU."""

from __future__ import annotations

import json
import math
import pickle
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmuhelp import InProcess, Instance, all_finite, in_process_session

from georotor.core.grid import Grid
from georotor.core.methods import METHODS, stability_limit
from georotor.core.systems import jeffcott
from georotor.fmi.slave import TIME_ULPS

STATES = ("q1", "q2", "p1", "p2")
OUT = (*STATES, "energy", "v1", "v2")
SETTINGS = dict(m=1.5, k=2.0, c=0.02, Omega=1.1, epsilon=0.1, method="verlet", h=0.05,
                input_mode="extrapolate")  # extrapolation: the state includes the last input


@pytest.fixture(scope="module")
def rotor() -> Iterator[InProcess]:
    yield from in_process_session()


def force(i: int) -> dict[str, float]:
    """A varying external force, so the held/extrapolated inputs are part of the state."""
    return {"F1": 0.1 * math.sin(0.05 * i), "F2": 0.05 * math.cos(0.03 * i)}


def drive(inst: Instance, i0: int, n: int, H: float = 0.1) -> list[list[float]]:
    """Steps i0 .. i0 + n - 1 with the inputs force(i); outputs after each step."""
    rows = []
    for i in range(i0, i0 + n):
        inst.set(**force(i))
        inst.slave.doStep(i * H, H)
        rows.append(inst.get(*OUT))
    return rows


def clean_run(rotor: InProcess, n: int, **settings) -> list[list[float]]:
    with rotor.instance() as inst:
        inst.init(**settings)
        return drive(inst, 0, n)


# --- FMU state --------------------------------------------------------------------------
def test_set_state_continues_bit_identically(rotor: InProcess) -> None:
    with rotor.instance() as inst:
        inst.init(**SETTINGS)
        drive(inst, 0, 50)
        state = inst.slave.getFMUstate()
        first = drive(inst, 50, 100)
        inst.slave.setFMUstate(state)
        again = drive(inst, 50, 100)
        assert again == first  # bit-identical, outputs included
        inst.slave.setFMUstate(state)  # a state can be restored any number of times
        assert drive(inst, 50, 100) == first
        inst.slave.freeFMUstate(state)
    assert first == clean_run(rotor, 150, **SETTINGS)[50:]


def test_get_state_restores_outputs_and_parameters(rotor: InProcess) -> None:
    with rotor.instance() as inst:
        inst.init(**SETTINGS)
        drive(inst, 0, 20)
        saved = inst.get(*OUT)
        state = inst.slave.getFMUstate()
        drive(inst, 20, 5)
        inst.slave.setFMUstate(state)
        assert inst.get(*OUT) == saved
        assert inst.get("method") == ["verlet"] and inst.real("m") == 1.5
        inst.slave.freeFMUstate(state)


def test_serialized_state_continues_in_a_fresh_instance(rotor: InProcess) -> None:
    with rotor.instance() as a:
        a.init(**SETTINGS)
        drive(a, 0, 40)
        blob = serialized(a)
        expected = drive(a, 40, 100)
    data = json.loads(blob)  # plain JSON, no pickle: a blob from elsewhere runs no code
    assert data["format"].startswith("georotor-fmu-state/") and data["model"] == "JeffcottRotor"
    with rotor.instance() as b:  # fresh: instantiated only, never initialized
        state = b.slave.deSerializeFMUstate(blob)
        b.slave.setFMUstate(state)
        b.slave.freeFMUstate(state)
        assert b.get("method", "input_mode") == ["verlet", "extrapolate"]
        assert drive(b, 40, 100) == expected


def serialized(inst) -> bytes:
    """The instance's current FMU state as a blob (the state taken, serialized and freed)."""
    state = inst.slave.getFMUstate()
    blob = inst.slave.serializeFMUstate(state)
    inst.slave.freeFMUstate(state)
    return blob


def good_blob(rotor: InProcess) -> bytes:
    with rotor.instance() as inst:
        inst.init(**SETTINGS)
        drive(inst, 0, 10)
        return serialized(inst)


def mutate(blob: bytes, fn: Callable[[dict], None]) -> bytes:
    data = json.loads(blob)
    fn(data)
    return json.dumps(data).encode()


class _Evil:
    """A pickle that would create a file when loaded: a state blob must never be unpickled."""

    def __reduce__(self) -> tuple:
        return (Path("/tmp/georotor_pickle_ran").touch, ())


BAD_BLOBS = {  # name: (blob maker, text the message must contain)
    "garbage": (lambda b: b"\x00\xffnot a state at all", "not JSON"),
    "truncated": (lambda b: b[: len(b) // 2], "not JSON"),
    "empty": (lambda b: b"", "not JSON"),
    "pickle": (lambda b: pickle.dumps(_Evil()), "not JSON"),
    "json-list": (lambda b: b"[1, 2, 3]", "not a georotor FMU state"),
    "other-format": (lambda b: mutate(b, lambda d: d.update(format="other/1")),
                     "not a georotor FMU state"),
    "other-model": (lambda b: mutate(b, lambda d: d.update(model="UnbalanceForcing")),
                    "'UnbalanceForcing', not of 'JeffcottRotor'"),
    "missing-variable": (lambda b: mutate(b, lambda d: d["values"].pop("q1")),
                         "variables do not match"),
    "wrong-type": (lambda b: mutate(b, lambda d: d["values"].update(q1="abc")),
                   "q1 has the wrong type"),
    "number-for-string": (lambda b: mutate(b, lambda d: d["values"].update(method=3)),
                          "method has the wrong type"),
    "bool-for-real": (lambda b: mutate(b, lambda d: d["values"].update(m=True)),
                      "m has the wrong type"),
    "extra-variable": (lambda b: mutate(b, lambda d: d["values"].update(x=1.0)),
                       "variables do not match"),
    "nan-value": (lambda b: mutate(b, lambda d: d["values"].update(q1=float("nan"))),
                  "q1: must be a finite number"),
    "non-finite-value": (lambda b: mutate(b, lambda d: d["values"].update(q2=float("inf"))),
                         "q2: must be a finite number"),
    "bad-parameter": (lambda b: mutate(b, lambda d: d["values"].update(m=-1.0)),
                      "m: must be > 0"),
    "unknown-method": (lambda b: mutate(b, lambda d: d["values"].update(method="magic")),
                       "known methods"),
    "bad-mode": (lambda b: mutate(b, lambda d: d.update(mode="flying")),
                 "unknown call-sequence state"),
    "bad-time": (lambda b: mutate(b, lambda d: d.update(time="soon")),
                 "time must be a finite number"),
    "bad-core": (lambda b: mutate(b, lambda d: d.update(core=[1, 2])),
                 "core state must be a mapping"),
    "deep-nesting": (lambda b: b"[" * 200_000, "not JSON"),
    "huge": (lambda b: b + b" " * (2 << 20), "larger than any state of 'JeffcottRotor'"),
}


@pytest.mark.parametrize("case", sorted(BAD_BLOBS))
def test_corrupt_or_foreign_blobs_are_refused(rotor: InProcess, case: str) -> None:
    make, text = BAD_BLOBS[case]
    blob = make(good_blob(rotor))
    marker = Path("/tmp/georotor_pickle_ran")
    marker.unlink(missing_ok=True)
    with rotor.instance() as inst:
        inst.init(**SETTINGS)
        before = drive(inst, 0, 10)
        inst.refused(inst.slave.deSerializeFMUstate, blob, match=text)
        assert not marker.exists()  # nothing in a blob is ever executed
        # no effect: the instance goes on exactly as a clean run
        assert before + drive(inst, 10, 20) == clean_run(rotor, 30, **SETTINGS)


def test_corrupt_core_state_is_refused_at_set_state(rotor: InProcess) -> None:
    """A blob that parses but whose core state is inconsistent (x of the wrong size) is
    refused by fmi2SetFMUstate, and the instance keeps its own state."""
    blob = mutate(good_blob(rotor), lambda d: d["core"].update(x=[0.0, 1.0]))
    with rotor.instance() as inst:
        inst.init(**SETTINGS)
        before = drive(inst, 0, 10)
        state = inst.slave.deSerializeFMUstate(blob)
        inst.refused(inst.slave.setFMUstate, state, match="x must be 4 finite numbers")
        inst.slave.freeFMUstate(state)
        assert before + drive(inst, 10, 20) == clean_run(rotor, 30, **SETTINGS)


# --- reset, instances ---------------------------------------------------------------------
def test_reset_gives_a_clean_run(rotor: InProcess) -> None:
    other = dict(SETTINGS, method="exp-strang", m=3.0, input_mode="hold")
    with rotor.instance() as inst:
        inst.init(**SETTINGS)
        first = drive(inst, 0, 60)
        inst.slave.reset()
        inst.init(**SETTINGS)  # the same settings again: the same run
        assert drive(inst, 0, 60) == first
        inst.slave.reset()
        inst.init(**other)  # other settings: as a fresh instance with them
        assert drive(inst, 0, 60) == clean_run(rotor, 60, **other)
        inst.slave.reset()  # back to the start values (none set this time)
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        assert inst.get("m", "k", "c", "h", *STATES) == [1.0, 1.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0]
        assert inst.get("method", "input_mode") == ["exp-strang", "hold"]
    assert first == clean_run(rotor, 60, **SETTINGS)


def test_reset_after_terminate_and_after_an_error(rotor: InProcess) -> None:
    with rotor.instance() as inst:
        inst.init(**SETTINGS)
        drive(inst, 0, 5)
        inst.slave.terminate()
        inst.slave.reset()
        inst.init(**SETTINGS)
        inst.refused(inst.slave.doStep, 0.5, 0.1, match="differs from the FMU's time")
        inst.slave.reset()
        inst.init(**SETTINGS)
        assert drive(inst, 0, 30) == clean_run(rotor, 30, **SETTINGS)


def test_state_of_a_reset_instance(rotor: InProcess) -> None:
    """(Found by the property test.) After fmi2Reset there is no core until the next
    initialization: a state taken then is the reset instance, and restoring it later
    gives a clean start."""
    with rotor.instance() as inst:
        inst.init(**SETTINGS)
        drive(inst, 0, 5)
        inst.slave.reset()
        state = inst.slave.getFMUstate()
        blob = inst.slave.serializeFMUstate(state)
        assert json.loads(blob)["core"] is None
        inst.init(**SETTINGS)
        drive(inst, 0, 5)
        inst.slave.setFMUstate(state)
        inst.slave.freeFMUstate(state)
        inst.init(**SETTINGS)
        assert drive(inst, 0, 20) == clean_run(rotor, 20, **SETTINGS)


def test_several_instances_are_independent(rotor: InProcess) -> None:
    a_set = SETTINGS
    b_set = dict(method="gauss4", h=0.1, m=2.0, k=5.0, epsilon=0.3, Omega=1.7, q1=0.5)
    expected_a = clean_run(rotor, 80, **a_set)
    expected_b = clean_run(rotor, 80, **b_set)
    with rotor.instance() as a, rotor.instance() as b, rotor.instance() as c:
        a.init(**a_set)
        b.init(**b_set)
        c.init()
        rows_a, rows_b = [], []
        for i in range(80):  # interleaved, with errors in a third instance in between
            rows_a += drive(a, i, 1)
            c.refused(c.slave.doStep, 123.0, 0.1, match="differs from the FMU's time")
            rows_b += drive(b, i, 1)
        assert rows_a == expected_a and rows_b == expected_b
        assert a.errors() == [] and b.errors() == [] and len(c.errors()) == 80


# --- bad input ----------------------------------------------------------------------------
BAD_PARAMETERS = {  # name: (variable, value, text the message must contain)
    "m-zero": ("m", 0.0, "m: must be > 0"),
    "m-negative": ("m", -2.0, "m: must be > 0"),
    "k-zero": ("k", 0.0, "k: must be > 0"),
    "k-negative": ("k", -1.0, "k: must be > 0"),
    "c-negative": ("c", -0.1, "c: must be >= 0"),
    "h-zero": ("h", 0.0, "h: must be > 0"),
    "h-negative": ("h", -0.01, "h: must be > 0"),
    "epsilon-negative": ("epsilon", -0.1, "epsilon: must be >= 0"),
    "m-nan": ("m", float("nan"), "m: must be a finite number"),
    "k-inf": ("k", float("inf"), "k: must be a finite number"),
    "Omega-inf": ("Omega", float("-inf"), "Omega: must be a finite number"),
    "h-nan": ("h", float("nan"), "h: must be a finite number"),
    "q1-nan": ("q1", float("nan"), "q1: must be a finite number"),
    "p2-inf": ("p2", float("inf"), "p2: must be a finite number"),
    "input_mode": ("input_mode", "spline", "must be 'hold' or 'extrapolate'"),
}


@pytest.mark.parametrize("case", sorted(BAD_PARAMETERS))
@pytest.mark.parametrize("when", ["instantiated", "initializationMode"])
def test_bad_parameters_are_refused_without_effect(rotor: InProcess, case: str,
                                                   when: str) -> None:
    name, value, text = BAD_PARAMETERS[case]
    with rotor.instance() as inst:
        if when == "initializationMode":
            inst.slave.setupExperiment(startTime=0.0)
            inst.slave.enterInitializationMode()
            inst.refused(lambda: inst.set(**{name: value}), match=(name, text))
        else:
            inst.refused(lambda: inst.set(**{name: value}), match=(name, text))
            inst.slave.setupExperiment(startTime=0.0)
            inst.slave.enterInitializationMode()
        inst.set(**SETTINGS)
        inst.slave.exitInitializationMode()
        rows = drive(inst, 0, 20)
    assert rows == clean_run(rotor, 20, **SETTINGS)  # the refused value never took effect
    assert all(all_finite(r) for r in rows)


def test_unknown_method_lists_the_known_ones(rotor: InProcess) -> None:
    with rotor.instance() as inst:
        text = inst.refused(lambda: inst.set(method="runge-kutta-99"),
                            match=("method", "'runge-kutta-99'"))
        for name in METHODS:
            assert name in text
        inst.init()
        assert inst.get("method") == ["exp-strang"]


@pytest.mark.parametrize("method,m,k,h", [("verlet", 1.0, 1.0, 2.0), ("verlet", 1.0, 4.0, 1.0),
                                          ("verlet", 2.0, 3.0, 5.0), ("heun", 1.0, 1.0, 1.5),
                                          ("rk4", 1.0, 1.0, 3.0),
                                          ("yoshida4", 1.0, 1.0, 1.6)])
def test_explicit_method_beyond_its_stability_limit(rotor: InProcess, method: str, m: float,
                                                    k: float, h: float) -> None:
    """Refused at fmi2ExitInitializationMode, naming the largest stable h (verlet: 2/omega)."""
    limit = stability_limit(method, jeffcott(m, k))
    assert h >= limit
    if method == "verlet":
        assert limit == pytest.approx(2.0 / math.sqrt(k / m), rel=1e-9)
    with rotor.instance() as inst:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(m=m, k=k, method=method, h=h)
        inst.refused(inst.slave.exitInitializationMode,
                     match=("h", f"must be below {limit:.6g} s", method))
        # still in initialization mode: correct h and go on
        inst.set(h=0.9 * limit)
        inst.slave.exitInitializationMode()
        rows = drive(inst, 0, 20)
    assert all(all_finite(r) for r in rows)


@pytest.mark.parametrize("name,value", [("F1", float("nan")), ("F2", float("inf")),
                                        ("phi", float("nan")), ("phi_dot", float("-inf"))])
def test_non_finite_inputs_are_refused(rotor: InProcess, name: str, value: float) -> None:
    with rotor.instance() as inst:
        inst.init(**SETTINGS)
        rows = drive(inst, 0, 10)
        inst.refused(lambda: inst.set(**{name: value}), match=(name, "must be a finite number"))
        rows += drive(inst, 10, 10)
        assert all(all_finite(r) for r in rows)
    assert rows == clean_run(rotor, 20, **SETTINGS)


@pytest.mark.parametrize("H", [0.0, -0.1, float("nan"), float("inf")])
def test_bad_communication_step_is_refused(rotor: InProcess, H: float) -> None:
    with rotor.instance() as inst:
        inst.init(**SETTINGS)
        rows = drive(inst, 0, 10)
        inst.refused(inst.slave.doStep, 1.0, H,
                     match=("communicationStepSize", "must be finite and > 0"))
        assert inst.real("q1") == rows[-1][0]
        rows += drive(inst, 10, 10)
    assert rows == clean_run(rotor, 20, **SETTINGS)


def _ulp_steps(t0: float, H: float, n: int) -> dict[str, list[float]]:
    """The communication points of n steps of H from t0 as masters compute them."""
    ns0, Hns = round(t0 * 1e9), round(H * 1e9)
    grid = Grid(t0, t0 + n * H, H)
    sums = [t0]
    for _ in range(n):
        sums.append(sums[-1] + H)
    return {"t0 + k H (fmpy, the C host)": [t0 + k * H for k in range(n + 1)],
            "running sum": sums,
            "georotor.core.grid.Grid": grid.points()[: n + 1],
            "libcosim (integer ns / 1e9)": [(ns0 + k * Hns) / 1e9 for k in range(n + 1)]}


@pytest.mark.parametrize("t0,H", [(0.0, 0.1), (1e9, 0.1), (1e9, 1e-3), (3.7e7, 0.02)])
def test_the_fmu_follows_the_masters_clock(rotor: InProcess, t0: float, H: float) -> None:
    """Each master's clock is accepted and becomes the FMU's time (so rounding never
    accumulates into a refusal), also at t = 1e9 s over thousands of steps.

    (Issue 11, item 8: this test used to accept a point 0.6e-9 t late at every step, a
    master whose clock runs wrong by 1e-9 relative. At t = 1e9 that tolerance accepts a
    point 1 s off: a missed or repeated step of 0.6 s. No master's clock is wrong by more
    than a few ulps (slave.TIME_ULPS), so the premise became the four real clocks.)"""
    n = 3000
    for name, points in _ulp_steps(t0, H, n).items():
        with rotor.instance() as inst:
            inst.init(start_time=points[0], **SETTINGS)
            for k in range(n):
                step = points[k + 1] - points[k] if "libcosim" not in name else round(
                    H * 1e9) / 1e9
                inst.slave.doStep(points[k], step)
                assert inst.slave.getRealStatus(2) == points[k] + step, name
            assert inst.errors() == [], name


def test_a_point_off_by_more_than_a_few_ulps_is_refused(rotor: InProcess) -> None:
    """(Issue 11, item 8.) At t = 1e9 a gap of 0.9 s and a step back of 0.6 s were taken as
    the current time; now a point off by more than TIME_ULPS ulps of t is refused, and a
    step too short to advance the time past that tolerance too."""
    t = 1e9
    with rotor.instance() as inst:
        inst.init(start_time=t, **SETTINGS)
        before = inst.get(*OUT)
        tol = TIME_ULPS * math.ulp(t + t)  # ulps of |t| + |startTime|
        for point in (t + 0.9, t - 0.6, t + 2 * tol, t - 2 * tol):
            inst.refused(inst.slave.doStep, point, 0.1, match="differs from the FMU's time")
        inst.refused(inst.slave.doStep, t, tol, match="above the time resolution")
        assert inst.get(*OUT) == before and inst.slave.getRealStatus(2) == t
        inst.slave.doStep(t + tol / 2, 0.1)  # within the tolerance: accepted, its time
        assert inst.slave.getRealStatus(2) == t + tol / 2 + 0.1


# --- illegal call sequences ---------------------------------------------------------------
def _setup(inst: Instance) -> None:
    inst.slave.setupExperiment(startTime=0.0)


def _enter(inst: Instance) -> None:
    _setup(inst)
    inst.slave.enterInitializationMode()


def _init(inst: Instance) -> None:
    _enter(inst)
    inst.slave.exitInitializationMode()


def _terminated(inst: Instance) -> None:
    _init(inst)
    inst.slave.terminate()


ILLEGAL = {  # name: (bring the instance here, the illegal call, text of the message)
    "doStep-before-init": (lambda i: None, lambda i: i.slave.doStep(0.0, 0.1),
                           "fmi2DoStep is not allowed in state 'instantiated'"),
    "doStep-in-init-mode": (_enter, lambda i: i.slave.doStep(0.0, 0.1),
                            "fmi2DoStep is not allowed in state 'initializationMode'"),
    "doStep-after-terminate": (_terminated, lambda i: i.slave.doStep(0.0, 0.1),
                               "not allowed in state 'terminated'"),
    "doStep-wrong-time": (_init, lambda i: i.slave.doStep(0.3, 0.1),
                          "currentCommunicationPoint 0.3 differs"),
    "terminate-in-init-mode": (_enter, lambda i: i.slave.terminate(),
                               "fmi2Terminate is not allowed in state 'initializationMode'"),
    "terminate-twice": (_terminated, lambda i: i.slave.terminate(),
                        "fmi2Terminate is not allowed in state 'terminated'"),
    "getReal-before-enter": (_setup, lambda i: i.get("q1"),
                             "fmi2GetReal is not allowed in state 'instantiated'"),
    "getString-before-enter": (lambda i: None, lambda i: i.get("method"),
                               "fmi2GetString is not allowed"),
    "exit-without-enter": (_setup, lambda i: i.slave.exitInitializationMode(),
                           "fmi2ExitInitializationMode is not allowed in state 'instantiated'"),
    "exit-twice": (_init, lambda i: i.slave.exitInitializationMode(),
                   "not allowed in state 'stepComplete'"),
    "enter-twice": (_enter, lambda i: i.slave.enterInitializationMode(),
                    "fmi2EnterInitializationMode is not allowed"),
    "setup-in-init-mode": (_enter, lambda i: i.slave.setupExperiment(startTime=0.0),
                           "fmi2SetupExperiment is not allowed"),
    "setup-stop-before-start": (lambda i: None,
                                lambda i: i.slave.setupExperiment(startTime=1.0, stopTime=0.5),
                                "startTime <= stopTime"),
    "set-fixed-parameter-after-init": (_init, lambda i: i.set(m=2.0),
                                       "parameter 'm' (variability fixed) cannot be set in "
                                       "state 'stepComplete'"),
    "set-method-after-init": (_init, lambda i: i.set(method="verlet"),
                              "cannot be set in state 'stepComplete'"),
    "set-state-after-init": (_init, lambda i: i.set(q1=1.0),
                             "output 'q1' (variability continuous) cannot be set in state"),
    "set-calculated-parameter": (_enter, lambda i: i.set(omega_h=1.0), "cannot be set"),
    "set-calculated-output": (_init, lambda i: i.set(energy=1.0), "'energy'"),
    "getReal-unknown-vr": (_init, lambda i: i.slave.getReal([999]),
                           "no Real variable has valueReference 999"),
    "setReal-on-a-string": (_enter, lambda i: i.slave.setReal(
        [i.fmu.vars["method"].valueReference], [1.0]), "no Real variable has valueReference"),
    "setString-on-a-real": (_enter, lambda i: i.slave.setString(
        [i.fmu.vars["m"].valueReference], ["x"]), "no String variable has valueReference"),
}


@pytest.mark.parametrize("case", sorted(ILLEGAL))
def test_illegal_calls_give_fmi2error_and_have_no_effect(rotor: InProcess, case: str) -> None:
    prepare, call, text = ILLEGAL[case]
    with rotor.instance() as inst:
        prepare(inst)
        inst.refused(call, inst, match=text)
        # the instance is as before: it can finish the (reset) sequence and run cleanly
        inst.slave.reset()
        inst.init(**SETTINGS)
        assert drive(inst, 0, 15) == clean_run(rotor, 15, **SETTINGS)


def test_errors_never_crash_and_never_leave_nan(rotor: InProcess) -> None:
    """A burst of every kind of bad call on one instance between good steps."""
    with rotor.instance() as inst:
        inst.init(**SETTINGS)
        rows = []
        for i in range(30):
            rows += drive(inst, i, 1)
            for bad in (lambda: inst.set(F1=float("nan")), lambda: inst.set(m=-1.0),
                        lambda t=(i + 1) * 0.1: inst.slave.doStep(t, -1.0),
                        lambda: inst.slave.doStep(99.0, 0.1),
                        lambda: inst.slave.exitInitializationMode()):
                with pytest.raises(FMICallException):
                    bad()
        assert all(all_finite(r) for r in rows)
        assert len(inst.errors()) == 150
    assert rows == clean_run(rotor, 30, **SETTINGS)


def test_states_as_starts_are_used(rotor: InProcess) -> None:
    """The state outputs are settable before initialization (initial = exact) and are the
    initial state of the run."""
    with rotor.instance() as inst:
        inst.init(epsilon=0.0, method="exp-strang", q1=1.0, q2=-0.5, p1=0.25, p2=2.0)
        assert inst.states() == [1.0, -0.5, 0.25, 2.0]
        inst.slave.doStep(0.0, math.pi)  # half a period of the free vibration (omega = 1)
        # 315 exact-flow substeps composed into one matrix: rounding ~ 1e-14
        assert np.allclose(inst.states(), [-1.0, 0.5, -0.25, -2.0], rtol=0.0, atol=1e-12)




@pytest.mark.parametrize("serialized", [False, True])
def test_state_taken_in_initialization_mode_keeps_what_was_set(rotor: InProcess,
                                                              serialized: bool) -> None:
    """(Found by the property test.) A get builds the core in initialization mode; a start
    value set after it, then an FMU state taken and restored (directly, or serialized and
    de-serialized), must still be the initial state: the stale core is never restored."""
    with rotor.instance() as inst, rotor.instance() as ref:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.get("q1")
        inst.set(p1=0.3, q2=-0.2)
        state = inst.slave.getFMUstate()
        if serialized:
            state = inst.slave.deSerializeFMUstate(inst.slave.serializeFMUstate(state))
        inst.slave.setFMUstate(state)
        inst.slave.freeFMUstate(state)
        inst.slave.exitInitializationMode()
        assert inst.get("p1", "q2") == [0.3, -0.2]
        ref.init(p1=0.3, q2=-0.2)
        assert drive(inst, 0, 10) == drive(ref, 0, 10)
