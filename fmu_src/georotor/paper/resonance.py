"""The resonance picture: peak |q1| over the shaft speed Omega at a fixed step h.

For the paper's undamped Jeffcott rotor (m q'' + k q = f_unbalance, x0 = 0) each method is run
in-process through :func:`georotor.core.simulate` on a grid of Omega values and the largest |q1| on
[0, T] is drawn against Omega, with the exact solution (:func:`georotor.exact_solution`, same
output grid) and, for the geometric methods, the backward-error prediction.

The prediction (derived here, checked against :func:`georotor.core.bea.predicted_peak` in the
tests).
With z = q1 + i q2 the unbalance is -epsilon Omega^2 e^{-i Omega t}, so
m z'' + k z = -epsilon Omega^2 e^{-i Omega t}. From z(0) = z'(0) = 0 the response is the
steady part A e^{-i Omega t}, A = -epsilon Omega^2 / (m (omega^2 - Omega^2)), plus the free
oscillation it sets off; its real part is exactly

    q1(t) = A (cos(Omega t) - cos(omega t))
          = 2 A sin((Omega + omega) t / 2) sin((omega - Omega) t / 2),

a carrier under a beat envelope 2 |A| |sin((Omega - omega) t / 2)|. So the peak over all time is

    peak = 2 epsilon Omega^2 / |m (omega^2 - Omega^2)|

(~ epsilon Omega / (m |Omega - omega|) near resonance: the 1/|Omega - omega| law),

and over a finite horizon [0, T], where the envelope may not have reached its first crest
(at t = pi / |Omega - omega|),

    peak_T = 2 |A| sin(min(|Omega - omega| T / 2, pi / 2)),

which stays finite at resonance: 2 |A| sin(delta T / 2) -> epsilon Omega^2 T / (m (omega + Omega))
~ epsilon Omega T / (2 m) as delta -> 0 (the linear growth of the resonant response). That is
why the exact and every geometric curve have a top of height ~ epsilon Omega T / (2 m) and a
width ~ 2 pi / T: the finite run, not the method, limits the height there.

A geometric method is the exact flow of a nearby rotor (backward error analysis): the same law
holds with omega replaced by the method's modified frequency omega_h
(:func:`georotor.core.bea.omega_h`, read off the one-step matrix). The forcing amplitude is
modified too, at O(h^2), so the closed law with epsilon unchanged (the dashed lines, cheap
enough for a fine grid) is close to the discrete map's exact peak ``bea.predicted_peak``,
which the measured peaks follow (both checked, with their bounds, in tests/test_sweep.py). A
non-geometric method has no such nearby rotor: Heun's free oscillation grows (every point is
lifted, the resonance smeared), the extrapolation method's decays (a damped, lower, wider
peak), and both move it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core import bea
from ..core.exact import exact_solution
from ..core.forcing import unbalance
from ..core.grid import sample_times
from ..core.methods import get_method
from ..core.simulate import simulate
from ..core.systems import jeffcott
from .figure import DEFAULT_H as FIGURE_H
from .figure import DEFAULT_T as FIGURE_T

# The paper figure's h and T (georotor.paper.figure: h = 0.25 s, T = 2000 s), so that
# ``python -m georotor.paper --sweep`` shows one experiment. They shift the geometric
# resonances visibly (midpoint -0.52 %, verlet +0.26 %, exp-strang 0: its linear flow is exact)
# against a width ~ 2 pi / T = 0.0031 rad/s, and keep Heun's growth over the run readable on a
# log scale (exp(omega^4 h^3 T / 8) ~ 50).
DEFAULT_H = FIGURE_H
DEFAULT_T = FIGURE_T
DEFAULT_N = 201
METHODS = ("midpoint", "verlet", "exp-strang", "heun", "extrapolation")
_STYLE = {
    "exact": dict(color="k", lw=2.2, label="exact"),
    "midpoint": dict(color="tab:blue", lw=1.3),
    "verlet": dict(color="tab:green", lw=1.3),
    "exp-strang": dict(color="tab:purple", lw=1.3),
    "heun": dict(color="tab:red", lw=1.3, ls="-."),
    "extrapolation": dict(color="tab:orange", lw=1.3, ls="-."),
}


def peak_law(
    Omega: np.ndarray | float, omega: float, epsilon: float, m: float = 1.0,
    T: float = math.inf,
) -> np.ndarray:
    """Peak |q1| on [0, T] of the undamped unbalance response from x0 = 0 (module doc):
    2 epsilon Omega^2 / |m (omega^2 - Omega^2)| * sin(min(|Omega - omega| T / 2, pi / 2))."""
    Om = np.asarray(Omega, float)
    d = np.abs(Om - omega)
    # 2|A| sin(x) = 2 epsilon Omega^2 / (m (omega + Omega)) * sin(x) / d; before the first
    # envelope crest sin(x) / d = (T / 2) sinc(d T / 2), finite at d = 0 (linear growth)
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = 1.0 / d if math.isinf(T) else np.where(
            d * T / 2.0 < math.pi / 2.0, (T / 2.0) * np.sinc(d * T / (2.0 * math.pi)), 1.0 / d)
    return 2.0 * epsilon * Om**2 / (m * (omega + Om)) * reach


@dataclass
class ResonanceCurves:
    """Measured peaks per method (and "exact") on the Omega grid, and what predicts them."""

    Omegas: np.ndarray
    h: float
    T: float
    m: float
    k: float
    epsilon: float
    peaks: dict[str, np.ndarray] = field(default_factory=dict)
    omega_h: dict[str, float] = field(default_factory=dict)

    def predicted(self, method: str, Omegas: np.ndarray | None = None,
                  finite_T: bool = True) -> np.ndarray:
        """The backward-error law at the method's omega_h (finite T unless told)."""
        Om = self.Omegas if Omegas is None else np.asarray(Omegas, float)
        return peak_law(Om, self.omega_h[method], self.epsilon, self.m,
                        self.T if finite_T else math.inf)


def exact_peak(t: np.ndarray, m: float, k: float, c: float, Omega: float, epsilon: float,
               x0: Sequence[float] = (0.0, 0.0, 0.0, 0.0)) -> float:
    """max |q1| over the grid t of the exact unbalance response of the Jeffcott rotor from
    x0 = (q1, q2, p1, p2)."""
    f = unbalance(4, (2, 3), epsilon, Omega)
    x = exact_solution(jeffcott(m, k, c), f, np.asarray(x0, float), np.asarray(t, float))
    return float(np.abs(x[:, 0]).max())


def peak_abs_q1(method: str, h: float, T: float, Omega: float, m: float = 1.0,
                k: float = 1.0, epsilon: float = 0.1) -> float:
    """max |q1| on the grid 0, h, ..., T of one in-process run ("exact": exact_solution)."""
    if method == "exact":
        return exact_peak(sample_times(0.0, T, h), m, k, 0.0, Omega, epsilon)
    f = unbalance(4, (2, 3), epsilon, Omega)
    return float(np.abs(simulate(jeffcott(m, k, 0.0), method, h, np.zeros(4), f, T, h).x[:, 0])
                 .max())


def resonance_curves(
    h: float = DEFAULT_H,
    Omegas: Sequence[float] | np.ndarray | None = None,
    T: float = DEFAULT_T,
    methods: Sequence[str] = METHODS,
    m: float = 1.0,
    k: float = 1.0,
    epsilon: float = 0.1,
    on_point: Callable[[], None] | None = None,
) -> ResonanceCurves:
    """Peak |q1| over Omega for "exact" and each method (one in-process run per point;
    ``on_point`` is called after each, e.g. a progress bar's update)."""
    Om = np.linspace(0.9, 1.1, DEFAULT_N) if Omegas is None else np.asarray(Omegas, float)
    out = ResonanceCurves(Om, float(h), float(T), float(m), float(k), float(epsilon))
    r = jeffcott(m, k, 0.0)
    out.omega_h["exact"] = math.sqrt(k / m)
    for name in ("exact", *methods):
        if name != "exact":
            out.omega_h[name] = bea.omega_h(r, name, h)
        peaks = []
        for O in Om:
            peaks.append(peak_abs_q1(name, h, T, O, m, k, epsilon))
            if on_point is not None:
                on_point()
        out.peaks[name] = np.array(peaks)
    return out


def resonance_figure(out_png: str, curves: ResonanceCurves | None = None,
                     **options: Any) -> ResonanceCurves:
    """Draw the resonance picture into out_png; return the curves it shows (``curves``, or
    :func:`resonance_curves` of ``options``).

    Left: the whole Omega range, every method, log scale. Right: the resonance zoomed, exact and
    the geometric methods, each with its backward-error prediction (dashed) and omega_h (dotted).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cur = resonance_curves(**options) if curves is None else curves
    h, T, m, k, epsilon = cur.h, cur.T, cur.m, cur.k, cur.epsilon
    methods = [n for n in cur.peaks if n != "exact"]
    Om = cur.Omegas
    fine = np.linspace(Om.min(), Om.max(), 4001)  # the law is cheap: draw it smooth
    geo = [n for n in methods if get_method(n).geometric]
    w0 = cur.omega_h["exact"]
    flat = epsilon * w0 * T / (2 * m)  # the beat-limited height at resonance
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(15, 6.2), gridspec_kw={"width_ratios": [1.25, 1]})
    for name in ("exact", *methods):
        st = dict(_STYLE.get(name, {"lw": 1.2}))
        if name != "exact":
            kind = "geometric" if get_method(name).geometric else "non-geometric"
            st.setdefault("label", f"{name} ({kind}), ω_h = {cur.omega_h[name]:.4f}")
        ax1.plot(Om, cur.peaks[name], **st)
        if name == "exact":
            ax2.plot(Om, cur.peaks[name], **st)
        elif name in geo:  # measured as markers, so the dashed prediction shows through
            ax2.plot(Om, cur.peaks[name], marker="o", ms=3.5, ls="none",
                     color=st["color"], label=f"{name}: measured")
    for name in geo:
        c = _STYLE.get(name, {}).get("color")
        for ax in (ax1, ax2):
            ax.plot(fine, cur.predicted(name, fine), color=c, lw=0.9, ls="--", alpha=0.9)
        ax2.axvline(cur.omega_h[name], color=c, lw=0.8, ls=":")
    ax2.plot([], [], color="0.3", lw=0.9, ls="--",
             label="backward-error prediction at ω_h:\n"
                   "2εΩ²/|m(ω_h²−Ω²)|·sin(min(|Ω−ω_h|T/2, π/2))")
    ax2.axhline(flat, color="0.5", lw=0.8, ls="-.")
    half = 0.02 * w0
    ax2.text(w0 - 0.95 * half, flat * 1.1,
             f"beat-limited height εΩT/(2m) = {flat:.3g} m", fontsize=8, color="0.35")
    ax2.set_xlim(w0 - half, w0 + half)
    inside = (Om >= w0 - half) & (Om <= w0 + half)
    if inside.any():  # no empty decade below the zoomed curves
        low = min(float(cur.peaks[n][inside].min()) for n in ("exact", *geo))
        ax2.set_ylim(0.8 * low, 1.6 * flat)  # room above the flat top for its label
    from matplotlib.ticker import FormatStrFormatter

    for axis in (ax2.yaxis,):  # plain numbers on the short log range of the zoom
        axis.set_major_formatter(FormatStrFormatter("%g"))
        axis.set_minor_formatter(FormatStrFormatter("%g"))
    for ax in (ax1, ax2):
        ax.set_yscale("log")
        ax.set_xlabel("shaft speed Ω [rad/s]")
        ax.grid(alpha=0.3, which="both")
    ax1.set_ylabel("peak |q1| on [0, T] [m]")
    ax1.set_title("all methods: geometric (solid) keep a sharp resonance;\n"
                  "non-geometric (dash-dot) smear it (Heun: growth) or damp and move it",
                  fontsize=10)
    ax2.set_title("zoom: a geometric method resonates sharply at its own ω_h\n"
                  "(dotted), as backward error analysis predicts (dashed)", fontsize=10)
    ax1.legend(fontsize=8, loc="upper left")
    ax2.legend(fontsize=8, loc="lower center")
    fig.suptitle(f"Resonance of the unbalanced Jeffcott rotor (m = {m:g} kg, k = {k:g} N/m, "
                 f"ε = {epsilon:g} kg m, x0 = 0): h = {h:g} s for every method, T = {T:g} s, "
                 f"{len(Om)} values of Ω", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return cur
