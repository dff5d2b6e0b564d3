"""The FMI per-call floor (issue 14): fmi2GetReal/Integer/Boolean of outputs and parameters are
served from a buffer the C layer holds (no Python runs), fmi2SetReal of a plain input is stored
there (no Python runs), and a co-simulation step enters Python once, in fmi2DoStep; the values
are exactly those the slave computes (also right after a set of a feedthrough model's input).
And a logger that calls back into the FMU from a Python host gets each message once (issue 11,
item 1). Speed itself is shown by benchmarks/fmu_overhead.py, not here."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from fmuhelp import Unzipped, unzip_session


@pytest.fixture(scope="module")
def rotor(fmu_dir: Path) -> Iterator[Unzipped]:
    yield from unzip_session(fmu_dir)


class PythonCalls:
    """Counts the Python functions of the FMU's own package called while active (the FMU runs
    in this thread: sys.setprofile sees them). The package is imported once per process under
    its content-derived name, from the first extraction of the FMU: frames are matched by that
    name, not by this extraction's folder."""

    def __init__(self, where: str) -> None:
        alias = (Path(where) / "resources" / "slavemodule.txt").read_text().split(".")[0]
        self.marker, self.names = f"/resources/{alias}/", []

    def __enter__(self) -> PythonCalls:
        def prof(frame, event, arg):
            if event == "call" and self.marker in frame.f_code.co_filename:
                self.names.append(frame.f_code.co_name)
        sys.setprofile(prof)
        return self

    def __exit__(self, *exc) -> None:
        sys.setprofile(None)


def test_a_step_enters_python_once_and_gets_and_sets_never(rotor: Unzipped) -> None:
    with rotor.instance() as inst:
        inst.init(method="verlet", h=0.01, drive=True)
        outs = [rotor.vars[n].valueReference for n in ("q1", "q2", "p1", "p2")]
        params = [rotor.vars[n].valueReference for n in ("m", "k", "h", "omega_h")]
        ins = [rotor.vars[n].valueReference for n in ("phi", "phi_dot", "phi_ddot")]
        drive, method = rotor.vars["drive"].valueReference, rotor.vars["method"].valueReference
        inst.slave.doStep(0.0, 0.01)
        with PythonCalls(rotor.dir) as calls:
            for k in range(1, 101):
                inst.slave.setReal(ins, [1.02 * k * 0.01, 1.02, 0.0])
                inst.slave.doStep(k * 0.01, 0.01)
                inst.slave.getReal(outs)
                inst.slave.getReal(params)
                inst.slave.getBoolean([drive])
        assert calls.names.count("_fmi_do_step") == 100
        assert "_fmi_get" not in calls.names and "_fmi_set" not in calls.names
        with PythonCalls(rotor.dir) as calls:
            inst.slave.getString([method])  # not buffered: Python answers
            inst.get("energy")  # computed when asked (lazy), then buffered until the next step
            inst.get("energy")
        assert calls.names.count("_fmi_get") == 2


def test_buffered_values_are_the_slaves(rotor: Unzipped) -> None:
    """What the buffer serves equals what the slave's _fmi_get answers, value for value, after
    steps, sets, a state restore and a reset: after a step the lazy outputs (energy, v1, v2)
    are stale, so a get of every Real goes to Python once; the same get again is served from
    the buffer."""
    names = [n for n, v in rotor.vars.items() if v.type == "Real"]

    def both() -> list[float]:
        with PythonCalls(rotor.dir) as slow:
            a = inst.get(*names)
        with PythonCalls(rotor.dir) as fast:
            b = inst.get(*names)
        assert slow.names.count("_fmi_get") == 1 and "_fmi_get" not in fast.names
        assert a == b
        return a

    with rotor.instance() as inst:
        inst.init(method="exp-strang", h=0.05, c=0.01, input_mode="extrapolate")
        for k in range(20):
            inst.set(F1=0.1 * k, F2=-0.05 * k)
            inst.slave.doStep(k * 0.1, 0.1)
            both()
        state = inst.slave.getFMUstate()
        saved = inst.get(*names)
        inst.slave.doStep(2.0, 0.1)
        assert both() != saved
        inst.slave.setFMUstate(state)
        assert inst.get(*names) == saved
        inst.slave.freeFMUstate(state)
        inst.slave.reset()
        with pytest.raises(FMICallException):  # instantiated: no get (the buffer knows)
            inst.get("q1")


def test_a_feedthrough_output_follows_its_input_at_once(fmu_dir: Path) -> None:
    u = Unzipped(fmu_dir / "LinearBearing.fmu")
    try:
        with u.instance() as inst:
            inst.init(Kxx=2.0, Cxx=0.5)
            for k in range(5):
                x, v = 0.1 * k, -0.2 * k
                inst.set(x=x, vx=v)
                assert inst.get("Fx") == [-2.0 * x - 0.5 * v]
                inst.slave.doStep(k * 0.1, 0.1)
                assert inst.get("Fx") == [-2.0 * x - 0.5 * v]
    finally:
        u.cleanup()


def test_a_logger_calling_back_gets_each_message_once(rotor: Unzipped) -> None:
    """fmpy's logger (Python, through ctypes) calls the FMU back: a get and a bad set, which
    logs an error itself. Each message arrives once, the logger is never entered recursively."""
    from fmpy.fmi2 import FMU2Slave

    from georotor.host import fmulog

    m = rotor.vars["m"].valueReference
    q1 = rotor.vars["q1"].valueReference
    seen: list[tuple[int, str]] = []
    depth = [0]
    slave: list = []

    def logger(env, name, status, category, message) -> None:
        depth[0] += 1
        seen.append((depth[0], message.decode()))
        if len(seen) < 5:
            s = slave[0]
            s.getReal([q1])
            try:
                s.setReal([m], [-2.0])
            except FMICallException:
                pass
        depth[0] -= 1

    from ctypes import byref

    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )
    from fmpy.logging import addLoggerProxy

    cb = fmi2CallbackFunctions()
    cb.logger = keep = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))  # fmpy's proxy formats the message, then calls logger
    s = FMU2Slave(guid=rotor.md.guid, unzipDirectory=rotor.dir,
                  modelIdentifier="JeffcottRotor", instanceName="reenter")
    s.instantiate(callbacks=cb)
    slave.append(s)
    try:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(0.0, 0.1)
        with pytest.raises(FMICallException):
            s.setReal([m], [-1.0])
    finally:
        s.freeInstance()
        fmulog.callbacks()  # the proxy's logger is global: the project's router again
        del keep
    assert [d for d, _ in seen] == [1] * 5  # 1 outer message, then one per nested bad set
    assert "cannot be set in state 'stepComplete'" in seen[0][1]
    assert len({msg for _, msg in seen}) == 1  # the same text: each call's own message


def test_the_benchmarks_layer_free_step_is_the_fmus(fmu_dir: Path) -> None:
    """benchmarks/fmu_overhead.py times a layer-free step written on the core's privates as a
    bound on what the Python step could still give; it must stay the FMU's step, bit for bit
    (it checks that itself before timing; here a change of the core that breaks it fails)."""
    import importlib.util

    path = Path(__file__).resolve().parent.parent / "benchmarks" / "fmu_overhead.py"
    spec = importlib.util.spec_from_file_location("fmu_overhead_bench", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    fmu = fmu_dir / "JeffcottRotor.fmu"
    real = bench.Runner(fmu, {"method": "verlet", "h": bench.H}, "percall_real")
    made = {}
    try:
        made = bench.instrument_runners(fmu, real, steps=300)  # exits if not bit-identical
        flat = made["georotor, layer-free"]
        outs = [real.vr[n] for n in ("q1", "q2", "p1", "p2")]
        for r in (real, flat):
            r.batch(300, "both")
        assert real.fmu.getReal(outs) == flat.fmu.getReal(outs)
        assert max(map(abs, real.fmu.getReal(outs))) > 0.0  # it moved
    finally:
        for r in (real, *made.values()):
            r.close()
