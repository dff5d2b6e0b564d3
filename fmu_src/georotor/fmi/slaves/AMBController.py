"""AMBController.fmu: the digital PID controller of an active magnetic bearing, sampled at its
communication points.

Per axis v, w (x, y turned by ``sensors_axis_rotation``), with e_k = -k_sense s(t_k) and T the
sampling period (the communication step that ended at t_k), Tustin's rule applied to ROSS's
C(s) = kp + ki_pid / s + kd s / (1 + s / n_f):

    I_k = I_(k-1) + ki_pid (T / 2) (e_k + e_(k-1)),
    D_k = a D_(k-1) + b (e_k - e_(k-1)),  a = (2 - n_f T) / (2 + n_f T), b = 2 kd n_f / (2 + n_f T),
    i_k = clip(k_amp (kp e_k + I_k + D_k), -i_max, i_max)   (the integral held while clipped)

Parameters as ROSS 2.3.0's MagneticBearingElement (kp_pid, ki_pid, kd_pid, k_amp, k_sense,
n_f, sensors_axis_rotation) and the amplifier's current limit i_max. Inputs: the sensed x, y
(a rotor port's x, y). Outputs: the control currents ix, iy of the magnet pairs on the axes v,
w (to MagneticBearing.fmu's ix, iy), held over a step; they follow the inputs at the current
point at once (direct feedthrough), fmi2DoStep commits that sample, and until an input is set
again the outputs are that held sample.

This class only maps FMI variables to a :class:`georotor.components.amb.AMBControllerModel`
(the derivation is there).
"""

from __future__ import annotations

from ...components.amb import CONTROLLER, AMBControllerModel
from ..slave import Slave


class AMBController(Slave):
    description_text = ("Digital PID controller of an active magnetic bearing (Tustin, sampled "
                        "at the communication points, current limit): sensed x, y in, the "
                        "control currents ix, iy out")
    default_start, default_stop, default_step = 0.0, 1.0, 1e-4

    def declare(self) -> None:
        P = self.parameter
        # defaults: ROSS's rotor_amb_example (Kp = 1000, Ki = 0, Kd = 5, k_amp = k_sense = 1)
        # with the element's defaults n_f = 10000 rad/s and sensors axis rotation 0.78539816
        # rad; i_max = 1 A, the example's bias current (the coils' currents i0 -+ i stay >= 0)
        P("kp_pid", 1000.0, "proportional gain", None, CONTROLLER["kp_pid"])
        P("ki_pid", 0.0, "integral gain", "1/s", CONTROLLER["ki_pid"])
        P("kd_pid", 5.0, "derivative gain", "s", CONTROLLER["kd_pid"])
        P("k_amp", 1.0, "power amplifier gain", "A/V", CONTROLLER["k_amp"])
        P("k_sense", 1.0, "displacement sensor gain", "V/m", CONTROLLER["k_sense"])
        P("n_f", 10000.0, "corner frequency of the derivative's low-pass filter", "rad/s",
          CONTROLLER["n_f"])
        P("sensors_axis_rotation", 0.78539816, "angle of the sensor (and actuator) axes v, w "
          "to x, y", "rad", CONTROLLER["sensors_axis_rotation"])
        P("i_max", 1.0, "current limit of the amplifier, |ix|, |iy| <= i_max", "A",
          CONTROLLER["i_max"])
        self.input("x", "sensed horizontal displacement", "m")
        self.input("y", "sensed vertical displacement", "m")
        self.output("ix", "control current of the magnet pair on the axis v", "A")
        self.output("iy", "control current of the magnet pair on the axis w", "A")
        self.lazy("ix", lambda: self._currents()[0], ("x", "y"))
        self.lazy("iy", lambda: self._currents()[1], ("x", "y"))

    def _currents(self) -> tuple[float, float]:
        v = self.values
        return self.core.currents(v["x"], v["y"])

    def _fmi_set(self, kind: str, vrs: list[int], values: list) -> int:
        # a set of an input is a new sample at this point (the outputs are held from the
        # step until then: georotor.components.amb); FMI bookkeeping, not numerics
        core = self.core
        fresh = core.fresh if core is not None else True
        if core is not None and any(0 <= vr < len(self.fmi_vars)
                                    and self.fmi_vars[vr].causality == "input" for vr in vrs):
            core.sample()
        status = super()._fmi_set(kind, vrs, values)
        if status != 0 and core is not None:
            core.fresh = fresh
        return status

    def build(self) -> AMBControllerModel:
        v = self.v
        return AMBControllerModel(v("kp_pid"), v("ki_pid"), v("kd_pid"), v("k_amp"),
                                  v("k_sense"), v("n_f"), v("sensors_axis_rotation"),
                                  v("i_max"))

    def step(self, t: float, H: float) -> None:
        v = self.values
        self.core.advance(H, v["x"], v["y"])

    def read(self) -> None:
        pass  # ix, iy are computed from the inputs and the state when asked (lazy)
