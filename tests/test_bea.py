"""Backward error analysis: symplecticity, modified frequencies, the modified system's
sub-algebra, the sub-algebra of the paper's problem, and the predicted peak."""

from __future__ import annotations

import math

import numpy as np
import pytest

from georotor import GEOMETRIC, NON_GEOMETRIC, PAPER, jeffcott, unbalance
from georotor.core import bea
from georotor.core.forcing import ExoForcing, fourier, harmonic, ramp, sub_algebra
from georotor.core.systems import in_sp

EPS, OM = PAPER["epsilon"], PAPER["Omega"]


def paper_forcing() -> ExoForcing:
    return unbalance(4, (2, 3), EPS, OM)


# --- symplecticity of the one-step map (Jeffcott, c = 0, h = 0.1) ---------------------
@pytest.mark.parametrize("method", GEOMETRIC)
def test_geometric_one_step_map_is_symplectic(method: str) -> None:
    R = bea.one_step_matrix(jeffcott(), method, 0.1)
    assert bea.symplecticity_defect(R) <= 1e-13  # the bound (round-off level)


def _rho2(method: str, theta: float) -> float:
    """|R(i theta)|^2 from the closed-form stability functions."""
    z = 1j * theta
    if method == "heun":
        R = 1 + z + z * z / 2
    elif method == "rk4":
        R = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
    elif method == "extrapolation":
        R = 2 / (1 - z / 2) ** 2 - 1 / (1 - z)
    else:  # sdirk2, gamma = 1 - sqrt(2)/2
        g = 1 - math.sqrt(2) / 2
        R = (1 + (1 - 2 * g) * z) / (1 - g * z) ** 2
    return abs(R) ** 2


@pytest.mark.parametrize("method", ["heun", "rk4", "extrapolation", "sdirk2"])
def test_non_geometric_one_step_map_is_not_symplectic(method: str) -> None:
    R = bea.one_step_matrix(jeffcott(), method, 0.1)
    d = bea.symplecticity_defect(R)
    assert d >= 1e-9  # the bound
    # m = k = 1: R acts on each (q_i, p_i) as a scalar times a rotation, so
    # R^T J R = det(R) J and the defect is exactly ||R(i theta)|^2 - 1|
    assert d == pytest.approx(abs(_rho2(method, 0.1) - 1.0), rel=1e-6)


def test_non_geometric_methods_are_the_papers_comparators() -> None:
    assert set(NON_GEOMETRIC) == {"heun", "rk4", "extrapolation", "sdirk2"}


# --- modified frequencies --------------------------------------------------------------
@pytest.mark.parametrize("m,k", [(1.0, 1.0), (2.0, 3.0), (0.5, 4.0)])
@pytest.mark.parametrize("theta", [0.05, 0.3, 1.0, 1.9])
def test_omega_h_closed_forms(m: float, k: float, theta: float) -> None:
    """omega_h read off R against (2/h) asin(omega h/2) (verlet), (2/h) atan(omega h/2)
    (midpoint): both from the exact one-step maps of the harmonic oscillator."""
    r = jeffcott(m, k)
    w = math.sqrt(k / m)
    h = theta / w
    wv, dv = bea.modified_frequencies(r, "verlet", h)
    wm, dm = bea.modified_frequencies(r, "midpoint", h)
    # eigenvalue angles are accurate to ~1e-15 absolute; /h relative to omega_h: 1e-12
    np.testing.assert_allclose(wv, 2 / h * math.asin(w * h / 2), rtol=1e-12)
    np.testing.assert_allclose(wm, 2 / h * math.atan(w * h / 2), rtol=1e-12)
    assert np.abs(dv).max() <= 1e-12 and np.abs(dm).max() <= 1e-12  # no numerical damping
    assert bea.omega_h(r, "verlet", h) == pytest.approx(2 / h * math.asin(w * h / 2), rel=1e-12)


def test_exact_omega_h_and_paper_beat_period() -> None:
    r = jeffcott()
    assert bea.omega_h(r, "exact", 0.25) == pytest.approx(1.0, rel=1e-13)
    assert bea.beat_period(OM, 1.0) == pytest.approx(2 * math.pi / 0.02, rel=1e-12)  # 314.16 s
    assert math.isinf(bea.beat_period(1.0, 1.0))


# --- the modified system and its sub-algebra --------------------------------------------
@pytest.mark.parametrize("method", GEOMETRIC)
def test_geometric_modified_system_stays_in_the_sub_algebra(method: str) -> None:
    ms = bea.modified_system(jeffcott(), method, 0.25, paper_forcing())
    assert ms.in_sub_algebra(), (ms.sp_defect, ms.lower_left, ms.time_defect)
    assert in_sp(bea.modified_generator(jeffcott(), method, 0.25))


@pytest.mark.parametrize("method", NON_GEOMETRIC)
def test_non_geometric_modified_system_leaves_it(method: str) -> None:
    ms = bea.modified_system(jeffcott(), method, 0.25, paper_forcing())
    assert not ms.in_sub_algebra()
    # the departure is in A_h (leaves sp(4)); the time flow stays exact for every method
    assert ms.sp_defect > 1e-6 and ms.time_defect <= 1e-12


def test_heun_modified_generator_is_not_hamiltonian() -> None:
    A_h = bea.modified_generator(jeffcott(), "heun", 0.25)
    # log|R(i theta)| / h: Heun's modified field has the anti-damping log(1 + theta^4/4)/(2h)
    # on the diagonal of each (q, p) pair, so A_h^T J + J A_h has entries of twice that
    expected = math.log(_rho2("heun", 0.25)) / (2 * 0.25)
    assert not in_sp(A_h)
    assert np.trace(A_h) == pytest.approx(4 * expected, rel=1e-9)


def test_paper_sub_algebra() -> None:
    """L_(Omega,1,0)(R^4, sp(4)): dim sp(4) = 4 * 5 / 2 = 10 (A = J S, S symmetric), the
    forcing space C_(Omega,1)(R^4) has (2k + 1) n = 3 * 4 = 12 (constant, cos, sin per
    coordinate), plus 1 for the time direction: 23."""
    r = jeffcott()
    info = sub_algebra(paper_forcing(), in_sp(r.A), 4)
    assert info["periodic"] and info["k"] == 1 and info["Omega"] == pytest.approx(OM)
    assert info["dimension"] == 10 + 12 + 1 == 23
    assert info["name"].startswith("L_(Omega,1,0)(R^4, sp(4))")


def test_other_sub_algebras() -> None:
    # damped: A leaves sp(4) -> gl(4), dim 16; two harmonics k = 2: 5 * 4 = 20
    rd = jeffcott(c=0.1)
    f2 = fourier(4, (2, 3), 0.5, cos=([1.0, 0.0], [0.0, 1.0]), sin=([0.0, 0.0], [0.0, 0.0]))
    info = sub_algebra(f2, in_sp(rd.A), 4)
    assert info["k"] == 2 and info["dimension"] == 16 + 20 + 1
    assert "gl(4)" in info["name"]
    # incommensurate frequencies (1 and sqrt 2): quasi-periodic, no single L_Omega
    fq = ExoForcing(4, (2, 3), (harmonic(1.0, [1, 0], [0, 0]), harmonic(math.sqrt(2), [0, 1],
                                                                        [0, 0])))
    assert not sub_algebra(fq, True, 4)["periodic"]
    # a ramp with a slope: polynomial forcing, not periodic
    fr = ExoForcing(4, (2, 3), (ramp([1.0, 0.0], [0.1, 0.0]),))
    assert not sub_algebra(fr, True, 4)["periodic"]


# --- predicted peak ----------------------------------------------------------------------
def test_predicted_peak_of_the_exact_flow() -> None:
    """Closed form: steady amplitude |C| = eps Om^2 / (Om^2 - 1) = 2.5752 m and the peak
    2 |C| = 5.1505 m (free and forced parts of equal size align at the beat crest)."""
    C = EPS * OM**2 / (OM**2 - 1.0)
    amp, peak = bea.predicted_peak(jeffcott(), "exact", 0.25, paper_forcing(), np.zeros(4))
    # 720 forcing phases sample the steady maximum to 1 - cos(pi/720) = 9.5e-6 relative
    assert amp == pytest.approx(C, rel=1e-5)
    assert peak == pytest.approx(2 * C, rel=1e-5)
