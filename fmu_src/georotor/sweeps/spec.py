"""What a sweep sweeps: the FMU's settable variables, the typed value lists, their product
(bounded: MAX_POINTS), and what it records (the FMU's outputs)."""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import GeorotorError, shown
from ..host.fmu import CosimError, convert_value, read_model, settable


@dataclass(frozen=True)
class Variable:
    """What a sweep needs of a modelDescription variable."""

    name: str
    type: str  # Real, Integer, Boolean, String (Enumeration is treated as Integer)
    causality: str
    start: Any


# The most points a sweep runs unless told otherwise (--max-points): each point is a dask
# task, and dask's scheduler spends 200 us to 1 ms per task (dask's best practices, "Avoid
# very large graphs"), so 1e5 points are up to 100 s of scheduling alone, and the points'
# dicts, futures and rows take about 1 kB each on this host before any result exists.
MAX_POINTS = 100_000
# The outputs recorded when none are chosen, where the FMU has q1 and q2 (JeffcottRotor);
# otherwise every Real output (FERotor: probe_x, ..., energy).
DEFAULT_OUTPUTS = ("q1", "q2", "energy")


@dataclass(frozen=True)
class FMUInfo:
    path: str
    model_name: str
    variables: dict[str, Variable]  # the ones a sweep may set (start values)
    start_time: float
    stop_time: float | None
    step: float | None
    outputs: tuple[str, ...] = ()  # the Real outputs a sweep can record
    units: dict[str, str] = field(default_factory=dict)  # every variable's unit ('' if none)
    calculated: tuple[str, ...] = ()  # Real calculated parameters (e.g. omega_h)


def fmu_info(fmu: str | os.PathLike) -> FMUInfo:
    """Read the modelDescription: settable variables with their types, outputs, units,
    DefaultExperiment; GeorotorError naming the file when it is not a co-simulation FMU."""
    path = os.path.abspath(os.fspath(fmu))
    if not os.path.exists(path):
        raise GeorotorError("fmu", f"no such file: {shown(path)}")
    if not os.path.isfile(path):  # (the sweep sends the file's bytes to its workers)
        raise GeorotorError("fmu", f"{shown(path)} is not an FMU file (a folder, a device or "
                            "a pipe); give the .fmu archive")
    try:
        md = read_model(path)  # (bounded: a device, a pipe or a zip bomb is refused)
    except CosimError as e:
        raise GeorotorError("fmu", str(e)) from None
    if md.coSimulation is None:
        raise GeorotorError("fmu", f"{path} is not a co-simulation FMU")
    variables = {}
    for v in md.modelVariables:
        if settable(v):
            typ = "Integer" if v.type == "Enumeration" else v.type
            start = None if v.start is None else convert_value(typ, v.start, v.name)
            variables[v.name] = Variable(v.name, typ, v.causality, start)
    outputs = tuple(v.name for v in md.modelVariables
                    if v.causality == "output" and v.type == "Real")
    calculated = tuple(v.name for v in md.modelVariables
                       if v.causality == "calculatedParameter" and v.type == "Real")
    units = {v.name: (getattr(v, "unit", None) or "") for v in md.modelVariables}
    de = md.defaultExperiment
    start = float(de.startTime) if de is not None and de.startTime is not None else 0.0
    stop = float(de.stopTime) if de is not None and de.stopTime is not None else None
    step = float(de.stepSize) if de is not None and de.stepSize is not None else None
    return FMUInfo(path, md.modelName, variables, start, stop, step, outputs, units,
                   calculated)


def choose_outputs(info: FMUInfo, names: Sequence[str] | None = None) -> tuple[str, ...]:
    """The outputs a sweep records: ``names`` (each a Real output of the FMU, else
    GeorotorError listing them), or by default q1, q2 (and energy) where the FMU has q1 and q2
    and otherwise every Real output."""
    if names:
        out = []
        for name in names:
            name = name.strip()
            if name not in info.outputs:
                raise GeorotorError("--output", f"{info.model_name} has no Real output "
                                    f"{name!r}; its outputs: {', '.join(info.outputs)}")
            if name not in out:
                out.append(name)
        return tuple(out)
    if not info.outputs:
        raise GeorotorError("--output", f"{info.model_name} has no Real output to record")
    if set(DEFAULT_OUTPUTS[:2]) <= set(info.outputs):  # a Jeffcott-like rotor
        return tuple(n for n in DEFAULT_OUTPUTS if n in info.outputs)
    return info.outputs


def grid_size(params: Mapping[str, Sequence[Any]]) -> int:
    """The number of points of the product of the value lists."""
    return math.prod(len(v) for v in params.values())


def check_size(n: int, max_points: int = MAX_POINTS, option: str = "--max-points",
               what: str = "points (each a dask task and a row)") -> None:
    """GeorotorError when n values exceed the cap ``max_points`` (MAX_POINTS' reason), naming
    the ``option`` that goes past it."""
    if n > max_points:
        raise GeorotorError(option, f"{n} {what}, more than the cap of {max_points}; give "
                            f"{option} {n} to run them anyway")


def check_params(info: FMUInfo, params: Mapping[str, Sequence[Any]]) -> dict[str, list]:
    """The value lists converted to the variables' types; names the FMU lacks are an error."""
    unknown = [n for n in params if n not in info.variables]
    if unknown:
        raise GeorotorError(
            unknown[0], f"{info.model_name} has no settable variable {unknown[0]!r}; it has: "
            + ", ".join(info.variables))
    out = {}
    for name, values in params.items():
        vals = [values] if isinstance(values, (str, bytes)) else list(values)
        if not vals:
            raise GeorotorError(name, "needs at least one value")
        out[name] = [convert_value(info.variables[name].type, v, name) for v in vals]
    return out


def grid(params: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """The product of the value lists, the last name varying fastest."""
    names = list(params)
    return [dict(zip(names, combo)) for combo in itertools.product(*params.values())]


def parse_values(spec: str, typ: str, name: str = "value", max_points: int = MAX_POINTS,
                 option: str = "--max-points") -> list[Any]:
    """``a:b:n`` (Real/Integer: n points from a to b inclusive) or ``x,y,z``, typed; at most
    ``max_points`` values either way (else GeorotorError naming ``option``)."""
    spec = spec.strip()
    what = "values" if option != "--max-points" else "points (each a dask task and a row)"
    if not spec:
        raise GeorotorError(name, "empty value list")
    parts = spec.split(":")
    if typ in ("Real", "Integer") and len(parts) not in (1, 3):
        raise GeorotorError(name, f"a range is a:b:n (n points from a to b), got {spec!r}")
    if typ in ("Real", "Integer") and len(parts) == 3 and "," not in spec:
        try:
            a, b = float(parts[0]), float(parts[1])
            n = int(parts[2])
        except ValueError:
            raise GeorotorError(name, f"a range is a:b:n with numbers a, b and a whole n, "
                                f"got {spec!r}") from None
        if n < 1 or not (math.isfinite(a) and math.isfinite(b)):
            raise GeorotorError(name, f"a range a:b:n needs finite a, b and n >= 1, got {spec!r}")
        check_size(n, max_points, option, what)  # before the values exist
        values = np.linspace(a, b, n) if n > 1 else np.array([a])
        # linspace values, not a + i*(b - a)/(n - 1) by hand: the ends are exactly a and b
        return [convert_value(typ, float(v), name) for v in values]
    check_size(spec.count(",") + 1, max_points, option, what)  # a list: the same cap
    return [convert_value(typ, item.strip(), name) for item in spec.split(",")]


def parse_params(specs: Sequence[str], variables: dict[str, Any],
                 max_points: int = MAX_POINTS) -> dict[str, list[Any]]:
    """``NAME=SPEC`` strings to {name: typed values}, checked against the FMU's variables
    (``variables``: name -> object with a ``type`` attribute, e.g. :class:`Variable`); their
    product at most ``max_points`` points."""
    out: dict[str, list[Any]] = {}
    for spec in specs:
        name, sep, values = spec.partition("=")
        name = name.strip()
        if not sep or not name:
            raise GeorotorError("--param", f"expected NAME=VALUES, got {spec!r}")
        if name not in variables:
            raise GeorotorError("--param", f"the FMU has no settable variable {name!r}; "
                                f"it has: {', '.join(variables)}")
        if name in out:
            raise GeorotorError("--param", f"{name} given twice")
        out[name] = parse_values(values, variables[name].type, name, max_points)
        check_size(grid_size(out), max_points)
    return out
