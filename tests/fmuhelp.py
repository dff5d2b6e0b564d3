"""Helpers for the FMU tests: fmpy's FMU2Slave with the FMU's log messages captured.

Everything goes through fmpy, as a user drives the FMU. The log of several instances is
routed by instance name (georotor.host.fmulog, the router the project's masters use too): every
:class:`Instance` gets a unique name and its own list.
"""

from __future__ import annotations

import itertools
import math
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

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

    def cleanup(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


class Instance:
    """One FMU2Slave instance; set/get by variable name, with its own captured log."""

    def __init__(self, fmu: Unzipped, name: str | None = None, logging_on: bool = False) -> None:
        self.fmu = fmu
        self.name = name or f"inst{next(_names)}"
        self.log = fmulog.register(self.name)
        self.slave = FMU2Slave(guid=fmu.md.guid, unzipDirectory=fmu.dir,
                               modelIdentifier=fmu.md.coSimulation.modelIdentifier,
                               instanceName=self.name)
        self.slave.instantiate(callbacks=fmulog.callbacks(), loggingOn=logging_on)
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
            self.slave.freeInstance()
            fmulog.unregister(self.name, self.log)

    def __enter__(self) -> Instance:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.free()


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
