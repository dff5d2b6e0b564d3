"""Frequency-domain analysis of finite-element rotors (host side, never in an FMU).

:mod:`.campbell` (the Campbell diagram: damped natural frequencies over speed, with a
method's own frequencies from its one-step map), :mod:`.unbalance` (the steady unbalance
response over speed), :mod:`.plot` (their pictures), :mod:`.speed` (the model at a speed,
with its bearings' K(W), C(W)) and :mod:`.amb` (a rotor on active magnetic bearings,
linearized: its unbalance response with the continuous or the digital controller, the closed
loop's sensitivity and ISO 14839-3 zone). The commands are ``georotor campbell`` and
``georotor unbalance``.
"""

from .campbell import COLUMNS as CAMPBELL_COLUMNS
from .campbell import CampbellTable, campbell
from .unbalance import COLUMNS as UNBALANCE_COLUMNS
from .unbalance import UnbalanceTable, unbalance_response

__all__ = ["CAMPBELL_COLUMNS", "UNBALANCE_COLUMNS", "CampbellTable", "UnbalanceTable",
           "campbell", "unbalance_response"]
