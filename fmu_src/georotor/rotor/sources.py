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
from array import array
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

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


# A table is read CHUNK characters at a time (cut at a row's end), each chunk in a few calls
# of C code (str.split, map(float), one regular expression, numpy): no Python call per row, so
# the work is linear in the table's length with a small constant (a table at its longest,
# SpeedProfile.TABLE_MAX_LENGTH, is read in each fmi2SetString, fmi2DeSerializeFMUstate and
# fmi2SetFMUstate). A chunk's tokens are Python strings of about 60 bytes each: 1 Mi
# characters keep them to tens of MB, whatever the table's length.
CHUNK = 1 << 20
# A line (rows split by ';' or newlines) that is neither blank nor two values separated by
# commas or blanks ([^\S\n]: a blank other than the newline; a line of commas is not blank).
_BAD_LINE = re.compile(r"^(?![^\S\n]*$|(?:[^\S\n]|,)*[^\s,]+(?:[^\S\n]|,)+[^\s,]+"
                       r"(?:[^\S\n]|,)*$).*$", re.M)
_NONBLANK = re.compile(r"^[^\S\n]*\S", re.M)


def parse_table(text: str, name: str = "table") -> tuple[np.ndarray, np.ndarray]:
    """'t0 w0; t1 w1; ...' (rows split by ';' or newlines, values by ',' or blanks) into
    strictly increasing, finite times and finite speeds, each segment's acceleration and
    angle increment finite; GeorotorError naming the first bad row."""
    lines = text.replace(";", "\n")
    values = array("d")
    start = 0
    while start < len(lines):
        end = lines.find("\n", start + CHUNK)
        end = len(lines) if end < 0 else end + 1
        chunk = lines[start:end]
        bad = _BAD_LINE.search(chunk)
        if bad:
            row = len(values) // 2 + len(_NONBLANK.findall(chunk, 0, bad.start())) + 1
            raise GeorotorError(name, f"row {row} {shown(bad.group().strip())}: need 'time "
                                "speed', e.g. '0 0; 100 1.02'")
        tokens = chunk.replace(",", " ").split()
        read = len(values)
        try:
            values.extend(map(float, tokens))
        except ValueError:
            j = next(j for j, tok in enumerate(tokens) if not _is_float(tok))
            row = tokens[j - j % 2:j - j % 2 + 2]
            raise GeorotorError(name, f"row {read // 2 + j // 2 + 1} {shown(' '.join(row))}: "
                                "not two numbers") from None
        start = end
    if not values:
        raise GeorotorError(name, "needs at least one row 'time speed'")
    tw = np.frombuffer(values, dtype=float).reshape(-1, 2)
    ts, ws = tw[:, 0], tw[:, 1]
    finite = np.isfinite(tw).all(axis=1)
    if not finite.all():
        i = int(np.argmin(finite))
        raise GeorotorError(name, f"row {i + 1}: values must be finite, got {ts[i]}, {ws[i]}")
    dt = np.diff(ts)
    later = dt > 0
    if not later.all():
        i = int(np.argmin(later))
        raise GeorotorError(name, f"row {i + 2}: times must increase strictly, got {ts[i + 1]} "
                            f"after {ts[i]}")
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is the refusal below
        slope, dphi = np.diff(ws) / dt, 0.5 * (ws[:-1] + ws[1:]) * dt
        ok = np.isfinite(dt) & np.isfinite(slope) & np.isfinite(dphi)
    if not ok.all():  # the segment's slope and angle increment must be finite
        i = int(np.argmin(ok))
        raise GeorotorError(name, f"rows {i + 1} and {i + 2}: the acceleration (w1 - w0) / "
                            f"(t1 - t0) = {slope[i]:.3g} rad/s2 and the angle increment "
                            f"{dphi[i]:.3g} rad must be finite (times {ts[i]:g}, {ts[i + 1]:g};"
                            f" speeds {ws[i]:g}, {ws[i + 1]:g})")
    return ts.copy(), ws.copy()


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


class SpeedTable:
    """phi' linear between the table's points and constant outside; phi = phi0 at t = 0.

    phi'' is the slope of the segment [t_i, t_i+1) containing t (right-continuous: at a table
    point the slope of the segment that starts there), 0 outside the table.

    phi at the table points is accumulated with the trapezoidal rule, which is exact for a
    linear speed; inside a segment phi = phi_i + w_i tau + a_i tau^2 / 2 (tau = t - t_i).
    """

    def __init__(self, times: Sequence[float], speeds: Sequence[float],
                 phi0: float = 0.0) -> None:
        ts, ws = np.asarray(times, dtype=float), np.asarray(speeds, dtype=float)
        if ts.shape != ws.shape or ts.ndim != 1 or not ts.size:
            raise GeorotorError("table", "needs as many speeds as times, at least one")
        self.phi0 = checked(UNBALANCE, phi0=phi0)["phi0"]
        dt = np.diff(ts)
        with np.errstate(all="ignore"):  # (parse_table refused what is not finite here)
            slopes = np.diff(ws) / dt
            increments = 0.5 * (ws[:-1] + ws[1:]) * dt
        # phi relative to the first point (a running sum, in order: rel[i + 1] = rel[i] +
        # increment i), then shifted so that phi(0) = phi0
        rel = np.concatenate(([0.0], increments)).cumsum()
        if not math.isfinite(rel[-1]):
            raise GeorotorError("table", f"the shaft angle over the table, {rel[-1]:g} rad, "
                                "must be finite")
        # 8 bytes a number (a tuple of floats takes 32), Python floats where indexed
        self.times, self.speeds, self.slopes, self._rel = (
            array("d", x.tobytes()) for x in (ts, ws, slopes, rel))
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
