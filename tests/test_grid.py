"""georotor.core.grid: the one time-grid convention, against rational arithmetic done here."""

from __future__ import annotations

import random
from fractions import Fraction

from georotor.core.grid import Grid, count_steps


def exact(start: float, H: float, stop: float, k: int, n: int) -> Fraction:
    s, h, e = Fraction(repr(start)), Fraction(repr(H)), Fraction(repr(stop))
    return e if k >= n else min(s + k * h, e)


def test_points_and_sub_points_in_any_order():
    start, stop, H = 0.1, 7.35, 0.2  # a shorter last step
    g = Grid(start, stop, H)
    assert g.n == count_steps(stop - start, H) == 37
    rng = random.Random(1)
    asks = [(k, j, parts) for k in range(g.n) for parts in (1, 3) for j in range(parts + 1)]
    rng.shuffle(asks)
    for k, j, parts in asks + asks[::-1]:  # every point asked more than once, out of order
        t0, t1 = exact(start, H, stop, k, g.n), exact(start, H, stop, k + 1, g.n)
        assert g.point(k, j, parts) == float(t0 + (t1 - t0) * Fraction(j, parts)), (k, j, parts)
    assert g.points() == [float(exact(start, H, stop, k, g.n)) for k in range(g.n + 1)]
    assert g.point(g.n) == stop and g.point(g.n - 1, 1, 1) == stop
