"""Oil whirl (issue 20): a Jeffcott rotor (georotor.analysis.oil_whirl: a shaft of two beam
elements with a disc at midspan) on two FluidFilmBearing FMUs at its ports.

The onset speed of instability from the linearized bearing coefficients (the eigenvalues of
the rotor with the bearings' K, C at the static equilibrium) against the time-domain onset of
the co-simulation (our master, the built FMUs): at 2 % below and above the linear onset the
co-simulated whirl decays and grows at the linear growth rates, and the speed where the
measured growth rate crosses zero is the linear onset within the issue's 2 %. The whirl
frequency ratio at and above the onset against the classic 1/2."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from georotor.analysis import oil_whirl as ow

# the linear onset lies between these speeds [rad/s] (growth < 0 at LOW, > 0 at HIGH; the
# test asserts it)
LOW, HIGH = 600.0, 1200.0
H = 5e-4  # communication step and the rotor's midpoint step [s]: 30 a whirl period at onset
T = 1.0  # the run [s]: three e-foldings at the growth rates 2 % off the onset
ONSET_TOL = 0.02  # the bound on the time-domain onset
# The envelope fit against the eigenvalue: the release's other modes and sampling the peaks
# at H (a phase of up to H of a 30-step period) leave a few percent
GROWTH_TOL = 0.05


@pytest.fixture(scope="module")
def rig_fmus(fmu_dir: Path):
    """The rotor variant (georotor build-fmu --model <the rig's .npz> --ports 0,2) beside the
    FluidFilmBearing.fmu of the session's build."""
    from georotor.build.fmu import build
    from georotor.build.variants import variant

    with tempfile.TemporaryDirectory(prefix="oil_whirl_") as d:
        d = Path(d)
        npz = d / "jeffcott_oil_whirl.npz"
        np.savez(npz, **ow.jeffcott_model())
        build(d, models=[], variants=(variant(npz, "0,2", ow.VARIANT),), quiet=True)
        (d / "FluidFilmBearing.fmu").write_bytes((fmu_dir / "FluidFilmBearing.fmu").read_bytes())
        yield d


def test_the_model_file_is_a_jeffcott_rotor() -> None:
    """The FE model's static stiffness at the disc on rigid journals is the simply supported
    beam's 48 E I / l^3 (Hermite elements are exact at the nodes), its mass the shaft's and the
    disc's."""
    fe = ow.jeffcott_model()
    K, M = fe["K"], fe["M"]
    free = [i for i in range(12) if i not in (0, 1, 8, 9)]  # journals pinned, tilts free
    Kf = K[np.ix_(free, free)]
    f = np.zeros(len(free))
    f[free.index(4)] = 1.0
    d = ow.RIG["diameter"]
    EI = ow.STEEL_E * math.pi * d ** 4 / 64
    assert abs(np.linalg.solve(Kf, f)[free.index(4)] * 48 * EI / ow.RIG["length"] ** 3 - 1
               ) <= 1e-12
    rigid_x = np.zeros(12)
    rigid_x[0::4] = 1.0
    mass = rigid_x @ M @ rigid_x
    assert abs(mass * ow.GRAVITY / ow.weight() - 1) <= 1e-12
    assert np.allclose(K, K.T, rtol=0, atol=1e-9 * np.abs(K).max())


def test_linear_onset_and_whirl_ratio() -> None:
    """The equilibrium is stable below the onset and unstable above it; at the onset the least
    stable mode whirls forward at about half the spin (the classic ratio: a lightly loaded
    bearing, eps ~ 0.05 there, whose film's mean speed is half the journal's), and above it
    the ratio stays near 1/2."""
    assert ow.growth(LOW) < 0 < ow.growth(HIGH)
    w = ow.onset_speed(LOW, HIGH)
    assert abs(ow.growth(w)) <= 1e-6
    assert abs(ow.whirl_ratio(w) - 0.5) <= 0.01
    for f in (1.2, 1.5):
        assert 0.4 <= ow.whirl_ratio(f * w) <= 0.5


def test_time_domain_onset_of_the_co_simulation(rig_fmus: Path) -> None:
    """Co-simulation at 2 % below and above the linear onset, released near the static
    equilibrium: the whirl decays below and grows above at the eigenvalue's growth rate
    (GROWTH_TOL); the zero of the measured growth rate (linear between the two speeds) is the
    linear onset within 2 %."""
    from georotor.host.cosim import simulate

    w_lin = ow.onset_speed(LOW, HIGH)
    speeds, rates = [], []
    for f in (0.98, 1.02):
        omega = f * w_lin
        system, (xe, ye) = ow.rig_system(rig_fmus, omega, H)
        res = simulate(system, stop_time=T, step=H, outputs=["rotor.port1_x", "rotor.port1_y"])
        a = np.hypot(res["rotor.port1_x"] - xe, res["rotor.port1_y"] - ye)
        assert 0 < a[0] <= 1e-3 * math.hypot(xe, ye) * 10  # the release: near the equilibrium
        sigma = ow.envelope_growth(res["time"], a, 2 * math.pi / (ow.whirl_ratio(omega) * omega))
        lin = ow.growth(omega)
        assert abs(sigma - lin) <= GROWTH_TOL * abs(lin), (f, sigma, lin)
        speeds.append(omega)
        rates.append(sigma)
    assert rates[0] < 0 < rates[1]
    w_td = speeds[0] - rates[0] * (speeds[1] - speeds[0]) / (rates[1] - rates[0])
    assert abs(w_td / w_lin - 1) <= ONSET_TOL
