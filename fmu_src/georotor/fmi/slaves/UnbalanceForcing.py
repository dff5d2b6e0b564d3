"""UnbalanceForcing.fmu: a shaft at constant angular acceleration carrying an unbalance.

    phi(t) = phi0 + Omega t + alpha t^2 / 2,   phi' = Omega + alpha t,   phi'' = alpha,
    F1 = -epsilon (phi'^2 cos phi + phi'' sin phi),
    F2 =  epsilon (phi'^2 sin phi - phi'' cos phi),
    Ft1 = -epsilon phi'' sin phi,  Ft2 = -epsilon phi'' cos phi   (the tangential part of F).

Closed forms at the FMU's time (absolute time t, so Omega is the speed at t = 0): valid right
after initialization at the start time and after every step, exact for any step size. For
alpha = 0 and phi0 = 0, F is the paper's f(t) = epsilon Omega^2 (-cos(Omega t), sin(Omega t)).

Two ways to feed JeffcottRotor.fmu:
* force coupling: F1, F2 -> rotor F1, F2 (rotor epsilon = 0);
* drive coupling: phi, phi_dot -> rotor phi, phi_dot (rotor drive = true, rotor epsilon = this
  epsilon); the rotor reproduces the centrifugal part over each step itself, in the paper's
  finite sub-algebra. For a run-up (alpha != 0) also connect phi_ddot -> rotor phi_ddot: the
  rotor then adds the tangential force eps phi'' (-sin, cos) over each step (or, for a rotor
  without that input, Ft1, Ft2 -> its F1, F2).

This class only maps FMI variables to a :class:`georotor.rotor.sources.UnbalanceSource`.
"""

from __future__ import annotations

from ...rotor.sources import UNBALANCE, ConstantAcceleration, UnbalanceSource
from ..shaft import ShaftSource


class UnbalanceForcing(ShaftSource):
    description_text = ("Unbalance of a shaft at constant angular acceleration (run-up): shaft "
                        "angle, speed and unbalance force in closed form")
    default_start, default_stop, default_step = 0.0, 100.0, 0.1

    def declare(self) -> None:
        P = self.parameter
        # defaults: the paper's Table 1 (epsilon, Omega), no run-up
        P("epsilon", 0.1, "unbalance m e (eccentric mass times eccentricity)", "kg.m",
          UNBALANCE["epsilon"])
        P("Omega", 1.02, "shaft speed at t = 0", "rad/s", UNBALANCE["Omega"])
        P("alpha", 0.0, "constant angular acceleration (run-up if > 0)", "rad/s2",
          UNBALANCE["alpha"])
        P("phi0", 0.0, "shaft angle at t = 0", "rad", UNBALANCE["phi0"])
        self.declare_outputs("shaft angle phi0 + Omega t + alpha t^2/2",
                             "shaft speed Omega + alpha t", "shaft angular acceleration alpha")

    def build(self) -> UnbalanceSource:
        v = self.v
        law = ConstantAcceleration(v("Omega"), v("alpha"), v("phi0"))
        return UnbalanceSource(law, v("epsilon"), self.time)
