"""LinearBearing.fmu: a linear bearing (springs and dampers, anisotropic and cross-coupled)
between a rotor's journal and ground, a component for a rotor's port.

    Fx = -(Kxx x + Kxy y + Cxx vx + Cxy vy),   Fy = -(Kyx x + Kyy y + Cyx vx + Cyy vy)

Two sets of names, on purpose:

* parameters, capital letters: the bearing's coefficient matrices K = [[Kxx, Kxy], [Kyx, Kyy]]
  [N/m] and C = [[Cxx, Cxy], [Cyx, Cyy]] [N.s/m], ROSS's BearingElement convention. Any finite
  value: fluid-film bearing and seal coefficients can be negative and cross-coupled with
  Kxy != Kyx (see georotor.components.bearings);
* outputs, lower case: the Jacobians of the force in the port convention every component at a
  rotor's port follows, kxx = -dFx/dx, kxy = -dFx/dy, kyx = -dFy/dx, kyy = -dFy/dy and
  cxx = -dFx/dvx, cxy = -dFx/dvy, cyx = -dFy/dvx, cyy = -dFy/dvy, which a master wires to the
  port's linearization inputs port<k>_kxx ... port<k>_cyy. For this linear element they equal
  the parameters (kxy = Kxy, ...) at every input: constant after initialization (a nonlinear
  component gives the same outputs, evaluated at its current inputs).

Inputs x, y, vx, vy: the journal displacement and velocity (a rotor's port<k>_x, _y, _vx, _vy;
JeffcottRotor's q1, q2, v1, v2). Outputs Fx, Fy: the force on the shaft (to port<k>_Fx, _Fy;
JeffcottRotor's F1, F2). Connected to a Jeffcott rotor (stiffness k, damping c) with
Kxx = Kyy = kb, Cxx = Cyy = cb and no cross terms, the feedback loop behaves like a rotor with
stiffness k + kb and damping c + cb, up to the coupling error of the master.

An algebraic element (no state, direct feedthrough): Fx, Fy follow the inputs at once, also
after fmi2SetReal in initialization mode and between steps (FMI 2.0 co-simulation allows
getting such outputs after setting the inputs), and a step does not change them.

This class only maps FMI variables to a :class:`georotor.components.bearings.LinearBearingModel`.
"""

from __future__ import annotations

from ...components.bearings import BEARING, LinearBearingModel
from ..slave import Slave

# The port convention's Jacobian outputs: k<i><j> = -dF_i/d<j>, c<i><j> = -dF_i/dv<j>.
JACOBIANS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")


class LinearBearing(Slave):
    description_text = ("Linear bearing, anisotropic and cross-coupled: force -(K x + C v) on "
                        "the shaft and its Jacobians K, C (a rotor port's component)")
    default_start, default_stop, default_step = 0.0, 10.0, 0.1

    def declare(self) -> None:
        P = self.parameter
        # defaults: isotropic, as stiff as the paper's shaft (k = 1 N/m); 0.1 N.s/m is 3.5 % of
        # the critical damping 2 sqrt(m (k + Kxx)) = 2.83 N.s/m of the paper's disc (m = 1 kg)
        # on both; no cross-coupling
        for name, start in (("Kxx", 1.0), ("Kxy", 0.0), ("Kyx", 0.0), ("Kyy", 1.0)):
            P(name, start, f"bearing stiffness: {name[1]} force per unit {name[2]} "
              "displacement", "N/m", BEARING[name])
        for name, start in (("Cxx", 0.1), ("Cxy", 0.0), ("Cyx", 0.0), ("Cyy", 0.1)):
            P(name, start, f"bearing viscous damping: {name[1]} force per unit {name[2]} "
              "velocity", "N.s/m", BEARING[name])
        self.input("x", "horizontal journal displacement", "m")
        self.input("y", "vertical journal displacement", "m")
        self.input("vx", "horizontal journal velocity", "m/s")
        self.input("vy", "vertical journal velocity", "m/s")
        self.output("Fx", "horizontal bearing force on the shaft -(Kxx x + Kxy y + Cxx vx + "
                    "Cxy vy)", "N")
        self.output("Fy", "vertical bearing force on the shaft -(Kyx x + Kyy y + Cyx vx + "
                    "Cyy vy)", "N")
        for name in JACOBIANS:
            i, j = name[1], name[2]
            if name[0] == "k":
                self.output(name, f"port Jacobian -dF{i}/d{j} = K{i}{j} (constant after "
                            "initialization)", "N/m")
            else:
                self.output(name, f"port Jacobian -dF{i}/dv{j} = C{i}{j} (constant after "
                            "initialization)", "N.s/m")
        # linear in the inputs, coefficients fixed after initialization; each force depends
        # on all four inputs (through the cross terms, whatever their values)
        inputs = ("x", "y", "vx", "vy")
        self.lazy("Fx", lambda: self._force()[0], inputs, "fixed")
        self.lazy("Fy", lambda: self._force()[1], inputs, "fixed")

    def _force(self) -> tuple[float, float]:
        v = self.values
        return self.core.force(v["x"], v["y"], v["vx"], v["vy"])

    def build(self) -> LinearBearingModel:
        v = self.v
        return LinearBearingModel(((v("Kxx"), v("Kxy")), (v("Kyx"), v("Kyy"))),
                                  ((v("Cxx"), v("Cxy")), (v("Cyx"), v("Cyy"))))

    def step(self, t: float, H: float) -> None:
        pass  # no state: the force is a function of the inputs

    def read(self) -> None:
        # Fx, Fy are computed from the inputs when asked (lazy); the Jacobians are the core's
        # coefficients (the same values after every step)
        v = self.values
        K, C = self.core.jacobians()
        (v["kxx"], v["kxy"]), (v["kyx"], v["kyy"]) = K
        (v["cxx"], v["cxy"]), (v["cyx"], v["cyy"]) = C
