"""The FMI 2.0 co-simulation call sequence as one table: which call is legal in which state.

After the Reference-FMUs' masks (one table says which call is legal when), with the states a
synchronous co-simulation FMU has (FMI 2.0 section 4.2.4; no asynchronous steps, so no
stepInProgress / stepCanceled, and a refused call leaves the state as it was, so no
stepFailed / error state either).
"""

from __future__ import annotations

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


def illegal_message(function: str, state: str, name: str | None = None) -> str:
    """Why ``function`` (a key of LEGAL; ``name``: the call as the host made it, e.g.
    fmi2GetReal for fmi2Get) is refused in ``state``."""
    allowed = [s for s in STATES if s in LEGAL[function]]
    return (f"{name or function} is not allowed in state {state!r} "
            f"(allowed in: {', '.join(allowed)})")


def settable_in(causality: str, variability: str, initial: str | None) -> tuple[str, ...]:
    """The states in which fmi2SetXXX may touch a variable (FMI 2.0, section 4.2.4): inputs
    and tunable parameters always; other parameters and variables with initial = "exact"
    before the end of initialization; nothing else."""
    if causality == "input" or (causality == "parameter" and variability == "tunable"):
        return (INSTANTIATED, INITIALIZATION, STEP_COMPLETE)
    if causality == "parameter" or initial == "exact":
        return (INSTANTIATED, INITIALIZATION)
    return ()
