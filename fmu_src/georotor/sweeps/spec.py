"""What a sweep sweeps: the FMU's settable variables, the typed value lists, their product."""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import GeorotorError
from ..host.fmu import convert_value, settable


@dataclass(frozen=True)
class Variable:
    """What a sweep needs of a modelDescription variable."""

    name: str
    type: str  # Real, Integer, Boolean, String (Enumeration is treated as Integer)
    causality: str
    start: Any


@dataclass(frozen=True)
class FMUInfo:
    path: str
    model_name: str
    variables: dict[str, Variable]  # the ones a sweep may set (start values)
    start_time: float
    stop_time: float | None
    step: float | None


def fmu_info(fmu: str | os.PathLike) -> FMUInfo:
    """Read the modelDescription: settable variables with their types, DefaultExperiment."""
    from fmpy import read_model_description

    path = os.path.abspath(os.fspath(fmu))
    if not os.path.isfile(path):
        raise GeorotorError("fmu", f"no such file: {path}")
    md = read_model_description(path)
    if md.coSimulation is None:
        raise GeorotorError("fmu", f"{path} is not a co-simulation FMU")
    variables = {}
    for v in md.modelVariables:
        if settable(v):
            typ = "Integer" if v.type == "Enumeration" else v.type
            start = None if v.start is None else convert_value(typ, v.start, v.name)
            variables[v.name] = Variable(v.name, typ, v.causality, start)
    de = md.defaultExperiment
    start = float(de.startTime) if de is not None and de.startTime is not None else 0.0
    stop = float(de.stopTime) if de is not None and de.stopTime is not None else None
    step = float(de.stepSize) if de is not None and de.stepSize is not None else None
    return FMUInfo(path, md.modelName, variables, start, stop, step)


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


def parse_values(spec: str, typ: str, name: str = "value") -> list[Any]:
    """``a:b:n`` (Real/Integer: n points from a to b inclusive) or ``x,y,z``, typed."""
    spec = spec.strip()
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
        values = np.linspace(a, b, n) if n > 1 else np.array([a])
        # linspace values, not a + i*(b - a)/(n - 1) by hand: the ends are exactly a and b
        return [convert_value(typ, float(v), name) for v in values]
    return [convert_value(typ, item.strip(), name) for item in spec.split(",")]


def parse_params(specs: Sequence[str], variables: dict[str, Any]) -> dict[str, list[Any]]:
    """``NAME=SPEC`` strings to {name: typed values}, checked against the FMU's variables
    (``variables``: name -> object with a ``type`` attribute, e.g. :class:`Variable`)."""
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
        out[name] = parse_values(values, variables[name].type, name)
    return out
