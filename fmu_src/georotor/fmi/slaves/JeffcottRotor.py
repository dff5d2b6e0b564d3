"""JeffcottRotor.fmu: the paper's unbalanced Jeffcott rotor with a geometric stepper inside.

    m q'' + c q' + k q = F + f_unbalance(t),   q = (q1, q2),  p = m q'

f_unbalance = epsilon Omega^2 (-cos(Omega t), sin(Omega t)) (internal, drive = false) or the
unbalance of a shaft at the input angle phi (drive = true):
F1 = -epsilon (phi'^2 cos phi + phi'' sin phi), F2 = epsilon (phi'^2 sin phi - phi'' cos phi),
with phi extrapolated as phi + phi_dot (t - t_k) and phi_ddot held over the step (the force
stays harmonic at phi_dot over each step: the paper's finite sub-algebra). Each communication
step H is divided into ceil(H / h) equal substeps of ``method`` (any georotor method name).

This class only maps FMI variables to a :class:`georotor.rotor.model.RotorModel`; the numerics and
the checks live in the core.
"""

from __future__ import annotations

from ...core.methods import METHODS, get_method
from ...rotor.model import HOLD, JEFFCOTT, check_input_mode, jeffcott_model
from ..slave import Slave


def _method(name: str) -> str:
    return get_method(name).name


class JeffcottRotor(Slave):
    description_text = ("Unbalanced Jeffcott rotor (Modin 2009) integrated by a geometric "
                        "(structure-preserving) method")
    default_start, default_stop, default_step = 0.0, 2000.0, 0.1

    def declare(self) -> None:
        P = self.parameter
        R = JEFFCOTT
        P("m", 1.0, "disc mass", "kg", R["m"])
        P("k", 1.0, "shaft/bearing stiffness", "N/m", R["k"])
        P("c", 0.0, "viscous damping", "N.s/m", R["c"])
        P("Omega", 1.02, "shaft speed of the internal unbalance", "rad/s", R["Omega"])
        P("epsilon", 0.1, "internal unbalance m e (0 switches it off)", "kg.m", R["epsilon"])
        P("method", "exp-strang", "integrator: " + ", ".join(sorted(METHODS)), None, _method,
          type="String")
        P("h", 0.01, "largest internal step; a communication step H takes ceil(H/h) substeps",
          "s", R["h"])
        P("input_mode", HOLD, "force inputs over a step: 'hold' (constant) or 'extrapolate' "
          "(linear, from the last two communication points)", None, check_input_mode,
          type="String")
        for name, unit, what in (("q1", "m", "horizontal displacement"),
                                 ("q2", "m", "vertical displacement"),
                                 ("p1", "kg.m/s", "horizontal momentum m q1'"),
                                 ("p2", "kg.m/s", "vertical momentum m q2'")):
            self.state_output(name, what + " (state; start value settable)", unit)
        self.input("F1", "external horizontal force on the disc", "N")
        self.input("F2", "external vertical force on the disc", "N")
        self.drive_inputs()
        self.output("energy", "kinetic plus potential energy", "J")
        self.output("v1", "horizontal velocity q1'", "m/s")
        self.output("v2", "vertical velocity q2'", "m/s")
        self.calculated_parameter("omega_h", "the method's modified natural frequency at h "
                                  "(backward error analysis)", "rad/s")
        self.lazy("energy", lambda: self.core.energy())
        self.lazy("v1", lambda: float(self.core.velocities()[0]))
        self.lazy("v2", lambda: float(self.core.velocities()[1]))
        self.certify("bounded", ("q1", "q2", "p1", "p2", "energy", "v1", "v2"))

    def build(self):
        v = self.v
        model = jeffcott_model(v("m"), v("k"), v("c"), v("Omega"), v("epsilon"), v("method"),
                               v("h"), v("drive"), v("input_mode"))
        model.reset(self.time, [v("q1"), v("q2"), v("p1"), v("p2")])
        self.values["omega_h"] = model.omega_h()
        return model

    def step(self, t: float, H: float) -> None:
        v = self.values
        # the inputs are valid: the FMI layer accepts finite Reals only
        self.core.advance_valid(H, [v["F1"], v["F2"]], v["phi"], v["phi_dot"], v["phi_ddot"])

    def read(self) -> None:
        vals = self.values
        vals["q1"], vals["q2"], vals["p1"], vals["p2"] = self.core.xl
