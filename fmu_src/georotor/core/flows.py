"""Exact sub-flows, the building blocks of every splitting method.

Each function takes the system and the sub-step s and returns the flow map
``apply(x, t, f) -> (x, t)``; matrices (exponentials) are computed once, here, so a
stepper built for a step h does no linear algebra setup per step. ``x`` may carry a
trailing batch axis; ``f(t)`` returns the full-state forcing vector (zero in the q-part for
a rotor).

Rotor flows, state x = (q, p), p = M q' (see :mod:`georotor.core.systems`):

* ``drift``:      q += s M^-1 p, t += s                        (the free flight)
* ``kick``:       p += s (-K q + F(t)), t frozen               (the potential plus forcing)
* ``damp``:       p <- exp(-s D) p, D = (C + Omega G) M^-1     (damping, gyroscopic momentum)
* ``gyro_drift``: exact flow of q' = M^-1 p, p' = -D p, t += s (drift with damping/gyroscopics)

Linear-system flows (any x' = A x + f(t)):

* ``linear_flow``: x <- exp(s A) x, t += s                     (the exact autonomous flow)
* ``force_kick``:  x += s f(t), t frozen                        (the forcing alone)

The time variable advances in the drift-type flows only and stays frozen in the kicks
(extended phase space; this keeps the RKN order conditions, see the coefficient notes).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.linalg import expm

from .systems import LinearSystem, Rotor

Forcing = Callable[[float], np.ndarray]
Flow = Callable[[np.ndarray, float, Forcing], tuple[np.ndarray, float]]


def drift(r: Rotor, s: float) -> Flow:
    n = r.ndof
    B = s * r.Minv

    def apply(x: np.ndarray, t: float, f: Forcing) -> tuple[np.ndarray, float]:
        y = x.copy()
        y[:n] += B @ x[n:]
        return y, t + s

    return apply


def kick(r: Rotor, s: float) -> Flow:
    n = r.ndof
    sK = s * r.K

    def apply(x: np.ndarray, t: float, f: Forcing) -> tuple[np.ndarray, float]:
        y = x.copy()
        y[n:] += s * f(t)[n:] - sK @ x[:n]
        return y, t

    return apply


def damp(r: Rotor, s: float) -> Flow:
    n = r.ndof
    P = expm(-s * r.D)

    def apply(x: np.ndarray, t: float, f: Forcing) -> tuple[np.ndarray, float]:
        y = x.copy()
        y[n:] = P @ x[n:]
        return y, t

    return apply


def gyro_drift(r: Rotor, s: float) -> Flow:
    n = r.ndof
    zero = np.zeros((n, n))
    if r.has_momentum_flow:
        Phi = expm(s * np.block([[zero, r.Minv], [zero, -r.D]]))
    else:  # D = 0: the plain drift, in closed form (no expm)
        Phi = np.block([[np.eye(n), s * r.Minv], [zero, np.eye(n)]])

    def apply(x: np.ndarray, t: float, f: Forcing) -> tuple[np.ndarray, float]:
        return Phi @ x, t + s

    return apply


def linear_flow(sys: LinearSystem, s: float) -> Flow:
    Phi = expm(s * sys.A)

    def apply(x: np.ndarray, t: float, f: Forcing) -> tuple[np.ndarray, float]:
        return Phi @ x, t + s

    return apply


def force_kick(sys: LinearSystem, s: float) -> Flow:
    def apply(x: np.ndarray, t: float, f: Forcing) -> tuple[np.ndarray, float]:
        return x + s * f(t), t

    return apply


# name -> (factory, needs rotor structure, skipped when the rotor has no momentum flow)
FLOWS: dict[str, tuple[Callable[..., Flow], bool, bool]] = {
    "drift": (drift, True, False),
    "kick": (kick, True, False),
    "damp": (damp, True, True),
    "gyro-drift": (gyro_drift, True, False),
    "flow": (linear_flow, False, False),
    "force": (force_kick, False, False),
}
