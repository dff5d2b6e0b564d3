"""The FMI 2.0 and FMI 3.0 co-simulation layer of every georotor FMU.

:class:`~.slave.Slave` (the FMI functions around a core object, for both versions),
:mod:`.sequence` (the call sequence as one table), :mod:`.variables` (variables and the
modelDescription.xml of either version), :mod:`.state` (FMU state blobs), :mod:`.slaves` (one
module per FMU) and ``c/`` (the FMI C code: ``fmi2_loader.c`` / ``fmi3_loader.c``, the FMU's
binary, which finds or starts the interpreter (``georotor_loader.h``), and the FMI layer that
calls the slave: the shared core ``georotor_core.c`` under the thin entry layer
``fmi2_python.c`` or ``fmi3_python.c``).
"""

from .slave import DISCARD, ERROR, FATAL, OK, WARNING, Message, Slave

__all__ = ["DISCARD", "ERROR", "FATAL", "OK", "WARNING", "Message", "Slave"]
