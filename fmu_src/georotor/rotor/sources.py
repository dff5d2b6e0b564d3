"""Sources a system simulator feeds a rotor with: shaft angle laws and unbalance.

The numerics behind the source FMUs (UnbalanceForcing, SpeedProfile); the slaves only map FMI
variables to these objects. Everything here is a closed form, evaluated at the time asked for,
so a source has no integration error and no dependence on the communication step. (The
bearing, a component at a rotor's port, is in georotor.components.bearings.)

Shaft angle laws phi(t) (absolute time t, as the rotor's own internal unbalance Omega t):

* :class:`ConstantAcceleration`: phi = phi0 + Omega t + alpha t^2 / 2 (a run-up for alpha > 0);
* :class:`SpeedTable`: phi' piecewise linear through a table (t_i, w_i), held constant outside
  it; phi is its exact integral (piecewise quadratic), phi'' the slope of the current segment.

The unbalance of a shaft at angle phi (eccentric mass m e = epsilon; the paper's f(t) for
phi = Omega t; the formula is :func:`georotor.core.forcing.unbalance_force`):

    F1 = -eps (phi'^2 cos phi + phi'' sin phi),   F2 = eps (phi'^2 sin phi - phi'' cos phi),

split into the centrifugal part (the phi'^2 terms) and the tangential part
Ft = -eps phi'' (sin phi, cos phi). In drive mode the rotor makes both itself from phi, phi'
and phi'' (its phi_ddot input); Ft is an output too, for a rotor that takes only forces.
"""

from __future__ import annotations

import bisect
import math
import re
from dataclasses import dataclass
from typing import Protocol

from ..core.forcing import unbalance_force
from ..errors import FINITE, NONNEGATIVE, GeorotorError, check_finite, checked, shown

# The sources' parameters and their ranges (their FMUs declare these).
UNBALANCE = {"epsilon": NONNEGATIVE, "Omega": FINITE, "alpha": FINITE, "phi0": FINITE}


class AngleLaw(Protocol):
    def angle(self, t: float) -> tuple[float, float, float]:
        """(phi, phi', phi'') at time t."""
        ...


@dataclass(frozen=True)
class ConstantAcceleration:
    """phi(t) = phi0 + Omega t + alpha t^2 / 2."""

    Omega: float
    alpha: float = 0.0
    phi0: float = 0.0

    def __post_init__(self) -> None:
        checked(UNBALANCE, Omega=self.Omega, alpha=self.alpha, phi0=self.phi0)

    def angle(self, t: float) -> tuple[float, float, float]:
        return (self.phi0 + (self.Omega + 0.5 * self.alpha * t) * t,
                self.Omega + self.alpha * t, self.alpha)


_ROW_SPLIT = re.compile(r"[;\n]")
_VALUE_SPLIT = re.compile(r"[,\s]+")


def parse_table(text: str, name: str = "table") -> tuple[tuple[float, ...], tuple[float, ...]]:
    """'t0 w0; t1 w1; ...' (rows split by ';' or newlines, values by ',' or blanks) into
    strictly increasing, finite times and finite speeds."""
    ts: list[float] = []
    ws: list[float] = []
    for i, row in enumerate(r for r in _ROW_SPLIT.split(text) if r.strip()):
        parts = [p for p in _VALUE_SPLIT.split(row.strip()) if p]
        if len(parts) != 2:
            raise GeorotorError(name, f"row {i + 1} {shown(row.strip())}: need 'time speed', "
                                "e.g. '0 0; 100 1.02'")
        try:
            t, w = float(parts[0]), float(parts[1])
        except ValueError:
            raise GeorotorError(name, f"row {i + 1} {shown(row.strip())}: not two numbers"
                                ) from None
        if not (math.isfinite(t) and math.isfinite(w)):
            raise GeorotorError(name, f"row {i + 1}: values must be finite, got {t}, {w}")
        if ts and not t > ts[-1]:
            raise GeorotorError(name, f"row {i + 1}: times must increase strictly, got {t} "
                                f"after {ts[-1]}")
        ts.append(t)
        ws.append(w)
    if not ts:
        raise GeorotorError(name, "needs at least one row 'time speed'")
    for i in range(len(ts) - 1):  # the segment's slope and angle increment must be finite
        dt = ts[i + 1] - ts[i]
        slope, dphi = (ws[i + 1] - ws[i]) / dt, 0.5 * (ws[i] + ws[i + 1]) * dt
        if not (math.isfinite(dt) and math.isfinite(slope) and math.isfinite(dphi)):
            raise GeorotorError(name, f"rows {i + 1} and {i + 2}: the acceleration (w1 - w0) / "
                                f"(t1 - t0) = {slope:.3g} rad/s2 and the angle increment "
                                f"{dphi:.3g} rad must be finite (times {ts[i]:g}, {ts[i + 1]:g};"
                                f" speeds {ws[i]:g}, {ws[i + 1]:g})")
    return tuple(ts), tuple(ws)


class SpeedTable:
    """phi' linear between the table's points and constant outside; phi = phi0 at t = 0.

    phi'' is the slope of the segment [t_i, t_i+1) containing t (right-continuous: at a table
    point the slope of the segment that starts there), 0 outside the table.

    phi at the table points is accumulated with the trapezoidal rule, which is exact for a
    linear speed; inside a segment phi = phi_i + w_i tau + a_i tau^2 / 2 (tau = t - t_i).
    """

    def __init__(self, times: tuple[float, ...], speeds: tuple[float, ...],
                 phi0: float = 0.0) -> None:
        if len(times) != len(speeds) or not times:
            raise GeorotorError("table", "needs as many speeds as times, at least one")
        self.times, self.speeds = tuple(times), tuple(speeds)
        self.phi0 = checked(UNBALANCE, phi0=phi0)["phi0"]
        n = len(times)
        self.slopes = tuple((speeds[i + 1] - speeds[i]) / (times[i + 1] - times[i])
                            for i in range(n - 1))
        # phi relative to the first point, then shifted so that phi(0) = phi0
        rel = [0.0]
        for i in range(n - 1):
            rel.append(rel[-1] + 0.5 * (speeds[i] + speeds[i + 1]) * (times[i + 1] - times[i]))
        if not math.isfinite(rel[-1]):
            raise GeorotorError("table", f"the shaft angle over the table, {rel[-1]:g} rad, "
                                "must be finite")
        self._rel = tuple(rel)
        self._offset = 0.0
        self._offset = self.phi0 - self.angle(0.0)[0]

    @classmethod
    def parse(cls, text: str, phi0: float = 0.0) -> SpeedTable:
        return cls(*parse_table(text), phi0=phi0)

    def angle(self, t: float) -> tuple[float, float, float]:
        ts = self.times
        if t < ts[0]:  # before the table: the first speed, held
            w = self.speeds[0]
            return self._offset + self._rel[0] + w * (t - ts[0]), w, 0.0
        i = bisect.bisect_right(ts, t) - 1
        if i >= len(ts) - 1:  # after the table: the last speed, held
            w = self.speeds[-1]
            return self._offset + self._rel[-1] + w * (t - ts[-1]), w, 0.0
        tau, w, a = t - ts[i], self.speeds[i], self.slopes[i]
        return self._offset + self._rel[i] + (w + 0.5 * a * tau) * tau, w + a * tau, a


@dataclass(frozen=True)
class UnbalanceState:
    """All outputs of an unbalance source at one time."""

    phi: float
    phi_dot: float
    phi_ddot: float
    F1: float
    F2: float
    Ft1: float
    Ft2: float


class UnbalanceSource:
    """A shaft following an angle law, carrying the unbalance epsilon = m e.

    The object behind the unbalance source FMUs: it holds the time t of its last
    communication point and evaluates the closed forms there (no state but t).
    """

    def __init__(self, law: AngleLaw, epsilon: float, t0: float = 0.0) -> None:
        self.law = law
        self.epsilon = checked(UNBALANCE, epsilon=epsilon)["epsilon"]
        self.t = self._t_undo = check_finite("time", t0)

    def at(self, t: float) -> UnbalanceState:
        """The outputs at t; nan forces where the angle is not finite (an overflow of the angle
        law: the FMI layer refuses such outputs by name)."""
        phi, w, a = self.law.angle(t)
        if not math.isfinite(phi):  # cos and sin of inf are undefined (math raises)
            return UnbalanceState(phi, w, a, math.nan, math.nan, math.nan, math.nan)
        F1, F2 = unbalance_force(self.epsilon, phi, w, a)
        Ft1, Ft2 = unbalance_force(self.epsilon, phi, 0.0, a)  # the tangential part
        return UnbalanceState(phi, w, a, F1, F2, Ft1, Ft2)

    def advance(self, H: float) -> None:
        self._t_undo = self.t
        self.t += H

    def undo(self) -> None:
        """Take back the last advance."""
        self.t = self._t_undo

    def get_state(self) -> dict:
        return {"t": self.t}

    def set_state(self, state: dict) -> None:
        try:
            t = float(state["t"])
        except (KeyError, TypeError, ValueError) as e:
            raise GeorotorError("state", f"malformed state: {e}") from None
        self.t = self._t_undo = check_finite("time", t)
