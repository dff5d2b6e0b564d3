"""What the shaft-source FMUs (UnbalanceForcing, SpeedProfile) share: their outputs, read from
a :class:`georotor.rotor.sources.UnbalanceSource` at the FMU's time."""

from __future__ import annotations

from dataclasses import fields

from ..rotor.sources import UnbalanceSource, UnbalanceState
from .slave import Slave

OUTPUTS = tuple(f.name for f in fields(UnbalanceState))


class ShaftSource(Slave):
    """A shaft following an angle law with an unbalance: phi, phi_dot, phi_ddot, the unbalance
    force F1, F2 and its tangential part Ft1, Ft2 (the subclass makes the angle law)."""

    def declare_outputs(self, phi: str, phi_dot: str, phi_ddot: str) -> None:
        """The outputs; ``phi``, ``phi_dot``, ``phi_ddot``: how this source defines them."""
        self.output("phi", phi, "rad")
        self.output("phi_dot", phi_dot, "rad/s")
        self.output("phi_ddot", phi_ddot, "rad/s2")
        self.output("F1", "horizontal unbalance force -eps (phi'^2 cos phi + phi'' sin phi)", "N")
        self.output("F2", "vertical unbalance force eps (phi'^2 sin phi - phi'' cos phi)", "N")
        self.output("Ft1", "tangential part of F1: -eps phi'' sin phi", "N")
        self.output("Ft2", "tangential part of F2: -eps phi'' cos phi", "N")

    core: UnbalanceSource

    def step(self, t: float, H: float) -> None:
        self.core.advance(H)

    def read(self) -> None:
        s = self.core.at(self.core.t)
        for name in OUTPUTS:
            self.values[name] = getattr(s, name)
