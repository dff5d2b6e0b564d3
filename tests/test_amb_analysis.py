"""georotor.analysis.amb: the linear AMB rotor's sensitivity function and its ISO 14839-3 zone,
the digital controller's first harmonic, against independent constructions (no ROSS, no FMUs):
the closed loop assembled axis by axis with its currents as unknowns (not the isotropic
shortcut and Sherman-Morrison of the module), scipy.signal's bilinear discretization, and the
peak by a bounded scalar maximization against the grid's."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal
from scipy.optimize import minimize_scalar

from georotor.analysis.amb import ISO_ZONES, AMBRotor, iso_zone, peak, pid, pid_sampled
from georotor.build.systems import AMB_ACTUATOR, AMB_PID
from georotor.components.amb import MU0
from georotor.errors import GeorotorError

ROOT = Path(__file__).resolve().parent.parent
NPZ = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / "rotor_amb_example.npz"
SPEED = 314.16


@pytest.fixture(scope="module")
def amb() -> AMBRotor:
    return AMBRotor(NPZ, AMB_ACTUATOR, AMB_PID)


def test_iso_zones() -> None:
    """A < 3 <= B < 4 <= C < 5 <= D (9.5, 12, 14 dB); a bad peak refused by name."""
    assert [limit for limit, _ in ISO_ZONES] == [3.0, 4.0, 5.0]
    for lim, db in zip((3.0, 4.0, 5.0), (9.5, 12.0, 14.0)):
        assert 20 * math.log10(lim) == pytest.approx(db, abs=0.05)
    got = [iso_zone(v) for v in (0.0, 2.999, 3.0, 3.999, 4.0, 4.999, 5.0, 1e9)]
    assert got == ["A", "A", "B", "B", "C", "C", "D", "D"]
    for bad in (float("nan"), -1.0, float("inf")):
        with pytest.raises(GeorotorError, match="peak"):
            iso_zone(bad)


def test_sampled_controller_is_scipys_bilinear() -> None:
    """C(e^(jwH)) of the Tustin rule: scipy.signal's bilinear transform of ROSS's C(s) written
    as one rational function over s (s + n_f), evaluated by
    freqz, times the hold and the delay written out."""
    p = dict(AMB_PID, ki_pid=30.0)  # an integral term too, to exercise it
    H, d = 1e-4, 2
    kp, ki, kd, nf = p["kp_pid"], p["ki_pid"], p["kd_pid"], p["n_f"]
    # C(s) = kp + ki/s + kd nf s/(s + nf)
    #      = ((kp + kd nf) s^2 + (kp nf + ki) s + ki nf) / (s^2 + nf s)
    num, den = [kp + kd * nf, kp * nf + ki, ki * nf], [1.0, nf, 0.0]
    bz, az = signal.bilinear(num, den, fs=1 / H)
    w = np.array([3.0, 55.0, 664.0, 5000.0, 20000.0])
    _, Cz = signal.freqz(bz, az, worN=w * H)
    want = Cz * (1 - np.exp(-1j * w * H)) / (1j * w * H) * np.exp(-1j * w * d * H)
    assert np.allclose(pid_sampled(p, H, d)(w), want, rtol=1e-9)
    # and the continuous one is the same rational function
    assert np.allclose(pid(p)(w), np.polyval(num, 1j * w) / np.polyval(den, 1j * w),
                       rtol=1e-12)
    with pytest.raises(GeorotorError, match="H"):
        pid_sampled(p, 0.0, 0)
    with pytest.raises(GeorotorError, match="delay"):
        pid_sampled(p, H, 1.5)


def _closed_loop_S(amb: AMBRotor, w: float, C: complex, node: int, axis: str, ross: bool
                   ) -> complex:
    """(y + d) / d with d = 1 on (node, axis): rotor, each axis' actuator force along its unit
    vector from the actuator's constants written here (k_m, ki, ks from the parameters), the
    currents unknowns: [Z_rotor, -ki B; k_amp C k_sense B^T, I] [X; i] = [0; -k_amp C d e]."""
    a = AMB_ACTUATOR
    km = MU0 * a["nw"] ** 2 * a["ag"] * math.cos(a["alpha"]) / 4
    ki, neg = 4 * km * a["i0"] / a["g0"] ** 2, 4 * km * a["i0"] ** 2 / a["g0"] ** 3  # dF/ds
    th = a["sensors_axis_rotation"]
    n = amb.M.shape[0]
    Zr = (amb.K - w**2 * amb.M + 1j * w * (amb.C + SPEED * amb.G)).astype(complex)
    B = np.zeros((n, 4))
    cols = []
    for k, (nd, ang) in enumerate((nd, ang) for nd in (12, 43) for ang in (th, th + np.pi / 2)):
        B[4 * nd, k], B[4 * nd + 1, k] = math.cos(ang), math.sin(ang)
        cols.append((nd, "v" if ang == th else "w"))
    j = cols.index((node, axis))
    kamp, ks_ = AMB_PID["k_amp"], AMB_PID["k_sense"]
    # the magnet's stiffness: physics F = +neg s (towards the near pole); ROSS's time domain
    # F = ks (s + d) with its ks = -neg
    Zm = Zr + neg * B @ B.T if ross else Zr - neg * B @ B.T
    A = np.block([[Zm, -ki * B], [kamp * C * ks_ * B.T, np.eye(4)]])
    rhs = np.zeros(n + 4, complex)
    rhs[n + j] = -kamp * C
    if ross:
        rhs[:n] = -neg * B[:, j]
    X = np.linalg.solve(A, rhs)[:n]
    return ks_ * (B[:, j] @ X) + 1.0


@pytest.mark.parametrize("model", ["iso", "ross-time"])
def test_sensitivity_is_the_closed_loop(amb: AMBRotor, model: str) -> None:
    """S on every axis at a few frequencies, continuous and sampled, against the loop
    assembled axis by axis."""
    w = np.array([1.0, 55.0, 300.0, 664.0, 4900.0])
    for C in (pid(AMB_PID), pid_sampled(AMB_PID, 1e-4, 2)):
        S = amb.sensitivity(w, SPEED, C, model)
        cond = np.array([np.linalg.cond(amb.dynamic_stiffness(wk, SPEED, C(np.array([wk]))[0]))
                         for wk in w])
        for (node, axis), vals in S.items():
            want = [_closed_loop_S(amb, wk, C(np.array([wk]))[0], node, axis,
                                   model == "ross-time") for wk in w]
            # both solves are as good as Z's condition number allows (near 1e10 at 1 rad/s:
            # the floating rotor's rigid modes held by damping alone): 100 eps cond(Z)
            # relative to max(1, |S|) (S = 1 - a term near 1 where |S| is small)
            want = np.array(want)
            err = np.abs(vals - want) / np.maximum(1.0, np.abs(want))
            assert np.all(err < 100 * np.finfo(float).eps * cond), (node, axis, err)
    with pytest.raises(GeorotorError, match="model"):
        amb.sensitivity(w, SPEED, pid(AMB_PID), "other")


def test_the_peak_and_its_zones(amb: AMBRotor) -> None:
    """The physical loop (ks < 0) of ROSS's example has zero static stiffness (ks + ki kp = 0):
    1 + L -> 0 as w -> 0, |S| grows as 1 / w (zone D); ROSS's time-domain AMB has a bounded
    peak near 55 rad/s (node 12), which a bounded scalar maximization finds as the grid does."""
    C = pid(AMB_PID)
    assert amb.ks + amb.gain * AMB_PID["kp_pid"] == pytest.approx(0.0, abs=1e-9 * -amb.ks)
    S = amb.sensitivity(np.array([0.1, 1.0, 10.0]), SPEED, C)[(12, "v")]
    assert abs(S[0]) / abs(S[1]) == pytest.approx(10.0, rel=2e-2)
    assert iso_zone(abs(S[1])) == "D"
    w = np.geomspace(20.0, 200.0, 400)
    Sr = amb.sensitivity(w, SPEED, C, "ross-time")[(12, "v")]
    pk, at = peak(w, Sr)
    res = minimize_scalar(lambda x: -abs(amb.sensitivity([x], SPEED, C, "ross-time")[(12, "v")][0]),
                          bounds=(at * 0.97, at * 1.03), method="bounded",
                          options={"xatol": 1e-6})
    assert -res.fun == pytest.approx(pk, rel=2e-3)  # the grid's spacing, 0.6 %, near a peak
    assert -res.fun >= pk
    assert peak(w, Sr, above=100.0)[1] >= 100.0
