"""JeffcottRotor.fmu: the paper's unbalanced Jeffcott rotor with a geometric stepper inside.

    m q'' + c q' + k q = F + f_unbalance(t),   q = (q1, q2),  p = m q'

f_unbalance = epsilon Omega^2 (-cos(Omega t), sin(Omega t)) (internal, drive = false) or the
unbalance of a shaft at the input angle phi (drive = true):
F1 = -epsilon (phi'^2 cos phi + phi'' sin phi), F2 = epsilon (phi'^2 sin phi - phi'' cos phi),
with phi extrapolated as phi + phi_dot (t - t_k) and phi_ddot held over the step (the force
stays harmonic at phi_dot over each step: the paper's finite sub-algebra). Each communication
step H is divided into ceil(H / h) equal substeps of ``method`` (any georotor method name).

This class only maps FMI variables to a :class:`georotor.model.RotorModel`; the numerics and
the checks live in the core.
"""

from __future__ import annotations

from georotor.errors import GeorotorError, check_finite, check_nonnegative, check_positive
from georotor.fmi import Slave
from georotor.methods import METHODS, get_method
from georotor.model import EXTRAPOLATE, HOLD, jeffcott_model


def _method(name: str) -> str:
    return get_method(name).name


def _input_mode(mode: str) -> str:
    if mode not in (HOLD, EXTRAPOLATE):
        raise GeorotorError("input_mode", f"must be {HOLD!r} or {EXTRAPOLATE!r}, got {mode!r}")
    return mode


class JeffcottRotor(Slave):
    description_text = ("Unbalanced Jeffcott rotor (Modin 2009) integrated by a geometric "
                        "(structure-preserving) method")
    default_start, default_stop, default_step = 0.0, 2000.0, 0.1

    def declare(self) -> None:
        P = self.parameter
        P("m", 1.0, "disc mass", "kg", lambda v: check_positive("m", v), min=0.0)
        P("k", 1.0, "shaft/bearing stiffness", "N/m", lambda v: check_positive("k", v), min=0.0)
        P("c", 0.0, "viscous damping", "N.s/m", lambda v: check_nonnegative("c", v), min=0.0)
        P("Omega", 1.02, "shaft speed of the internal unbalance", "rad/s",
          lambda v: check_finite("Omega", v))
        P("epsilon", 0.1, "internal unbalance m e (0 switches it off)", "kg.m",
          lambda v: check_nonnegative("epsilon", v), min=0.0)
        P("method", "exp-strang", "integrator: " + ", ".join(sorted(METHODS)), None, _method,
          type="String")
        P("h", 0.01, "largest internal step; a communication step H takes ceil(H/h) substeps",
          "s", lambda v: check_positive("h", v), min=0.0)
        P("drive", False, "unbalance from the shaft angle inputs phi, phi_dot instead of Omega t",
          None, None, type="Boolean")
        P("input_mode", HOLD, "force inputs over a step: 'hold' (constant) or 'extrapolate' "
          "(linear, from the last two communication points)", None, _input_mode, type="String")
        for name, unit, what in (("q1", "m", "horizontal displacement"),
                                 ("q2", "m", "vertical displacement"),
                                 ("p1", "kg.m/s", "horizontal momentum m q1'"),
                                 ("p2", "kg.m/s", "vertical momentum m q2'")):
            self.state_output(name, what + " (state; start value settable)", unit)
        self.input("F1", "external horizontal force on the disc", "N")
        self.input("F2", "external vertical force on the disc", "N")
        self.input("phi", "shaft angle (used when drive = true)", "rad")
        self.input("phi_dot", "shaft speed (used when drive = true)", "rad/s")
        self.input("phi_ddot", "shaft angular acceleration (used when drive = true; held over a "
                   "step: the tangential part of the unbalance force in a run-up)", "rad/s2")
        self.output("energy", "kinetic plus potential energy", "J")
        self.output("v1", "horizontal velocity q1'", "m/s")
        self.output("v2", "vertical velocity q2'", "m/s")
        self.calculated_parameter("omega_h", "the method's modified natural frequency at h "
                                  "(backward error analysis)", "rad/s")
        self.lazy("energy", lambda: self.core.energy())
        self.lazy("v1", lambda: float(self.core.velocities()[0]))
        self.lazy("v2", lambda: float(self.core.velocities()[1]))

    def build(self):
        v = self.v
        model = jeffcott_model(v("m"), v("k"), v("c"), v("Omega"), v("epsilon"), v("method"),
                               v("h"), v("drive"), v("input_mode"))
        model.reset(self.time, [v("q1"), v("q2"), v("p1"), v("p2")])
        self.values["omega_h"] = model.omega_h()
        return model

    def step(self, t: float, H: float) -> None:
        v = self.values
        self.core.advance(H, (v["F1"], v["F2"]), v["phi"], v["phi_dot"], v["phi_ddot"])

    def read(self) -> None:
        vals = self.values
        vals["q1"], vals["q2"], vals["p1"], vals["p2"] = self.core.xl
