"""Rub.fmu: a stator ring with a radial clearance around a rotor's node (ROSS 2.3.0's
run_rubbing model), a component for a rotor's port.

In contact (|q| >= distance): F = F_k + F_c + F_f, F_k = -k (|q| - distance) q / |q|,
F_c = -c v, F_f ROSS's friction (f times the spring and damping force component by component,
the signs from the slip direction vx cos phi - vy sin phi + Omega r); out of contact 0.
Parameters: distance, contact_stiffness, contact_damping, friction_coeff (ROSS's names) and
the shaft's radius at the node. Inputs: the port's x, y, vx, vy and the shaft speed. Outputs:
the force on the shaft Fx, Fy and its Jacobians kxx ... cyy at the inputs, which switch with
the contact (georotor.components.rub says how the coupling behaves there).

An algebraic element (no state, direct feedthrough). This class only maps FMI variables to a
:class:`georotor.components.rub.RubModel`.
"""

from __future__ import annotations

from ...components.rub import RUB, RubModel
from ..slave import Slave

INPUTS = ("x", "y", "vx", "vy", "shaft_speed")

# The port convention's Jacobian outputs (as LinearBearing.fmu's; an FMU carries only its own
# slave module, so the names are repeated here): k<i><j> = -dF_i/d<j>, c<i><j> = -dF_i/dv<j>.
JACOBIANS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")


class Rub(Slave):
    description_text = ("Rub against a stator ring with a clearance (ROSS's run_rubbing model): "
                        "contact spring, damping and friction on the shaft and their Jacobians "
                        "(a rotor port's component)")
    default_start, default_stop, default_step = 0.0, 1.0, 1e-4

    def declare(self) -> None:
        P = self.parameter
        # defaults: the example of ROSS's Rubbing (faults/rubbing.py, on
        # rotor_example_with_damping at its shaft element 12, od 0.019 m)
        P("distance", 7.95e-5, "radial clearance between shaft and stator", "m",
          RUB["distance"])
        P("contact_stiffness", 1.1e6, "contact stiffness", "N/m", RUB["contact_stiffness"])
        P("contact_damping", 40.0, "contact damping", "N.s/m", RUB["contact_damping"])
        P("friction_coeff", 0.3, "friction coefficient", None, RUB["friction_coeff"])
        P("radius", 0.0095, "shaft radius at the node", "m", RUB["radius"])
        self.input("x", "horizontal journal displacement", "m")
        self.input("y", "vertical journal displacement", "m")
        self.input("vx", "horizontal journal velocity", "m/s")
        self.input("vy", "vertical journal velocity", "m/s")
        self.input("shaft_speed", "shaft speed Omega", "rad/s")
        self.output("Fx", "horizontal rub force on the shaft", "N")
        self.output("Fy", "vertical rub force on the shaft", "N")
        for name in JACOBIANS:
            i, j = name[1], name[2]
            if name[0] == "k":
                self.output(name, f"port Jacobian -dF{i}/d{j} at the inputs", "N/m")
            else:
                self.output(name, f"port Jacobian -dF{i}/dv{j} at the inputs", "N.s/m")
        self.lazy("Fx", lambda: self._force()[0], INPUTS)
        self.lazy("Fy", lambda: self._force()[1], INPUTS)
        for n, (m, a, b) in zip(JACOBIANS, [(m, a, b) for m in (0, 1) for a in (0, 1)
                                            for b in (0, 1)]):
            self.lazy(n, lambda m=m, a=a, b=b: self._jacobians()[m][a][b], INPUTS)

    def _inputs(self) -> tuple[float, ...]:
        v = self.values
        return tuple(v[n] for n in INPUTS)

    def _force(self) -> tuple[float, float]:
        return self.core.force(*self._inputs())

    def _jacobians(self):
        return self.core.jacobians(*self._inputs())

    def build(self) -> RubModel:
        v = self.v
        return RubModel(v("distance"), v("contact_stiffness"), v("contact_damping"),
                        v("friction_coeff"), v("radius"))

    def step(self, t: float, H: float) -> None:
        pass  # no state

    def read(self) -> None:
        pass  # every output is computed from the inputs when asked (lazy)
