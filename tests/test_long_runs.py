"""Long runs (issue 23, the attack's class "1e6-step runs"): many communication steps, checked
against closed forms, so that a clock that drifts, a state that creeps or an invariant that
leaks shows.

The bounds are rounding work, not tuning: a substep rounds its state by a few eps (relative),
and N substeps by at most N times that (docs/reliability.md, "Long steps": an accepted step of
rounding work W is accurate to 2 W eps)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmuhelp import InProcess

EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, InProcess]:
    where = tmp_path_factory.mktemp("md")
    return {m: InProcess(m, where) for m in ("JeffcottRotor", "UnbalanceForcing")}


def test_a_long_midpoint_run_keeps_its_energy_and_its_modified_frequency(fmus) -> None:
    """The free undamped Jeffcott rotor (m = k = 1, epsilon = 0) under the implicit midpoint
    rule, n steps of H = 10 h. The midpoint rule preserves quadratic invariants, so the energy
    changes by rounding only; and on q'' = -q it is the Cayley rotation by 2 atan(h / 2) a
    substep (the closed form of its modified frequency), so q1 after N substeps is
    A cos(2 N atan(h / 2)) up to the rounding of N substeps."""
    n, H, h, A = 20_000, 0.1, 0.01, 1e-3
    substeps = n * round(H / h)
    with fmus["JeffcottRotor"].instance() as inst:
        inst.init(method="midpoint", epsilon=0.0, Omega=0.0, c=0.0, h=h, q1=A)
        (e0,) = inst.get("energy")
        for i in range(n):
            inst.slave.doStep(i * H, H)
        q1, q2, p1, p2 = inst.get("q1", "q2", "p1", "p2")
        (e1,) = inst.get("energy")
        t = inst.slave.getRealStatus(2)  # fmi2LastSuccessfulTime
    assert e0 == pytest.approx(A * A / 2, rel=4 * EPS)
    assert abs(e1 - e0) <= 4 * substeps * EPS * e0, (e1 - e0) / e0
    angle = 2 * substeps * math.atan(h / 2)
    bound = 4 * substeps * EPS * A
    assert abs(q1 - A * math.cos(angle)) <= bound and abs(p1 + A * math.sin(angle)) <= bound
    assert q2 == 0.0 and p2 == 0.0  # the other axis is never excited, not even by rounding
    assert abs(t - n * H) <= 4 * math.ulp(n * H), t


def test_a_long_run_of_the_forcing_keeps_the_masters_clock(fmus) -> None:
    """UnbalanceForcing over n steps of fmpy's clock t0 + i H: its force after each step is the
    closed form at the master's time, so the clock neither drifts nor rounds away (each output
    within a few ulps of the angle times the force's size)."""
    n, H, eps, Omega, t0 = 100_000, 1e-3, 0.1, 1.02, 1e3
    times = t0 + H * np.arange(1, n + 1)
    with fmus["UnbalanceForcing"].instance() as inst:
        inst.init(start_time=t0, epsilon=eps, Omega=Omega)
        F1 = np.array([row[0] for row in inst.run(H, n, t0=t0, names=("F1",))])
    exact = -eps * Omega**2 * np.cos(Omega * times)
    bound = 8 * EPS * (Omega * times) * eps * Omega**2
    assert np.all(np.abs(F1 - exact) <= bound), np.max(np.abs(F1 - exact) / bound)
