"""Events inside a communication step: where a run-up reaches a speed, or a port's node a
radius, so that an FMI 3.0 step can return early there (``earlyReturnAllowed``).

An event function g of the state changes sign: the event is the first time in the step where
g leaves the side it had at the step's start. Two kinds:

* the shaft speed reaching ``event_speed``, g = W - event_speed. Driven (drive = true), W(tau)
  = phi_dot + phi_ddot tau is the step's own input: the crossing is the root of that line,
  :func:`speed_crossing` (exact, no search). With the torque shaft W is a state: it is found by
  :func:`locate` on the step map;
* a port's node reaching the radius ``event_radius`` (a stator's clearance: where a rub would
  start), g = max_k |(x_k, y_k)| - event_radius, found by :func:`locate`.

A sign is read at the step's end only (the step map is the core's: no dense output inside it):
a g that leaves its side and comes back within one step is not seen. A g within
:func:`at_event`'s width of zero at the step's start is at the event already (the last step
returned there): it is not announced again.
"""

from __future__ import annotations

import math
from collections.abc import Callable

# Width of "at the event" in units of the ulp of g's scale: the step that returned early put
# the state on the event's far side to the root's last bits; the next step's start (the
# master's own inputs at that time, a speed phi_dot = W0 + a t rounded in the master) may be
# back on the near side by a few roundings of that scale. 8 ulps covers the master's two
# operations and ours, each within 1/2 ulp, with a factor 2.
AT_EVENT_ULPS = 8.0
# Most step-map evaluations of one search: bisection halves the bracket at least every second
# evaluation (the Illinois safeguard below), and a bracket of H shrinks below the ulp of the
# time in at most 2 * 64 halvings of a double.
MAX_EVALUATIONS = 130


def at_event(g0: float, scale: float) -> bool:
    """The start value g0 is at the event (within AT_EVENT_ULPS ulps of ``scale``)."""
    return abs(g0) <= AT_EVENT_ULPS * math.ulp(scale)


def crossed(g0: float, g1: float, scale: float) -> bool:
    """g went from one side (g0, not at the event) to the other (or onto it) in the step."""
    return not at_event(g0, scale) and (g1 == 0.0 or (g0 > 0.0) != (g1 > 0.0))


def speed_crossing(phi_dot: float, phi_ddot: float, target: float, H: float) -> float | None:
    """The tau in (0, H) where the drive's speed phi_dot + phi_ddot tau reaches ``target``, or
    None (not within the step, already there, or a constant speed)."""
    scale = max(abs(phi_dot), abs(target))
    g0 = phi_dot - target
    if phi_ddot == 0.0 or at_event(g0, scale):
        return None
    tau = -g0 / phi_ddot
    if not 0.0 < tau < H:
        return None
    # the first double at or past the root, so that the end speed is on the far side (the
    # next step does not see the same crossing again) and no earlier double is. The rounded
    # g can be zero, or on either side, over many doubles around the root (a slow drive at a
    # high speed): bisect on the doubles, the common case in one test.
    def past(t: float) -> bool:
        g = phi_dot + phi_ddot * t - target
        return g == 0.0 or (g > 0.0) != (g0 > 0.0)

    if past(tau):
        if not past(math.nextafter(tau, 0.0)):
            return tau
        lo, hi = 0.0, tau
    elif past(H):
        lo, hi = tau, H
    else:
        return None
    while True:  # lo not past, hi past: at most ~1100 halvings of a double interval
        mid = lo + 0.5 * (hi - lo)
        if not lo < mid < hi:
            break
        if past(mid):
            hi = mid
        else:
            lo = mid
    return hi if hi < H else None


def locate(g_after: Callable[[float], float], H: float, g0: float, gH: float,
           xtol: float) -> float:
    """The first step length in (0, H] after which g is on gH's side, to within xtol: a
    bracketing search (Illinois regula falsi with a bisection safeguard) on ``g_after(s)``,
    g at the end of a step of length s from the step's start state. g0: g at the start, gH:
    after the whole step (on the other side, or zero). Returns the bracket's far end."""
    far = g0 < 0.0  # the side g crosses to (gH may be 0: on the event)

    def past(g: float) -> bool:
        return g == 0.0 or (g > 0.0) == far

    a, b, ga, gb = 0.0, H, g0, gH
    side = 0
    n = 0
    while b - a > xtol and n < MAX_EVALUATIONS:
        width = b - a
        s = b - gb * (b - a) / (gb - ga) if gb != ga else 0.5 * (a + b)
        if not a < s < b:
            s = 0.5 * (a + b)
        gs = g_after(s)
        n += 1
        if gs == 0.0:
            return s  # on the event
        if past(gs):
            b, gb = s, gs
            if side == 1:
                ga *= 0.5  # Illinois: the same end twice, halve the other's weight
            side = 1
        else:
            a, ga = s, gs
            if side == -1:
                gb *= 0.5
            side = -1
        if b - a > 0.5 * width and n % 2 == 0:  # slow progress: bisect once
            m = 0.5 * (a + b)
            gm = g_after(m)
            n += 1
            if gm == 0.0:
                return m
            if past(gm):
                b, gb = m, gm
            else:
                a, ga = m, gm
    return b
