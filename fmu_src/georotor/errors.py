"""The one exception type of georotor, and the allowed ranges of values, declared once.

A :class:`Range` is what a value may be; the same object checks it in the core (raising
:class:`GeorotorError` with the variable's name and the range) and gives an FMU variable its
``min``/``max`` in modelDescription.xml, so the FMU declares exactly what it accepts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass


class GeorotorError(ValueError):
    """Bad input. ``variable`` names what was wrong; the message gives the allowed range."""

    def __init__(self, variable: str, message: str) -> None:
        super().__init__(f"{variable}: {message}")
        self.variable = variable


class NonFiniteError(GeorotorError):
    """A result (a state, an output) that would not be a finite number: the input was finite
    but too large for the model (an overflow) or the method is unstable at its step. The FMI
    layer refuses the call and adds the parameters and inputs most likely to be the cause."""


# Longest rendering of a user's value in a message (a 1 MB string is not echoed back).
SHOWN = 80


def shown(value: object) -> str:
    """repr(value), cut to SHOWN characters for a message."""
    text = repr(value)
    return text if len(text) <= SHOWN else f"{text[:SHOWN - 20]}...({len(text)} characters)"


@dataclass(frozen=True)
class Range:
    """Finite numbers from ``low`` to ``high``; an open end excludes the bound itself."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    integer: bool = False

    def text(self) -> str:
        """The range as a message says it: '> 0', '>= 1', 'in [0, 1)'."""
        lo, hi = math.isfinite(self.low), math.isfinite(self.high)
        fmt = (lambda v: str(int(v))) if self.integer else (lambda v: f"{v:g}")
        if lo and hi:
            return (f"in {'(' if self.low_open else '['}{fmt(self.low)}, {fmt(self.high)}"
                    f"{')' if self.high_open else ']'}")
        if lo:
            return f"{'>' if self.low_open else '>='} {fmt(self.low)}"
        if hi:
            return f"{'<' if self.high_open else '<='} {fmt(self.high)}"
        return "finite"

    def contains(self, v: float) -> bool:
        if not isinstance(v, int) and not math.isfinite(v):  # (an int is exact, maybe huge)
            return False
        if v < self.low or (self.low_open and v == self.low):
            return False
        return not (v > self.high or (self.high_open and v == self.high))

    def check(self, name: str, value: float) -> float:
        """``value`` as a float (an int for an integer range), or GeorotorError naming
        ``name`` and the range."""
        if self.integer:
            if isinstance(value, float) and not value.is_integer():
                raise GeorotorError(name, f"must be a whole number {self.text()}, got {value}")
            v: float = int(value)
        else:
            try:
                v = float(value)
            except OverflowError:  # an int beyond the double range
                v = math.inf if value > 0 else -math.inf
            if not math.isfinite(v):
                raise GeorotorError(name, f"must be a finite number, got {v}")
        if not self.contains(v):
            raise GeorotorError(name, f"must be {self.text()}, got {v}")
        return v

    def bounds(self) -> dict[str, float]:
        """FMI min/max (inclusive) of the accepted values: an open end is the next
        representable number past the bound."""
        out: dict[str, float] = {}
        if math.isfinite(self.low):
            out["min"] = (self.low + 1 if self.integer else math.nextafter(self.low, math.inf)
                          ) if self.low_open else self.low
        if math.isfinite(self.high):
            out["max"] = (self.high - 1 if self.integer else math.nextafter(self.high, -math.inf)
                          ) if self.high_open else self.high
        return {k: (int(v) if self.integer else float(v)) for k, v in out.items()}


FINITE = Range()
POSITIVE = Range(0.0, low_open=True)
NONNEGATIVE = Range(0.0)


def check_finite(name: str, value: float) -> float:
    return FINITE.check(name, value)


def check_positive(name: str, value: float) -> float:
    return POSITIVE.check(name, value)


def check_nonnegative(name: str, value: float) -> float:
    return NONNEGATIVE.check(name, value)


def checked(ranges: Mapping[str, Range], **values: float) -> dict[str, float]:
    """Each value checked against its entry in ``ranges`` (a model's table of parameter
    ranges, which its FMU declares too)."""
    return {name: ranges[name].check(name, v) for name, v in values.items()}
