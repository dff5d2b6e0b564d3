"""georotor: geometric (structure-preserving) integration of rotors, in-process and as FMUs.

The core: systems (:mod:`.systems`), forcing as exosystems (:mod:`.forcing`), exact sub-flows
(:mod:`.flows`), coefficient tables (:mod:`.tableaus`), the generic engine and the method
registry (:mod:`.methods`), the exact reference solution (:mod:`.exact`), backward error
analysis (:mod:`.bea`) and the fixed-step driver (:mod:`.simulate`). Around it: the FMI layer
(:mod:`.fmi`), the rotor model behind the FMUs (:mod:`.model`, :mod:`.fe`, :mod:`.sparse`), the
sources (:mod:`.sources`), the co-simulation master (:mod:`.cosim`), sweeps on dask
(``georotor.sweep(...)``, :mod:`.sweeps`, the ``georotor`` command) and the paper's figures
(:mod:`.paper`, :mod:`.resonance`).
"""

from .errors import GeorotorError
from .exact import exact_solution
from .forcing import ExoForcing, unbalance
from .methods import GEOMETRIC, METHODS, NON_GEOMETRIC, Stepper, get_method
from .simulate import Run, simulate
from .systems import PAPER, LinearSystem, Rotor, jeffcott, rotor

__all__ = [
    "GEOMETRIC", "METHODS", "NON_GEOMETRIC", "PAPER", "ExoForcing", "GeorotorError",
    "LinearSystem", "Rotor", "Run", "Stepper", "exact_solution", "get_method", "jeffcott",
    "rotor", "simulate", "unbalance",
]
__version__ = "0.1.0"


def __getattr__(name: str):
    # georotor.sweep(...) without importing dask at package import (every FMU imports
    # this package in-process): the sweep module is loaded on first use only.
    if name == "sweep":
        from .sweeps import sweep

        return sweep
    raise AttributeError(f"module 'georotor' has no attribute {name!r}")
