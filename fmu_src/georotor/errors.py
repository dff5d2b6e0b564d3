"""The one exception type of georotor: bad input, with the variable and its allowed range."""

from __future__ import annotations


class GeorotorError(ValueError):
    """Bad input. ``variable`` names what was wrong; the message gives the allowed range."""

    def __init__(self, variable: str, message: str) -> None:
        super().__init__(f"{variable}: {message}")
        self.variable = variable


def check_finite(name: str, value: float) -> float:
    value = float(value)
    if value != value or value in (float("inf"), float("-inf")):
        raise GeorotorError(name, f"must be a finite number, got {value}")
    return value


def check_positive(name: str, value: float) -> float:
    value = check_finite(name, value)
    if value <= 0.0:
        raise GeorotorError(name, f"must be > 0, got {value}")
    return value


def check_nonnegative(name: str, value: float) -> float:
    value = check_finite(name, value)
    if value < 0.0:
        raise GeorotorError(name, f"must be >= 0, got {value}")
    return value
