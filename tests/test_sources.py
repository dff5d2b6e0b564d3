"""The source FMUs (UnbalanceForcing, SpeedProfile) and their core (georotor.rotor.sources):
closed forms, outputs at the start time and after steps, bad input, FMU state, and the
cross-check reference results under models/<Model>/. (LinearBearing, a component:
tests/test_components.py.)"""

from __future__ import annotations

import importlib.util
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_csv, simulate_fmu
from fmpy.util import read_ref_opt_file, validate_result
from fmuhelp import InProcess, in_process_session

from georotor.core.forcing import unbalance, unbalance_force
from georotor.errors import GeorotorError
from georotor.host import crosscheck
from georotor.rotor.sources import (
    ConstantAcceleration,
    SpeedTable,
    UnbalanceSource,
    parse_table,
)

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"


def _make_ref(model: str):
    spec = importlib.util.spec_from_file_location(f"make_ref_{model}",
                                                  MODELS / model / "make_ref.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def forcing():
    yield from in_process_session("UnbalanceForcing")


@pytest.fixture(scope="module")
def profile():
    yield from in_process_session("SpeedProfile")


# --- the core ---------------------------------------------------------------------------
def test_unbalance_is_the_papers_forcing_at_constant_speed() -> None:
    """alpha = 0, phi0 = 0: F is the paper's f(t) = eps Omega^2 (-cos Omega t, sin Omega t)."""
    src = UnbalanceSource(ConstantAcceleration(1.02), 0.1)
    f = unbalance(4, (2, 3), 0.1, 1.02)
    for t in (0.0, 0.3, 17.0, 1999.9):
        s = src.at(t)
        assert np.allclose([s.F1, s.F2], f(t)[2:], rtol=0, atol=1e-15)
        assert s.Ft1 == 0.0 and s.Ft2 == 0.0


def test_unbalance_matches_the_drive_formula_and_its_derivation() -> None:
    """F = unbalance_force(eps, phi, phi', phi'') = eps d^2/dt^2 (cos phi, -sin phi)."""
    law = ConstantAcceleration(Omega=0.8, alpha=0.37, phi0=0.4)
    src = UnbalanceSource(law, 0.25)
    for t in (0.0, 1.3, 9.0):
        s = src.at(t)
        assert np.allclose([s.F1, s.F2], unbalance_force(0.25, *law.angle(t)),
                           rtol=1e-14, atol=1e-13)
        # second difference of eps (cos phi, -sin phi): O(d^2) = 1e-8 relative
        d = 1e-4
        g = [np.array([math.cos(law.angle(x)[0]), -math.sin(law.angle(x)[0])]) * 0.25
             for x in (t - d, t, t + d)]
        assert np.allclose([s.F1, s.F2], (g[0] - 2 * g[1] + g[2]) / d**2, atol=1e-6)
        assert math.isclose(s.Ft1, -0.25 * 0.37 * math.sin(s.phi), abs_tol=1e-16)
        assert math.isclose(s.Ft2, -0.25 * 0.37 * math.cos(s.phi), abs_tol=1e-16)


def test_speed_table_is_exact_integral() -> None:
    tab = "-5 0.3; 10, 1.0\n20 0.2; 30 0.2"
    st = SpeedTable.parse(tab, phi0=0.7)
    assert st.angle(0.0)[0] == pytest.approx(0.7, abs=1e-15)
    ts = np.linspace(-20.0, 50.0, 7001)
    w = np.array([st.angle(t)[1] for t in ts])
    phi = np.array([st.angle(t)[0] for t in ts])
    # trapezoids of a piecewise-linear speed with kinks on the grid are exact
    trap = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(ts))])
    assert np.abs(phi - phi[0] - trap).max() < 1e-12
    assert st.angle(-20.0)[1:] == (0.3, 0.0) and st.angle(50.0)[1:] == (0.2, 0.0)
    assert st.angle(10.0)[2] == pytest.approx(-0.08)  # right-continuous: the next segment
    assert st.angle(5.0)[2] == pytest.approx(0.7 / 15)
    # the cross-check reference's independent numpy implementation agrees
    ref = _make_ref("SpeedProfile").closed_form(
        ts, ((-5.0, 0.3), (10.0, 1.0), (20.0, 0.2), (30.0, 0.2)), 0.7, 0.1)
    assert np.abs(ref["phi"] - phi).max() < 1e-12
    assert np.abs(ref["phi_dot"] - w).max() < 1e-15


@pytest.mark.parametrize("text, match", [
    ("", "at least one row"), ("0 1 2", "need 'time speed'"), ("0 a", "not two numbers"),
    ("0 1; 0 2", "increase strictly"), ("0 1; nan 2", "finite"), ("0 inf", "finite"),
])
def test_bad_tables(text: str, match: str) -> None:
    with pytest.raises(GeorotorError, match=match):
        parse_table(text)


# --- the FMUs ---------------------------------------------------------------------------
def _closed(t: float, eps: float, Om: float, al: float, phi0: float) -> list[float]:
    phi = phi0 + Om * t + 0.5 * al * t * t
    w = Om + al * t
    c, s = math.cos(phi), math.sin(phi)
    return [phi, w, -eps * (w * w * c + al * s), eps * (w * w * s - al * c), -eps * al * s,
            -eps * al * c]


OUT = ("phi", "phi_dot", "F1", "F2", "Ft1", "Ft2")


@pytest.mark.parametrize("t0", [0.0, 12.5])
def test_unbalance_forcing_outputs_at_start_and_after_steps(forcing: InProcess,
                                                            t0: float) -> None:
    p = {"epsilon": 0.3, "Omega": 1.7, "alpha": 0.05, "phi0": -0.4}
    with forcing.instance() as f:
        f.set(**p)
        f.slave.setupExperiment(startTime=t0)
        f.slave.enterInitializationMode()
        # valid already in initialization mode, and right after it, at the start time
        assert np.allclose(f.get(*OUT), _closed(t0, *p.values()), rtol=1e-14, atol=1e-13)
        f.slave.exitInitializationMode()
        assert np.allclose(f.get(*OUT), _closed(t0, *p.values()), rtol=1e-14, atol=1e-13)
        t = t0
        for H in (0.1, 0.37, 2.0, 1e-3, 5.0):  # any step size: closed forms, no error
            f.slave.doStep(t, H)
            t += H
            assert np.allclose(f.get(*OUT), _closed(t, *p.values()), rtol=1e-14, atol=1e-13)


def test_unbalance_forcing_state_and_bad_input(forcing: InProcess) -> None:
    with forcing.instance() as f:
        f.init(alpha=0.2)
        f.slave.doStep(0.0, 1.0)
        state = f.slave.getFMUstate()
        f.slave.doStep(1.0, 1.0)
        after = f.get(*OUT)
        f.slave.setFMUstate(state)
        assert f.get(*OUT) == pytest.approx(_closed(1.0, 0.1, 1.02, 0.2, 0.0), abs=1e-15)
        f.slave.doStep(1.0, 1.0)
        assert f.get(*OUT) == after  # bit-identical continuation
        f.slave.freeFMUstate(state)
    with forcing.instance() as f:
        f.refused(lambda: f.set(epsilon=-0.1), match=("epsilon", ">= 0"))
        f.refused(lambda: f.set(Omega=math.inf), match="Omega")


def test_speed_profile_fmu(profile: InProcess) -> None:
    tab = "0 0.5; 50 1.5; 80 1.0"
    st = SpeedTable.parse(tab, 0.3)
    names = ("phi", "phi_dot", "phi_ddot", "F1", "F2", "Ft1", "Ft2")
    with profile.instance() as f:
        f.set(table=tab, phi0=0.3, epsilon=0.2)
        f.init()
        t = 0.0
        for H in (0.0, 10.0, 40.0, 0.5, 29.5, 3.0, 100.0):
            if H:
                f.slave.doStep(t, H)
                t += H
            phi, w, a = st.angle(t)
            F1, F2 = unbalance_force(0.2, phi, w, a)
            want = [phi, w, a, F1, F2, -0.2 * a * math.sin(phi), -0.2 * a * math.cos(phi)]
            assert np.allclose(f.get(*names), want, rtol=1e-14, atol=1e-14), t
    with profile.instance() as f:
        f.refused(lambda: f.set(table="0 1; -1 2"), match=("table", "increase strictly"))


# --- cross-check reference results --------------------------------------------------------
def _rows(data: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    return np.column_stack([data[n] for n in names])


@pytest.mark.parametrize("model", ["UnbalanceForcing", "SpeedProfile"])
def test_source_reference_results(fmu_dir: Path, model: str) -> None:
    """models/<Model>/<Model>_ref.csv (closed forms) is up to date, inside the FMU under
    extra/, and matches a run of the FMU at its defaults: fmpy's validate_result and a tight
    norm (closed forms: only rounding differs)."""
    mod = _make_ref(model)
    assert crosscheck.differing(mod.files(), MODELS / model, **mod.OPTIONS) == []
    with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as z:
        for name in mod.files():
            assert z.read(f"extra/{name}") == (MODELS / model / name).read_bytes()
    ref = read_csv(MODELS / model / f"{model}_ref.csv")
    opt = read_ref_opt_file(MODELS / model / f"{model}_ref.opt")
    names = ref.dtype.names[1:]
    res = simulate_fmu(str(fmu_dir / f"{model}.fmu"), start_time=opt["StartTime"],
                       stop_time=opt["StopTime"], output_interval=opt["StepSize"],
                       output=list(names))
    assert validate_result(res, ref) == 0
    # the reference's grid is a subset of the run's
    idx = np.searchsorted(res["time"], ref["time"])
    assert np.allclose(res["time"][idx], ref["time"], rtol=0, atol=1e-9)
    scale = np.abs(_rows(ref, names)).max()
    assert np.abs(_rows(res[idx], names) - _rows(ref, names)).max() <= 1e-12 * scale
