"""The paper's rotor example reproduced: Modin, Sec. "Example: Linear Rotor Dynamics".

``python -m georotor.paper --out DIR`` runs the Table data (m = 1 kg, k = 1 N/m,
Omega = 1.02 rad/s, epsilon = 0.1 kg m, x0 = 0) and writes

* ``DIR/paper_figure.png``: q1(t) in five stacked panels as in the paper's figure: exact,
  implicit midpoint and Stormer-Verlet (geometric), the implicit extrapolation method and
  Heun's method (non-geometric); all second order, one step h for all;
* ``DIR/paper_table.csv``: one row per method with the columns

  ``method``                the method name (``exact`` for the reference run);
  ``h``                     the step [s] (empty for ``exact``, sampled every 0.01 s);
  ``geometric``             ``yes``/``no``: whether the one-step map is symplectic;
  ``max_abs_q1``            max |q1| over [0, T], in m (exact: 5.1505);
  ``beat_period``           measured from the envelope of q1 (:func:`measure_beat_period`) [s];
                            empty where the run shows no beating;
  ``predicted_beat_period`` 2 pi / |Omega - omega_h| with omega_h read off the method's
                            one-step matrix (:func:`georotor.core.bea.omega_h`) [s]; given for
                            every method (for Heun and extrapolation it is the beat their
                            omega_h would produce, hidden by their growth or decay);
  ``relative_energy_drift`` relative drift of the energy of the *unforced* rotor under the
                            method (the
                            forced energy beats, so it has no meaningful drift): from
                            x0 = (1, 0, 0, 1) (a circular whirl, E = 1 J), over the same h and
                            [0, T], the mean energy over the last tenth of the run divided by
                            the mean over the first tenth, minus 1. Means over many periods
                            remove the bounded O(h^p) energy oscillation of a symplectic
                            method, so what remains is the drift: ~0 for the exact flow and the
                            geometric methods, > 0 for Heun (growth), < 0 for the dissipative
                            extrapolation, sdirk2 and rk4.

The figure and the table come from the same runs; :func:`paper_table` and
:func:`measure_beat_period` are the function API the tests call. (A resonance sweep,
``--sweep``, adds DIR/resonance.png from :mod:`georotor.paper.resonance`, at the same h and T.)

Command-line limits (:func:`check_run`): 0 < h <= H_MAX (every explicit method of the table
stays stable on the rotor, Heun grows by at most 2x per natural period) and at most
MAX_SAMPLES samples per run (T / h, and T / EXACT_DT for the exact run); a run that still
overflows (Heun's growth over a long T) is reported, not drawn.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..core import bea
from ..core.exact import exact_solution
from ..core.forcing import ExoForcing, no_forcing, unbalance
from ..core.grid import sample_times
from ..core.methods import get_method, stability_theta
from ..core.simulate import simulate
from ..core.systems import PAPER, Rotor, jeffcott
from ..errors import GeorotorError

# The step and horizon of the figure: h = 0.25 s (theta = omega h = 0.25) shows every effect
# the paper describes within T = 2000 s (6.4 exact beats of 314.16 s): midpoint's beat is
# shorter (omega_h < omega), Verlet's longer (omega_h > omega), Heun's amplitude grows
# (|R| = 1 + theta^4/8 per step, x 50 over the run), and extrapolation's free oscillation
# decays (amplitude time constant 278 s), leaving the steady response without beats.
DEFAULT_H = 0.25
DEFAULT_T = 2000.0

FIGURE_PANELS = ("exact", "midpoint", "verlet", "extrapolation", "heun")
TABLE_METHODS = (
    "exact", "midpoint", "verlet", "heun", "extrapolation",  # the paper's four, plus exact
    "exp-strang", "gauss4", "rk4", "sdirk2", "yoshida4", "blanes-moan4", "kahan-li8",
)
COLUMNS = ("method", "h", "geometric", "max_abs_q1", "beat_period", "predicted_beat_period",
           "relative_energy_drift")

_LABELS = {
    "exact": "exact solution",
    "midpoint": "implicit midpoint (geometric)",
    "verlet": "Störmer-Verlet (geometric)",
    "extrapolation": "implicit extrapolation (non-geometric)",
    "heun": "Heun, explicit (non-geometric)",
}

# A run "shows beating" when its envelope drops, in every full beat cycle, to at most this
# fraction of the cycle's maximum. Resonant beating of x0 = 0 has free and forced parts of
# equal size, so its envelope goes (nearly) to zero; a decaying free part (extrapolation)
# leaves a shallow ripple on the steady response, and a growing one (Heun) a near-monotone
# envelope. 0.5 separates the two with wide margins on the paper's data.
BEAT_DEPTH = 0.5

# The exact run is sampled finely so its max |q1| is the true peak: sampling every dt misses
# the crest by at most 1 - cos(dt/2) relatively (1.25e-5 for dt = 0.01 s; 5.1505 m stays 5.1505).
EXACT_DT = 0.01
# Samples per run at most: the figure keeps q1(t) and t of its 13 runs (16 bytes a sample),
# and a run's state x (32 bytes a sample) exists while it runs: 1e6 samples are about
# 0.25 GB, T <= 1e4 s for the exact run at EXACT_DT.
MAX_SAMPLES = 1_000_000


def h_max() -> float:
    """The largest h at which every explicit method of the table is stable on the paper's
    rotor (omega = 1 rad/s): the smallest stability_theta (Heun, which has no stability
    interval: where it grows by 2x per natural period)."""
    omega = math.sqrt(PAPER["k"] / PAPER["m"])
    return min(stability_theta(m) for m in dict.fromkeys(FIGURE_PANELS + TABLE_METHODS)
               if m != "exact") / omega


def check_run(h: float, T: float) -> None:
    """GeorotorError naming --h or --T outside the limits of the module doc."""
    if not (math.isfinite(h) and 0.0 < h <= h_max()):
        raise GeorotorError("--h", f"must be in (0, {h_max():.4g}] s (every explicit method "
                            f"of the table stable: Heun's limit), got {h:g}")
    if not (math.isfinite(T) and T > h):
        raise GeorotorError("--T", f"must be finite and > h = {h:g} s, got {T:g}")
    n = max(T / h, T / EXACT_DT)
    if n > MAX_SAMPLES:
        raise GeorotorError("--h" if T / h > T / EXACT_DT else "--T",
                            f"T = {T:g} s with h = {h:g} s is {n:.3g} samples per run, more "
                            f"than the limit {MAX_SAMPLES:.0e} (T <= "
                            f"{MAX_SAMPLES * min(h, EXACT_DT):g} s at this h)")


def check_rows(rows: list[dict]) -> None:
    """GeorotorError naming the methods whose runs overflowed (a non-finite table value)."""
    bad = [r["method"] for r in rows
           if any(isinstance(r[k], float) and not math.isfinite(r[k])
                  for k in ("max_abs_q1", "relative_energy_drift"))]
    if bad:
        raise GeorotorError("--T", f"the run of {', '.join(bad)} overflows at this h and T "
                            "(growth beyond the largest float): choose a smaller h or T")


def paper_problem() -> tuple[Rotor, ExoForcing, np.ndarray]:
    """(rotor, forcing, x0) of the paper's Table data."""
    r = jeffcott(PAPER["m"], PAPER["k"], PAPER["c"])
    f = unbalance(4, (2, 3), PAPER["epsilon"], PAPER["Omega"])
    return r, f, np.zeros(4)


def envelope(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(times, values) of the envelope of an oscillating signal: its carrier peaks.

    Every local maximum of |q| is refined by the parabola through its three samples (the
    vertex), so the envelope does not jitter by the sampling of the carrier.
    """
    t = np.asarray(t, float)
    a = np.abs(np.asarray(q, float))
    i = np.flatnonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])) + 1
    y0, y1, y2 = a[i - 1], a[i], a[i + 1]
    curv = y0 - 2.0 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(curv < 0.0, 0.5 * (y0 - y2) / curv, 0.0)  # vertex offset, in samples
    d = np.clip(d, -0.5, 0.5)
    dt = t[i + 1] - t[i]
    return t[i] + d * dt, y1 - 0.25 * (y0 - y2) * d


def measure_beat_period(t: np.ndarray, q1: np.ndarray, depth: float = BEAT_DEPTH) -> float | None:
    """The beat period of q1(t) from its envelope, or None when q1 shows no beating.

    For q1 = A cos(Omega t + a) + B cos(w t + b) the squared envelope is
    A^2 + B^2 + 2 A B cos((Omega - w) t + c): a sinusoid with the beat period
    2 pi / |Omega - w|. The period is measured as the mean spacing of its upward crossings
    of the mid level (max + min) / 2, located by linear interpolation (a sinusoid is
    straight at its mid level, so this is accurate even with a coarse envelope). Beating
    means a repeated, deep modulation: at least two full cycles (three crossings; a single
    cycle can be the transient of a decaying free oscillation) and, in every cycle, an
    envelope minimum at most ``depth`` times the cycle's maximum.
    """
    te, e = envelope(t, q1)
    if len(e) < 4:
        return None
    e2 = e * e
    level = 0.5 * (e2.max() + e2.min())
    k = np.flatnonzero((e2[:-1] < level) & (e2[1:] >= level))
    if len(k) < 3:
        return None
    frac = (level - e2[k]) / (e2[k + 1] - e2[k])
    tc = te[k] + frac * (te[k + 1] - te[k])
    for j in range(len(k) - 1):
        cyc = e[k[j]:k[j + 1] + 2]
        if cyc.min() > depth * cyc.max():
            return None
    return float((tc[-1] - tc[0]) / (len(tc) - 1))


@dataclass
class PaperRun:
    method: str
    h: float
    t: np.ndarray
    q1: np.ndarray


def run_method(method: str, h: float = DEFAULT_H, T: float = DEFAULT_T) -> PaperRun:
    """q1(t) on [0, T], sampled every h, for a method or ``"exact"``."""
    r, f, x0 = paper_problem()
    if method == "exact":
        t = sample_times(0.0, T, EXACT_DT)
        return PaperRun("exact", EXACT_DT, t, exact_solution(r, f, x0, t)[:, 0])
    run = simulate(r, method, h, x0, f, T, h)
    return PaperRun(method, run.h, run.t, run.x[:, 0])


def energy_drift(method: str, h: float = DEFAULT_H, T: float = DEFAULT_T) -> float:
    """Relative drift of the mean unforced energy, as defined in the module doc."""
    r, _, _ = paper_problem()
    x0 = np.array([1.0, 0.0, 0.0, 1.0])  # circular whirl, E = 1 J
    nf = no_forcing(4)
    if method == "exact":
        t = sample_times(0.0, T, h)
        x = exact_solution(r, nf, x0, t)
    else:
        x = simulate(r, method, h, x0, nf, T, h).x
    E = r.energy(x.T)
    w = max(1, len(E) // 10)
    return float(E[-w:].mean() / E[:w].mean() - 1.0)


def table_row(method: str, h: float = DEFAULT_H, T: float = DEFAULT_T,
              run: PaperRun | None = None) -> dict:
    """One row of the paper table (numbers, None for empty cells)."""
    r, _, _ = paper_problem()
    run = run if run is not None else run_method(method, h, T)
    geometric = True if method == "exact" else get_method(method).geometric
    w_h = bea.omega_h(r, method, h)
    return {
        "method": method,
        "h": None if method == "exact" else run.h,
        "geometric": geometric,
        "max_abs_q1": float(np.abs(run.q1).max()),
        "beat_period": measure_beat_period(run.t, run.q1),
        "predicted_beat_period": bea.beat_period(PAPER["Omega"], w_h),
        "relative_energy_drift": energy_drift(method, h, T),
    }


def paper_table(h: float = DEFAULT_H, T: float = DEFAULT_T,
                methods: Sequence[str] = TABLE_METHODS) -> list[dict]:
    """The table rows for ``methods`` at step h over [0, T]."""
    return [table_row(m, h, T) for m in methods]


def _fmt(key: str, v) -> str:
    if v is None:
        return ""
    if key == "geometric":
        return "yes" if v else "no"
    if key == "h":
        return f"{v:g}"
    if key == "relative_energy_drift":
        return f"{v:.3e}"
    if isinstance(v, float):
        return f"{v:.4f}" if key == "max_abs_q1" else f"{v:.2f}"
    return str(v)


def write_table(rows: list[dict], path: str) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for row in rows:
            w.writerow([_fmt(k, row[k]) for k in COLUMNS])


def plot_figure(runs: dict[str, PaperRun], rows: dict[str, dict], path: str) -> None:
    """Five stacked q1(t) panels; dashed lines mark the exact peak +-5.1505 m in each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    peak = rows["exact"]["max_abs_q1"]
    # one y-scale for the panels that stay near the exact amplitude, so their amplitudes
    # compare at a glance; a run beyond twice the exact peak (Heun's growth) gets its own
    near = [rows[n]["max_abs_q1"] for n in FIGURE_PANELS if rows[n]["max_abs_q1"] <= 2 * peak]
    ylim = 1.12 * max(near)
    fig, axes = plt.subplots(len(FIGURE_PANELS), 1, figsize=(11, 11.5), sharex=True)
    for ax, name in zip(axes, FIGURE_PANELS, strict=True):
        run, row = runs[name], rows[name]
        own = row["max_abs_q1"] > 2 * peak
        if not own:
            ax.set_ylim(-ylim, ylim)
        ax.plot(run.t, run.q1, lw=0.45, color="tab:blue" if row["geometric"] else "tab:red")
        for s in (-1, 1):
            ax.axhline(s * peak, color="0.4", lw=0.7, ls="--")
        bp = row["beat_period"]
        if bp is not None:
            beat = f"beat period {bp:.1f} s (predicted {row['predicted_beat_period']:.1f} s)"
        else:  # say why, from the unforced energy drift (> 1 % either way)
            drift = row["relative_energy_drift"]
            why = ("amplitude grows" if drift > 0.01 else
                   "free oscillation decays" if drift < -0.01 else "")
            beat = "no beating" + (f" ({why})" if why else "")
        head = _LABELS[name] + ("" if name == "exact" else f", h = {run.h:g} s")
        ax.set_title(f"({FIGURE_PANELS.index(name) + 1}) {head}:  {beat},  "
                     f"max |q1| = {row['max_abs_q1']:.5g} m"
                     + ("  (own y-scale)" if own else ""), fontsize=10, loc="left")
        ax.set_ylabel("q1 [m]")
        ax.margins(x=0)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle("q1(t) of the unbalanced Jeffcott rotor near resonance (Modin, Table 1: "
                 "m = 1 kg, k = 1 N/m, Ω = 1.02 rad/s,\nε = 0.1 kg m, x0 = 0); "
                 f"dashed: the exact peak ±{peak:.4f} m; blue: geometric, red: non-geometric",
                 fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)


PAPER_RUNS = tuple(dict.fromkeys(FIGURE_PANELS + TABLE_METHODS))  # one run each


def make_paper_outputs(out: str, h: float = DEFAULT_H, T: float = DEFAULT_T,
                       on_run: Callable[[], None] | None = None) -> list[dict]:
    """Write DIR/paper_figure.png and DIR/paper_table.csv; return the table rows
    (GeorotorError when a run overflowed: nothing is written then). ``on_run`` is called
    after each method's run and row (PAPER_RUNS), e.g. a progress bar's update."""
    os.makedirs(out, exist_ok=True)
    runs, by_name = {}, {}
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported below
        for m in PAPER_RUNS:
            runs[m] = run_method(m, h, T)
            by_name[m] = table_row(m, h, T, runs[m])
            if on_run is not None:
                on_run()
    rows = [by_name[m] for m in TABLE_METHODS]
    check_rows(rows)
    write_table(rows, os.path.join(out, "paper_table.csv"))
    plot_figure(runs, by_name, os.path.join(out, "paper_figure.png"))
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m georotor.paper``: one line and exit status 2 for bad --out, --h, --T
    (checked before any run), 1 for a run that overflows, never a traceback."""
    from ..host.console import add_run_options, first_sentence, progress, set_blas_threads

    prog = "python -m georotor.paper"
    p = argparse.ArgumentParser(prog=prog, description=first_sentence(__doc__))
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--h", type=float, default=DEFAULT_H,
                   help=f"step h [s] (default %(default)s; at most {h_max():.4g})")
    p.add_argument("--T", type=float, default=DEFAULT_T,
                   help=f"horizon [s] (default %(default)s; at most {MAX_SAMPLES:.0e} samples "
                   "per run)")
    p.add_argument("--sweep", action="store_true",
                   help="also draw DIR/resonance.png: peak |q1| over Omega in 0.9..1.1 per "
                        "method at the same h and T, with the backward-error prediction "
                        "(georotor.paper.resonance)")
    add_run_options(p)
    args = p.parse_args(argv)
    from ..host.table import writable_dir

    try:
        check_run(args.h, args.T)
        out = str(writable_dir(args.out))
    except GeorotorError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    set_blas_threads(args.blas_threads)
    bar = progress(len(PAPER_RUNS), "the paper's runs", not args.no_progress, "run")
    try:
        rows = make_paper_outputs(out, args.h, args.T, on_run=bar.update)
    except GeorotorError as e:
        bar.close()
        print(f"{prog}: {e}", file=sys.stderr)
        return 1
    bar.close()
    width = max(len(c) for c in COLUMNS)
    print("  ".join(f"{c:>{width}}" for c in COLUMNS))
    for row in rows:
        print("  ".join(f"{_fmt(c, row[c]):>{width}}" for c in COLUMNS))
    print(f"wrote {os.path.join(out, 'paper_figure.png')} and "
          f"{os.path.join(out, 'paper_table.csv')}")
    if args.sweep:
        from .resonance import DEFAULT_N, METHODS, resonance_figure

        png = os.path.join(out, "resonance.png")
        bar = progress(DEFAULT_N * (1 + len(METHODS)), "resonance sweep", not args.no_progress,
                       "run")
        resonance_figure(png, h=args.h, T=args.T, on_point=bar.update)
        bar.close()
        print(f"wrote {png} (h = {args.h:g} s, T = {args.T:g} s, as the table)")
    return 0
