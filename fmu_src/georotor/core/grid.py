"""Time grids, in one convention for every part of georotor.

* :func:`count_steps`: how many steps of at most ``step`` cover a span (a communication step
  divided into substeps of at most h, a run divided into communication steps);
* :func:`sample_times`: the output times of an in-process run (georotor.simulate and the
  exact solutions compared with it);
* :class:`Grid`: the communication points of a fixed-step run, t_k = start + k H computed
  exactly and rounded once, the last one clipped to stop (the masters: georotor.host.cosim and
  the sweeps).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

# A span of k steps computed in floating point (k H rounded, a difference of grid points)
# divided by the step comes out a few ulps (~1e-16 relative each) above k: that is k steps,
# not k + 1. 1e-12 relative allows thousands of ulps and is far below any real remainder; a
# substep longer than h by 1e-12 relative is no accuracy or stability concern.
SLACK = 1e-12


def count_steps(span: float, step: float) -> int:
    """ceil(span / step) with the relative SLACK: span = k step gives exactly k (at least 1)."""
    return max(1, math.ceil(span / step * (1.0 - SLACK)))


def sample_times(t0: float, t_end: float, dt: float) -> np.ndarray:
    """t0 + k dt for k = 0..n, n = (t_end - t0) / dt rounded to the nearest integer (a span
    of a whole number of dt up to rounding; an output step that does not divide the span
    ends at the nearest multiple)."""
    return t0 + dt * np.arange(int(round((t_end - t0) / dt)) + 1)


class Grid:
    """Communication points t_k = start + k H (k = 0..n), exact in rational arithmetic on the
    decimal values of start and H, rounded once; t_n = stop (a shorter last step if the span
    is not a multiple of H).

    An FMU is stepped from t_k by h_k = t_k+1 - t_k: the difference of neighbouring doubles is
    exact (Sterbenz's lemma, 0 <= t_k <= t_k+1 <= 2 t_k), so an FMU that adds up its steps
    stays on the grid. This is what libcosim does with its integer-nanosecond clock, so for an
    H that is a whole number of nanoseconds both give the FMUs the same doubles.
    """

    def __init__(self, start: float, stop: float, H: float) -> None:
        self.n = count_steps(stop - start, H)
        self._start, self._stop = Fraction(repr(start)), Fraction(repr(stop))
        self._H = Fraction(repr(H))
        # the last few t_k: a master asks for t_k and t_k+1 at every step (the rational
        # arithmetic costs microseconds a point)
        self._recent: dict[int, float] = {}

    def _exact(self, k: int) -> Fraction:
        return self._stop if k >= self.n else min(self._start + k * self._H, self._stop)

    def point(self, k: int, j: int = 0, parts: int = 1) -> float:
        """t_k, or the j-th of ``parts`` equal sub-points of [t_k, t_k+1]."""
        if j == parts:
            k, j = k + 1, 0
        if not j:
            recent = self._recent
            t = recent.get(k)
            if t is None:
                if len(recent) >= 4:
                    recent.clear()
                t = recent[k] = float(self._exact(k))
            return t
        t = self._exact(k)
        return float(t + (self._exact(k + 1) - t) * Fraction(j, parts))

    def points(self) -> list[float]:
        return [self.point(k) for k in range(self.n + 1)]
