"""LinearBearing.fmu: an isotropic linear bearing (spring and damper) between journal and ground.

    F1 = -kb x1 - cb v1,   F2 = -kb x2 - cb v2

Inputs: the journal displacement x1, x2 and velocity v1, v2 (from JeffcottRotor's q1, q2 and
v1, v2). Outputs: the bearing force on the journal F1, F2 (to the rotor's force inputs).
Connected so, it closes a feedback loop that behaves like a rotor with stiffness k + kb and
damping c + cb, up to the coupling error of the master.

An algebraic element (no state, direct feedthrough): the outputs follow the inputs at once,
also after fmi2SetReal in initialization mode and between steps (FMI 2.0 co-simulation allows
getting such outputs after setting the inputs), and a step does not change them.

This class only maps FMI variables to a :class:`georotor.rotor.sources.LinearBearingModel`.
"""

from __future__ import annotations

from ...rotor.sources import BEARING, LinearBearingModel
from ..slave import Slave


class LinearBearing(Slave):
    description_text = "Isotropic linear bearing: force -kb x - cb v on the journal"
    default_start, default_stop, default_step = 0.0, 10.0, 0.1

    def declare(self) -> None:
        P = self.parameter
        # defaults: as stiff as the paper's shaft (k = 1 N/m); cb = 0.1 N.s/m is 3.5 % of the
        # critical damping 2 sqrt(m (k + kb)) = 2.83 N.s/m of the paper's disc (m = 1 kg) on both
        P("kb", 1.0, "bearing stiffness", "N/m", BEARING["kb"])
        P("cb", 0.1, "bearing viscous damping", "N.s/m", BEARING["cb"])
        self.input("x1", "horizontal journal displacement", "m")
        self.input("x2", "vertical journal displacement", "m")
        self.input("v1", "horizontal journal velocity", "m/s")
        self.input("v2", "vertical journal velocity", "m/s")
        self.output("F1", "horizontal bearing force on the journal -kb x1 - cb v1", "N")
        self.output("F2", "vertical bearing force on the journal -kb x2 - cb v2", "N")
        # linear in the inputs, coefficients fixed after initialization
        self.lazy("F1", lambda: self._force()[0], ("x1", "v1"), "fixed")
        self.lazy("F2", lambda: self._force()[1], ("x2", "v2"), "fixed")

    def _force(self) -> tuple[float, float]:
        v = self.values
        return self.core.force(v["x1"], v["x2"], v["v1"], v["v2"])

    def build(self) -> LinearBearingModel:
        return LinearBearingModel(self.v("kb"), self.v("cb"))

    def step(self, t: float, H: float) -> None:
        pass  # no state: the force is a function of the inputs

    def read(self) -> None:
        pass  # F1, F2 are computed from the inputs when asked (lazy)
