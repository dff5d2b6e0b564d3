"""The picture of a sweep: the peak |q1| against the first swept parameter, one curve per
combination of the others (e.g. per method), with the exact curve where the model has one."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..core.grid import Grid
from ..errors import GeorotorError
from ..paper.resonance import exact_peak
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


# model name -> (the variables the exact peak depends on, the function of their values and
# the output grid giving the exact peak |q1| or None); the names key a cache, so the exact
# run of a point is done once for all methods
EXACT_PEAKS: dict[str, tuple[tuple[str, ...], Callable[[Mapping[str, Any], np.ndarray],
                                                        float | None]]] = {
    "JeffcottRotor": (("m", "k", "c", "Omega", "epsilon", "q1", "q2", "p1", "p2", "drive",
                       "F1", "F2"), jeffcott_exact_peak),
}


def plot_sweep(table: SweepTable, out_png: str | os.PathLike, exact: bool = True) -> None:
    """Peak |q1| against the first swept parameter, one curve per combination of the other
    swept parameters (e.g. per method), with the exact curve where the model has one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    meta = table.meta
    params = list(table.params)
    varying = [p for p in params if len({_key(r[p]) for r in table.rows}) > 1] or params[:1]
    xname, others = varying[0], varying[1:]
    xs_all = list(dict.fromkeys(_key(r[xname]) for r in table.rows))
    numeric = meta.get("types", {}).get(xname) in ("Real", "Integer")
    pos = {x: (float(x) if numeric else i) for i, x in enumerate(xs_all)}
    groups: dict[tuple, list[dict]] = {}
    for r in table.rows:
        groups.setdefault(tuple(_key(r[p]) for p in others), []).append(r)
    fig, ax = plt.subplots(figsize=(10, 6))
    entry = EXACT_PEAKS.get(meta.get("model", "")) if exact and not meta.get("rig") else None
    depends, exact_fn = entry if entry is not None else ((), None)
    t = (np.array(Grid(meta["t0"], meta["t_end"], meta["step"]).points()) if exact_fn
         else None)
    exact_cache: dict[tuple, float | None] = {}
    exact_curves: dict[tuple, tuple[list, list]] = {}
    for gkey, rows in groups.items():
        rows = sorted(rows, key=lambda r: pos[_key(r[xname])])
        x = [pos[_key(r[xname])] for r in rows]
        y = [r["max_abs_q1"] for r in rows]
        label = ", ".join(f"{p}={v}" for p, v in zip(others, gkey)) or "FMU"
        if all(r["error"] for r in rows):
            continue  # nothing to draw (every point of the curve failed)
        ax.plot(x, y, marker="o", ms=3, lw=1.2, label=label)
        if exact_fn is not None:
            ey = []
            for r in rows:
                values = {**meta["starts"], **{p: r[p] for p in params}}
                k = tuple(_key(values.get(n)) for n in depends)
                if k not in exact_cache:
                    exact_cache[k] = exact_fn(values, t)
                ey.append(math.nan if exact_cache[k] is None else exact_cache[k])
            if not all(math.isnan(v) for v in ey):
                exact_curves.setdefault((tuple(x), tuple(ey)), (x, ey))
    for j, (x, ey) in enumerate(exact_curves.values()):
        ax.plot(x, ey, color="k", lw=2.0, zorder=0, alpha=0.8,
                label="exact" if j == 0 else None)
    y_all = np.array([r["max_abs_q1"] for r in table.rows], float)
    good = y_all[np.isfinite(y_all) & (y_all > 0)]
    if good.size and good.max() > 20 * good.min():
        ax.set_yscale("log")
    if not numeric:
        ax.set_xticks(range(len(xs_all)), [str(x) for x in xs_all])
    ax.set_xlabel(xname)
    ax.set_ylabel("peak |q1| over the run")
    nfail = len(table.failed)
    title = (f"{meta.get('model', 'FMU')}: sweep of {len(table)} points, "
             f"t_end = {meta['t_end']:g}, step = {meta['step']:g}")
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


def _key(v: Any) -> Any:
    """A hashable, plain form of a value (numpy scalars to Python)."""
    return v.item() if isinstance(v, np.generic) else v
