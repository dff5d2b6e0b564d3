"""The sixth-order run-up method runup-6 (georotor.rotor.runup_methods, issue 22: runup-4
composed as Suzuki's five substeps), each property against an independent reference: scipy's
DOP853 at rtol 1e-12 on the monolithic run-up equation read straight from the .npz
(models/fe/runup_reference.py), the composed Pade (2,2) maps computed densely, the stability
function's closed form, the exact eigenvalues of the constant-speed system and the states
stepped back. The small models are tests/test_runup_high.py's, as are the tests both
higher-order rows share (the composed map at constant speed, the stiff overdamped modes,
symmetry, FERotor's method parameter, the memory estimate, state continuation: parametrized
over runup-4 and runup-6 there). (No test of the energy balance
integrated from the states, as runup-4 has: a sixth-order quadrature of dE/dt over the states
errs as much as the method on these runs, the reference's states giving the same defect.)
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_runup_high import RR, _core, _grid_npz, _run, _small_npz

from georotor.errors import GeorotorError
from georotor.rotor import fedata
from georotor.rotor.runup_methods import PADE22, SUZUKI6, HighOrderRunup, get_runup_method

EPS = np.finfo(float).eps
RAMP = RR.Ramp((0.0, 0.1), (40.0, 90.0))  # 40 -> 90 rad/s in 0.1 s: the first resonance
H, NSTEPS = 8e-4, 125  # communication steps over the ramp (the reference's samples)


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> dict:
    d = tmp_path_factory.mktemp("small6")
    out = {k: _small_npz(d / f"{k}.npz", k == "damped") for k in ("undamped", "damped")}
    out["grid"] = _grid_npz(d / "grid.npz")
    return out


def _stability(z: complex) -> complex:
    """runup-6's map of x' = lambda x at constant speed, z = h lambda, from the table: each
    stage g is runup-4's R(g z / 2)^2 (R = Pade (2,2))."""
    out = 1.0 + 0j
    for g in get_runup_method("runup-6").composition:
        out *= PADE22(g * z / 2) ** 2
    return out


def test_the_row() -> None:
    """runup-6 is runup-4's factors composed: order 6, stages summing to the substep, Suzuki's
    condition 4 g^5 + (1 - 4 g)^5 = 0 (the odd fifth-order error term of the symmetric
    runup-4 cancels), every stage inside the substep (W never leaves [W_n, W_n+1]); its
    stability function matches exp(z) to O(z^7): the error falls by 2^7 a halving of z (within
    0.5 at z = 0.6: the next term, z^9, is odd too, a symmetric method's)."""
    m, m4 = get_runup_method("runup-6"), get_runup_method("runup-4")
    assert m.order == 6 and (m.nodes, m.factors, m.approximant) == (m4.nodes, m4.factors,
                                                                      m4.approximant)
    assert m.composition == SUZUKI6 and sum(SUZUKI6) == pytest.approx(1.0, abs=1e-15)
    assert abs(sum(g ** 5 for g in SUZUKI6)) <= 1e-15
    assert SUZUKI6 == SUZUKI6[::-1] and min(SUZUKI6) < 0.0
    for off, g in m.stages:
        assert 0.0 <= min(off, off + g) and max(off, off + g) <= 1.0 + 1e-15
    e = [abs(_stability(z) - np.exp(z)) for z in (0.6, 0.3)]
    assert abs(math.log2(e[0] / e[1]) - 7.0) <= 0.5, e


def test_the_stability_function_grows_only_near_its_poles() -> None:
    """The negative stage puts poles of R(g z / 2) in the left half-plane at z = 2 c / g (c the
    Pade poles, on the rays of damping ratio sqrt(3)/2): |R6| <= 1 on the negative real axis
    (every overdamped mode, h lambda to -1e9) and on rays of damping ratio 0.1 .. 0.99 off a
    sliver of 1e-4 around sqrt(3)/2, where it exceeds 1 near the pole (what the module doc
    says; not A-stable): within 1e-5 of the pole |R6| > 10."""
    x = -np.geomspace(1e-3, 1e9, 20001)
    assert np.abs(_stability(x)).max() <= 1.0 + 1e-12
    r = np.geomspace(1e-2, 1e5, 20001)
    for zeta in (0.1, 0.5, 0.8, 0.86, 0.8659, 0.8662, 0.87, 0.95, 0.99):
        z = r * np.exp(1j * (math.pi - math.acos(zeta)))
        assert np.abs(_stability(z)).max() <= 1.0 + 1e-12, zeta
    pole = 2 * PADE22.poles[0] / SUZUKI6[2]
    assert pole.real < 0 and abs(_stability(pole * (1 + 1e-5))) > 10.0


def _errors(path: Path, method: str, ref: dict | None = None) -> tuple[list[float], dict]:
    """``method``'s probe errors (node 1, max / peak) at h = H and H/2 over RAMP (unbalance at
    node 0) against DOP853 at rtol 1e-12 (``ref``: the reference made before)."""
    if ref is None:
        ref = RR.reference(path, RAMP, np.arange(NSTEPS + 1) * H, unbalance=0, rtol=1e-12,
                           atol_q=1e-20)
    fe = fedata.load(path)
    dofs = (fe.dof(1, 0), fe.dof(1, 1))
    want = ref["q"][1:][:, list(dofs)]
    errs = []
    for h in (H, H / 2):
        y = _run(_core(fe, method, h, W0=40.0), RAMP, H, NSTEPS, dofs)
        errs.append(float(np.abs(y - want).max() / np.abs(want).max()))
    return errs, ref


def test_observed_order_is_six_against_dop853(small) -> None:
    """Across the small model's first resonance (acceleration 500 rad/s^2, damped): the error
    against DOP853 (rtol 1e-12) falls by 2^6 from h = 8e-4 to 4e-4 (observed order within 5 %
    of 6), and at 4e-4 it is below runup-4's at a quarter of that step."""
    errs, ref = _errors(small["damped"], "runup-6")
    order = math.log2(errs[0] / errs[1])
    assert abs(order - 6.0) <= 0.3, (errs, order)
    assert errs[1] > 1e-11, errs  # (a hundred times the reference's own error, 1e-13)
    fe = fedata.load(small["damped"])
    dofs = (fe.dof(1, 0), fe.dof(1, 1))
    y4 = _run(_core(fe, "runup-4", H / 8, W0=40.0), RAMP, H, NSTEPS, dofs)
    want = ref["q"][1:][:, list(dofs)]
    assert errs[1] < float(np.abs(y4 - want).max() / np.abs(want).max())


def test_across_grid_speeds_the_order_stays_six(small, monkeypatch) -> None:
    """The model with speed-tabulated bearings (K(W), C(W) kinked at four grid speeds inside
    the ramp): the substep is cut where W meets a grid speed and each piece composed (its
    stages stay inside it), so the observed order stays within 5 % of 6 from h = 8e-4 to
    4e-4, and the error is below a tenth of what the same steps make uncut."""
    errs, ref = _errors(small["grid"], "runup-6")
    order = math.log2(errs[0] / errs[1])
    assert abs(order - 6.0) <= 0.3, (errs, order)
    monkeypatch.setattr(HighOrderRunup, "crossings", lambda self, *args: [])
    uncut = _errors(small["grid"], "runup-6", ref)[0]
    assert errs[0] < 0.1 * uncut[0] and errs[1] < 0.1 * uncut[1], (errs, uncut)


def test_bad_input_is_refused_as_for_runup4(small) -> None:
    """An unknown row names the parameter and lists runup-6; a NaN speed input and a model
    above the dense size are refused naming the variable, the state unchanged."""
    from georotor.rotor.runup_methods import make_runup
    from georotor.rotor.sparse import DENSE_MAX_STATES

    with pytest.raises(GeorotorError, match="runup-6") as err:
        get_runup_method("runup-7")
    assert err.value.variable == "method"
    fe = fedata.load(small["damped"])
    core = _core(fe, "runup-6", 1e-4, W0=40.0)
    core.advance(1e-4, None, *RAMP.state(0.0))
    x = core.x.copy()
    with pytest.raises(GeorotorError, match="phi_dot"):
        core.advance(1e-4, None, 0.0, math.nan, 500.0)
    assert np.array_equal(core.x, x)

    class Big:  # (only the size is read before the refusal)
        ndof = DENSE_MAX_STATES // 2 + 1

    with pytest.raises(GeorotorError, match="dense") as err:
        make_runup("runup-6", Big(), None, None, 1e-4, (0, 1), ())
    assert err.value.variable == "method"
