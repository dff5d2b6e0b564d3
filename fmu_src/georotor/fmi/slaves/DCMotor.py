"""DCMotor.fmu: a permanent-magnet DC motor, a drive to start a rotor in torque mode.

    L di/dt = V - R i - k_t W,    torque = k_t i   (the air-gap torque on the shaft)

Inputs: the terminal voltage V and the shaft speed W (``shaft_speed``, from the rotor), held
over a communication step or (``input_mode = "extrapolate"``) extrapolated linearly from the
last two communication points. A step is the exact solution for those inputs, whatever its
size. Outputs: ``torque`` -> the rotor's torque input, ``inertia`` = J_m -> the rotor's
torque_inertia input, and ``current``, ``back_emf`` = k_t W, ``power`` = V i (these two follow
their input at once: direct feedthrough).

The motor's rotor inertia J_m is not applied by the motor: the torque it takes, J_m W', needs
the shaft's acceleration, which only the rotor knows. The rotor adds J_m to its own polar
moment inside its implicit step (stable for any J_m), so the motor hands it over as an output.

This class only maps FMI variables to a :class:`georotor.components.motor.MotorModel`; the
numerics, the derivations and the checks live there.
"""

from __future__ import annotations

from ...components.motor import MOTOR, MotorModel
from ...rotor.model import HOLD, check_input_mode
from ..slave import Slave


class DCMotor(Slave):
    description_text = ("Permanent-magnet DC motor: the winding current in closed form (exact "
                        "for any step), the air-gap torque on the shaft and the motor's inertia")
    default_start, default_stop, default_step = 0.0, 1.0, 1e-3

    def declare(self) -> None:
        P = self.parameter
        # defaults: a small drive that starts a rotor of polar moment J = 0.05 kg.m2 (motor
        # and shaft together) at V = 100 V: no-load speed V / k_t = 250 rad/s, stall current
        # V / R = 200 A (stall torque 80 N.m, peak power V^2 / (4 R) = 5 kW), mechanical time
        # constant J R / k_t^2 = 0.16 s, so the speed is within 0.2 % of 250 rad/s after 1 s
        # (e^(-1 / 0.156) = 0.0017); electrical time constant L / R = 2 ms, well below it.
        # J_m = 2e-3 kg.m2: the motor's share of the 0.05 kg.m2.
        P("R", 0.5, "winding resistance", "Ohm", MOTOR["R"])
        P("L", 1e-3, "winding inductance", "H", MOTOR["L"])
        P("k_t", 0.4, "torque constant (= back-EMF constant in SI units, V.s/rad)", "N.m/A",
          MOTOR["k_t"])
        P("J_m", 2e-3, "the motor rotor's inertia (not applied here: output inertia, for the "
          "rotor to add to its polar moment)", "kg.m2", MOTOR["J_m"])
        P("i0", 0.0, "winding current at the start time", "A", MOTOR["i0"])
        P("input_mode", HOLD, "inputs over a step: 'hold' (constant) or 'extrapolate' "
          "(linear, from the last two communication points)", None, check_input_mode,
          type="String")
        self.input("V", "terminal voltage", "V")
        self.input("shaft_speed", "shaft speed W (from the rotor)", "rad/s")
        self.output("torque", "air-gap torque k_t i on the shaft (to the rotor's torque)", "N.m")
        self.output("current", "winding current i", "A")
        self.output("inertia", "J_m, the inertia turning with the shaft, -d torque / d W' (to "
                    "the rotor's torque_inertia)", "kg.m2")
        self.output("back_emf", "back-EMF k_t W", "V")
        self.output("power", "electrical input power V i (= R i^2 + d/dt (L i^2 / 2) + torque "
                    "W)", "W")
        # linear in the input, coefficient fixed after initialization / changing every step
        self.lazy("back_emf", lambda: self.core.back_emf(self.values["shaft_speed"]),
                  ("shaft_speed",), "fixed")
        self.lazy("power", lambda: self.core.power(self.values["V"]), ("V",))

    def build(self) -> MotorModel:
        v = self.v
        return MotorModel(v("R"), v("L"), v("k_t"), v("J_m"), v("i0"), v("input_mode"),
                          self.time)

    def step(self, t: float, H: float) -> None:
        v = self.values
        self.core.advance(H, v["V"], v["shaft_speed"])

    def read(self) -> None:
        core, vals = self.core, self.values
        vals["current"] = core.i
        vals["torque"] = core.torque
        vals["inertia"] = core.J_m
