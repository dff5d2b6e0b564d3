"""MagneticBearing.fmu: the actuator of an active magnetic bearing, two opposed pairs of
electromagnets, a component for a rotor's port.

    (v, w) = R (x, y),  F_a = k_m [ (i0 + i_a)^2 / (g0 - s_a)^2 - (i0 - i_a)^2 / (g0 + s_a)^2 ],
    (Fx, Fy) = R^T (F_v, F_w),   k_m = mu0 nw^2 ag cos(alpha) / 4

(R turns x, y by ``sensors_axis_rotation`` onto the bearing's axes v, w). Parameters as ROSS
2.3.0's MagneticBearingElement: g0, i0, ag, nw, alpha, sensors_axis_rotation. Inputs: the
port's x, y and the control currents ix, iy of the pairs on the axes v, w (from
AMBController.fmu). Outputs: the force on the shaft Fx, Fy, nonlinear in gap and current, and
its Jacobians kxx ... kyy = -dF/d[x, y] at the inputs (``linearization = "local"``; "centre":
ROSS's ks I, constant; cxx ... cyy = 0: no velocity dependence) for the port's linearization
inputs; calculated parameters ki, ks: ROSS's
linearization at the centre (ks in the bearing convention, negative).

An algebraic element (no state, direct feedthrough from x, y, ix, iy). A displacement at or
beyond the air gap on an axis is refused naming x, y.

This class only maps FMI variables to a
:class:`georotor.components.amb.MagneticActuatorModel`.
"""

from __future__ import annotations

from ...components.amb import ACTUATOR, LOCAL, MagneticActuatorModel, check_linearization
from ..slave import Slave

INPUTS = ("x", "y", "ix", "iy")

# The port convention's Jacobian outputs (as LinearBearing.fmu's; an FMU carries only its own
# slave module, so the names are repeated here): k<i><j> = -dF_i/d<j>, c<i><j> = -dF_i/dv<j>.
JACOBIANS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")


class MagneticBearing(Slave):
    description_text = ("Active magnetic bearing actuator: two opposed electromagnet pairs, "
                        "the force on the shaft nonlinear in gap and current, its Jacobians "
                        "and ROSS's ki, ks (a rotor port's component)")
    default_start, default_stop, default_step = 0.0, 1.0, 1e-4

    def declare(self) -> None:
        P = self.parameter
        # defaults: ROSS's rotor_amb_example (rotor_assembly.py): s0 = 1e-3 m, i0 = 1 A,
        # A = 1e-4 m2, n = 200 turns, alpha = 0.392 rad, and the element's default sensors
        # axis rotation 0.78539816 rad
        P("g0", 1e-3, "nominal air gap", "m", ACTUATOR["g0"])
        P("i0", 1.0, "bias current of the coils", "A", ACTUATOR["i0"])
        P("ag", 1e-4, "pole area", "m2", ACTUATOR["ag"])
        P("nw", 200.0, "turns per coil", None, ACTUATOR["nw"])
        P("alpha", 0.392, "angle of a pole to its axis", "rad", ACTUATOR["alpha"])
        P("sensors_axis_rotation", 0.78539816, "angle of the bearing's axes v, w to x, y",
          "rad", ACTUATOR["sensors_axis_rotation"])
        P("linearization", LOCAL, "the Jacobian outputs: 'local' (-dF/dx at the inputs) or "
          "'centre' (ROSS's ks I at every input: constant, a rotor's step map built once)",
          None, check_linearization, type="String")
        self.input("x", "horizontal journal displacement", "m")
        self.input("y", "vertical journal displacement", "m")
        self.input("ix", "control current of the magnet pair on the axis v", "A")
        self.input("iy", "control current of the magnet pair on the axis w", "A")
        self.output("Fx", "horizontal magnetic force on the shaft", "N")
        self.output("Fy", "vertical magnetic force on the shaft", "N")
        for name in JACOBIANS:
            i, j = name[1], name[2]
            if name[0] == "k":
                self.output(name, f"port Jacobian -dF{i}/d{j} at the inputs", "N/m")
            else:
                self.output(name, f"port Jacobian -dF{i}/dv{j} (0: no velocity dependence)",
                            "N.s/m")
        self.calculated_parameter("ki", "current gain dF/di at the centre (ROSS's ki)", "N/A")
        self.calculated_parameter("ks", "stiffness -dF/ds at the centre (ROSS's ks, negative)",
                                  "N/m")
        self.lazy("Fx", lambda: self._force()[0], INPUTS)
        self.lazy("Fy", lambda: self._force()[1], INPUTS)
        for n, (a, b) in zip(JACOBIANS[:4], ((0, 0), (0, 1), (1, 0), (1, 1))):
            self.lazy(n, lambda a=a, b=b: self._stiffness()[a][b], ("x", "y", "ix", "iy"))

    def _inputs(self) -> tuple[float, float, float, float]:
        v = self.values
        return v["x"], v["y"], v["ix"], v["iy"]

    def _force(self) -> tuple[float, float]:
        return self.core.force(*self._inputs())

    def _stiffness(self):
        return self.core.jacobians(*self._inputs())[0]

    def build(self) -> MagneticActuatorModel:
        v = self.v
        return MagneticActuatorModel(v("g0"), v("i0"), v("ag"), v("nw"), v("alpha"),
                                     v("sensors_axis_rotation"), v("linearization"))

    def step(self, t: float, H: float) -> None:
        pass  # no state: the force is a function of the inputs

    def read(self) -> None:
        v = self.values
        v["ki"], v["ks"] = self.core.ki, self.core.ks
        for name in JACOBIANS[4:]:
            v[name] = 0.0
