"""The AMBRig system (issue 20): ROSS's rotor_amb_example on two active magnetic bearings, at
each bearing's port a MagneticBearing actuator and an AMBController, built by build_fmu.py
with the FMUs; in our master, libcosim, fmpy.ssp and ecos (under env -i) against its
reference in the cross-check layout (models/AMBRig: the monolithic sampled-data system, the
FE rotor with the actuators' nonlinear force and the controllers' Tustin recurrence written
out apart from the components, solved by Radau at rtol 1e-10; never a co-simulation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from fmuhelp import fmpy_ssp_parameters, fmpy_ssp_with_strings, load_script, reference_error

from georotor.build import ssp as sspmod
from georotor.build.systems import AMB_ACTUATOR, AMB_PID, AMB_RIG
from georotor.host import crosscheck
from georotor.host.cosim import simulate
from georotor.host.rig import described_system
from georotor.rotor.fedata import load

ROOT = Path(__file__).resolve().parent.parent
HERE = ROOT / "models" / "AMBRig"
NS = 1_000_000_000  # libcosim's clock
REF = read_csv(str(HERE / "AMBRig_ref.csv"))
OUT = [n for n in REF.dtype.names if n != "time"]
# What the co-simulation differs from the monolithic system by: the ports' force linearized
# with the actuators' centre stiffness ks instead of the local one (a relative difference
# 3 (s / g0)^2 + (i / i0)^2 < 1e-4 of ks on this orbit, times the change of the displacement
# over a step) and round-off; what the reference guarantees: its Radau tolerances, atol 1e-6
# of the peaks (models/AMBRig/make_ref.py), which is the bound.
BOUND = 1e-6


def ours(fmu_dir: Path, **kw) -> np.ndarray:
    return simulate(described_system(AMB_RIG, fmu_dir), AMB_RIG["stop"], AMB_RIG["step"],
                    AMB_RIG["start"], outputs=OUT, **kw)


def error(time: np.ndarray, values: dict[str, np.ndarray], names: list[str]) -> float:
    return reference_error(REF, time, values, names)


def test_the_reference_and_the_committed_ssd(fmu_dir: Path) -> None:
    """The stored reference is on the experiment's communication points with make_ref.py's
    columns and options (regenerating it, Radau over the 100 sampling intervals, takes
    minutes: ``python models/AMBRig/make_ref.py --check``), and the committed SSD is what the
    build writes."""
    mod = load_script(HERE / "make_ref.py")
    assert REF.dtype.names == mod.COLUMNS
    every = round(mod.OUTPUT_STEP / AMB_RIG["step"])
    t = AMB_RIG["start"] + AMB_RIG["step"] * (every * np.arange(len(REF)))
    assert np.array_equal(REF["time"], t)
    assert REF["time"][-1] == pytest.approx(AMB_RIG["stop"], rel=1e-12)
    opt = (HERE / "AMBRig_ref.opt").read_text()
    assert opt == crosscheck.opt_text(AMB_RIG["start"], AMB_RIG["stop"], AMB_RIG["step"],
                                      mod.RTOL)
    assert (HERE / "SystemStructure.ssd").read_text(encoding="utf-8") == sspmod.ssd_text(
        fmu_dir, AMB_RIG)
    assert (fmu_dir / "AMBRig.ssp").is_file()


def test_the_rig_is_rosss_example() -> None:
    """The bundled rotor_amb_example.npz is ROSS's rotor_amb_example (its magnetic bearings at
    nodes 12 and 43, the ports), and the rig's parameters are ROSS's example's."""
    fe = load("rotor_amb_example")
    assert [int(n) for n in fe.bearing_nodes] == [12, 43]
    assert list(fe.bearing_types) == ["MagneticBearingElement"] * 2
    d = np.load(ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / "rotor_amb_example.npz")
    assert (int(d["probe_node"]), int(d["unbalance_node"])) == (29, 29)
    rs = pytest.importorskip("ross")
    from georotor.host.ross import export_arrays, quiet

    with quiet():
        rotor = rs.rotor_amb_example()
        arrays, _ = export_arrays(rotor)
    for k in ("M", "K_shaft", "C_shaft", "G"):  # (ROSS's assembly rounds by its BLAS)
        assert np.allclose(arrays[k], d[k], rtol=1e-12, atol=1e-12 * np.abs(d[k]).max()), k
    for b in rotor.bearing_elements:
        assert (b.g0, float(b.i0), b.ag, b.nw, b.alpha) == tuple(
            AMB_ACTUATOR[k] for k in ("g0", "i0", "ag", "nw", "alpha"))
        assert (b.kp_pid, b.ki_pid, b.kd_pid, b.n_f, b.sensors_axis_rotation) == tuple(
            AMB_PID[k] for k in ("kp_pid", "ki_pid", "kd_pid", "n_f", "sensors_axis_rotation"))
        assert float(b.k_amp) == AMB_PID["k_amp"] and float(b.k_sense) == AMB_PID["k_sense"]


@pytest.fixture(scope="module")
def mine(fmu_dir: Path) -> np.ndarray:
    return ours(fmu_dir)


def test_amb_rig_in_our_master(mine: np.ndarray) -> None:
    """Jacobi (the SSD's masters' ordering), H = 1e-4 s: every output against the monolithic
    reference."""
    assert error(mine["time"], mine, OUT) < BOUND
    assert np.abs(mine["rotor.probe_x"]).max() > 1e-7  # the unbalance moves the rotor


@pytest.fixture(scope="module")
def libcosim():
    pytest.importorskip("libcosimpy")
    import test_cosim_libcosim as lc  # its drivers of libcosimpy 0.0.6

    return lc


def test_amb_rig_in_libcosim(fmu_dir: Path, libcosim, mine: np.ndarray) -> None:
    """libcosim from the SSP (its bindings, its step): ours, bit for bit."""
    from libcosimpy.CosimExecution import CosimExecution

    ex = CosimExecution.from_ssp_file(str(fmu_dir / "AMBRig.ssp"))
    n = round((AMB_RIG["stop"] - AMB_RIG["start"]) / AMB_RIG["step"])
    got = libcosim._run(ex, OUT, AMB_RIG["stop"], n)
    t = got[OUT[0]][0] / NS
    vals = {o: got[o][1] for o in OUT}
    idx = np.searchsorted(mine["time"], t - 1e-12)
    for o in OUT:
        assert np.array_equal(vals[o], mine[o][idx]), o
    assert error(t, vals, OUT) < BOUND


def test_amb_rig_in_fmpy_ssp(fmu_dir: Path, monkeypatch) -> None:
    """fmpy.ssp (parameters passed): its rows stamped one step early and no initial exchange
    (the first step without the actuators' stiffness at the ports, at rest: nothing moves it
    yet but the unbalance), the reference within the bound."""
    import fmpy.ssp.simulation as sim

    fmpy_ssp_with_strings(monkeypatch)
    s = AMB_RIG
    fm = sim.simulate_ssp(str(fmu_dir / "AMBRig.ssp"), stop_time=s["stop"],
                          step_size=s["step"], parameter_set=fmpy_ssp_parameters(s))
    t = np.concatenate([[0.0], fm["time"] + s["step"]])
    vals = {o: np.concatenate([[0.0], fm[o]]) for o in OUT}
    assert error(t, vals, OUT) < BOUND


@pytest.fixture(scope="module")
def ecos() -> Path:
    import test_cosim_ecos as te

    return te.ecos_binary()


def test_amb_rig_in_ecos(fmu_dir: Path, tmp_path: Path, ecos: Path) -> None:
    """ecos under env -i with the SSD's parameter set runs the rig to its end, every
    parameter as the set gives it, the currents finite and of the reference's size. Its
    values are not the Jacobi reference's: they follow a Gauss-Seidel master's, each
    component stepped after the ones before it in the SSD (rotor, amb1, amb2, ctrl1, ctrl2)
    and seeing their new outputs: ecos's currents are several times closer to our master's
    run in that order than to its Jacobi run. (Its CSV's 6 decimals do not show the
    micrometre displacements.)"""
    import test_cosim_ecos as te

    s = AMB_RIG
    cols = te.simulate(ecos, fmu_dir / "AMBRig.ssp", tmp_path / "amb", s["stop"], s["step"],
                       "--parameterSet", s["name"])
    assert np.isclose(float(np.asarray(cols["time"])[-1]), s["stop"])
    for comp, (_, params) in s["components"].items():
        for name, value in params.items():
            if not isinstance(value, str):
                # (its CSV's 6 decimals)
                got = np.asarray(cols[f"{comp}.{name}"])
                assert np.all(np.abs(got - float(value)) <= te.CSV_ROUNDING), (comp, name)
    for o in ("ctrl1.ix", "ctrl1.iy", "ctrl2.ix", "ctrl2.iy"):
        got = np.asarray(cols[o], float)
        assert np.all(np.isfinite(got))
        peak = np.abs(REF[o]).max()
        assert 0.5 * peak <= np.abs(got).max() <= 2.0 * peak, o
    t = np.asarray(cols["time"], float)
    order = list(s["components"])
    gauss_seidel = ours(fmu_dir, ordering="gauss-seidel", order=order)
    jacobi = ours(fmu_dir)
    for o in ("ctrl1.ix", "ctrl1.iy", "ctrl2.ix", "ctrl2.iy"):
        got = np.asarray(cols[o], float)
        far = np.abs(got - np.interp(t, jacobi["time"], jacobi[o])).max()
        near = np.abs(got - np.interp(t, gauss_seidel["time"], gauss_seidel[o])).max()
        assert near < far / 4, (o, near, far)


def test_the_linear_model_is_rosss_unbalance_response() -> None:
    """ROSS 2.3.0's run_unbalance_response of rotor_amb_example at 10 speeds from 10 to 1000
    rad/s and 664 rad/s (through the first bending pair), 1e-6 kg.m at node 29, at the AMB
    nodes and node 29: the harmonic solution of the bundled file (what the rig's rotor
    carries) with each AMB the actuator's centre linearization and the continuous PID,
    ks + ki k_amp k_sense C(jw), within 1 % (ROSS interpolates its coefficients between the
    points of its frequency table). Not the co-simulation: benchmarks/amb_vs_ross.py prints
    what the digital controller changes."""
    rs = pytest.importorskip("ross")
    from georotor.components.amb import MagneticActuatorModel
    from georotor.host.ross import quiet

    speeds = np.sort(np.concatenate([np.linspace(10.0, 1000.0, 10), [664.0]]))
    me, probes = 1e-6, (12, 43, 29)
    with quiet():
        res = rs.rotor_amb_example().run_unbalance_response(
            node=29, unbalance_magnitude=me, unbalance_phase=0.0, frequency=speeds)
    fr = np.asarray(res.forced_resp)
    d = np.load(ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / "rotor_amb_example.npz")
    M, K, C, G = (np.asarray(d[k], float) for k in ("M", "K_shaft", "C_shaft", "G"))
    act = MagneticActuatorModel(**{k: v for k, v in AMB_ACTUATOR.items()
                                   if k != "linearization"})
    p = AMB_PID
    for k, w in enumerate(speeds):
        s = 1j * w
        Cw = p["kp_pid"] + p["ki_pid"] / s + p["kd_pid"] * s / (1 + s / p["n_f"])
        Z = (K - w**2 * M + 1j * w * (C + w * G)).astype(complex)
        for n in (12, 43):
            for j in (0, 1):
                Z[4 * n + j, 4 * n + j] += act.ks + act.ki * p["k_amp"] * p["k_sense"] * Cw
        F = np.zeros(M.shape[0], complex)
        F[4 * 29], F[4 * 29 + 1] = me * w**2, -1j * me * w**2
        X = np.linalg.solve(Z, F)
        for node in probes:
            for j in (0, 1):
                assert abs(X[4 * node + j]) == pytest.approx(abs(fr[6 * node + j, k]),
                                                             rel=1e-2), (w, node, j)


def test_the_reference_is_the_jacobi_timing(fmu_dir: Path) -> None:
    """The reference sees the chain's timing: the rig stepped Gauss-Seidel (rotor, then the
    controllers, then the actuators: a sample acts at once, port_delay = 0) is a different
    sampled-data system, far outside the bound from the Jacobi reference."""
    s = described_system(AMB_RIG, fmu_dir, {"rotor": {"port_delay": 0}})
    gs = simulate(s, AMB_RIG["stop"], AMB_RIG["step"], AMB_RIG["start"], outputs=OUT,
                  ordering="gauss-seidel", order=["rotor", "ctrl1", "ctrl2", "amb1", "amb2"])
    assert error(gs["time"], gs, OUT) > 1e3 * BOUND


@pytest.fixture(scope="module")
def at_1000(fmu_dir: Path):
    """AMBRig at 1000 rad/s in our master (Jacobi, H = 1e-4 s, 1.5 s from rest), the steady
    amplitudes fitted at nodes 12, 43, 29 (benchmarks/amb_vs_ross.py), and the benchmark."""
    bench = load_script(ROOT / "benchmarks" / "amb_vs_ross.py", "amb_vs_ross")
    me = AMB_RIG["components"]["rotor"][1]["unbalance_me"]
    return bench, me, bench.cosim(fmu_dir, 1000.0, me)[0]


def test_the_cosimulation_is_the_digital_linear_model(at_1000) -> None:
    """No ROSS: the co-simulated amplitude at 1000 rad/s against georotor.analysis.amb's
    harmonic solution with the digital controller's first harmonic (Tustin, hold, the Jacobi
    chain's 2 samples of delay; from the model file and the components' formulas, not the
    FMUs) within 1e-3 (what the first harmonic leaves out: the sampling's sidebands, which the
    rotor filters, and the fit's scatter), and farther than 2e-3 from the continuous PID's at
    node 43, where the predicted digital deviation exceeds that."""
    from georotor.analysis.amb import pid, pid_sampled

    bench, me, amps = at_1000
    w = np.array([1000.0])
    pred = bench.harmonic(me, pid_sampled(AMB_PID, AMB_RIG["step"], 2), w)[0]
    cont = bench.harmonic(me, pid(AMB_PID), w)[0]
    for a, p in zip(amps, pred):
        assert abs(a / p - 1) < 1e-3
    assert abs(amps[1] / cont[1] - 1) > 2e-3


def test_the_cosimulation_against_ross(fmu_dir: Path, at_1000) -> None:
    """ROSS 2.3.0's run_unbalance_response at the AMB nodes and node 29: the co-simulation
    within 1 % at 1000 rad/s (Jacobi, H = 1e-4 s: the digital deviation is a few 1e-3 there)
    and at the resonance, 664 rad/s, stepped Gauss-Seidel (rotor, controllers, actuators: a
    sample acts at once; 6 s from rest, the last 3 s fitted), where the Jacobi chain's two
    samples of delay put the amplitude several percent above ROSS; there within 2e-3 of the
    first-harmonic prediction of that controller (d = 0), whose own deviation from ROSS (more
    than 5e-3) is the remaining gap. (2e-3: besides the sidebands and the fit, the linear
    prediction leaves out the actuator's nonlinearity, its stiffness off ks by 3 (s/g0)^2 +
    (i/i0)^2, up to 1e-2 on the resonance's orbit of 2.3 % of g0.)"""
    pytest.importorskip("ross")
    from georotor.analysis.amb import pid_sampled

    bench, me, amps = at_1000
    speeds = np.array([664.0, 1000.0])
    ross, _ = bench.ross(me, speeds)
    for a, r in zip(amps, ross[1]):
        assert abs(a / r - 1) < 1e-2
    gs, _ = bench.cosim(fmu_dir, 664.0, me, "gauss-seidel", AMB_RIG["step"])
    pred = bench.harmonic(me, pid_sampled(AMB_PID, AMB_RIG["step"], 0), speeds[:1])[0]
    for a, r, p in zip(gs, ross[0], pred):
        assert abs(a / r - 1) < 1e-2
        assert abs(a / p - 1) < 2e-3
        assert abs(p / r - 1) > 5e-3  # the gap is the digital controller's, not nothing
