"""FMU log messages through fmpy, per instance.

fmpy's C logger proxy (it formats the FMU's printf-style messages, which a ctypes callback
cannot take) keeps ONE global Python logger: whichever callbacks struct installed it last.
So every master here (georotor.host.cosim, the sweeps, the tests) installs the same router, and the
router files each message under its instance name. Messages of instances nobody registered
are printed, as fmpy's default logger does. fmpy is imported only when callbacks are made.
"""

from __future__ import annotations

from typing import Any

Message = tuple[int, str, str]  # (fmi2Status, category, text)
_LOGS: dict[str, list[Message]] = {}
_LIMITS: dict[str, int | None] = {}
_ROUTER: Any = None  # the ctypes callback object: must outlive every instance


def _route(env: Any, name: bytes | None, status: int, category: bytes | None,
           message: bytes | None) -> None:
    key = (name or b"").decode("utf-8", "replace")
    log = _LOGS.get(key)
    if log is None:
        from fmpy.fmi1 import printLogMessage

        printLogMessage(env, name, status, category, message)
        return
    log.append((status, (category or b"").decode("utf-8", "replace"),
                (message or b"").decode("utf-8", "replace")))
    limit = _LIMITS.get(key)
    if limit is not None:
        del log[:-limit]


def register(name: str, limit: int | None = None) -> list[Message]:
    """The list the messages of instance ``name`` go to (the last ``limit`` kept)."""
    log: list[Message] = []
    _LOGS[name], _LIMITS[name] = log, limit
    return log


def unregister(name: str, log: list[Message]) -> None:
    if _LOGS.get(name) is log:
        del _LOGS[name], _LIMITS[name]


def registered(name: str) -> bool:
    return name in _LOGS


def callbacks() -> Any:
    """A fresh fmi2CallbackFunctions whose logger, via fmpy's proxy, is the router."""
    global _ROUTER
    from ctypes import byref

    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )
    from fmpy.logging import addLoggerProxy

    if _ROUTER is None:
        _ROUTER = fmi2CallbackLoggerTYPE(_route)
    cb = fmi2CallbackFunctions()
    cb.logger = _ROUTER
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))  # (re)installs the router as the proxy's global logger
    return cb
