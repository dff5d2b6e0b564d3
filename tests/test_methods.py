"""Every method of the registry: convergence order, energy behaviour, damping, stability, and
the composed (matrix power) path against the looped stepper.

References are closed forms or the exact solution (itself checked against closed forms and
scipy in test_exact.py), never the code under test.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from georotor import (
    GEOMETRIC,
    METHODS,
    PAPER,
    GeorotorError,
    exact_solution,
    jeffcott,
    simulate,
    unbalance,
)
from georotor.core.forcing import no_forcing
from georotor.core.methods import check_stable, stability_theta
from georotor.rotor.model import fastest_rate

# --- observed order ------------------------------------------------------------------
# A forced oscillator away from resonance: m = k = 1 (omega = 1), unbalance forcing at
# OM = 3 rad/s with a = eps OM^2, x0 = (1, 0, 0, 0.5), error at T = 2 s (short: no phase
# error accumulates, so the error stays far above round-off even for order 8).
OM, EPS, T_ORD = 3.0, 0.1, 2.0
X0 = np.array([1.0, 0.0, 0.0, 0.5])
EPS_F = float(np.finfo(float).eps)

# Coarse step per nominal order: the pair (h, h/2) lies in the asymptotic regime (the next
# term of the error expansion changes the ratio by < 3 %, found by scanning h = 1/2 ... 1/256
# for every method on this problem) and h/2 keeps the error >= 1e-13, i.e. >= 30 times the
# round-off floor of these runs (1e-15 .. 1e-14, the error level where refining stops helping).
H_COARSE = {2: 1 / 16, 4: 1 / 32, 6: 1 / 8, 8: 1 / 4}


def forced_closed_form(t: float) -> np.ndarray:
    """q1'' + q1 = -a cos(OM t), q2'' + q2 = a sin(OM t), q(0) = (1, 0), q'(0) = (0, 0.5):
    q1 = cos t + a/(OM^2 - 1) (cos OM t - cos t), q2 = 0.5 sin t + a/(1 - OM^2) (sin OM t -
    OM sin t); p = q' (m = 1)."""
    a = EPS * OM**2
    c = a / (OM**2 - 1.0)
    q1 = math.cos(t) + c * (math.cos(OM * t) - math.cos(t))
    p1 = -math.sin(t) + c * (-OM * math.sin(OM * t) + math.sin(t))
    q2 = 0.5 * math.sin(t) - c * (math.sin(OM * t) - OM * math.sin(t))
    p2 = 0.5 * math.cos(t) - c * OM * (math.cos(OM * t) - math.cos(t))
    return np.array([q1, q2, p1, p2])


def final_error(method: str, h: float) -> float:
    """max-norm error at T_ORD of the looped stepper (every substep run)."""
    r = jeffcott()
    run = simulate(r, method, h, X0, unbalance(4, (2, 3), EPS, OM), T_ORD, T_ORD, compose=False)
    return float(np.abs(run.x[-1] - forced_closed_form(T_ORD)).max())


def free_error(method: str, h: float, T: float = 8.0) -> float:
    """max-norm error at T of the unforced oscillator from x0 = (1, 0, 0, 0.5): cos/sin."""
    r = jeffcott()
    run = simulate(r, method, h, X0, no_forcing(4), T, T, compose=False)
    exact = np.array([math.cos(T), 0.5 * math.sin(T), -math.sin(T), 0.5 * math.cos(T)])
    return float(np.abs(run.x[-1] - exact).max())


@pytest.mark.parametrize("method", [m for m in METHODS if math.isfinite(METHODS[m].order)])
def test_observed_order_equals_nominal(method: str) -> None:
    p = METHODS[method].order
    if p == 10:
        # Order 10 on the forced problem is asymptotic only below round-off (ratio 1.11 * 2^10
        # at h = 1/2 -> 1/4, the last pair above it). On the free oscillator over T = 8 the
        # pair h = 1, 1/2 is asymptotic (errors 3.6e-9, 3.5e-12: far above round-off).
        e1, e2 = free_error(method, 1.0), free_error(method, 0.5)
    else:
        h = H_COARSE[p]
        e1, e2 = final_error(method, h), final_error(method, h / 2)
    assert e2 >= 1e-13, f"{method}: error {e2:.2e} too close to round-off"
    ratio = e1 / e2
    # the criterion: the error ratio under halving h within 5 % of 2^p
    assert abs(ratio / 2**p - 1.0) <= 0.05, f"{method}: ratio {ratio:.4g}, 2^p = {2**p}"


@pytest.mark.parametrize("h", [2.0, 0.5, 1 / 16, 1 / 256])
def test_exact_flow_has_no_truncation_error(h: float) -> None:
    """``exact`` (order inf): at every h, looped and composed, the error against the closed
    form is round-off, at most 2 W eps with W = N max(1, h rho) the rounding work of its N
    steps (rho: the system's fastest rate and the forcing's OM; model.ROUNDING_WORK_MAX). A
    method of finite order p would show C h^p instead (2nd order at h = 2: of order 1)."""
    r = jeffcott()
    f = unbalance(4, (2, 3), EPS, OM)
    N = round(T_ORD / h)
    W = N * max(1.0, h * max(fastest_rate(r), OM))
    for compose in (False, True):
        run = simulate(r, "exact", h, X0, f, T_ORD, h, compose=compose)
        err = float(np.abs(run.x[-1] - forced_closed_form(T_ORD)).max())
        assert err <= 2 * W * EPS_F, (compose, err, W)
    assert METHODS["exact"].geometric and not METHODS["exact"].explicit


# --- unforced energy ------------------------------------------------------------------
H_E, T_E = 0.25, 2000.0  # theta = omega h = 0.25; 8000 steps
X0_E = np.array([1.0, 0.0, 0.0, 0.5])

# Methods whose step for the unforced problem conserves E = |x|^2 / 2 exactly in exact
# arithmetic, so only round-off remains: Gauss collocation conserves every quadratic
# invariant (Hairer-Lubich-Wanner, GNI IV.2.1), and the exp-* splittings reduce, without
# forcing, to products of exact flows e^{s A} with sum(s) = h, i.e. to e^{hA}, the exact
# flow itself.
EXACT_ENERGY = {"midpoint", "gauss4", "exact"} | {m for m in METHODS if m.startswith("exp-")}
# Round-off bound for those: per step |det|/norm of R is off by ~ a few eps, so over
# N = 8000 steps E drifts by <= ~ 2 N * 10 eps = 3.5e-11 (measured <= 2.7e-12).
ROUNDOFF_E = 1e-10


def unforced_energy(method: str, h: float = H_E, T: float = T_E) -> np.ndarray:
    r = jeffcott()
    run = simulate(r, method, h, X0_E, no_forcing(4), T, h)
    return r.energy(run.x.T)


# sofspa10's energy error at theta = 0.25 (~ theta^10) lies below round-off, which then
# random-walks (4e-13 -> 4e-12); at theta = 1 (its stability limit is 5.97) it is 1.9e-9,
# far above round-off, so the boundedness is visible there.
H_ENERGY = {"sofspa10": 1.0}


@pytest.mark.parametrize("method", GEOMETRIC)
def test_geometric_energy_error_is_bounded(method: str) -> None:
    h = H_ENERGY.get(method, H_E)
    E = unforced_energy(method, h)
    E0 = E[0]
    err = np.abs(E - E0) / E0
    n200 = int(round(200.0 / h))
    short, long_ = err[: n200 + 1].max(), err.max()
    if method in EXACT_ENERGY:
        assert long_ <= ROUNDOFF_E
    else:
        # bounded: the error over [0, 2000] is within 5 % of that over [0, 200] (issue)
        assert long_ <= 1.05 * short, f"{method}: {short:.3e} -> {long_:.3e}"


def _stability_function(method: str, z: complex) -> complex:
    """Closed-form stability functions R(z) of the non-geometric Runge-Kutta methods."""
    if method == "heun":  # explicit trapezoid: 1 + z + z^2 / 2
        return 1 + z + z * z / 2
    if method == "extrapolation":  # T22 = 2 (implicit Euler h/2)^2 - implicit Euler h
        return 2 / (1 - z / 2) ** 2 - 1 / (1 - z)
    if method == "sdirk2":  # stiffly accurate SDIRK: (1 + (1 - 2 g) z) / (1 - g z)^2
        g = 1 - math.sqrt(2) / 2
        return (1 + (1 - 2 * g) * z) / (1 - g * z) ** 2
    raise KeyError(method)


@pytest.mark.parametrize("method,grows", [("heun", True), ("extrapolation", False),
                                          ("sdirk2", False)])
def test_non_geometric_energy_grows_or_decays(method: str, grows: bool) -> None:
    E = unforced_energy(method)
    n = np.arange(len(E))
    # m = k = 1: each coordinate pair sees the skew matrix [[0, 1], [-1, 0]], a normal
    # matrix, so a Runge-Kutta step scales |x| by exactly |R(i theta)| per step and
    # E_n = E_0 |R(i theta)|^(2n)
    rho2 = abs(_stability_function(method, 1j * H_E)) ** 2
    expected = E[0] * rho2**n
    assert np.abs(E / expected - 1.0).max() <= 1e-9  # round-off over 8000 steps: ~1e-12
    n200 = int(round(200.0 / H_E))
    err = np.abs(E - E[0]) / E[0]
    if grows:
        assert rho2 > 1 and E[-1] > E[0] and err.max() > 1.05 * err[: n200 + 1].max()
    else:
        assert rho2 < 1 and np.all(np.diff(E) < 0.0)


# --- composed path ----------------------------------------------------------------------
@pytest.mark.parametrize("method", ["verlet", "exp-strang", "midpoint", "blanes-moan4",
                                    "kahan-li8", "rk4", "heun", "extrapolation"])
def test_compose_equals_loop(method: str) -> None:
    r = jeffcott()
    f = unbalance(4, (2, 3), PAPER["epsilon"], PAPER["Omega"])
    a = simulate(r, method, 0.1, np.zeros(4), f, 200.0, 1.0, compose=True)
    b = simulate(r, method, 0.1, np.zeros(4), f, 200.0, 1.0, compose=False)
    np.testing.assert_array_equal(a.t, b.t)
    # the same map, different rounding: 2000 steps near resonance (measured <= 1.2e-13)
    assert np.abs(a.x - b.x).max() <= 1e-12 * np.abs(b.x).max()


@pytest.mark.parametrize("method", ["exact", "exp-strang", "midpoint", "rk4"])
@pytest.mark.parametrize("t_end", [200.0, 7.0, 1.0])
def test_outputs_in_blocks_equal_the_composed_run(method: str, t_end: float) -> None:
    """simulate with outputs (y = C x of b points at a time, from the rows C Phi^1 .. C Phi^b)
    is simulate's composed run seen through C: the same map, different rounding (2000, 70
    and 10 points: full blocks, a partial last block, one point a block)."""
    r = jeffcott(c=0.01)
    f = unbalance(4, (2, 3), PAPER["epsilon"], PAPER["Omega"])
    x0 = np.array([0.1, 0.0, 0.0, 0.2])
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 2.0], [0.3, 0.0, 1.0, 0.0]])
    a = simulate(r, method, 0.05, x0, f, t_end, 0.1, outputs=C)
    b = simulate(r, method, 0.05, x0, f, t_end, 0.1)
    np.testing.assert_array_equal(a.t, b.t)
    y = b.x @ C.T
    assert a.x.shape == y.shape and a.h == b.h
    assert np.abs(a.x - y).max() <= 1e-12 * np.abs(y).max()


# --- damping -------------------------------------------------------------------------
def test_damped_verlet_keeps_order_two() -> None:
    """c > 0: verlet wraps the exact damping flow around kick-drift-kick (symmetric)."""
    r = jeffcott(c=0.2)
    f = unbalance(4, (2, 3), EPS, OM)
    ref = exact_solution(r, f, X0, np.array([0.0, T_ORD]))[1]
    e = [np.abs(simulate(r, "verlet", h, X0, f, T_ORD, T_ORD, compose=False).x[-1] - ref).max()
         for h in (1 / 16, 1 / 32)]
    assert abs(e[0] / e[1] / 4.0 - 1.0) <= 0.05


@pytest.mark.parametrize("c", [0.05, 0.2])
def test_damped_verlet_energy_decays_like_exact(c: float) -> None:
    """The energy follows the exact decay with an O(h^2) relative error uniform over
    [0, 100] s (no drift of its own): the error halves twice under halving h."""
    r = jeffcott(c=c)
    nf = no_forcing(4)
    devs = []
    for h in (0.1, 0.05):
        run = simulate(r, "verlet", h, X0_E, nf, 100.0, 0.1)
        E_ex = r.energy(exact_solution(r, nf, X0_E, run.t).T)
        devs.append(np.abs(r.energy(run.x.T) / E_ex - 1.0).max())
    # 2^2 within 10 %: the max over t of an oscillating error, sampled on a 0.1 s grid
    assert abs(devs[0] / devs[1] / 4.0 - 1.0) <= 0.10
    # and small: below theta^2 = 0.01, a few times verlet's undamped relative energy
    # oscillation theta^2/4 / (1 - theta^2/4) (measured 0.0027 at c = 0.05, 0.0068 at 0.2)
    assert devs[0] <= 0.1**2


# --- stability -----------------------------------------------------------------------
def test_stability_theta_closed_forms() -> None:
    # Stormer-Verlet: |tr R| = |2 - theta^2| <= 2 iff theta <= 2.
    assert stability_theta("verlet") == pytest.approx(2.0, abs=1e-9)
    # RK4: |R(i theta)|^2 = 1 - theta^6/72 + theta^8/576 <= 1 iff theta^2 <= 8.
    assert stability_theta("rk4") == pytest.approx(2.0 * math.sqrt(2.0), abs=1e-9)
    # implicit and exact-flow methods: no limit
    assert math.isinf(stability_theta("midpoint"))
    assert math.isinf(stability_theta("exp-strang"))


def test_check_stable_names_h_and_the_limit() -> None:
    r = jeffcott(k=4.0)  # omega = 2 rad/s: verlet is stable for h < 2 / 2 = 1 s
    check_stable("verlet", r, 0.99)
    with pytest.raises(GeorotorError) as info:
        check_stable("verlet", r, 1.2)
    assert info.value.variable == "h"
    msg = str(info.value)
    assert "1.2" in msg
    # the limit is the last "<number> s" of the message (wording free, the number is not)
    limit = float(re.findall(r"(\d+(?:\.\d*)?(?:e[+-]?\d+)?) s\b", msg)[-1])
    assert limit == pytest.approx(1.0, rel=1e-6)
    check_stable("midpoint", r, 100.0)  # implicit: never refused
