"""The FMI 2.0 co-simulation layer shared by every georotor FMU.

One place for what every model needs, in the manner of the Reference-FMUs' shared layer:
the call sequence (which function is legal in which state), variable declarations with
units and ranges (and the modelDescription.xml that follows from them), parameter and input
checks that answer fmi2Error with a message naming the variable and the allowed range, and
FMU state blobs that are plain JSON (never pickle: a blob from elsewhere cannot run code).

Each ``_fmi_*`` method is called by the FMU's C layer (``fmu_src/fmi2shim/fmi2_python.c``)
and returns an fmi2Status; nothing may raise through it. A rejected call has no effect: the
instance keeps the state it had (so a master may correct the call and go on).

A model subclasses :class:`Slave`, declares its variables in ``__init__`` and implements
``build`` (make the core object from the parameters), ``step`` (advance it) and ``read``
(copy the core's outputs into the variables); the numerics stay in the core.
"""

from __future__ import annotations

import copy
import json
import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

from .errors import GeorotorError

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
# Call-sequence states of FMI 2.0 co-simulation (spec 4.2.4, simplified: no async steps).
INSTANTIATED, INITIALIZATION, STEP_COMPLETE, TERMINATED = (
    "instantiated", "initializationMode", "stepComplete", "terminated")
STATE_FORMAT = "georotor-fmu-state/1"
MAX_STATE_BYTES = 1 << 20  # a state blob is a few hundred bytes; refuse anything huge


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
    check: Callable[[Any], Any] | None = None  # raises GeorotorError on a bad value
    vr: int = -1
    extra: dict = field(default_factory=dict)  # min, max, ... for the XML

    @property
    def settable_states(self) -> tuple[str, ...]:
        """Where fmi2SetXXX may touch this variable (FMI 2.0, table in section 4.2.4)."""
        if self.causality == "input":
            return (INSTANTIATED, INITIALIZATION, STEP_COMPLETE)
        if self.causality == "parameter" and self.variability == "tunable":
            return (INSTANTIATED, INITIALIZATION, STEP_COMPLETE)
        if self.causality == "parameter" or self.initial == "exact":
            return (INSTANTIATED, INITIALIZATION)
        return ()


def _convert(var: Var, value: Any) -> Any:
    if var.type == "Real":
        v = float(value)
        if not math.isfinite(v):
            raise GeorotorError(var.name, f"must be a finite number, got {v}")
        return v
    if var.type == "Integer":
        return int(value)
    if var.type == "Boolean":
        return bool(value)
    if value is None:
        raise GeorotorError(var.name, "must be a string, got NULL")
    return str(value)


def _track_bundle(resources: str | None) -> None:
    """Let this package find its submodules in the newest FMU's resources.

    Inside an FMU this package is a bundled copy (georotor_<hash>), imported once per process
    from the resources/ of the first FMU instantiated. A master may free that FMU and delete
    its extracted folder; a submodule imported later (lazily) must still be found, so every
    instance puts its own copy first on the package's search path.
    """
    if not resources or not __package__:
        return
    mine = os.path.join(resources, __package__)
    pkg = sys.modules.get(__package__)
    if pkg is not None and os.path.isdir(mine) and mine not in pkg.__path__:
        pkg.__path__.insert(0, mine)


class Slave(Fmi2Slave):
    """Base class of the georotor FMUs: the FMI call sequence around a core object."""

    description_text = ""
    default_start, default_stop, default_step = 0.0, 1.0, 0.01

    def __init__(self, **kwargs: Any) -> None:
        self.fmi_guid = kwargs.pop("guid", "")
        super().__init__(**kwargs)
        _track_bundle(self.resources)
        self.fmi_vars: list[Var] = []
        self.by_name: dict[str, Var] = {}
        self.values: dict[str, Any] = {}
        self.mode = INSTANTIATED
        self.time = 0.0
        self.start_time = 0.0
        self.core: Any = None
        self._dirty = True
        self._lazy: dict[str, Callable[[], Any]] = {}
        self._all_lazy: frozenset[str] = frozenset()
        self._feedthrough: frozenset[str] = frozenset()
        self._stale: frozenset[str] = frozenset()
        self.declare()
        self._starts = dict(self.values)
        self._names = {kind: {v.vr: v.name for v in self.fmi_vars if v.type == kind}
                       for kind in ("Real", "Integer", "Boolean", "String")}

    # --- declarations (subclasses) -----------------------------------------------------
    def declare(self) -> None:
        raise NotImplementedError

    def build(self) -> Any:
        """The core object from the current parameters (raise GeorotorError if bad)."""
        raise NotImplementedError

    def step(self, t: float, H: float) -> None:
        raise NotImplementedError

    def read(self) -> None:
        """Copy the core's outputs into self.values."""
        raise NotImplementedError

    def core_state(self) -> dict:
        return self.core.get_state() if self.core is not None else {}

    def set_core_state(self, state: dict) -> None:
        if self.core is not None and state:
            self.core.set_state(state)

    def add(self, name: str, type: str, causality: str, variability: str, start: Any,
            description: str = "", unit: str | None = None, initial: str | None = None,
            check: Callable[[Any], Any] | None = None, **extra: Any) -> Var:
        var = Var(name, type, causality, variability, start, description, unit, initial, check,
                  len(self.fmi_vars), extra)
        self.fmi_vars.append(var)
        self.by_name[name] = var
        self.values[name] = start
        return var

    def parameter(self, name: str, start: Any, description: str, unit: str | None = None,
                  check: Callable[[Any], Any] | None = None, type: str = "Real", **extra) -> Var:
        return self.add(name, type, "parameter", "fixed", start, description, unit, None, check,
                        **extra)

    def input(self, name: str, description: str, unit: str | None = None,
              start: float = 0.0) -> Var:
        return self.add(name, "Real", "input", "continuous", start, description, unit)

    def state_output(self, name: str, description: str, unit: str | None = None) -> Var:
        """A state as an output with initial="exact": settable before initialization."""
        return self.add(name, "Real", "output", "continuous", 0.0, description, unit, "exact")

    def output(self, name: str, description: str, unit: str | None = None) -> Var:
        return self.add(name, "Real", "output", "continuous", 0.0, description, unit,
                        "calculated")

    def calculated_parameter(self, name: str, description: str, unit: str | None = None) -> Var:
        return self.add(name, "Real", "calculatedParameter", "fixed", 0.0, description, unit,
                        "calculated")

    def v(self, name: str) -> Any:
        return self.values[name]

    def lazy(self, name: str, fn: Callable[[], Any], feedthrough: bool = False) -> None:
        """Compute output ``name`` only when a master asks for it (after each read()).

        ``feedthrough``: the output depends directly on inputs, so setting an input makes it
        stale too (an algebraic element such as a bearing)."""
        self._lazy[name] = fn
        self._all_lazy = frozenset(self._lazy)
        if feedthrough:
            self._feedthrough = self._feedthrough | {name}

    def _read(self) -> None:
        self.read()
        self._stale = self._all_lazy

    # --- logging ------------------------------------------------------------------------
    def _error(self, message: str) -> int:
        self.log(message, Fmi2Status.error, "logStatusError")
        return ERROR

    def _guard(self, fn: Callable[[], int | None], where: str) -> int:
        """Run fn; GeorotorError and any other exception become fmi2Error plus a message."""
        try:
            r = fn()
            return OK if r is None else r
        except GeorotorError as e:
            return self._error(f"{where}: {e}")
        except Exception as e:  # never let Python errors escape into the host
            return self._error(f"{where}: internal error {type(e).__name__}: {e}")

    def _illegal(self, fn: str, allowed: tuple[str, ...]) -> int:
        return self._error(f"{fn} is not allowed in state {self.mode!r} "
                           f"(allowed in: {', '.join(allowed)})")

    def _ensure_core(self) -> None:
        if self._dirty or self.core is None:
            self.core = self.build()
            self._dirty = False
            self._read()

    # --- FMI functions --------------------------------------------------------------------
    def _fmi_setup_experiment(self, tol_defined: int, tol: float, start: float,
                              stop_defined: int, stop: float) -> int:
        if self.mode != INSTANTIATED:
            return self._illegal("fmi2SetupExperiment", (INSTANTIATED,))
        if not math.isfinite(start) or (stop_defined and not (stop >= start)):
            return self._error(f"fmi2SetupExperiment: need a finite startTime <= stopTime, "
                               f"got start {start}, stop {stop}")
        self.start_time = float(start)
        return OK

    def _fmi_enter_initialization_mode(self) -> int:
        if self.mode != INSTANTIATED:
            return self._illegal("fmi2EnterInitializationMode", (INSTANTIATED,))
        self.mode = INITIALIZATION
        self.time = self.start_time
        self._dirty = True
        return OK

    def _fmi_exit_initialization_mode(self) -> int:
        if self.mode != INITIALIZATION:
            return self._illegal("fmi2ExitInitializationMode", (INITIALIZATION,))

        def go() -> None:
            self._ensure_core()
            self.mode = STEP_COMPLETE

        return self._guard(go, "fmi2ExitInitializationMode")

    def _fmi_do_step(self, t: float, H: float, no_set_prior: int) -> int:
        # The hot path of every co-simulation: kept flat (no closures, no extra calls).
        if self.mode != STEP_COMPLETE:
            return self._illegal("fmi2DoStep", (STEP_COMPLETE,))
        if not (H > 0.0 and math.isfinite(H)):
            return self._error(f"fmi2DoStep: communicationStepSize must be finite and > 0, got {H}")
        time = self.time
        # 1e-9 relative: far above the rounding of a master's own t0 + k H or running sum
        # (k eps, 1e-9 only after ~1e7 steps) and far below any real mismatch (a step or more)
        if not abs(t - time) <= 1e-9 * (abs(time) if abs(time) > 1.0 else 1.0):  # (NaN too)
            return self._error(f"fmi2DoStep: currentCommunicationPoint {t!r} differs from the "
                               f"FMU's time {time!r}")
        try:
            self.step(time, H)  # the core's step is atomic: a refused step has no effect
        except GeorotorError as e:
            return self._error(f"fmi2DoStep: {e}")
        except Exception as e:  # never let Python errors escape into the host
            return self._error(f"fmi2DoStep: internal error {type(e).__name__}: {e}")
        # the master's clock, not a sum of H: a master computing t = t0 + n H would otherwise
        # drift away from the FMU's sum by ~n eps t and be refused after ~1e8 steps
        self.time = t + H
        self.read()
        self._stale = self._all_lazy
        return OK

    def _fmi_terminate(self) -> int:
        if self.mode != STEP_COMPLETE:  # as the Reference-FMUs (not from initialization mode)
            return self._illegal("fmi2Terminate", (STEP_COMPLETE,))
        self.mode = TERMINATED
        return OK

    def _fmi_reset(self) -> int:
        self.values = dict(self._starts)
        self.mode = INSTANTIATED
        self.time = self.start_time = 0.0
        self.core = None
        self._dirty = True
        self._stale = frozenset()  # lazy outputs need a core: none until the next build
        return OK

    def _fmi_free(self) -> int:
        self.core = None
        return OK

    def _fmi_get(self, kind: str, vrs: list[int]) -> tuple[int, list]:
        if self.mode == INSTANTIATED:
            return self._illegal(f"fmi2Get{kind}", (INITIALIZATION, STEP_COMPLETE, TERMINATED)), []
        table = self._names.get(kind, {})
        try:
            names = [table[vr] for vr in vrs]
        except KeyError as e:
            return self._error(f"fmi2Get{kind}: no {kind} variable has valueReference {e}"), []
        if self.mode == INITIALIZATION:
            status = self._guard(self._ensure_core, f"fmi2Get{kind}")
            if status != OK:
                return status, []
        stale = self._stale
        if stale and not stale.isdisjoint(names):  # isdisjoint: no new set in the common case
            todo = stale.intersection(names)
            for name in todo:
                self.values[name] = self._lazy[name]()
            self._stale = stale - todo
        values = self.values
        return OK, [values[name] for name in names]

    def _fmi_set(self, kind: str, vrs: list[int], values: list) -> int:
        if len(vrs) != len(values):
            return self._error(f"fmi2Set{kind}: {len(vrs)} references but {len(values)} values")
        staged: dict[str, Any] = {}
        for vr, value in zip(vrs, values):
            if not 0 <= vr < len(self.fmi_vars) or self.fmi_vars[vr].type != kind:
                return self._error(f"fmi2Set{kind}: no {kind} variable has valueReference {vr}")
            var = self.fmi_vars[vr]
            allowed = var.settable_states
            if self.mode not in allowed:
                what = f"{var.causality} {var.name!r} (variability {var.variability})"
                if not allowed:
                    return self._error(f"fmi2Set{kind}: {what} cannot be set")
                return self._error(f"fmi2Set{kind}: {what} cannot be set in state {self.mode!r}"
                                   f" (allowed in: {', '.join(allowed)})")
            try:
                value = _convert(var, value)
                if var.check is not None:
                    checked = var.check(value)
                    value = value if checked is None else checked
            except GeorotorError as e:
                return self._error(f"fmi2Set{kind}: {e}")
            except (TypeError, ValueError) as e:
                return self._error(f"fmi2Set{kind}: {var.name}: {e}")
            staged[var.name] = value
        self.values.update(staged)  # all or nothing
        if self._feedthrough and self.core is not None and any(
            self.by_name[n].causality == "input" for n in staged
        ):
            self._stale = self._stale | self._feedthrough
        if self.mode in (INSTANTIATED, INITIALIZATION) and any(
            self.by_name[n].causality == "parameter" or self.by_name[n].initial == "exact"
            for n in staged
        ):
            self._dirty = True
        return OK

    def _fmi_status(self, kind: str, which: int) -> tuple[int, Any]:
        if kind == "Real" and which == 2:  # fmi2LastSuccessfulTime
            return OK, self.time
        if kind == "Boolean" and which == 3:  # fmi2Terminated
            return OK, False
        if kind == "Status" and which == 0:  # fmi2DoStepStatus: steps are synchronous
            return OK, OK
        self.log("fmi2Get*Status: status not available (doStep is synchronous)",
                 Fmi2Status.discard, "logStatusDiscard")
        return DISCARD, None

    # --- FMU state: plain data only ---------------------------------------------------
    def _fmi_get_state(self) -> dict:
        for name in self._stale:  # a state holds current values only
            self.values[name] = self._lazy[name]()
        self._stale = frozenset()
        return {
            "format": STATE_FORMAT, "model": self.modelName, "mode": self.mode,
            "time": self.time, "start_time": self.start_time,
            "values": copy.deepcopy(self.values),
            "core": copy.deepcopy(self.core_state()) if self.core is not None else None,
        }

    def _validate_state(self, state: Any) -> dict:
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise GeorotorError("FMUstate", f"not a georotor FMU state (format {STATE_FORMAT})")
        if state.get("model") != self.modelName:
            raise GeorotorError("FMUstate", f"a state of {state.get('model')!r}, not of "
                                f"{self.modelName!r}")
        if state.get("mode") not in (INSTANTIATED, INITIALIZATION, STEP_COMPLETE, TERMINATED):
            raise GeorotorError("FMUstate", "unknown call-sequence state")
        values = state.get("values")
        if not isinstance(values, dict) or set(values) != set(self.by_name):
            raise GeorotorError("FMUstate", "variables do not match this model")
        clean = {}
        for name, value in values.items():
            var = self.by_name[name]
            ok_type = {"Real": (int, float), "Integer": (int,), "Boolean": (bool,),
                       "String": (str,)}[var.type]
            is_bool_number = var.type in ("Real", "Integer") and isinstance(value, bool)
            if not isinstance(value, ok_type) or is_bool_number:
                raise GeorotorError("FMUstate", f"{name} has the wrong type")
            value = _convert(var, value)
            if var.check is not None:  # a blob must not smuggle in what fmi2SetXXX refuses
                checked = var.check(value)
                value = value if checked is None else checked
            clean[name] = value
        for key in ("time", "start_time"):
            if not isinstance(state.get(key), (int, float)) or not math.isfinite(state[key]):
                raise GeorotorError("FMUstate", f"{key} must be a finite number")
        core = state.get("core")
        if core is not None and not isinstance(core, dict):
            raise GeorotorError("FMUstate", "core state must be a mapping")
        return {**state, "values": clean}

    def _fmi_set_state(self, state: Any) -> int:
        def go() -> None:
            s = self._validate_state(state)
            previous = (self.values, self.mode, self.time, self.start_time, self.core, self._dirty,
                        self._stale)
            try:
                self.values = copy.deepcopy(s["values"])
                self.mode, self.time, self.start_time = s["mode"], s["time"], s["start_time"]
                if s["core"] is not None:
                    self.core = self.build()
                    self.set_core_state(copy.deepcopy(s["core"]))
                    self._dirty = False
                    self._read()
                else:
                    self.core, self._dirty, self._stale = None, True, frozenset()
            except Exception:
                (self.values, self.mode, self.time, self.start_time, self.core,
                 self._dirty, self._stale) = previous
                raise

        return self._guard(go, "fmi2SetFMUstate")

    def _fmi_serialize(self, state: Any) -> bytes:
        return json.dumps(state, allow_nan=False, separators=(",", ":")).encode("utf-8")

    def _fmi_deserialize(self, blob: bytes) -> dict | None:
        try:
            if len(blob) > MAX_STATE_BYTES:
                raise GeorotorError("FMUstate", f"blob of {len(blob)} bytes is too large")
            try:
                state = json.loads(blob.decode("utf-8"))
            except (UnicodeDecodeError, ValueError, RecursionError):  # (Recursion: deep nesting)
                raise GeorotorError("FMUstate", "not a georotor FMU state (not JSON)") from None
            return self._validate_state(state)
        except GeorotorError as e:
            self._error(f"fmi2DeSerializeFMUstate: {e}")
            return None

    # --- modelDescription.xml ------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """The whole model description (pythonfmu's misses units and InitialUnknowns)."""
        import datetime

        root = Element("fmiModelDescription", {
            "fmiVersion": "2.0", "modelName": self.modelName, "guid": f"{{{self.guid!s}}}",
            "description": self.description_text, "generationTool": "georotor build_fmu.py",
            "generationDateAndTime": datetime.datetime.now(datetime.timezone.utc)
            .isoformat(timespec="seconds").replace("+00:00", "Z"),
            "variableNamingConvention": "flat", "numberOfEventIndicators": "0",
        })
        SubElement(root, "CoSimulation", {
            "modelIdentifier": self.modelName, "needsExecutionTool": "false",
            "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
            "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false",
        })
        units = sorted({v.unit for v in self.fmi_vars if v.unit})
        if units:
            ud = SubElement(root, "UnitDefinitions")
            for u in units:
                SubElement(ud, "Unit", {"name": u})
        cats = SubElement(root, "LogCategories")
        for name, desc in self.log_categories.items():
            SubElement(cats, "Category", {"name": name, "description": desc})
        SubElement(root, "DefaultExperiment", {
            "startTime": repr(self.default_start), "stopTime": repr(self.default_stop),
            "stepSize": repr(self.default_step)})
        mv = SubElement(root, "ModelVariables")
        for var in self.fmi_vars:
            attrs = {"name": var.name, "valueReference": str(var.vr),
                     "causality": var.causality, "variability": var.variability}
            if var.description:
                attrs["description"] = var.description
            if var.initial:
                attrs["initial"] = var.initial
            sv = SubElement(mv, "ScalarVariable", attrs)
            t_attrs: dict[str, str] = {}
            if var.unit:
                t_attrs["unit"] = var.unit
            for k, val in var.extra.items():
                t_attrs[k] = repr(val) if isinstance(val, float) else str(val)
            if var.initial != "calculated":
                start = var.start
                t_attrs["start"] = (("true" if start else "false") if var.type == "Boolean"
                                    else repr(start) if var.type == "Real" else str(start))
            SubElement(sv, var.type, t_attrs)
        ms = SubElement(root, "ModelStructure")
        outputs = [v for v in self.fmi_vars if v.causality == "output"]
        if outputs:
            o = SubElement(ms, "Outputs")
            for v in outputs:
                SubElement(o, "Unknown", {"index": str(v.vr + 1)})
        initial = [v for v in self.fmi_vars
                   if (v.causality == "output" and v.initial != "exact")
                   or v.causality == "calculatedParameter"]
        if initial:
            iu = SubElement(ms, "InitialUnknowns")
            for v in initial:
                SubElement(iu, "Unknown", {"index": str(v.vr + 1)})
        return root

    # pythonfmu's own do_step is abstract; the C layer calls _fmi_do_step instead.
    def do_step(self, current_time: float, step_size: float) -> bool:
        return self._fmi_do_step(current_time, step_size, 0) == OK
