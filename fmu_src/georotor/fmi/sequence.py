"""The FMI co-simulation call sequence as one table: which call is legal in which state.

After the Reference-FMUs' masks (one table says which call is legal when), with the states a
synchronous co-simulation FMU has (FMI 2.0 section 4.2.4; no asynchronous steps, so no
stepInProgress / stepCanceled, and a refused call leaves the state as it was, so no
stepFailed / error state either).

FMI 3.0 (its co-simulation state machine without event mode) has the same four states, named
Instantiated, Initialization Mode, Step Mode and Terminated, and the same legal calls: its
fmi3EnterInitializationMode does fmi2SetupExperiment's work and fmi2EnterInitializationMode's
in one call (the FMI 3.0 layer makes both), the rest map one to one. The table is kept in FMI
2.0's names; an FMI 3.0 instance's messages say FMI 3.0's (:func:`fmi3_text`, :func:`state_name`).
"""

from __future__ import annotations

import re

INSTANTIATED, INITIALIZATION, STEP_COMPLETE, TERMINATED = (
    "instantiated", "initializationMode", "stepComplete", "terminated")
STATES = (INSTANTIATED, INITIALIZATION, STEP_COMPLETE, TERMINATED)
_ANY = frozenset(STATES)

LEGAL: dict[str, frozenset[str]] = {
    "fmi2SetupExperiment": frozenset({INSTANTIATED}),
    "fmi2EnterInitializationMode": frozenset({INSTANTIATED}),
    "fmi2ExitInitializationMode": frozenset({INITIALIZATION}),
    "fmi2DoStep": frozenset({STEP_COMPLETE}),
    # as the Reference-FMUs: not from initialization mode (nothing to terminate yet)
    "fmi2Terminate": frozenset({STEP_COMPLETE}),
    "fmi2Reset": _ANY,
    "fmi2Get": frozenset({INITIALIZATION, STEP_COMPLETE, TERMINATED}),
    # which variable may be set in which state: settable_in() below
    "fmi2Set": frozenset({INSTANTIATED, INITIALIZATION, STEP_COMPLETE}),
    "fmi2GetFMUstate": _ANY,
    "fmi2SetFMUstate": _ANY,
    "fmi2SerializeFMUstate": _ANY,
    "fmi2DeSerializeFMUstate": _ANY,
    "fmi2GetStatus": _ANY,
}


def legal(function: str, state: str) -> bool:
    return state in LEGAL[function]


# FMI 3.0's names of the states (the FMI 3.0 standard's co-simulation state machine)
FMI3_STATES = {INSTANTIATED: "Instantiated", INITIALIZATION: "Initialization Mode",
               STEP_COMPLETE: "Step Mode", TERMINATED: "Terminated"}


def state_name(state: str, version: int = 2) -> str:
    """A state as FMI ``version`` names it."""
    return FMI3_STATES[state] if version == 3 else state


def illegal_message(function: str, state: str, name: str | None = None,
                    version: int = 2) -> str:
    """Why ``function`` (a key of LEGAL; ``name``: the call as the host made it, e.g.
    fmi2GetReal for fmi2Get) is refused in ``state``; states named as FMI ``version`` does."""
    allowed = [state_name(s, version) for s in STATES if s in LEGAL[function]]
    return (f"{name or function} is not allowed in state {state_name(state, version)!r} "
            f"(allowed in: {', '.join(allowed)})")


# FMI 2.0's names in messages and their FMI 3.0 counterparts, where they are not just
# fmi2X -> fmi3X (FMI 3.0's types and functions: Real -> Float64, Integer -> Int32,
# FMUstate -> FMUState)
FMI3_NAMES = {
    "fmi2GetReal": "fmi3GetFloat64", "fmi2SetReal": "fmi3SetFloat64",
    "fmi2GetInteger": "fmi3GetInt32", "fmi2SetInteger": "fmi3SetInt32",
    "fmi2Integer": "fmi3Int32", "fmi2Real": "fmi3Float64",
    "fmi2SetupExperiment": "fmi3EnterInitializationMode",
    "fmi2Instantiate": "fmi3InstantiateCoSimulation",
    "fmi2GetFMUstate": "fmi3GetFMUState", "fmi2SetFMUstate": "fmi3SetFMUState",
    "fmi2FreeFMUstate": "fmi3FreeFMUState", "fmi2SerializeFMUstate": "fmi3SerializeFMUState",
    "fmi2SerializedFMUstateSize": "fmi3SerializedFMUStateSize",
    "fmi2DeSerializeFMUstate": "fmi3DeserializeFMUState",
}
_FMI2_NAME = re.compile(r"\bfmi2(\w*)")
_FMI2_KIND = re.compile(r"\b(Real|Integer) (variable|value)")
_FMI3_KIND = {"Real": "Float64", "Integer": "Int32"}


def fmi3_text(message: str) -> str:
    """A message of the shared slave in FMI 3.0's names (the calls, the types)."""
    message = _FMI2_NAME.sub(lambda m: FMI3_NAMES.get(m.group(0), "fmi3" + m.group(1)), message)
    return _FMI2_KIND.sub(lambda m: f"{_FMI3_KIND[m.group(1)]} {m.group(2)}", message)


def settable_in(causality: str, variability: str, initial: str | None) -> tuple[str, ...]:
    """The states in which fmi2SetXXX may touch a variable (FMI 2.0, section 4.2.4): inputs
    and tunable parameters always; other parameters and variables with initial = "exact"
    before the end of initialization; nothing else."""
    if causality == "input" or (causality == "parameter" and variability == "tunable"):
        return (INSTANTIATED, INITIALIZATION, STEP_COMPLETE)
    if causality == "parameter" or initial == "exact":
        return (INSTANTIATED, INITIALIZATION)
    return ()
