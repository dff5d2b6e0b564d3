"""The RubRig system (issue 20): ROSS 2.3.0's run_rubbing case, rotor_example with a Rub at its
node 3 (a port), built by build_fmu.py with the FMUs; in our master, libcosim, fmpy.ssp and
ecos (under env -i) against its reference in the cross-check layout (models/RubRig: the
monolithic nonlinear ODE, the FE rotor with ROSS's contact law written out apart from the
components, solved by Radau at rtol 1e-10 with the contact's switches as events; never a
co-simulation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from fmuhelp import fmpy_ssp_parameters, fmpy_ssp_with_strings, load_script, reference_error

from georotor.build import ssp as sspmod
from georotor.build.systems import RUB, RUB_NODE, RUB_RIG
from georotor.host import crosscheck
from georotor.host.cosim import simulate
from georotor.host.fmu import CosimError
from georotor.host.rig import described_system
from georotor.rotor.fedata import load

ROOT = Path(__file__).resolve().parent.parent
HERE = ROOT / "models" / "RubRig"
NS = 1_000_000_000  # libcosim's clock
REF = read_csv(str(HERE / "RubRig_ref.csv"))
OUT = [n for n in REF.dtype.names if n != "time"]
DISPLACEMENTS = [n for n in OUT if not n.endswith(("_vx", "_vy"))]
VELOCITIES = [n for n in OUT if n.endswith(("_vx", "_vy"))]
# What the co-simulation differs from the monolithic ODE by: the port's linearization of the
# rub over a step (second order in the step's change of state), the contact's switch taken at
# a communication point (an O(H) shift of an instant where the force jumps by the damping's
# and friction's part only, small here) and the rotor's midpoint at h = H (second order): a
# second-order error overall, which test_the_error_is_second_order checks. The bounds: what
# the rig is for, comparing its orbit with ROSS's at 2 % of the peak (benchmarks/rub_vs_ross.py),
# with a margin of 20 on the displacements; the velocities, differentiated once more, a
# factor 10 looser.
BOUND_Q, BOUND_V = 1e-3, 1e-2
H = RUB_RIG["step"]


def run(fmu_dir: Path, step: float = H) -> np.ndarray:
    """RubRig in our master (Jacobi, the SSD's masters' ordering) at this communication step
    (the rotor's midpoint substep with it: h = H)."""
    s = described_system(RUB_RIG, fmu_dir, {"rotor": {"h": step}})
    return simulate(s, RUB_RIG["stop"], step, RUB_RIG["start"], outputs=OUT)


def errors(time: np.ndarray, values) -> tuple[float, float]:
    """(displacements', velocities') largest error over their peaks."""
    return (reference_error(REF, time, values, DISPLACEMENTS),
            reference_error(REF, time, values, VELOCITIES))


def test_the_reference_and_the_committed_ssd(fmu_dir: Path) -> None:
    """The stored reference is on the experiment's communication points with make_ref.py's
    columns and options (regenerating it takes seconds: ``python
    models/RubRig/make_ref.py --check``), and the committed SSD is what the build writes."""
    mod = load_script(HERE / "make_ref.py")
    assert REF.dtype.names == mod.COLUMNS
    every = round(mod.OUTPUT_STEP / H)
    t = RUB_RIG["start"] + H * (every * np.arange(len(REF)))
    assert np.array_equal(REF["time"], t)
    assert REF["time"][-1] == pytest.approx(RUB_RIG["stop"], rel=1e-12)
    opt = (HERE / "RubRig_ref.opt").read_text()
    assert opt == crosscheck.opt_text(RUB_RIG["start"], RUB_RIG["stop"], H, mod.RTOL)
    assert (HERE / "SystemStructure.ssd").read_text(encoding="utf-8") == sspmod.ssd_text(
        fmu_dir, RUB_RIG)
    assert (fmu_dir / "RubRig.ssp").is_file()
    # the run goes into contact and stays there past its first peak
    rho = np.hypot(REF["rotor.port1_x"], REF["rotor.port1_y"])
    assert rho.max() > 5 * RUB["distance"]


def test_the_rig_is_rosss_case() -> None:
    """The bundled rotor_example.npz is ROSS's rotor_example (bearings at nodes 0 and 6, in K),
    and the rub's radius is the outer radius of ROSS's shaft element 3, which run_rubbing
    (n = 3) takes."""
    fe = load("rotor_example")
    assert [int(n) for n in fe.bearing_nodes] == [0, 6]
    rs = pytest.importorskip("ross")
    from georotor.host.ross import export_arrays, quiet

    with quiet():
        rotor = rs.rotor_example()
        arrays, _ = export_arrays(rotor)
    d = np.load(ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / "rotor_example.npz")
    for k in ("M", "K", "C", "G"):
        assert np.allclose(arrays[k], d[k], rtol=1e-12, atol=1e-12 * np.abs(d[k]).max()), k
    (elem,) = [e for e in rotor.shaft_elements if e.n == RUB_NODE]
    assert elem.n_l == RUB_NODE
    assert RUB["radius"] == elem.odl / 2


def test_a_change_for_no_component_is_refused(fmu_dir: Path) -> None:
    """described_system names a changed instance the system does not have."""
    with pytest.raises(CosimError, match="no component bearing in RubRig"):
        described_system(RUB_RIG, fmu_dir, {"bearing": {"Kxx": 1.0}})


@pytest.fixture(scope="module")
def mine(fmu_dir: Path) -> np.ndarray:
    return run(fmu_dir)


def test_rub_rig_in_our_master(mine: np.ndarray) -> None:
    """Jacobi, H = 1e-5 s: the rub node's and the probe's displacements and the node's
    velocity against the monolithic reference."""
    eq, ev = errors(mine["time"], mine)
    assert eq < BOUND_Q and ev < BOUND_V


def test_the_error_is_second_order(fmu_dir: Path, mine: np.ndarray) -> None:
    """At 2 H the error is about four times that at H (second order; 3 allows for the
    contact's first-order part and the reference's own error)."""
    coarse = run(fmu_dir, 2 * H)
    for e2, e1 in zip(errors(coarse["time"], coarse), errors(mine["time"], mine)):
        assert e2 > 3 * e1


@pytest.fixture(scope="module")
def libcosim():
    pytest.importorskip("libcosimpy")
    import test_cosim_libcosim as lc  # its drivers of libcosimpy 0.0.6

    return lc


def test_rub_rig_in_libcosim(fmu_dir: Path, libcosim, mine: np.ndarray) -> None:
    """libcosim from the SSP (its bindings, its step): ours, bit for bit."""
    from libcosimpy.CosimExecution import CosimExecution

    ex = CosimExecution.from_ssp_file(str(fmu_dir / "RubRig.ssp"))
    n = round((RUB_RIG["stop"] - RUB_RIG["start"]) / H)
    got = libcosim._run(ex, OUT, RUB_RIG["stop"], n)
    del ex
    t = got[OUT[0]][0] / NS
    vals = {o: got[o][1] for o in OUT}
    idx = np.searchsorted(mine["time"], t - 1e-12)
    for o in OUT:
        assert np.array_equal(vals[o], mine[o][idx]), o


def test_rub_rig_in_fmpy_ssp(fmu_dir: Path, monkeypatch) -> None:
    """fmpy.ssp (parameters passed): its rows stamped one step early and no initial exchange
    (at rest, out of contact: the rub's outputs are zero either way), the reference within
    the bounds."""
    import fmpy.ssp.simulation as sim

    fmpy_ssp_with_strings(monkeypatch)
    s = RUB_RIG
    fm = sim.simulate_ssp(str(fmu_dir / "RubRig.ssp"), stop_time=s["stop"], step_size=H,
                          parameter_set=fmpy_ssp_parameters(s))
    t = np.concatenate([[0.0], fm["time"] + H])
    vals = {o: np.concatenate([[0.0], fm[o]]) for o in OUT}
    eq, ev = errors(t, vals)
    assert eq < BOUND_Q and ev < BOUND_V


@pytest.fixture(scope="module")
def ecos() -> Path:
    import test_cosim_ecos as te

    return te.ecos_binary()


def test_rub_rig_in_ecos(fmu_dir: Path, tmp_path: Path, ecos: Path) -> None:
    """ecos under env -i with the SSD's parameter set: every parameter as the set gives it,
    and the rub node's displacement and velocity the reference's within its CSV's 6 decimals
    (1 um) plus the bounds."""
    import test_cosim_ecos as te

    s = RUB_RIG
    cols = te.simulate(ecos, fmu_dir / "RubRig.ssp", tmp_path / "rub", s["stop"], H,
                       "--parameterSet", s["name"])
    t = np.asarray(cols["time"], float)
    assert np.isclose(t[-1], s["stop"])
    for comp, (_, params) in s["components"].items():
        for name, value in params.items():
            if not isinstance(value, str):
                got = np.asarray(cols[f"{comp}.{name}"])
                assert np.all(np.abs(got - float(value)) <= te.CSV_ROUNDING), (comp, name)
    idx = np.searchsorted(t, REF["time"] - 1e-12)
    assert np.allclose(t[idx], REF["time"], rtol=0, atol=1e-9)
    for o in ("rotor.port1_x", "rotor.port1_y", "rotor.port1_vx", "rotor.port1_vy"):
        bound = BOUND_V if o in VELOCITIES else BOUND_Q
        dev = np.abs(np.asarray(cols[o], float)[idx] - REF[o])
        assert dev.max() <= te.CSV_ROUNDING + bound * np.abs(REF[o]).max(), o


def test_the_first_peak_is_rosss(mine: np.ndarray) -> None:
    """ROSS 2.3.0's run_rubbing of the case over the rig's span (benchmarks/rub_vs_ross.py) at
    dt = 2.5e-5 and 1.25e-5 s: its first peak of the orbit in contact converged (the two
    within 0.2 %, a tenth of the comparison's bound), and the rig's and the monolithic
    reference's peaks within 2 % of ROSS's at the finer dt (issue 20's bound)."""
    pytest.importorskip("ross")
    bench = load_script(ROOT / "benchmarks" / "rub_vs_ross.py", "rub_vs_ross")
    span = (RUB_RIG["start"], RUB_RIG["stop"])
    coarse, fine = (bench.peak(*bench.ross(dt, span[1])[:3], span) for dt in (2.5e-5, 1.25e-5))
    assert abs(coarse / fine - 1) < 2e-3
    ours = bench.peak(mine["time"], mine["rotor.port1_x"], mine["rotor.port1_y"], span)
    ref = bench.peak(REF["time"], REF["rotor.port1_x"], REF["rotor.port1_y"], span)
    assert abs(ours / fine - 1) < 0.02 and abs(ref / fine - 1) < 0.02
