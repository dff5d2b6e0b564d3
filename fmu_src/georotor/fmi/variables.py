"""FMU variables (declared once, with unit and range) and the modelDescription.xml they make."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any
from xml.etree.ElementTree import Element, SubElement

from ..errors import GeorotorError, Range
from .sequence import fmi3_text, settable_in

# SI base-unit exponents of every unit a georotor variable uses (FMI 2.0 BaseUnit; the SSP
# files use the same table).
UNITS: dict[str, dict[str, int]] = {
    "m": {"m": 1}, "s": {"s": 1}, "kg": {"kg": 1}, "J": {"kg": 1, "m": 2, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2}, "N/m": {"kg": 1, "s": -2}, "N.s/m": {"kg": 1, "s": -1},
    "kg.m": {"kg": 1, "m": 1}, "kg.m/s": {"kg": 1, "m": 1, "s": -1}, "m/s": {"m": 1, "s": -1},
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    # a drive's shaft and winding (DCMotor): V = W/A, Ohm = V/A, H = V.s/A, W = J/s
    "N.m": {"kg": 1, "m": 2, "s": -2}, "kg.m2": {"kg": 1, "m": 2},
    "W": {"kg": 1, "m": 2, "s": -3}, "A": {"A": 1}, "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "Ohm": {"kg": 1, "m": 2, "s": -3, "A": -2}, "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
    "N.m/A": {"kg": 1, "m": 2, "s": -2, "A": -1},
    "Pa.s": {"kg": 1, "m": -1, "s": -1},  # an oil's dynamic viscosity (FluidFilmBearing)
    # an active magnetic bearing (MagneticBearing, AMBController): pole area, force per
    # current, the sensor's and the amplifier's gains, the PID's integral gain
    "m2": {"m": 2}, "N/A": {"kg": 1, "m": 1, "s": -2, "A": -1},
    "V/m": {"kg": 1, "m": 1, "s": -3, "A": -1}, "A/V": {"kg": -1, "m": -2, "s": 3, "A": 2},
    "1/s": {"s": -1},
}
TYPES = ("Real", "Integer", "Boolean", "String")
# The default longest String value: PATH_MAX of Linux (a model path is the longest string a
# georotor FMU takes, apart from a speed table).
MAX_STRING = 4096
INT32 = (-(2 ** 31), 2 ** 31 - 1)


@dataclass
class Var:
    name: str
    type: str  # Real, Integer, Boolean, String
    causality: str  # parameter, calculatedParameter, input, output
    variability: str  # fixed, tunable, continuous, discrete
    start: Any
    description: str = ""
    unit: str | None = None
    initial: str | None = None  # exact, calculated (None: the FMI default)
    range: Range | None = None  # numeric values: the accepted range (also min/max in XML)
    check: Callable[[Any], Any] | None = None  # other checks (raise GeorotorError)
    vr: int = -1
    # outputs: the inputs they depend on directly (() no feedthrough) and how (FMI 2.0
    # dependenciesKind: "dependent" in general, "fixed" for linear with coefficients fixed
    # after initialization)
    depends_on: tuple[str, ...] = ()
    depends_kind: str = "dependent"
    # String values: the longest accepted (a model path, a method name; a speed table sets
    # its own). A bound on what a set or a state blob may hold (fmi.state.bytes_limit).
    max_length: int = MAX_STRING
    # FMI 3.0 array outputs (Slave.array_output): the number of elements (one dimension)
    size: int = 1
    # its Dimensions (Slave.array_view: rows, columns, ...); () is one of size elements
    shape: tuple[int, ...] = ()
    # declared in FMI 3.0 only (after every other scalar: FMI 2.0's indices are vr + 1)
    fmi3_only: bool = False

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: type must be one of {TYPES}, got {self.type!r}")
        if self.unit is not None and self.unit not in UNITS:
            raise ValueError(f"{self.name}: unit {self.unit!r} is not in variables.UNITS")

    @property
    def settable_states(self) -> tuple[str, ...]:
        return settable_in(self.causality, self.variability, self.initial)

    def accept(self, value: Any) -> Any:
        """The value as this variable's Python type, checked; GeorotorError naming it."""
        value = convert(self, value)
        if self.type == "String" and len(value) > self.max_length:
            raise GeorotorError(self.name, f"at most {self.max_length} characters, got "
                                f"{len(value)}")
        if self.range is not None:
            value = self.range.check(self.name, value)
        if self.check is not None:
            checked = self.check(value)
            value = value if checked is None else checked
        return value


def convert(var: Var, value: Any) -> Any:
    """A value from the C layer (or a state blob) as the variable's Python type."""
    try:
        if var.type == "Real":
            v = float(value)
            if not math.isfinite(v):
                raise GeorotorError(var.name, f"must be a finite number, got {v}")
            return v
        if var.type == "Integer":
            v = int(value)
            if not INT32[0] <= v <= INT32[1]:  # fmi2Integer is a C int
                raise GeorotorError(var.name, f"must be an fmi2Integer (32 bits), got {v}")
            return v
        if var.type == "Boolean":
            return bool(value)
    except (TypeError, ValueError, OverflowError) as e:
        raise GeorotorError(var.name, f"not a {var.type}: {e}") from None
    if value is None:
        raise GeorotorError(var.name, "must be a string, got NULL")
    return str(value)


def _literal(var: Var, value: Any) -> str:
    if var.type == "Boolean":
        return "true" if value else "false"
    return repr(float(value)) if var.type == "Real" else str(value)


@dataclass
class Description:
    """What modelDescription.xml says besides the variables."""

    model_name: str
    guid: str
    description: str = ""
    generation_tool: str = "georotor build_fmu.py"
    generation_date: str = ""
    default_experiment: tuple[float, float, float] = (0.0, 1.0, 0.01)
    log_categories: dict[str, str] = field(default_factory=dict)
    version: str = ""
    license: str = ""
    # FMI 3.0: the FMU may end a doStep before its end when the master allows it
    # (earlyReturnAllowed): Slave.might_return_early
    might_return_early: bool = False


def model_description(d: Description, variables: Sequence[Var], fmi_version: int = 2,
                      arrays: Sequence[Var] = ()) -> Element:
    """The whole model description: co-simulation capabilities, units with SI base units,
    variables with unit, min/max and start, and the model structure with the outputs'
    dependencies on inputs (their direct feedthrough); FMI 2.0's or (``fmi_version`` 3) FMI
    3.0's, from the same declarations."""
    if fmi_version == 3:
        return model_description3(d, variables, arrays)
    variables = [v for v in variables if not v.fmi3_only]
    if any(v.vr != i for i, v in enumerate(variables)):
        raise ValueError("FMI 3.0-only variables must follow every other variable")
    attrs = {"fmiVersion": "2.0", "modelName": d.model_name, "guid": f"{{{d.guid}}}",
             "description": d.description, "generationTool": d.generation_tool,
             "variableNamingConvention": "flat", "numberOfEventIndicators": "0"}
    root = Element("fmiModelDescription", _header(d, attrs))
    SubElement(root, "CoSimulation", {
        "modelIdentifier": d.model_name, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false",
    })
    _units(root, variables)
    cats = SubElement(root, "LogCategories")
    for name, desc in d.log_categories.items():
        SubElement(cats, "Category", {"name": name, "description": desc})
    start, stop, step = d.default_experiment
    SubElement(root, "DefaultExperiment", {"startTime": repr(start), "stopTime": repr(stop),
                                           "stepSize": repr(step)})
    mv = SubElement(root, "ModelVariables")
    index = {v.name: v.vr + 1 for v in variables}
    for var in variables:
        a = {"name": var.name, "valueReference": str(var.vr), "causality": var.causality,
             "variability": var.variability}
        if var.description:
            a["description"] = var.description
        if var.initial:
            a["initial"] = var.initial
        sv = SubElement(mv, "ScalarVariable", a)
        t: dict[str, str] = {}
        if var.unit:
            t["unit"] = var.unit
        if var.range is not None and var.type in ("Real", "Integer"):
            for k, bound in var.range.bounds().items():
                t[k] = repr(float(bound)) if var.type == "Real" else str(int(bound))
        if var.initial != "calculated":
            t["start"] = _literal(var, var.start)
        SubElement(sv, var.type, t)
    ms = SubElement(root, "ModelStructure")
    outputs = [v for v in variables if v.causality == "output"]
    if outputs:
        o = SubElement(ms, "Outputs")
        for v in outputs:
            deps = v.depends_on
            a = {"index": str(index[v.name]),
                 "dependencies": " ".join(str(index[n]) for n in deps)}
            if deps:
                a["dependenciesKind"] = " ".join(v.depends_kind for _ in deps)
            SubElement(o, "Unknown", a)
    initial = [v for v in variables
               if (v.causality == "output" and v.initial != "exact")
               or v.causality == "calculatedParameter"]
    if initial:
        iu = SubElement(ms, "InitialUnknowns")
        for v in initial:
            SubElement(iu, "Unknown", {"index": str(index[v.name])})
    return root


# FMI 3.0's element of each variable type (FMI 2.0's Real and Integer: C double and int)
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def _header(d: Description, attrs: dict[str, str]) -> dict[str, str]:
    """The root element's attributes: ``attrs`` and those of ``d`` that are set."""
    optional = {"generationDateAndTime": d.generation_date, "version": d.version,
                "license": d.license}
    return {**attrs, **{k: v for k, v in optional.items() if v}}


def _units(root: Element, variables: Sequence[Var], also: tuple[str, ...] = ()) -> None:
    units = sorted({v.unit for v in variables if v.unit} | set(also))
    if units:
        ud = SubElement(root, "UnitDefinitions")
        for u in units:
            unit = SubElement(ud, "Unit", {"name": u})
            SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[u].items()})


def model_description3(d: Description, variables: Sequence[Var], arrays: Sequence[Var] = ()
                       ) -> Element:
    """The FMI 3.0 model description of the same variables: co-simulation without event mode
    or intermediate update, early return where the slave declares it; FMU state get, set and
    serialize as in FMI 2.0; the
    variables typed Float64/Int32/Boolean/String with the same names, value references,
    causalities, variabilities, units, ranges and starts; the model structure by value
    reference (FMI 3.0's ModelStructure refers to value references, FMI 2.0's to indices);
    and the independent variable, time in s; ``arrays``: FMI 3.0 arrays (Float64 with their
    Dimensions: outputs, and inputs that view scalar inputs), after time."""
    attrs = {"fmiVersion": "3.0", "modelName": d.model_name,
             "instantiationToken": f"{{{d.guid}}}", "description": d.description,
             "generationTool": d.generation_tool, "variableNamingConvention": "flat"}
    root = Element("fmiModelDescription", _header(d, attrs))
    SubElement(root, "CoSimulation", {
        "modelIdentifier": d.model_name, "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false",
        "maxOutputDerivativeOrder": "0", "providesIntermediateUpdate": "false",
        "mightReturnEarlyFromDoStep": str(d.might_return_early).lower(),
        "canReturnEarlyAfterIntermediateUpdate": "false",
        "canHandleVariableCommunicationStepSize": "true", "hasEventMode": "false",
    })
    _units(root, variables, also=("s",))  # the independent variable's
    cats = SubElement(root, "LogCategories")
    for name, desc in d.log_categories.items():
        SubElement(cats, "Category", {"name": name, "description": fmi3_text(desc)})
    start, stop, step = d.default_experiment
    SubElement(root, "DefaultExperiment", {"startTime": repr(start), "stopTime": repr(stop),
                                           "stepSize": repr(step)})
    mv = SubElement(root, "ModelVariables")
    # FMI 3.0 wants the independent variable declared (fmpy's validation: "exactly one"): the
    # FMU's time, at the value reference after the model's (Slave.time_vr)
    SubElement(mv, "Float64", {"name": "time", "valueReference": str(len(variables)),
                               "causality": "independent", "variability": "continuous",
                               "description": "the FMU's time", "unit": "s"})
    for var in variables:
        a = {"name": var.name, "valueReference": str(var.vr), "causality": var.causality,
             "variability": var.variability}
        if var.description:
            a["description"] = var.description
        if var.initial:
            a["initial"] = var.initial
        if var.unit:
            a["unit"] = var.unit
        if var.range is not None and var.type in ("Real", "Integer"):
            for k, bound in var.range.bounds().items():
                a[k] = repr(float(bound)) if var.type == "Real" else str(int(bound))
        has_start = var.initial != "calculated"
        if has_start and var.type != "String":
            a["start"] = _literal(var, var.start)
        el = SubElement(mv, FMI3_TYPES[var.type], a)
        if has_start and var.type == "String":
            SubElement(el, "Start", {"value": str(var.start)})
    for var in arrays:
        a = {"name": var.name, "valueReference": str(var.vr), "causality": var.causality,
             "variability": "continuous"}
        if var.causality == "output":
            a["initial"] = "calculated"
        if var.description:
            a["description"] = var.description
        if var.unit:
            a["unit"] = var.unit
        if var.causality == "input":  # FMI 3.0: an array's start lists its elements
            a["start"] = " ".join(repr(float(x)) for x in var.start)
        el = SubElement(mv, "Float64", a)
        for n in var.shape or (var.size,):
            SubElement(el, "Dimension", {"start": str(n)})
    ms = SubElement(root, "ModelStructure")
    vrs = {v.name: v.vr for v in variables}
    for v in variables:
        if v.causality == "output":
            a = {"valueReference": str(v.vr),
                 "dependencies": " ".join(str(vrs[n]) for n in v.depends_on)}
            if v.depends_on:
                a["dependenciesKind"] = " ".join(v.depends_kind for _ in v.depends_on)
            SubElement(ms, "Output", a)
    outputs = [v for v in arrays if v.causality == "output"]
    for v in outputs:  # the core's state: no input feeds through
        SubElement(ms, "Output", {"valueReference": str(v.vr), "dependencies": ""})
    for v in variables:
        if (v.causality == "output" and v.initial != "exact") or (
                v.causality == "calculatedParameter"):
            SubElement(ms, "InitialUnknown", {"valueReference": str(v.vr)})
    for v in outputs:
        SubElement(ms, "InitialUnknown", {"valueReference": str(v.vr)})
    return root
