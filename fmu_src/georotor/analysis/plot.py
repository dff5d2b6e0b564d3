"""The pictures of the frequency-domain tools: the Campbell diagram and the Bode plot of the
unbalance response (matplotlib, Agg: files only)."""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from .campbell import CampbellTable
from .unbalance import UnbalanceTable

# marker of each whirl: filled (forward), open (backward), square (mixed), diamond (planar)
_WHIRL_STYLE = {"forward": dict(marker="o"), "backward": dict(marker="o", mfc="white"),
                "mixed": dict(marker="s", ms=3.5), "planar": dict(marker="D", ms=3.5)}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# Two modes closer than this fraction of the frequency axis at some speed are drawn as one
# band at the picture's size (6.4 in of axis at 100 dpi: 2 % is about 10 pixels, the width of
# two markers): they get a zoom panel of their own.
CLOSE_FRACTION = 0.02


def close_modes(curves: dict[int, tuple[np.ndarray, np.ndarray]], span: float) -> list[int]:
    """The modes of the tightest cluster whose neighbours (by mean frequency) come within
    CLOSE_FRACTION of ``span`` of each other at a common speed; [] if none do. ``curves``:
    mode -> (speeds, frequencies)."""
    order = sorted(curves, key=lambda m: float(np.nanmean(curves[m][1])))
    gaps = []
    for a, b in zip(order, order[1:]):
        (xa, ya), (xb, yb) = curves[a], curves[b]
        common, ia, ib = np.intersect1d(xa, xb, return_indices=True)
        d = np.abs(ya[ia] - yb[ib])
        gaps.append(float(np.nanmin(d)) if len(common) and np.isfinite(d).any() else math.inf)
    best: list[int] = []
    best_gap = math.inf
    i = 0
    while i < len(gaps):  # runs of consecutive close pairs form a cluster
        if gaps[i] >= CLOSE_FRACTION * span:
            i += 1
            continue
        j = i
        while j < len(gaps) and gaps[j] < CLOSE_FRACTION * span:
            j += 1
        if min(gaps[i:j]) < best_gap:
            best, best_gap = order[i:j + 1], min(gaps[i:j])
        i = j
    return best


def plot_campbell(table: CampbellTable, out_png: str | os.PathLike) -> None:
    """Exact frequencies solid, the method's dashed (same colour per mode), the whirl as the
    marker, the 1x line and the critical speeds (where a curve crosses it) marked; modes
    that would merge into one band (:func:`close_modes`) again in a zoom panel below, each
    curve labelled with its mode; the legend and the critical speeds under the axes, which
    keep the figure's width."""
    plt = _pyplot()
    meta = table.meta
    modes = sorted({r["mode"] for r in table.rows})
    colors = plt.get_cmap("tab10" if len(modes) <= 10 else "tab20")
    ncol = 10 if len(modes) <= 10 else 20
    has_num = meta.get("method") is not None
    speeds = np.array(sorted({r["speed_rad_s"] for r in table.rows}))
    lo, hi = float(speeds.min()), float(speeds.max())
    curves, top = {}, hi
    for mode in modes:
        rows = [r for r in table.rows if r["mode"] == mode]
        curves[mode] = (np.array([r["speed_rad_s"] for r in rows]),
                        np.array([r["exact_rad_s"] for r in rows]), [r["whirl"] for r in rows],
                        np.array([r["numerical_rad_s"] for r in rows]))
        for y in curves[mode][1], curves[mode][3]:
            if np.isfinite(y).any():
                top = max(top, float(np.nanmax(y)))
    ytop = 1.08 * top
    zoom = close_modes({m: c[:2] for m, c in curves.items()}, ytop)
    fig = plt.figure(figsize=(10, 9.2 if zoom else 7.6))
    ratios = [4.2, 1.9, 1.3] if zoom else [4.2, 1.3]  # the axes, the zoom, the legend
    grid = fig.add_gridspec(len(ratios), 1, height_ratios=ratios, hspace=0.3)
    ax = fig.add_subplot(grid[0])
    axz = fig.add_subplot(grid[1], sharex=ax) if zoom else None
    info = fig.add_subplot(grid[-1])
    info.axis("off")
    crit = table.critical_speeds()
    ncrit = table.critical_speeds("numerical_rad_s") if has_num else []
    for a in (ax, axz) if zoom else (ax,):
        for i, mode in enumerate(modes):
            x, y, kinds, yn = curves[mode]
            if a is axz and mode not in zoom:
                continue
            c = colors(i % ncol)
            main = max(set(kinds), key=kinds.count)
            a.plot(x, y, color=c, lw=1.6, label=f"mode {mode} ({main})" if a is ax else None)
            for kind, st in _WHIRL_STYLE.items():
                sel = [k == kind for k in kinds]
                if any(sel):
                    a.plot(x[sel], y[sel], ls="none", color=c, ms=st.get("ms", 4.5),
                           **{k: v for k, v in st.items() if k != "ms"})
            if has_num:
                a.plot(x, yn, color=c, lw=1.2, ls="--")
            k = int(np.nanargmax(x))  # the label at the curve's right end
            a.annotate(f"{mode}", (x[k], y[k]), xytext=(3, 0), textcoords="offset points",
                       fontsize=7.5, color=c, va="center", ha="left", annotation_clip=False)
        a.plot([lo, hi], [lo, hi], color="k", lw=1.0, ls=":",
               label="1x (frequency = speed)" if a is ax else None)
        for j, cs in enumerate(crit):
            w = cs["speed_rad_s"]
            a.plot([w], [w], marker="X", ms=10, color="crimson", mec="k", mew=0.6, zorder=5,
                   ls="none", label="critical speed (exact)" if j == 0 and a is ax else None)
        for j, cs in enumerate(ncrit):
            w = cs["speed_rad_s"]
            a.plot([w], [w], marker="X", ms=8, mfc="white", mec="crimson", zorder=5,
                   ls="none", label=f"critical speed ({meta['method']})"
                   if j == 0 and a is ax else None)
        a.grid(alpha=0.3)
    lines = [f"{cs['speed_rad_s']:.5g}  mode {cs['mode']} ({cs['whirl']})" for cs in crit]
    if has_num:
        lines += [f"{meta['method']}: " + ", ".join(f"{cs['speed_rad_s']:.5g}" for cs in ncrit)
                  ] if ncrit else []
        ax.plot([], [], color="0.3", ls="--", lw=1.2,
                label=f"{meta['method']}, h = {meta['h']:g} s (its one-step map)")
    shown = lines[:8] + (["..."] if len(lines) > 8 else [])
    info.text(1.0, 1.0, "critical speeds [rad/s]:\n" + ("\n".join(shown) if shown else "none"),
              transform=info.transAxes, fontsize=7.5, va="top", ha="right", family="monospace")
    for kind, st in _WHIRL_STYLE.items():
        ax.plot([], [], ls="none", color="0.3", ms=st.get("ms", 4.5), label=f"{kind} whirl",
                **{k: v for k, v in st.items() if k != "ms"})
    # one speed: a span around it that a double can tell from it (lo + 1 == lo at 1e17 rad/s)
    ax.set_xlim(lo, hi if hi > lo else lo + max(1.0, 1e-3 * abs(lo)))
    ax.set_ylim(0, ytop)
    ax.set_ylabel("damped natural frequency [rad/s]")
    if zoom:
        ys = np.concatenate([np.r_[curves[m][1], curves[m][3]] for m in zoom])
        ys = ys[np.isfinite(ys)]
        pad = 0.15 * max(float(ys.max() - ys.min()), 1e-9 * abs(float(ys.max())))
        axz.set_ylim(float(ys.min()) - pad, float(ys.max()) + pad)
        axz.set_ylabel("zoom [rad/s]")
        names = ", ".join(str(m) for m in zoom[:-1]) + f" and {zoom[-1]}"
        axz.set_title(f"modes {names} (close together above), zoomed", fontsize=9)
        axz.set_xlabel("shaft speed Ω [rad/s]")
        ax.tick_params(labelbottom=True)
    else:
        ax.set_xlabel("shaft speed Ω [rad/s]")
    title = (f"Campbell diagram of {meta.get('model', 'model')} ({meta.get('ndof', '?')} DOF), "
             f"{len(speeds)} speeds")
    if has_num:
        title += (f"\nsolid: exact (M q'' + (C(Ω) + Ω G) q' + K(Ω) q = 0); dashed: "
                  f"{meta['method']} at h = {meta['h']:g} s")
    ax.set_title(title, fontsize=10)
    handles, labels = ax.get_legend_handles_labels()
    info.legend(handles, labels, fontsize=7.5, loc="upper left", ncol=3, borderaxespad=0,
                frameon=False)
    fig.subplots_adjust(left=0.07, right=0.97, top=0.93, bottom=0.02)
    fig.savefig(out_png, dpi=100)
    plt.close(fig)


def plot_unbalance(table: UnbalanceTable, out_png: str | os.PathLike,
                   grid: tuple[float, float] | None = None) -> None:
    """Bode plot: amplitudes (x, y, orbit semi-major axis) on a log scale and phases [deg]
    against speed; ``grid``: the model's coefficient grid (speeds outside it are shaded)."""
    plt = _pyplot()
    meta = table.meta
    W = table["speed_rad_s"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True,
                                   gridspec_kw={"height_ratios": [1.6, 1]})
    ax1.plot(W, table["major_axis_m"], color="k", lw=2.0, label="orbit semi-major axis")
    ax1.plot(W, table["amplitude_x_m"], color="tab:blue", lw=1.2, label="|x|")
    ax1.plot(W, table["amplitude_y_m"], color="tab:orange", lw=1.2, ls="--", label="|y|")
    if any(np.any(table[c] > 0) for c in ("major_axis_m", "amplitude_x_m", "amplitude_y_m")):
        ax1.set_yscale("log")  # (no positive amplitude, e.g. the one speed 0: a linear axis)
    ax1.set_ylabel("amplitude [m]")
    for col, c, ls, label in (("phase_x_rad", "tab:blue", "-", "phase of x"),
                              ("phase_y_rad", "tab:orange", "--", "phase of y")):
        p = table[col]
        ok = np.isfinite(p)
        deg = np.full(p.shape, math.nan)
        deg[ok] = np.degrees(np.unwrap(p[ok]))
        ax2.plot(W, deg, color=c, lw=1.2, ls=ls, label=label)
    ax2.set_ylabel("phase [deg]")
    ax2.set_xlabel("shaft speed Ω [rad/s]")
    if grid is not None:
        for ax in (ax1, ax2):
            lo, hi = float(np.nanmin(W)), float(np.nanmax(W))
            if lo < grid[0]:
                ax.axvspan(lo, grid[0], color="0.9", zorder=0)
            if hi > grid[1]:
                ax.axvspan(grid[1], hi, color="0.9", zorder=0,
                           label="outside the coefficient grid" if ax is ax1 else None)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    ax1.set_title(f"Unbalance response of {meta.get('model', 'model')}: {meta['me']:g} kg m at "
                  f"node {meta['node']} (phase {meta['phase']:g} rad), probe at node "
                  f"{meta['probe']}\nsteady harmonic solution with K(Ω), C(Ω); phase of "
                  "q = Re(Q exp(iΩt)), phase = arg Q", fontsize=10)
    fig.tight_layout()
    fig.savefig(out_png, dpi=100)
    plt.close(fig)
