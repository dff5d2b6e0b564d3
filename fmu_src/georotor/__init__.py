"""georotor: geometric (structure-preserving) integration of rotors, in-process and as FMUs.

The core: systems (:mod:`.systems`), forcing as exosystems (:mod:`.forcing`), exact sub-flows
(:mod:`.flows`), coefficient tables (:mod:`.tableaus`), the generic engine and the method
registry (:mod:`.methods`), the exact reference solution (:mod:`.exact`), backward error
analysis (:mod:`.bea`) and the fixed-step driver (:mod:`.simulate`).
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
