"""FMU state blobs: plain data, checked like fmi2SetXXX before anything is restored.

A state is a dict of plain values (never pickle: a blob from elsewhere cannot run code); its
serialized form is JSON. ``core`` is the core object's own state (its get_state()), or None
when the core is to be built from the variables (before initialization, or after a parameter
was set since the core was last built).

A core's state is a flat mapping of names to numbers, None or lists of numbers (what every
core's get_state makes: times, states, held inputs). Its numbers are read here, once for every
core (:func:`core_numbers`): a number must be a JSON number, not a string or a boolean (which
float() would take), and finite within the double range (an integer such as 10**400 is not);
the cores' set_state see floats only and check what their state means (shapes, times).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from typing import Any

from ..errors import GeorotorError, shown
from .sequence import INITIALIZATION, INSTANTIATED, STATES, STEP_COMPLETE, TERMINATED
from .variables import Var

FORMAT = "georotor-fmu-state/1"
# The largest blob a model can make, what from_bytes accepts (bytes_limit): its variables at
# their largest plus its core's state. A number or a boolean is at most 32 bytes of JSON with
# its name (repr of a double: <= 24 characters); a string of L characters at most 12 L + 2
# (json.dumps escapes a character outside ASCII as \\uXXXX, one outside the BMP as a pair of
# them); the core's state (x, t, inputs: a few hundred numbers for the Jeffcott rotor, 2 ndof
# + a few for an FE rotor) fits in CORE_BYTES up to 40 000 states (25 bytes a number), more
# than an FE model within the memory budget has (georotor.rotor.fedata).
NUMBER_BYTES = 32
CORE_BYTES = 1 << 20
_PY_TYPES = {"Real": (int, float), "Integer": (int,), "Boolean": (bool,), "String": (str,)}


def make(model: str, mode: str, time: float, start_time: float, values: dict,
         core: dict | None) -> dict:
    return {"format": FORMAT, "model": model, "mode": mode, "time": time,
            "start_time": start_time, "values": values, "core": core}


def validate(state: Any, model: str, variables: Mapping[str, Var]) -> dict:
    """The state with its values converted and checked, or GeorotorError saying what is
    wrong: a blob must not smuggle in what fmi2SetXXX refuses."""
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise GeorotorError("FMUstate", f"not a georotor FMU state (format {FORMAT})")
    if state.get("model") != model:
        raise GeorotorError("FMUstate", f"a state of {state.get('model')!r}, not of {model!r}")
    if state.get("mode") not in STATES:
        raise GeorotorError("FMUstate", "unknown call-sequence state")
    values = state.get("values")
    if not isinstance(values, dict) or set(values) != set(variables):
        raise GeorotorError("FMUstate", "variables do not match this model")
    clean = {}
    for name, value in values.items():
        var = variables[name]
        is_bool_number = var.type in ("Real", "Integer") and isinstance(value, bool)
        if not isinstance(value, _PY_TYPES[var.type]) or is_bool_number:
            raise GeorotorError("FMUstate", f"{name} has the wrong type")
        clean[name] = var.accept(value)
    times = {}
    for key in ("time", "start_time"):
        v = state.get(key)
        times[key] = _finite_float(v)
        if times[key] is None:
            raise GeorotorError("FMUstate", f"{key} must be a finite number")
    core = state.get("core")
    if core is not None:
        if not isinstance(core, dict):
            raise GeorotorError("FMUstate", "core state must be a mapping")
        core = core_numbers(core)
    # what the call sequence makes: no core before initialization, one from its end on (a
    # state taken there always has it); the time starts at the start time and only grows
    mode = state["mode"]
    if mode == INSTANTIATED and core is not None:
        raise GeorotorError("FMUstate", "a state before initialization has no core state")
    if mode in (STEP_COMPLETE, TERMINATED) and core is None:
        raise GeorotorError("FMUstate", f"a state in {mode!r} must have a core state")
    if mode == INITIALIZATION and times["time"] != times["start_time"]:
        raise GeorotorError("FMUstate", "in initialization mode the time is the start time")
    if mode in (STEP_COMPLETE, TERMINATED) and not times["time"] >= times["start_time"]:
        raise GeorotorError("FMUstate", "the time is before the start time")
    return {**state, "values": clean, **times, "core": core}


def core_numbers(core: Mapping[str, Any]) -> dict[str, Any]:
    """A core's state with its numbers as floats (a copy), or GeorotorError naming the field
    (``core.x[3]``) that is not a number, None or a list of numbers (module doc)."""
    clean: dict[str, Any] = {}
    for key, v in core.items():
        if v is None:
            clean[key] = None
        elif isinstance(v, list):
            # (what get_state makes, checked in C: floats, all finite; else one by one, to
            # name the first that is not a number)
            plain = set(map(type, v)) <= {float} and all(map(math.isfinite, v))
            clean[key] = list(v) if plain else [_number(key, i, x) for i, x in enumerate(v)]
        else:
            clean[key] = _number(key, None, v)
    return clean


def _number(key: str, i: int | None, v: Any) -> float:
    f = _finite_float(v)
    if f is not None:
        return f
    where = f"core.{key}" if i is None else f"core.{key}[{i}]"
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        allowed = "a number, None or a list of numbers" if i is None else "a number"
        raise GeorotorError("FMUstate", f"{where} must be {allowed} (JSON numbers, not "
                            f"strings or booleans), got {_what(v)}")
    raise GeorotorError("FMUstate", f"{where} must be a finite number within the double "
                        f"range, got {_what(v)}")


def _what(v: Any) -> str:
    """v for a message: an integer by its size (its digits may be thousands)."""
    if isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > 64:
        return f"an integer of {v.bit_length()} bits"
    return f"{type(v).__name__} {shown(v)}"


def _finite_float(v: Any) -> float | None:
    """v as a float if it is a finite number (a bool is not; 10**400 is not finite)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    try:
        f = float(v)
    except OverflowError:
        return None
    return f if math.isfinite(f) else None


def bytes_limit(variables: Iterable[Var]) -> int:
    """The largest serialized state of a model with these variables (see NUMBER_BYTES)."""
    size = CORE_BYTES
    for var in variables:
        size += NUMBER_BYTES + len(var.name)
        if var.type == "String":
            size += 12 * var.max_length + 2
    return size


def to_bytes(state: dict) -> bytes:
    return json.dumps(state, allow_nan=False, separators=(",", ":")).encode("utf-8")


def from_bytes(blob: bytes, model: str, variables: Mapping[str, Var], max_bytes: int) -> dict:
    """The state in ``blob``, validated; refused unread if longer than ``max_bytes`` (the
    model's own bytes_limit)."""
    if len(blob) > max_bytes:
        raise GeorotorError("FMUstate", f"blob of {len(blob)} bytes is larger than any state "
                            f"of {model!r} ({max_bytes} bytes at most)")
    try:
        state = json.loads(blob.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):  # (Recursion: deep nesting)
        raise GeorotorError("FMUstate", "not a georotor FMU state (not JSON)") from None
    return validate(state, model, variables)
