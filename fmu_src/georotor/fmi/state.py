"""FMU state blobs: plain data, checked like fmi2SetXXX before anything is restored.

A state is a dict of plain values (never pickle: a blob from elsewhere cannot run code); its
serialized form is JSON. ``core`` is the core object's own state (its get_state()), or None
when the core is to be built from the variables (before initialization, or after a parameter
was set since the core was last built).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

from ..errors import GeorotorError
from .sequence import STATES
from .variables import Var

FORMAT = "georotor-fmu-state/1"
MAX_BYTES = 1 << 20  # a state blob is a few hundred bytes; refuse anything huge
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
    for key in ("time", "start_time"):
        v = state.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise GeorotorError("FMUstate", f"{key} must be a finite number")
    core = state.get("core")
    if core is not None and not isinstance(core, dict):
        raise GeorotorError("FMUstate", "core state must be a mapping")
    return {**state, "values": clean}


def to_bytes(state: dict) -> bytes:
    return json.dumps(state, allow_nan=False, separators=(",", ":")).encode("utf-8")


def from_bytes(blob: bytes, model: str, variables: Mapping[str, Var]) -> dict:
    if len(blob) > MAX_BYTES:
        raise GeorotorError("FMUstate", f"blob of {len(blob)} bytes is too large")
    try:
        state = json.loads(blob.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):  # (Recursion: deep nesting)
        raise GeorotorError("FMUstate", "not a georotor FMU state (not JSON)") from None
    return validate(state, model, variables)
