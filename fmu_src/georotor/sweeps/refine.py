"""Points near each method's resonance: a sweep of Omega that would step over a sharp peak.

A geometric method resonates at its own modified frequency omega_h (backward error analysis,
:mod:`georotor.paper.resonance`); from rest the undamped peak over [t0, t_end] (T = t_end -
t0) at a distance d = |Omega - omega_h| is

    peak_T(d) = (2 epsilon Omega^2 / (m (omega_h + Omega))) sin(min(d T / 2, pi / 2)) / d,

flat within d < pi / T: 1 at d = 0, 0.90 at pi / (2T), 0.64 at pi / T of its top, and 1 / d
beyond. A grid coarser than that misses the top (a grid spacing of 5e-3 in Omega at
T = 1500 s can leave omega_h farther than pi / T from every point). So for every
combination of the other swept values an FMU that declares omega_h (a calculated
parameter; JeffcottRotor) gets the points omega_h + OFFSETS pi / T inside the swept range,
unless the grid already has a point within pi / (4T) of one.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

from ..host.fmu import CosimError, FMUInstance
from .spec import FMUInfo

SWEPT, CALCULATED = "Omega", "omega_h"
OFFSETS = (0.0, -0.5, 0.5, -1.0, 1.0, -2.0, 2.0)  # in units of pi / T (module doc)


def applies(info: FMUInfo, typed: Mapping[str, Sequence[Any]]) -> bool:
    """Whether the sweep is one to refine: Omega swept over several values, omega_h known."""
    return (CALCULATED in info.calculated and info.variables.get(SWEPT) is not None
            and info.variables[SWEPT].type == "Real" and len(typed.get(SWEPT, ())) > 1)


def omega_h_values(info: FMUInfo, combos: list[dict[str, Any]]) -> list[float | None]:
    """The FMU's omega_h after initialization with each combination of start values (None
    where the FMU refuses one: that point's own row will say why)."""
    inst = FMUInstance(info.path, "georotor-sweep-refine")
    vr = inst.variables[CALCULATED].valueReference
    out: list[float | None] = []
    try:
        for combo in combos:
            try:
                inst.call("setupExperiment", startTime=info.start_time)
                inst.set_start_values(combo)
                inst.call("enterInitializationMode")
                inst.call("exitInitializationMode")
                w = float(inst.get("Real", [vr])[0])
                out.append(w if math.isfinite(w) else None)
                inst.call("terminate")
            except CosimError:
                out.append(None)
            finally:
                inst.call("reset")
    finally:
        inst.close()
    return out


def resonance_points(info: FMUInfo, typed: Mapping[str, Sequence[Any]],
                     t_end: float) -> list[dict[str, Any]]:
    """The points to add (module doc), per combination of the other swept values in the
    product's order, ascending in Omega."""
    if not applies(info, typed):
        return []
    others = [n for n in typed if n != SWEPT]
    omegas = sorted(float(v) for v in typed[SWEPT])
    lo, hi = omegas[0], omegas[-1]
    width = math.pi / (t_end - info.start_time)
    combos = [dict(zip(others, c)) for c in itertools.product(*(typed[n] for n in others))]
    found = omega_h_values(info, [{**c, SWEPT: lo} for c in combos])
    points = []
    for combo, w in zip(combos, found):
        if w is None:
            continue
        new = sorted({w + k * width for k in OFFSETS if lo <= w + k * width <= hi})
        have = omegas
        for x in new:
            if min(abs(x - y) for y in have) > width / 4:
                points.append({**combo, SWEPT: x})
                have = [*have, x]
    order = {n: i for i, n in enumerate(typed)}
    return [{n: p[n] for n in sorted(p, key=order.__getitem__)} for p in points]
