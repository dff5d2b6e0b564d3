"""The picture of a sweep: the peak of the first recorded output against the first swept
parameter, one curve per combination of the others (e.g. per method), units on both axes,
with the exact curve where the model has one (drawn on top, dashed, so that a method that
equals it, exp-strang on JeffcottRotor, does not hide it; sampled also near the exact natural
frequency, :mod:`.refine`)."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..core.grid import Grid
from ..errors import GeorotorError
from ..paper.resonance import exact_peak
from .refine import OFFSETS
from .table import SweepTable


def jeffcott_exact_peak(values: Mapping[str, Any], t: np.ndarray) -> float | None:
    """max |q1| of the exact solution on the grid t for a JeffcottRotor point (None when the
    run is driven by inputs: then the FMU's forcing is not the internal unbalance)."""
    if values.get("drive") or any(values.get(n) for n in ("F1", "F2")):
        return None
    x0 = [values[n] for n in ("q1", "q2", "p1", "p2")]
    try:
        return exact_peak(t, values["m"], values["k"], values["c"], values["Omega"],
                          values["epsilon"], x0)
    except GeorotorError:
        return None


# model name -> (the output, the variables the exact peak depends on, the function of their
# values and the output grid giving the exact peak or None, the natural frequency of the
# values: the exact curve is sampled near it too); the names key a cache, so the exact run of
# a point is done once for all methods
EXACT_PEAKS: dict[str, tuple[str, tuple[str, ...],
                             Callable[[Mapping[str, Any], np.ndarray], float | None],
                             Callable[[Mapping[str, Any]], float]]] = {
    "JeffcottRotor": ("q1", ("m", "k", "c", "Omega", "epsilon", "q1", "q2", "p1", "p2",
                             "drive", "F1", "F2"), jeffcott_exact_peak,
                      lambda v: math.sqrt(v["k"] / v["m"])),
}


def _label(name: str, units: Mapping[str, str]) -> str:
    unit = units.get(name, "")
    return f"{name} [{unit}]" if unit else name


def plot_sweep(table: SweepTable, out_png: str | os.PathLike, exact: bool = True) -> None:
    """The peak of the first recorded output (``max_abs_<name>``) against the first swept
    parameter, one curve per combination of the other swept parameters (e.g. per method),
    with the exact curve where the model has one. GeorotorError when no point has a value to
    draw (every point failed)."""
    meta = table.meta
    outputs = meta.get("outputs") or ("q1",)
    yname = outputs[0]
    ycol = f"max_abs_{yname}"
    units = meta.get("units", {})
    good_rows = [r for r in table.rows if not r["error"] and math.isfinite(r[ycol])]
    if not good_rows:
        raise GeorotorError("sweep", f"nothing to draw: no point has a value of {ycol} "
                            f"({len(table.failed)} of {len(table)} points failed)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    params = list(table.params)
    varying = [p for p in params if len({_key(r[p]) for r in table.rows}) > 1] or params[:1]
    xname, others = varying[0], varying[1:]
    numeric = meta.get("types", {}).get(xname) in ("Real", "Integer")
    xs_all = list(dict.fromkeys(_key(r[xname]) for r in table.rows))
    if numeric:
        xs_all.sort()
    pos = {x: (float(x) if numeric else i) for i, x in enumerate(xs_all)}
    groups: dict[tuple, list[dict]] = {}
    for r in table.rows:
        groups.setdefault(tuple(_key(r[p]) for p in others), []).append(r)
    fig, ax = plt.subplots(figsize=(10, 6))
    entry = EXACT_PEAKS.get(meta.get("model", "")) if exact and not meta.get("rig") else None
    if entry is not None and (entry[0] != yname or not numeric):
        entry = None
    for gkey, rows in groups.items():
        rows = sorted(rows, key=lambda r: pos[_key(r[xname])])
        if all(r["error"] for r in rows):
            continue  # nothing to draw (every point of the curve failed)
        label = ", ".join(f"{p}={v}" for p, v in zip(others, gkey)) or "FMU"
        ax.plot([pos[_key(r[xname])] for r in rows], [r[ycol] for r in rows], marker="o",
                ms=3, lw=1.2, label=label)
    if entry is not None:
        _draw_exact(ax, table, entry, xname, params)
    y_all = np.array([r[ycol] for r in good_rows], float)
    good = y_all[np.isfinite(y_all) & (y_all > 0)]
    if good.size and good.max() > 20 * good.min():
        ax.set_yscale("log")
    if not numeric:
        ax.set_xticks(range(len(xs_all)), [str(x) for x in xs_all])
    ax.set_xlabel(_label(xname, units))
    ax.set_ylabel(f"max |{yname}| over the run" + (f" [{units[yname]}]" if units.get(yname)
                                                    else ""))
    nfail = len(table.failed)
    title = (f"{meta.get('model', 'FMU')}: sweep of {len(table)} points, "
             f"t_end = {meta['t_end']:g} s, step = {meta['step']:g} s")
    if meta.get("refined"):
        title += f" ({meta['refined']} of them near omega_h)"
    if nfail:
        title += f" ({nfail} failed, not drawn)"
    if table.interrupted:
        title += f" (interrupted: {len(table)} of {table.total})"
    fixed = [p for p in params if p not in varying and table.rows]
    if fixed:
        title += "\n" + ", ".join(f"{p} = {table.rows[0][p]}" for p in fixed)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    plt.close(fig)


def _draw_exact(ax: Any, table: SweepTable, entry: tuple, xname: str,
                params: list[str]) -> None:
    """The exact peak on the union of the swept x values of each set of exact-relevant
    values, plus points near the exact natural frequency; black, dashed, on top."""
    _, depends, exact_fn, natural = entry
    meta = table.meta
    t = np.array(Grid(meta["t0"], meta["t_end"], meta["step"]).points())
    width = math.pi / (meta["t_end"] - meta["t0"])
    curves: dict[tuple, tuple[dict, set]] = {}
    for r in table.rows:
        values = {**meta["starts"], **{p: r[p] for p in params}}
        key = tuple(_key(values.get(n)) for n in depends if n != xname)
        curves.setdefault(key, (values, set()))[1].add(float(r[xname]))
    drawn = 0
    for values, xs in curves.values():
        lo, hi = min(xs), max(xs)
        try:
            w = natural(values)
            xs = xs | {w + k * width for k in OFFSETS if lo <= w + k * width <= hi}
        except (KeyError, ValueError, ZeroDivisionError):
            pass
        x = sorted(xs)
        y = [exact_fn({**values, xname: v}, t) for v in x]
        y = [math.nan if v is None else v for v in y]
        if all(math.isnan(v) for v in y):
            continue
        ax.plot(x, y, color="k", lw=1.4, ls="--", zorder=5,
                label="exact" if drawn == 0 else None)
        drawn += 1


def _key(v: Any) -> Any:
    """A hashable, plain form of a value (numpy scalars to Python)."""
    return v.item() if isinstance(v, np.generic) else v
