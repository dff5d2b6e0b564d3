"""Oil whirl (issue 20): a Jeffcott rotor (georotor.analysis.oil_whirl: a shaft of two beam
elements with a disc at midspan) on two FluidFilmBearing FMUs at its ports.

The onset speed of instability from the linearized bearing coefficients (the eigenvalues of
the rotor with the bearings' K, C at the static equilibrium) against the time-domain onset of
the co-simulation (our master, the built FMUs): at 2 % below and above the linear onset the
co-simulated whirl decays and grows at the linear growth rates, and the speed where the
measured growth rate crosses zero is the linear onset within the issue's 2 %. The whirl
frequency ratio at and above the onset against the classic 1/2.

The rig as an SSP (models/OilWhirl.ssp, georotor.build.systems.OIL_WHIRL: the journals dropped
onto the film from the centre below the onset) in our master, libcosim, fmpy.ssp and ecos,
against its reference in the cross-check layout (models/OilWhirl: Radau at rtol 1e-10 on the
monolithic FE rotor with the film forces, never a co-simulation)."""

from __future__ import annotations

import math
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


def test_time_domain_onset_of_the_co_simulation(fmu_dir: Path) -> None:
    """Co-simulation at 2 % below and above the linear onset, released near the static
    equilibrium: the whirl decays below and grows above at the eigenvalue's growth rate
    (GROWTH_TOL); the zero of the measured growth rate (linear between the two speeds) is the
    linear onset within 2 %."""
    from georotor.host.cosim import simulate

    w_lin = ow.onset_speed(LOW, HIGH)
    speeds, rates = [], []
    for f in (0.98, 1.02):
        omega = f * w_lin
        system, (xe, ye) = ow.rig_system(fmu_dir, omega, H)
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


# --- the rig as an SSP (models/OilWhirl.ssp) in the hosts ---------------------------------
OW_OUT = ["rotor.port1_x", "rotor.port1_y", "rotor.port2_x", "rotor.port2_y", "rotor.probe_x",
          "rotor.probe_y"]


def _ow_ref() -> np.ndarray:
    from fmpy.util import read_csv

    return read_csv(str(ROOT / "models" / "OilWhirl" / "OilWhirl_ref.csv"))


ROOT = Path(__file__).resolve().parent.parent


def test_the_committed_model_file_and_ssd_are_what_the_code_writes(fmu_dir: Path) -> None:
    from georotor.build import ssp as sspmod
    from georotor.build.systems import OIL_WHIRL

    with np.load(ow.MODEL_FILE, allow_pickle=False) as d:
        fe = ow.jeffcott_model()
        assert sorted(d.files) == sorted(fe)
        for k, v in fe.items():
            assert np.array_equal(d[k], v), k
    committed = ROOT / "models" / "OilWhirl" / "SystemStructure.ssd"
    assert committed.read_text(encoding="utf-8") == sspmod.ssd_text(fmu_dir, OIL_WHIRL)
    assert (fmu_dir / "OilWhirl.ssp").is_file()


def test_oil_whirl_reference_is_its_script(tmp_path: Path) -> None:
    """The stored reference is what make_ref.py writes (Radau on the monolithic equations;
    the regeneration is make_ref.py --check, not run here) and the journals settle towards
    the bearings' static equilibrium (below the onset)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "make_ref_OilWhirl", ROOT / "models" / "OilWhirl" / "make_ref.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ref = _ow_ref()
    from georotor.build.systems import OIL_WHIRL

    (xe, ye), _, _ = ow.coefficients(OIL_WHIRL["components"]["rotor"][1]["Omega"])
    dev = np.hypot(ref["rotor.port1_x"] - xe, ref["rotor.port1_y"] - ye)
    thirds = np.array_split(dev, 3)
    assert thirds[2].max() < thirds[1].max() < thirds[0].max()  # settling
    assert thirds[2].max() <= 0.5 * math.hypot(xe, ye)
    # the film force of the reference against the component's closed forms (two independent
    # computations of one integral)
    from georotor.components.fluidfilm import FluidFilmBearingModel

    b = FluidFilmBearingModel(**ow.BEARING)
    q, v = np.array([2e-5, -3e-5]), np.array([1e-3, -2e-3])
    assert np.allclose(mod.film_force(q, v, 800.0, **ow.BEARING), b.force(*q, *v, 800.0),
                       rtol=1e-12, atol=0)


# The rig against its reference, every output over its peak: the linear-implicit coupling's
# second-order error at H (test_oil_whirl_converges_at_second_order: H / 2 divides it by
# about four) and the rotor's midpoint at h = H / 10, within this bound at the system's H.
OW_BOUND = 2e-2


@pytest.fixture(scope="module")
def ow_ours(fmu_dir: Path) -> np.ndarray:
    from test_systems import ours

    from georotor.build.systems import OIL_WHIRL

    return ours(fmu_dir, OIL_WHIRL, OW_OUT)


def test_oil_whirl_in_our_master(ow_ours: np.ndarray) -> None:
    """Jacobi with port_delay = 1 (the SSD's masters' ordering): the monolithic Radau
    reference within OW_BOUND, the journals dropped onto the film from the centre and within
    the clearance."""
    from test_systems import error

    ref = _ow_ref()
    assert error(ow_ours["time"], ow_ours, ref, OW_OUT) <= OW_BOUND
    c = ow.BEARING["c"]
    assert 0.05 <= np.hypot(ow_ours["rotor.port1_x"], ow_ours["rotor.port1_y"]).max() / c < 1


def test_oil_whirl_converges_at_second_order(fmu_dir: Path, ow_ours: np.ndarray) -> None:
    """At H / 2 (h / 2 too) the error against the reference falls by a factor 3 .. 5: the
    coupling's and midpoint's second order (4 in the limit)."""
    import copy

    from test_systems import error, ours

    from georotor.build.systems import OIL_WHIRL

    ref = _ow_ref()
    s = copy.deepcopy(OIL_WHIRL)
    s["step"] /= 2
    s["components"]["rotor"][1]["h"] /= 2
    half = ours(fmu_dir, s, OW_OUT)
    ratio = error(ow_ours["time"], ow_ours, ref, OW_OUT) / error(half["time"], half, ref,
                                                                  OW_OUT)
    assert 3.0 <= ratio <= 5.0


def test_oil_whirl_in_libcosim(fmu_dir: Path, ow_ours: np.ndarray) -> None:
    """libcosim from the SSP (its bindings, the weight on an input among them; its step):
    our master's run to the last bit, so the reference within OW_BOUND."""
    pytest.importorskip("libcosimpy")
    import test_cosim_libcosim as lc
    from test_systems import run_libcosim

    from georotor.build.systems import OIL_WHIRL

    t, vals = run_libcosim(lc, fmu_dir / "OilWhirl.ssp", OIL_WHIRL, OW_OUT)
    assert np.array_equal(t, ow_ours["time"])
    for o in OW_OUT:
        assert np.array_equal(vals[o], ow_ours[o]), o


def test_oil_whirl_in_fmpy_ssp(fmu_dir: Path, monkeypatch) -> None:
    """fmpy.ssp (parameters passed: tests/fmuhelp.py) equals our master with its conventions
    (no initial exchange, rows stamped one step early) within the rounding of steps whose
    times differ in the last bits. Not the reference: its first step runs on the inputs'
    start values, the rotor's ports without the film's Jacobians (its damping) for one step,
    a different start of the drop."""
    import fmpy.ssp.simulation as sim
    from fmuhelp import fmpy_ssp_parameters, fmpy_ssp_with_strings
    from test_systems import ours, rounding_bound

    from georotor.build.systems import OIL_WHIRL

    fmpy_ssp_with_strings(monkeypatch)
    s = OIL_WHIRL
    fm = sim.simulate_ssp(str(fmu_dir / "OilWhirl.ssp"), stop_time=s["stop"],
                          step_size=s["step"], parameter_set=fmpy_ssp_parameters(s))
    mine = ours(fmu_dir, s, OW_OUT, init_exchange=False)
    n = len(mine) - 1
    fm = fm[:n]
    r = s["components"]["rotor"][1]
    # test_systems' bound for two runs whose step times differ in the last bits, theta = 1:
    # the midpoint rule's map (a Cayley transform) does not grow a substep's rounding
    bound = rounding_bound(n, round(s["step"] / r["h"]), 1.0)
    for o in OW_OUT:
        assert np.abs(fm[o] - mine[o][1:]).max() <= bound * np.abs(mine[o]).max(), o


def test_oil_whirl_in_ecos(fmu_dir: Path, tmp_path: Path) -> None:
    """ecos under env -i with the SSD's parameter set: the reference within its CSV's
    6-decimal rounding and the bound (the journals' displacements are micrometres: the CSV
    shows their first digit)."""
    import test_cosim_ecos as te

    from georotor.build.systems import OIL_WHIRL

    s = OIL_WHIRL
    ref = _ow_ref()
    cols = te.simulate(te.ecos_binary(), fmu_dir / "OilWhirl.ssp", tmp_path / "ow", s["stop"],
                       s["step"], "--parameterSet", s["name"])
    n, worst = te.deviation(cols, ref, {o: o for o in OW_OUT})
    assert n >= len(ref) - 2
    assert worst <= te.CSV_ROUNDING + OW_BOUND * max(np.abs(ref[o]).max() for o in OW_OUT)
