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


def plot_campbell(table: CampbellTable, out_png: str | os.PathLike) -> None:
    """Exact frequencies solid, the method's dashed (same colour per mode), the whirl as the
    marker, the 1x line and the critical speeds (where a curve crosses it) marked."""
    plt = _pyplot()
    meta = table.meta
    fig, ax = plt.subplots(figsize=(10, 6.4))
    modes = sorted({r["mode"] for r in table.rows})
    colors = plt.get_cmap("tab10" if len(modes) <= 10 else "tab20")
    ncol = 10 if len(modes) <= 10 else 20
    has_num = meta.get("method") is not None
    speeds = np.array(sorted({r["speed_rad_s"] for r in table.rows}))
    top = 0.0
    for i, mode in enumerate(modes):
        rows = [r for r in table.rows if r["mode"] == mode]
        x = np.array([r["speed_rad_s"] for r in rows])
        y = np.array([r["exact_rad_s"] for r in rows])
        c = colors(i % ncol)
        kinds = [r["whirl"] for r in rows]
        main = max(set(kinds), key=kinds.count)
        ax.plot(x, y, color=c, lw=1.6, label=f"mode {mode} ({main})")
        for kind, st in _WHIRL_STYLE.items():
            sel = [k == kind for k in kinds]
            if any(sel):
                ax.plot(x[sel], y[sel], ls="none", color=c, ms=st.get("ms", 4.5),
                        **{k: v for k, v in st.items() if k != "ms"})
        top = max(top, float(np.nanmax(y)))
        if has_num:
            yn = np.array([r["numerical_rad_s"] for r in rows])
            ax.plot(x, yn, color=c, lw=1.2, ls="--")
            if np.isfinite(yn).any():
                top = max(top, float(np.nanmax(yn)))
    lo, hi = float(speeds.min()), float(speeds.max())
    ax.plot([lo, hi], [lo, hi], color="k", lw=1.0, ls=":", label="1x (frequency = speed)")
    crit = table.critical_speeds()
    for j, cs in enumerate(crit):
        w = cs["speed_rad_s"]
        ax.plot([w], [w], marker="X", ms=10, color="crimson", mec="k", mew=0.6, zorder=5,
                ls="none", label="critical speed (exact)" if j == 0 else None)
    lines = [f"{cs['speed_rad_s']:.5g}  mode {cs['mode']} ({cs['whirl']})" for cs in crit]
    if has_num:
        ncrit = table.critical_speeds("numerical_rad_s")
        for j, cs in enumerate(ncrit):
            w = cs["speed_rad_s"]
            ax.plot([w], [w], marker="X", ms=8, mfc="white", mec="crimson", zorder=5,
                    ls="none", label=f"critical speed ({meta['method']})" if j == 0 else None)
        lines += [f"{meta['method']}: " + ", ".join(f"{cs['speed_rad_s']:.5g}" for cs in ncrit)
                  ] if ncrit else []
        ax.plot([], [], color="0.3", ls="--", lw=1.2,
                label=f"{meta['method']}, h = {meta['h']:g} s (its one-step map)")
    shown = lines[:12] + (["..."] if len(lines) > 12 else [])
    ax.text(1.015, 0.0, "critical speeds [rad/s]:\n" + ("\n".join(shown) if shown else "none"),
            transform=ax.transAxes, fontsize=7.5, va="bottom", ha="left", family="monospace")
    for kind, st in _WHIRL_STYLE.items():
        ax.plot([], [], ls="none", color="0.3", ms=st.get("ms", 4.5), label=f"{kind} whirl",
                **{k: v for k, v in st.items() if k != "ms"})
    # one speed: a span around it that a double can tell from it (lo + 1 == lo at 1e17 rad/s)
    ax.set_xlim(lo, hi if hi > lo else lo + max(1.0, 1e-3 * abs(lo)))
    ax.set_ylim(0, 1.08 * max(top, hi))
    ax.set_xlabel("shaft speed Ω [rad/s]")
    ax.set_ylabel("damped natural frequency [rad/s]")
    title = (f"Campbell diagram of {meta.get('model', 'model')} ({meta.get('ndof', '?')} DOF), "
             f"{len(speeds)} speeds")
    if has_num:
        title += (f"\nsolid: exact (M q'' + (C(Ω) + Ω G) q' + K(Ω) q = 0); dashed: "
                  f"{meta['method']} at h = {meta['h']:g} s")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.tight_layout()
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
