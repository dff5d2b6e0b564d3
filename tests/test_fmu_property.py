"""A stateful property test: random FMI call sequences on the JeffcottRotor slave, in-process
(the slave as the C layer calls it) and, with fewer examples, through the built FMU.

Hypothesis drives one instance with random calls (setup, initialization, parameter
and input sets with good and bad values, steps of random length, gets, FMU state get / set /
serialize, terminate, reset) next to an oracle: the FMI 2.0 call-sequence rules plus a core
RotorModel driven with the same parameters and inputs. Every call must give the oracle's
status; a legal sequence gives exactly (bit for bit) the oracle's outputs; a refused call
(illegal in its state, or a bad value) gives fmi2Error with a log message and has no effect;
the host never crashes.

The examples are derandomized by default (tests/conftest.py: the same sequences on every run,
in CI too); ``GEOROTOR_HYPOTHESIS=random pytest tests/test_fmu_property.py`` draws new ones.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmuhelp import ERROR, OK, InProcess, Instance, Unzipped, in_process_session, unzip_session
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    Bundle,
    RuleBasedStateMachine,
    initialize,
    invariant,
    rule,
    run_state_machine_as_test,
)

from georotor.core.methods import METHODS
from georotor.errors import GeorotorError
from georotor.rotor.model import jeffcott_model

STATES = ("q1", "q2", "p1", "p2")
INPUTS = ("F1", "F2", "phi", "phi_dot", "phi_ddot")
DEFAULTS: dict[str, Any] = {
    "m": 1.0, "k": 1.0, "c": 0.0, "Omega": 1.02, "epsilon": 0.1, "method": "exp-strang",
    "h": 0.01, "drive": False, "input_mode": "hold", "q1": 0.0, "q2": 0.0, "p1": 0.0, "p2": 0.0,
}
NAN, INF = float("nan"), float("inf")
# Values a master might send, good and bad. Few distinct h, H and phi_dot keep the number of
# step maps the FMU (and the oracle) compute small: each is a matrix power, ~1 ms.
VALUES = {
    "m": [1.0, 2.5, 0.0, -1.0, NAN], "k": [1.0, 4.0, 0.0, -2.0, INF],
    "c": [0.0, 0.05, -0.1, NAN], "Omega": [1.02, 0.5, INF], "epsilon": [0.1, 0.0, -0.1],
    "method": ["exp-strang", "verlet", "gauss4", "heun", "yoshida4", "bogus"],
    "h": [0.01, 0.05, 0.4, 1.5, 0.0, -0.01, NAN], "drive": [False, True],
    "input_mode": ["hold", "extrapolate", "cubic"],
    "q1": [0.0, 1.0, NAN], "q2": [0.0, -0.5], "p1": [0.0, 0.3, INF], "p2": [0.0, 2.0],
}
INPUT_VALUES = [0.0, 0.2, -0.3, 1.0, NAN, INF]
STEPS = [0.1, 0.25, 0.5, 0.0, -0.1]


def documented_ranges(fmu: Unzipped | InProcess) -> dict[str, tuple[float, float]]:
    """(min, max) of every numeric variable, as the model description declares them."""
    out = {}
    for v in fmu.md.modelVariables:
        if v.type in ("Real", "Integer"):
            out[v.name] = (-math.inf if v.min is None else float(v.min),
                           math.inf if v.max is None else float(v.max))
    return out


def valid(name: str, value: Any, ranges: dict[str, tuple[float, float]]) -> bool:
    """Whether fmi2SetXXX must accept the value: the documented interface (finite numbers
    within the declared min/max; a method of the list; a documented input mode)."""
    if name == "method":
        return value in METHODS
    if name == "input_mode":
        return value in ("hold", "extrapolate")
    if name == "drive":
        return True
    lo, hi = ranges[name]
    return math.isfinite(value) and lo <= value <= hi


class Oracle:
    """What the FMU must do: mode, time, values, and a core model once initialized."""

    def __init__(self) -> None:
        self.mode = "instantiated"
        self.start_time = 0.0
        self.time = 0.0
        self.values = dict(DEFAULTS)
        self.inputs = dict.fromkeys(INPUTS, 0.0)
        self.model = None

    def build(self):
        """The core model from the current values, or the GeorotorError the FMU reports."""
        v = self.values
        model = jeffcott_model(v["m"], v["k"], v["c"], v["Omega"], v["epsilon"], v["method"],
                               v["h"], v["drive"], v["input_mode"])
        model.reset(self.time, [v[n] for n in STATES])
        return model


class FMUMachine(RuleBasedStateMachine):
    fmu: Unzipped | InProcess  # set by the test
    ranges: dict[str, tuple[float, float]] = {}

    saved = Bundle("saved")

    def __init__(self) -> None:
        super().__init__()
        self.inst: Instance | None = None
        self.oracle = Oracle()
        self.states: list = []  # every FMU state taken, freed at the end

    @initialize(initialized=st.sampled_from([True, True, True, False]), data=st.data())
    def instantiate(self, initialized: bool, data: st.DataObject) -> None:
        """A fresh instance; mostly taken through a legal initialization with valid values
        (so that the random calls after it reach the stepping), sometimes left instantiated."""
        self.inst = self.fmu.instance()
        if initialized:
            values = {name: data.draw(st.sampled_from(
                [v for v in vs if valid(name, v, self.ranges)])) for name, vs in VALUES.items()}
            self.setup_experiment(0.0)
            self.enter_initialization_mode()
            for name, value in values.items():
                self.call(True, lambda n=name, v=value: self.inst.set(**{n: v}))
                self.oracle.values[name] = value
            self.exit_initialization_mode()  # may be refused: h beyond a stability limit

    def teardown(self) -> None:
        if self.inst is not None:
            for state in self.states:
                self.inst.slave.freeFMUstate(state)
            self.inst.free()

    # --- helpers ----------------------------------------------------------------------
    def call(self, legal: bool, fn, *args: Any) -> Any:
        """Run an FMI call; legal calls must succeed, others give fmi2Error + a message."""
        before = len(self.inst.log)
        try:
            result = fn(*args)
        except FMICallException as e:
            assert not legal, f"legal call refused: {self.inst.log[before:]}"
            assert e.status == ERROR, f"status {e.status}"
            assert any(s == ERROR and m for s, _, m in self.inst.log[before:]), "no message"
            return None
        assert legal, "an illegal call was accepted"
        assert all(s == OK for s, _, _ in self.inst.log[before:]), self.inst.log[before:]
        return result

    # --- the call sequence ------------------------------------------------------------
    @rule(start=st.sampled_from([0.0, 1.5]))
    def setup_experiment(self, start: float) -> None:
        o = self.oracle
        legal = o.mode == "instantiated"
        self.call(legal, lambda: self.inst.slave.setupExperiment(startTime=start))
        if legal:
            o.start_time = start

    @rule()
    def enter_initialization_mode(self) -> None:
        o = self.oracle
        legal = o.mode == "instantiated"
        self.call(legal, self.inst.slave.enterInitializationMode)
        if legal:
            o.mode, o.time = "initializationMode", o.start_time

    @rule()
    def exit_initialization_mode(self) -> None:
        o = self.oracle
        model = None
        if o.mode == "initializationMode":
            try:
                model = o.build()
            except GeorotorError:
                model = None  # e.g. h beyond an explicit method's stability limit
        self.call(model is not None, self.inst.slave.exitInitializationMode)
        if model is not None:
            o.mode, o.model = "stepComplete", model

    @rule(name=st.sampled_from(sorted(VALUES)), data=st.data())
    def set_parameter_or_start(self, name: str, data: st.DataObject) -> None:
        value = data.draw(st.sampled_from(VALUES[name]))
        o = self.oracle
        legal = (o.mode in ("instantiated", "initializationMode")
                 and valid(name, value, self.ranges))
        self.call(legal, lambda: self.inst.set(**{name: value}))
        if legal:
            o.values[name] = value

    @rule(name=st.sampled_from(INPUTS), value=st.sampled_from(INPUT_VALUES))
    def set_input(self, name: str, value: float) -> None:
        o = self.oracle
        legal = o.mode != "terminated" and math.isfinite(value)
        self.call(legal, lambda: self.inst.set(**{name: value}))
        if legal:
            o.inputs[name] = value

    @rule(H=st.sampled_from(STEPS), off=st.sampled_from([0.0, 0.0, 0.0, 0.7]))
    def do_step(self, H: float, off: float) -> None:
        o = self.oracle
        legal = o.mode == "stepComplete" and H > 0 and off == 0.0
        self.call(legal, self.inst.slave.doStep, o.time + off, H)
        if legal:
            i = o.inputs
            o.model.advance(H, (i["F1"], i["F2"]), i["phi"], i["phi_dot"], i["phi_ddot"])
            o.time += H

    @rule(Hs=st.lists(st.sampled_from(STEPS[:3]), min_size=1, max_size=8))
    def run(self, Hs: list[float]) -> None:
        """Several legal-length steps in a row (the common case of a co-simulation)."""
        for H in Hs:
            self.do_step(H, 0.0)

    @rule()
    def terminate(self) -> None:
        o = self.oracle
        legal = o.mode == "stepComplete"
        self.call(legal, self.inst.slave.terminate)
        if legal:
            o.mode = "terminated"

    @rule()
    def reset(self) -> None:
        self.call(True, self.inst.slave.reset)
        self.oracle = Oracle()

    # --- outputs ----------------------------------------------------------------------
    @rule()
    def get_outputs(self) -> None:
        o = self.oracle
        expected = None
        if o.mode == "initializationMode":
            try:  # the FMU builds its core for the first get in initialization mode
                expected = o.build()
            except GeorotorError:
                expected = None
        elif o.mode in ("stepComplete", "terminated"):
            expected = o.model
        got = self.call(expected is not None,
                        lambda: self.inst.get(*STATES, "energy", "omega_h"))
        if expected is not None:
            want = [*expected.xl, expected.energy(), expected.omega_h()]
            assert got == want, (got, want)  # bit-identical to the core
            assert self.call(True, lambda: self.inst.get("method")) == [o.values["method"]]

    # --- FMU state --------------------------------------------------------------------
    @rule(target=saved)
    def get_fmu_state(self):
        state = self.call(True, self.inst.slave.getFMUstate)
        self.states.append(state)
        return (state, copy.deepcopy(self.oracle))

    @rule(saved=saved)
    def set_fmu_state(self, saved) -> None:
        state, oracle = saved
        self.call(True, self.inst.slave.setFMUstate, state)
        self.oracle = copy.deepcopy(oracle)

    @rule(saved=saved)
    def serialize_round_trip(self, saved) -> None:
        """A serialized state, de-serialized and set, is the state itself."""
        state, oracle = saved
        blob = self.call(True, self.inst.slave.serializeFMUstate, state)
        again = self.call(True, self.inst.slave.deSerializeFMUstate, blob)
        self.call(True, self.inst.slave.setFMUstate, again)
        self.inst.slave.freeFMUstate(again)
        self.oracle = copy.deepcopy(oracle)

    @rule(junk=st.binary(max_size=64))
    def deserialize_junk(self, junk: bytes) -> None:
        self.call(False, self.inst.slave.deSerializeFMUstate, junk)

    @invariant()
    def alive(self) -> None:
        # the instance answers (fmi2GetRealStatus, fmi2LastSuccessfulTime, is always legal)
        if self.inst is not None:
            assert math.isfinite(self.inst.slave.getRealStatus(2))


def _run(fmu: Unzipped | InProcess, examples: int) -> None:
    FMUMachine.fmu, FMUMachine.ranges = fmu, documented_ranges(fmu)
    run_state_machine_as_test(FMUMachine, settings=settings(
        max_examples=examples, stateful_step_count=50, deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much]))


def test_random_call_sequences() -> None:
    for slave in in_process_session():
        _run(slave, 200)


def test_random_call_sequences_through_the_fmu(fmu_dir: Path) -> None:
    for fmu in unzip_session(fmu_dir):
        _run(fmu, 30)


def test_machine_draws_every_settable_variable(fmu_dir: Path) -> None:
    """The machine sets every variable the interface lets a master set (so the oracle's
    coverage keeps up when variables are added)."""
    md = read_model_description(str(fmu_dir / "JeffcottRotor.fmu"))
    settable = {v.name for v in md.modelVariables
                if v.causality in ("parameter", "input") or v.initial == "exact"}
    assert settable == {*VALUES, *INPUTS} == {*DEFAULTS, *INPUTS}
