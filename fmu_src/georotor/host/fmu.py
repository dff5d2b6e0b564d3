"""An FMU instance for the host-side tools: fmpy's FMU2Slave with the FMU's own log messages,
typed values by value reference, and start values.

Every master here (the co-simulation master, the sweeps, the tests) drives FMUs through
:class:`FMUInstance`, so an FMU call that fails is reported the same way everywhere: a
:class:`CosimError` carrying the FMU's last log messages (routed per instance name by
:mod:`georotor.host.fmulog`).
"""

from __future__ import annotations

import shutil
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GeorotorError, shown
from ..fmi.sequence import INSTANTIATED, settable_in
from . import fmulog

# fmi2Get/Set function suffix per modelDescription type (FMI 2.0: Enumeration is an Integer)
KIND = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
        "String": "String"}
LOG_LIMIT = 20  # messages kept per instance, for the error text
_TRUE, _FALSE = ("true", "1", "yes", "on"), ("false", "0", "no", "off")
# The modelDescription.xml is parsed whole (lxml): 256 MiB is a million variables of about
# 250 bytes each, far beyond any FMU, and keeps out an archive that inflates to gigabytes.
MD_MAX = 256 << 20


def settable(var: Any) -> bool:
    """Whether a master may set this (fmpy ModelDescription) variable's start value before
    initialization (FMI 2.0: the FMI layer's own rule, sequence.settable_in)."""
    return INSTANTIATED in settable_in(var.causality, var.variability,
                                       getattr(var, "initial", None))


class CosimError(RuntimeError):
    """A bad system description or an FMU call that failed (with the FMU's last messages)."""


def convert_value(typ: str, value: Any, name: str) -> Any:
    """A value (native or text) as the Python value of FMI type ``typ`` (Enumeration counts as
    Integer); GeorotorError naming the variable if it is not one."""
    try:
        if typ == "Real":
            return float(value)
        if typ in ("Integer", "Enumeration"):
            if isinstance(value, str):
                value = float(value) if any(c in value for c in ".eE") else int(value)
            if isinstance(value, (float, np.floating)) and not float(value).is_integer():
                raise ValueError(f"{value!r} is not an integer")
            return int(value)
        if typ == "Boolean":
            if isinstance(value, str):
                low = value.strip().lower()
                if low in _TRUE or low in _FALSE:
                    return low in _TRUE
                raise ValueError(f"{value!r} is not a Boolean (true/false)")
            return bool(value)
        return str(value)
    except (TypeError, ValueError, OverflowError) as e:
        raise GeorotorError(name, f"{typ} value expected: {e}") from None


def read_model(fmu: str | Path) -> Any:
    """fmpy's ModelDescription of ``fmu`` (an .fmu archive, or an extracted FMU's folder),
    read within bounds: a regular file (a device or a pipe, /dev/zero, has no end where a
    zip's central directory could be found, and was read without end), a zip archive with a
    modelDescription.xml of at most MD_MAX bytes; CosimError naming the file otherwise."""
    from fmpy import read_model_description

    path = Path(fmu)
    name = shown(str(path))
    try:
        if path.is_dir():
            xml = path / "modelDescription.xml"
            if not xml.is_file():
                raise CosimError(f"{name} is not an FMU (a folder without a "
                                 "modelDescription.xml file)")
            size = xml.stat().st_size
        elif path.is_file():
            if not zipfile.is_zipfile(path):  # (reads only the file's end)
                raise CosimError(f"{name} is not an FMU (not a zip archive)")
            with zipfile.ZipFile(path) as zf:
                try:
                    size = zf.getinfo("modelDescription.xml").file_size
                except KeyError:
                    raise CosimError(f"{name} is not an FMU (no modelDescription.xml in the "
                                     "archive)") from None
        else:
            why = "no such file" if not path.exists() else "not a regular file or folder"
            raise CosimError(f"{name} is not an FMU ({why})")
    except (OSError, zipfile.BadZipFile) as e:
        raise CosimError(f"{name}: cannot be read ({getattr(e, 'strerror', None) or e})"
                         ) from None
    if size > MD_MAX:
        raise CosimError(f"{name}: its modelDescription.xml is {size} bytes, more than the "
                         f"{MD_MAX} read (MD_MAX)")
    try:
        return read_model_description(str(path))
    except Exception as e:  # fmpy's and lxml's errors on a broken modelDescription.xml
        raise CosimError(f"{name}: unreadable modelDescription.xml: {type(e).__name__}: "
                         f"{shown(str(e))}") from None


class FMUInstance:
    """An extracted, instantiated co-simulation FMU; its log messages are kept in ``log``
    (routed by instance name: names must be unique per process). ``close()`` frees it and
    deletes the extracted files."""

    def __init__(self, fmu: str | Path, name: str, model_description: Any = None,
                 unzipdir: str | None = None, log_limit: int | None = LOG_LIMIT) -> None:
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave

        self.name = name
        self.md = read_model(fmu) if model_description is None else model_description
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.log = fmulog.register(name, log_limit)
        self._callbacks = fmulog.callbacks()  # kept: the FMU holds a pointer to it
        self.instantiated = self.initialized = False
        self.unzipdir = None
        try:
            self.unzipdir = extract(str(fmu), unzipdir=unzipdir)
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier,
                                 instanceName=name)
            self.call("instantiate", callbacks=self._callbacks)
        except Exception:
            self._cleanup()
            raise
        self.instantiated = True

    def call(self, fn: str, *args: Any, **kwargs: Any) -> Any:
        """FMU2Slave.<fn>(*args, **kwargs); a failure is a CosimError with the FMU's messages."""
        return self._guarded(fn, lambda: getattr(self.fmu, fn)(*args, **kwargs))

    def _guarded(self, what: str, thunk: Any) -> Any:
        from fmpy.fmi1 import FMICallException

        try:
            return thunk()
        except FMICallException as e:
            msg = "; ".join(self.messages[-3:]) or "no message from the FMU"
            raise CosimError(f"{self.name}: {e} ({msg})") from None
        except Exception as e:  # instantiate raises a plain Exception
            raise CosimError(f"{self.name}: {what} failed: {e}") from None

    @property
    def messages(self) -> list[str]:
        return [text for _, _, text in self.log]

    def get(self, kind: str, vrs: list[int]) -> list[Any]:
        return list(self.call("get" + kind, vrs))

    def set(self, kind: str, vrs: list[int], values: list[Any]) -> None:
        self.call("set" + kind, vrs, values)

    def set_start_values(self, values: Mapping[str, Any]) -> None:
        """Start values by name (native or text, typed by the model description), through
        fmpy's apply_start_values; an unknown name or a bad value is a CosimError."""
        from fmpy.simulation import apply_start_values

        typed = {}
        for name, value in values.items():
            var = self.variables.get(name)
            if var is None:
                raise CosimError(f"{self.name}: the FMU has no variable {name!r}")
            try:
                typed[name] = convert_value(var.type, value, name)
            except GeorotorError as e:
                raise CosimError(f"start value of {self.name}.{name}: {e}") from None
        self._guarded("setting start values",
                      lambda: apply_start_values(self.fmu, self.md, typed))

    def close(self) -> None:
        # closing after a failure too: the first error is the one to report, so errors of
        # terminate and freeInstance are not raised over it
        for fn, needed in (("terminate", self.initialized), ("freeInstance", self.instantiated)):
            if needed:
                try:
                    getattr(self.fmu, fn)()
                except Exception:
                    pass
        self.initialized = self.instantiated = False
        self._cleanup()

    def _cleanup(self) -> None:
        if self.unzipdir is not None:
            shutil.rmtree(self.unzipdir, ignore_errors=True)
        fmulog.unregister(self.name, self.log)
