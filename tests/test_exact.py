"""The reference run: exact_solution against closed forms and against scipy's DOP853."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from georotor import PAPER, exact_solution, jeffcott, unbalance
from georotor.core.forcing import ExoForcing, fourier, ramp
from georotor.core.systems import LinearSystem

EPS, OM = PAPER["epsilon"], PAPER["Omega"]


def paper_closed_form(t: np.ndarray) -> np.ndarray:
    """Table data (m = k = 1, x0 = 0): q1'' + q1 = -a cos(Om t), q2'' + q2 = a sin(Om t),
    a = eps Om^2, so q1 = C (cos Om t - cos t), q2 = -C (sin Om t - Om sin t),
    C = a / (Om^2 - 1); p = q'."""
    C = EPS * OM**2 / (OM**2 - 1.0)
    q1 = C * (np.cos(OM * t) - np.cos(t))
    q2 = -C * (np.sin(OM * t) - OM * np.sin(t))
    p1 = C * (-OM * np.sin(OM * t) + np.sin(t))
    p2 = -C * OM * (np.cos(OM * t) - np.cos(t))
    return np.stack([q1, q2, p1, p2], axis=1)


def test_paper_data_matches_closed_form() -> None:
    t = np.linspace(0.0, 2000.0, 20001)
    r = jeffcott(PAPER["m"], PAPER["k"], PAPER["c"])
    x = exact_solution(r, unbalance(4, (2, 3), EPS, OM), np.zeros(4), t)
    ref = paper_closed_form(t)
    # e^{At} by eigen-decomposition carries a phase rounding of at most ~ eps * omega t
    # (2.2e-16 * 2000 = 4.4e-13) on terms of size |C| = 2.58, i.e. <= 1.1e-12 absolute
    assert np.abs(x - ref).max() <= 2e-12


def test_paper_peak_and_beat_period() -> None:
    """The figures quoted for the paper's data: peak 2 eps Om^2 / (Om^2 - 1) = 5.1505 m at
    the beat maxima, beat period 2 pi / |Om - 1| = 314.16 s."""
    peak = 2.0 * EPS * OM**2 / (OM**2 - 1.0)
    assert peak == pytest.approx(5.1505, abs=5e-5)
    assert 2.0 * math.pi / (OM - 1.0) == pytest.approx(314.16, abs=5e-3)
    # around the first beat maximum t = pi / |Om - 1| = 157.08 s, sampled finely
    t = np.linspace(140.0, 175.0, 35001)
    r = jeffcott()
    x = exact_solution(r, unbalance(4, (2, 3), EPS, OM), np.zeros(4), np.r_[0.0, t])[1:]
    # the sampled crest misses the true one by <= 1 - cos(1e-3 / 2) ~ 1.3e-7 relatively
    assert np.abs(x[:, 0]).max() == pytest.approx(peak, rel=1e-6)


def dop853(A: np.ndarray, forcing: ExoForcing, x0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """scipy's DOP853 at rtol 1e-12, atol 1e-14 (the issue's reference setting)."""
    sol = solve_ivp(lambda s, x: A @ x + forcing(s), (t[0], t[-1]), x0, method="DOP853",
                    t_eval=t, rtol=1e-12, atol=1e-14)
    assert sol.success
    return sol.y.T


def _case_paper():
    return jeffcott().A, unbalance(4, (2, 3), EPS, OM), np.zeros(4), np.linspace(0, 400, 801)


def _case_damped_fourier():
    # damped rotor, x0 != 0, constant + two harmonics (k = 2), started at t0 = 3 s
    r = jeffcott(m=2.0, k=3.0, c=0.3)
    f = fourier(4, (2, 3), 0.7, a0=[0.2, -0.1], cos=([1.0, 0.5], [0.3, 0.0]),
                sin=([0.0, -0.4], [0.2, 0.1]))
    return r.A, f, np.array([0.3, -0.2, 0.1, 0.5]), np.linspace(3.0, 60.0, 571)


def _case_ramp():
    # a linearly extrapolated input: exact_solution's augmented-exponential branch
    r = jeffcott(k=2.0)
    f = ExoForcing(4, (2, 3), (ramp([0.5, -0.2], [0.05, 0.02]),))
    return r.A, f, np.array([1.0, 0.0, 0.0, 0.5]), np.linspace(0.0, 40.0, 41)


def _case_general():
    # a general linear system (not a rotor, not in sp(4)) with harmonic forcing
    A = np.array([[-0.1, 1.0, 0.2, 0.0], [-1.0, -0.1, 0.0, 0.3],
                  [0.0, 0.0, -0.2, 2.0], [0.1, 0.0, -2.0, -0.2]])
    f = unbalance(4, (0, 3), 0.5, 1.3)
    return LinearSystem(A).A, f, np.array([0.0, 1.0, 0.0, -1.0]), np.linspace(0.0, 50.0, 501)


@pytest.mark.parametrize("case", [_case_paper, _case_damped_fourier, _case_ramp, _case_general],
                         ids=["paper", "damped-fourier-t0", "ramp", "general-A"])
def test_exact_agrees_with_dop853(case) -> None:
    A, f, x0, t = case()
    x = exact_solution(LinearSystem(A), f, x0, t)
    ref = dop853(A, f, x0, t)
    # DOP853 at rtol 1e-12 accumulates ~1e-12 per unit of relative error over these spans;
    # the issue asks for agreement to 1e-9 relative to the solution's size
    assert np.abs(x - ref).max() <= 1e-9 * np.abs(ref).max()


def test_initial_value_is_kept() -> None:
    A, f, x0, t = _case_damped_fourier()
    x = exact_solution(LinearSystem(A), f, x0, t)
    assert np.abs(x[0] - x0).max() <= 1e-14
