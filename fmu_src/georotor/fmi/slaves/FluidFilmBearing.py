"""FluidFilmBearing.fmu: a plain journal bearing, short-bearing (Ocvirk) theory with
half-Sommerfeld (pi-film) cavitation and the squeeze terms, a component for a rotor's port.

Parameters: journal radius R [m], length L [m], radial clearance c [m], oil viscosity mu
[Pa.s], each positive and finite. Inputs x, y, vx, vy: the journal's displacement and velocity
from the bearing's centre (a rotor's port<k>_x, _y, _vx, _vy); phi_dot: the journal's spin
[rad/s] (counter-clockwise, from x to y; a rotor's shaft_speed or the rig's speed). Outputs:
Fx, Fy, the film's force on the shaft, and its exact Jacobians in the port convention,
kxx = -dFx/dx ... kyy = -dFy/dy, cxx = -dFx/dvx ... cyy = -dFy/dvy, which a master wires to the
port's linearization inputs port<k>_kxx ... port<k>_cyy. All of them are functions of the five
inputs at the same instant (direct feedthrough; see georotor.components.fluidfilm for the
model, its closed forms and where its Jacobians are not derivatives).

An eccentricity ratio hypot(x, y) / c >= 1 (the journal touching the bearing) is refused:
fmi2Error naming the eccentricity (no contact law), the instance unchanged.

This class only maps FMI variables to a
:class:`georotor.components.fluidfilm.FluidFilmBearingModel`.
"""

from __future__ import annotations

from ...components.fluidfilm import FLUID_FILM, FluidFilmBearingModel
from ..slave import Slave

# The port convention's Jacobian outputs: k<i><j> = -dF_i/d<j>, c<i><j> = -dF_i/dv<j>.
JACOBIANS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")
INPUTS = ("x", "y", "vx", "vy", "phi_dot")


class FluidFilmBearing(Slave):
    description_text = ("Plain journal bearing, short-bearing theory with pi-film cavitation and "
                        "squeeze: the film's force on the shaft and its exact Jacobians (a rotor "
                        "port's component)")
    default_start, default_stop, default_step = 0.0, 1.0, 0.01

    def declare(self) -> None:
        P = self.parameter
        # defaults: a 50 mm journal, L/D = 0.4 (short-bearing theory's range, L/D <~ 0.5:
        # Childs 1993, ch. 3), c = 50 um (a diametral clearance of 2/1000 of the diameter,
        # the usual 1 .. 2/1000 of plain journal bearings), mu = 0.02 Pa.s (ISO VG 32 near
        # 50 C: about 21 mm2/s at 860 kg/m3)
        P("R", 0.025, "journal radius", "m", FLUID_FILM["R"])
        P("L", 0.02, "bearing length", "m", FLUID_FILM["L"])
        P("c", 5e-5, "radial clearance", "m", FLUID_FILM["c"])
        P("mu", 0.02, "oil dynamic viscosity", "Pa.s", FLUID_FILM["mu"])
        self.input("x", "horizontal journal displacement from the bearing centre", "m")
        self.input("y", "vertical journal displacement from the bearing centre", "m")
        self.input("vx", "horizontal journal velocity", "m/s")
        self.input("vy", "vertical journal velocity", "m/s")
        self.input("phi_dot", "journal spin speed (counter-clockwise, x towards y)", "rad/s")
        self.output("Fx", "horizontal film force on the shaft", "N")
        self.output("Fy", "vertical film force on the shaft", "N")
        for name in JACOBIANS:
            i, j = name[1], name[2]
            if name[0] == "k":
                self.output(name, f"port Jacobian -dF{i}/d{j}", "N/m")
            else:
                self.output(name, f"port Jacobian -dF{i}/dv{j}", "N.s/m")
        # each output a nonlinear function of the five inputs at the same instant
        self.lazy("Fx", lambda: self._out()[0][0], INPUTS)
        self.lazy("Fy", lambda: self._out()[0][1], INPUTS)
        for name in JACOBIANS:
            which = 1 if name[0] == "k" else 2
            r, s = "xy".index(name[1]), "xy".index(name[2])
            self.lazy(name, lambda w=which, r=r, s=s: self._out()[w][r][s], INPUTS)

    def _out(self) -> tuple:
        v = self.values
        return self.core.evaluate(v["x"], v["y"], v["vx"], v["vy"], v["phi_dot"])

    def build(self) -> FluidFilmBearingModel:
        v = self.v
        return FluidFilmBearingModel(v("R"), v("L"), v("c"), v("mu"))

    def step(self, t: float, H: float) -> None:
        pass  # no state: the force is a function of the inputs

    def read(self) -> None:
        pass  # every output is lazy, computed from the inputs when asked
