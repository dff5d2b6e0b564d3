"""The fixed-step Radau IIA reference of models/fe/runup_reference.py (benchmarks/
runup_precision.py --tight's reference on the stiff damped model): its coefficients against
the collocation conditions and Hairer and Wanner's table, and its run-ups against scipy's
DOP853 at rtol 1e-12 on tests/test_runup_high.py's small damped model, at its order."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_runup_high import RR, _small_npz


@pytest.mark.parametrize("s", [2, 3, 4, 5])
def test_radau_iia_coefficients_are_the_collocation_method(s: int) -> None:
    """c_s = 1; B(2s - 1): sum_j b_j c_j^(k-1) = 1/k for k <= 2s - 1 (order 2s - 1, b the
    last row of a) and not for k = 2s; C(s): sum_j a_ij c_j^(k-1) = c_i^k / k for k <= s."""
    c, a = RR.radau_iia(s)
    b = a[-1]
    assert c[-1] == pytest.approx(1.0, abs=1e-15) and np.all(np.diff(c) > 0) and c[0] > 0
    for k in range(1, 2 * s):
        assert b @ c ** (k - 1) == pytest.approx(1.0 / k, abs=1e-14), k
    assert abs(b @ c ** (2 * s - 1) - 1.0 / (2 * s)) > 1e-6
    for k in range(1, s + 1):
        assert np.abs(a @ c ** (k - 1) - c ** k / k).max() <= 1e-14, k


def test_radau_iia_3_is_the_tabulated_one() -> None:
    """Hairer and Wanner, Table IV.5.6: c = (4 -+ sqrt 6)/10, 1; b = (16 -+ sqrt 6)/36, 1/9;
    a_11 = (88 - 7 sqrt 6)/360."""
    c, a = RR.radau_iia(3)
    r6 = math.sqrt(6)
    assert np.allclose(c, [(4 - r6) / 10, (4 + r6) / 10, 1.0], rtol=0, atol=1e-15)
    assert np.allclose(a[-1], [(16 - r6) / 36, (16 + r6) / 36, 1 / 9], rtol=0, atol=1e-15)
    assert a[0, 0] == pytest.approx((88 - 7 * r6) / 360, abs=1e-15)


def test_the_collocation_reference_meets_dop853_at_its_order(tmp_path) -> None:
    """The small damped model across its first resonance (40 -> 90 rad/s in 0.1 s, from
    rest): the 4-stage reference's whole q against DOP853 at rtol 1e-12 falls at its order 7
    (log2 of the ratio from h = 1e-3 to 5e-4 within 5 % of 7) and is within 1e-9 of the peak
    at h = 2.5e-4."""
    path = _small_npz(tmp_path / "damped.npz", True)
    ramp = RR.Ramp((0.0, 0.1), (40.0, 90.0))
    t = np.arange(101) * 1e-3
    ref = RR.reference(path, ramp, t, unbalance=0, rtol=1e-12, atol_q=1e-20)["q"]
    peak = np.abs(ref).max()
    errs = [np.abs(RR.collocation_reference(path, ramp, t, unbalance=0, h=h, stages=4)["q"]
                   - ref).max() / peak for h in (1e-3, 5e-4, 2.5e-4)]
    assert abs(math.log2(errs[0] / errs[1]) - 7.0) <= 0.35, errs
    assert errs[2] <= 1e-9, errs
