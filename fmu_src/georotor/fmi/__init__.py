"""The FMI 2.0 co-simulation layer of every georotor FMU.

:class:`~.slave.Slave` (the FMI functions around a core object), :mod:`.sequence` (the call
sequence as one table), :mod:`.variables` (variables and modelDescription.xml), :mod:`.state`
(FMU state blobs), :mod:`.slaves` (one module per FMU) and ``c/`` (the FMI C code:
``fmi2_loader.c``, the FMU's binary, which finds or starts the interpreter, and
``fmi2_python.c``, the FMI layer that calls the slave).
"""

from .slave import DISCARD, ERROR, FATAL, OK, WARNING, Message, Slave

__all__ = ["DISCARD", "ERROR", "FATAL", "OK", "WARNING", "Message", "Slave"]
