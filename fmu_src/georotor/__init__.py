"""georotor: geometric (structure-preserving) integration of rotors, in-process and as FMUs.

What runs inside an FMU (an FMU carries a copy of exactly these):

* :mod:`.errors`: the one exception type and the allowed ranges of values;
* :mod:`.core`: systems, forcing as exosystems, exact sub-flows, coefficient tables, the
  engine, fixed-step runs, the exact solution, backward error analysis;
* :mod:`.rotor`: the rotor models behind the FMUs (Jeffcott, finite-element, run-ups, the
  torque-driven shaft, sources);
* :mod:`.components`: what connects to a rotor's ports and shaft (bearings, drives);
* :mod:`.fmi`: the FMI 2.0 layer (the Slave and its call-sequence table, variables and the
  model description, state blobs, the slaves, the C layer).

Host-side tools, never bundled: :mod:`.host` (FMU log routing, the co-simulation master, the
rig), :mod:`.sweeps` (parameter sweeps on dask, ``georotor.sweeps.sweep``), :mod:`.paper` (the
paper's figure and table, the resonance picture), :mod:`.build` (the FMUs, their variants
with ports and the systems' SSPs: ``georotor build-fmu``) and :mod:`.cli` (the ``georotor``
command).
"""

from .core.exact import exact_solution
from .core.forcing import ExoForcing, unbalance
from .core.methods import GEOMETRIC, METHODS, NON_GEOMETRIC, Stepper, get_method
from .core.simulate import Run, simulate
from .core.systems import PAPER, LinearSystem, Rotor, jeffcott, rotor
from .errors import GeorotorError

__all__ = [
    "GEOMETRIC", "METHODS", "NON_GEOMETRIC", "PAPER", "ExoForcing", "GeorotorError",
    "LinearSystem", "Rotor", "Run", "Stepper", "exact_solution", "get_method", "jeffcott",
    "rotor", "simulate", "unbalance",
]
__version__ = "0.3.0"

