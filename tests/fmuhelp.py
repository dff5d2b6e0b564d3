"""Helpers for the FMU tests: one :class:`Instance` interface over two ways to drive a model.

* :class:`Unzipped`: a built FMU through fmpy's FMU2Slave, as a user drives it (the C layer
  included). The log of several instances is routed by instance name (georotor.host.fmulog,
  the router the project's masters use too): every :class:`Instance` gets a unique name.
* :class:`InProcess`: the model's :class:`georotor.fmi.Slave` itself, driven through
  :class:`SlaveDriver`, which calls the ``_fmi_*`` methods as the C layer does and raises as
  fmpy does (fast, no build, no compiler: the FMI semantics tests use it).
"""

from __future__ import annotations

import ctypes
import importlib
import itertools
import math
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import ElementTree

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from georotor.host import fmulog

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
_names = itertools.count()


class Unzipped:
    """An FMU extracted once, with its model description and variable tables."""

    def __init__(self, fmu: Path, where: Path | None = None) -> None:
        self.path = Path(fmu)
        self.md = read_model_description(str(fmu))
        self.dir = extract(str(fmu), unzipdir=None if where is None else str(where))
        self.vars = {v.name: v for v in self.md.modelVariables}

    def instance(self, **kw: Any) -> Instance:
        return Instance(self, **kw)

    def open(self, name: str, logging_on: bool) -> tuple[list, Any]:
        """(log, FMU2Slave) of a new instance."""
        log = fmulog.register(name)
        slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                          modelIdentifier=self.md.coSimulation.modelIdentifier,
                          instanceName=name)
        slave.instantiate(callbacks=fmulog.callbacks(), loggingOn=logging_on)
        return log, slave

    def close(self, name: str, log: list, slave: Any) -> None:
        slave.freeInstance()
        fmulog.unregister(name, log)

    def cleanup(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


class InProcess:
    """A model's Slave class in this process, with the model description it declares (read
    back by fmpy, so tests look variables up as for a built FMU)."""

    def __init__(self, model: str | type, where: Path) -> None:
        """``model``: a slave module's name, or a slave class (a variant with ports)."""
        if isinstance(model, str):
            self.cls = getattr(importlib.import_module(f"georotor.fmi.slaves.{model}"), model)
        else:
            self.cls, model = model, model.__name__
        self.path = Path(where) / f"{model}_modelDescription.xml"
        ElementTree(self.cls(instance_name="md").to_xml("in-process")).write(
            self.path, encoding="UTF-8", xml_declaration=True)
        self.md = read_model_description(str(self.path))
        self.vars = {v.name: v for v in self.md.modelVariables}

    def instance(self, **kw: Any) -> Instance:
        return Instance(self, **kw)

    def open(self, name: str, logging_on: bool) -> tuple[list, Any]:
        log: list = []
        return log, SlaveDriver(self.cls(instance_name=name), log, logging_on)

    def close(self, name: str, log: list, slave: Any) -> None:
        slave.freeInstance()

    def cleanup(self) -> None:
        self.path.unlink(missing_ok=True)


class SlaveDriver:
    """FMU2Slave's methods on a Slave object, as the FMI C layer calls it: values converted as
    C converts them, the slave's log queue forwarded (messages above fmi2OK, or all with
    logging on) and a status above fmi2Warning raised as fmpy raises it."""

    def __init__(self, slave: Any, log: list, logging_on: bool = False) -> None:
        self.obj, self.log, self.logging_on = slave, log, logging_on

    def _done(self, fn: str, status: int) -> int:
        for m in self.obj.log_queue:
            if m.status > OK or self.logging_on:
                self.log.append((m.status, m.category, m.msg))
        self.obj.log_queue.clear()
        if status > WARNING:
            raise FMICallException(function=fn, status=status)
        return status

    def setupExperiment(self, tolerance: float | None = None, startTime: float = 0.0,
                        stopTime: float | None = None) -> int:
        return self._done("fmi2SetupExperiment", self.obj._fmi_setup_experiment(
            tolerance is not None, tolerance or 0.0, float(startTime), stopTime is not None,
            0.0 if stopTime is None else float(stopTime)))

    def enterInitializationMode(self) -> int:
        return self._done("fmi2EnterInitializationMode",
                          self.obj._fmi_enter_initialization_mode())

    def exitInitializationMode(self) -> int:
        return self._done("fmi2ExitInitializationMode",
                          self.obj._fmi_exit_initialization_mode())

    def doStep(self, currentCommunicationPoint: float, communicationStepSize: float,
               noSetFMUStatePriorToCurrentPoint: bool = True) -> int:
        return self._done("fmi2DoStep", self.obj._fmi_do_step(
            float(currentCommunicationPoint), float(communicationStepSize),
            bool(noSetFMUStatePriorToCurrentPoint)))

    def terminate(self) -> int:
        return self._done("fmi2Terminate", self.obj._fmi_terminate())

    def reset(self) -> int:
        return self._done("fmi2Reset", self.obj._fmi_reset())

    def freeInstance(self) -> None:
        self.obj._fmi_free()
        self._done("fmi2FreeInstance", OK)

    def _get(self, kind: str, vr: list[int], conv: Callable[[Any], Any]) -> list:
        status, values = self.obj._fmi_get(kind, [int(v) for v in vr])
        self._done(f"fmi2Get{kind}", status)
        return [conv(v) for v in values]

    def getReal(self, vr: list[int]) -> list[float]:
        return self._get("Real", vr, float)

    def getInteger(self, vr: list[int]) -> list[int]:
        return self._get("Integer", vr, lambda v: ctypes.c_int(v).value)

    def getBoolean(self, vr: list[int]) -> list[bool]:
        return self._get("Boolean", vr, bool)

    def getString(self, vr: list[int]) -> list[bytes]:
        return self._get("String", vr, lambda v: v.encode())

    def _set(self, kind: str, vr: list[int], values: list) -> int:
        return self._done(f"fmi2Set{kind}", self.obj._fmi_set(kind, [int(v) for v in vr],
                                                             values))

    def setReal(self, vr: list[int], value: list) -> int:
        return self._set("Real", vr, [ctypes.c_double(v).value for v in value])

    def setInteger(self, vr: list[int], value: list) -> int:
        return self._set("Integer", vr, [ctypes.c_int(v).value for v in value])

    def setBoolean(self, vr: list[int], value: list) -> int:
        return self._set("Boolean", vr, [bool(ctypes.c_int(v).value) for v in value])

    def setString(self, vr: list[int], value: list) -> int:
        return self._set("String", vr, [None if v is None else
                                        (v.decode("utf-8", "replace") if isinstance(v, bytes)
                                         else str(v)) for v in value])

    def getFMUstate(self) -> Any:
        state = self.obj._fmi_get_state()
        self._done("fmi2GetFMUstate", OK)
        return state

    def setFMUstate(self, state: Any) -> int:
        return self._done("fmi2SetFMUstate", self.obj._fmi_set_state(state))

    def freeFMUstate(self, state: Any) -> None:
        self._done("fmi2FreeFMUstate", OK)

    def serializeFMUstate(self, state: Any) -> bytes:
        blob = self.obj._fmi_serialize(state)
        self._done("fmi2SerializeFMUstate", OK)
        return blob

    def deSerializeFMUstate(self, serializedState: bytes, state: Any = None) -> Any:
        restored = self.obj._fmi_deserialize(bytes(serializedState))
        self._done("fmi2DeSerializeFMUstate", ERROR if restored is None else OK)
        return restored

    def getRealStatus(self, kind: int) -> float:
        status, value = self.obj._fmi_status("Real", int(kind))
        self._done("fmi2GetRealStatus", status)
        return value


class Instance:
    """One instance (FMU2Slave, or SlaveDriver in-process); set/get by variable name, with its
    own captured log."""

    def __init__(self, fmu: Unzipped | InProcess, name: str | None = None,
                 logging_on: bool = False) -> None:
        self.fmu = fmu
        self.name = name or f"inst{next(_names)}"
        self.log, self.slave = fmu.open(self.name, logging_on)
        self.alive = True

    # --- values by name -----------------------------------------------------------------
    def set(self, **values: Any) -> None:
        """fmi2SetXXX per variable (one call each, in the given order)."""
        for name, value in values.items():
            v = self.fmu.vars[name]
            fn = {"Real": self.slave.setReal, "Integer": self.slave.setInteger,
                  "Boolean": self.slave.setBoolean, "String": self.slave.setString}[v.type]
            fn([v.valueReference], [value])

    def get(self, *names: str) -> list:
        """Values of same-typed variables in one fmi2GetXXX call."""
        types = {self.fmu.vars[n].type for n in names}
        assert len(types) == 1, "one type per call"
        fn = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
              "Boolean": self.slave.getBoolean, "String": self.slave.getString}[types.pop()]
        out = fn([self.fmu.vars[n].valueReference for n in names])
        return [o.decode() if isinstance(o, bytes) else o for o in out]

    def real(self, name: str) -> float:
        return self.get(name)[0]

    def states(self) -> list[float]:
        return self.get("q1", "q2", "p1", "p2")

    # --- the call sequence --------------------------------------------------------------
    def init(self, start_time: float = 0.0, **values: Any) -> Instance:
        """setupExperiment, enterInitializationMode, set values, exitInitializationMode."""
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        self.set(**values)
        self.slave.exitInitializationMode()
        return self

    def run(self, H: float, n: int, t0: float = 0.0, names: tuple[str, ...] = ("q1", "q2",
            "p1", "p2")) -> list[list[float]]:
        """n steps of H from t0 (time as t0 + i H, as fmpy's simulate_fmu does); the outputs
        after each step."""
        rows = []
        for i in range(n):
            self.slave.doStep(t0 + i * H, H)
            rows.append(self.get(*names))
        return rows

    def errors(self) -> list[str]:
        return [m for s, _, m in self.log if s >= ERROR]

    def refused(self, fn: Callable[..., Any], *args: Any, match: str | tuple[str, ...] = ()
                ) -> str:
        """Call fn(*args), which must give fmi2Error with a new log message containing every
        string of ``match``; returns that message."""
        before = len(self.log)
        with pytest.raises(FMICallException) as info:
            fn(*args)
        assert info.value.status == ERROR, f"status {info.value.status}, not fmi2Error"
        new = [m for s, _, m in self.log[before:] if s == ERROR]
        assert new, "fmi2Error without a log message"
        text = " | ".join(new)
        for m in (match,) if isinstance(match, str) else match:
            assert m in text, f"{m!r} not in the log message {text!r}"
        return text

    def free(self) -> None:
        if self.alive:
            self.alive = False
            self.fmu.close(self.name, self.log, self.slave)

    def __enter__(self) -> Instance:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.free()


def in_process_session(model: str = "JeffcottRotor") -> Iterator[InProcess]:
    """For a fixture: the model's Slave, in-process (its model description in a temporary
    folder, removed after)."""
    where = Path(tempfile.mkdtemp(prefix=f"{model}_md_"))
    try:
        yield InProcess(model, where)
    finally:
        shutil.rmtree(where, ignore_errors=True)


def unzip_session(fmu_dir: Path, model: str = "JeffcottRotor") -> Iterator[Unzipped]:
    """For a fixture: the model's FMU extracted once into a temporary folder (removed after)."""
    where = Path(tempfile.mkdtemp(prefix=f"{model}_"))
    u = Unzipped(fmu_dir / f"{model}.fmu", where)
    try:
        yield u
    finally:
        u.cleanup()


def all_finite(values: list[float]) -> bool:
    return all(math.isfinite(v) for v in values)


# --- fmpy.ssp ------------------------------------------------------------------------------
def fmpy_ssp_parameters(system: dict) -> Any:
    """A system's parameters (georotor.build.systems) as fmpy.ssp's ParameterSet, typed,
    "component.variable": fmpy.ssp (0.3.32) applies none of the SSD's bindings itself."""
    from fmpy.ssp.ssd import Parameter, ParameterSet

    ps = ParameterSet()
    for comp, (_, params) in system["components"].items():
        for k, v in params.items():
            p = Parameter(name=f"{comp}.{k}")
            p.type = {bool: "Boolean", float: "Real", int: "Integer", str: "String"}[type(v)]
            p.value = v
            ps.parameters.append(p)
    return ps


def fmpy_ssp_with_strings(monkeypatch: Any) -> None:
    """fmpy.ssp's set_value with the one branch it lacks (String: it raises "Unsupported
    type"); the rest is fmpy.ssp's own."""
    import fmpy.ssp.simulation as sim

    original = sim.set_value

    def set_value(component, name, value):
        v = component.variables[name]
        if v.type == "String":
            component.fmu.setString([v.valueReference], [str(value)])
        else:
            original(component, name, value)

    monkeypatch.setattr(sim, "set_value", set_value)


def load_script(path: Path, name: str | None = None) -> Any:
    """A script of the tree (a make_ref.py, a benchmark) as a module."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name or f"script_{path.parent.name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def reference_error(ref: np.ndarray, time: np.ndarray, values: Any, names: list[str]) -> float:
    """max |run - reference| / max |reference| over the named columns of a cross-check
    reference ``ref``, at its times (communication points of the run: checked)."""
    idx = np.searchsorted(time, ref["time"] - 1e-12)
    assert np.allclose(np.asarray(time)[idx], ref["time"], rtol=0, atol=1e-9)
    return max(float(np.abs(np.asarray(values[n])[idx] - ref[n]).max() / np.abs(ref[n]).max())
               for n in names)


def component_reference_run(inst: Any, here: Path, outputs: tuple[str, ...],
                            fmu: Path | None = None) -> tuple[np.ndarray, np.ndarray, Any]:
    """A component's cross-check reference in ``here`` (models/<Model>/): its make_ref.py
    regenerates the stored files, the built ``fmu`` (if given) carries them under extra/, and
    the in-process instance ``inst`` is run with the input table interpolated and set at every
    point of the reference's grid, read, then stepped to the next point (a component with
    direct feedthrough: fmpy's simulate_fmu would show it one step late). Returns (its
    outputs, the reference's, the input table)."""
    import zipfile

    from fmpy.util import read_csv

    from georotor.host import crosscheck

    model = here.name
    mod = load_script(here / "make_ref.py", f"make_ref_{model}")
    files = mod.files()
    assert crosscheck.differing(files, here, **mod.OPTIONS) == []
    if fmu is not None:
        with zipfile.ZipFile(fmu) as z:
            for name in files:
                assert z.read(f"extra/{name}") == (here / name).read_bytes()
    inp = read_csv(str(here / f"{model}_in.csv"))
    ref = read_csv(str(here / f"{model}_ref.csv"))
    assert ref.dtype.names[1:] == tuple(outputs)
    inst.init()
    got = []
    for i, t in enumerate(ref["time"]):
        if i:
            inst.slave.doStep(ref["time"][i - 1], t - ref["time"][i - 1])
        inst.set(**{n: float(np.interp(t, inp["time"], inp[n])) for n in mod.INPUTS})
        got.append(inst.get(*outputs))
    return np.array(got), np.column_stack([ref[n] for n in outputs]), inp
