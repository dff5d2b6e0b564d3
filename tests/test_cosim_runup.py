"""A run-up and a coast-down of an FE rotor as a system: models/FERunup.ssp (SpeedProfile.fmu
drive-coupled to FERotor.fmu, rotor_example_with_damping 0 -> 300 -> 0 rad/s) in libcosim and
fmpy.ssp, against the reference results in the cross-check layout (models/FERunup/, a
tight-tolerance solution of the run-up equation, never a co-simulation), whose first half is
checked against the DOP853 run-up stored with ROSS's in models/fe/ross_reference.json.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from fmuhelp import fmpy_ssp_parameters, fmpy_ssp_with_strings

from georotor.build import ssp as sspmod
from georotor.build.systems import FE_RUNUP

ROOT = Path(__file__).resolve().parent.parent
HERE = ROOT / "models" / "FERunup"
NS = 1_000_000_000  # libcosim's clock: nanoseconds


def _module(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


RIG = FE_RUNUP
REF = read_csv(str(HERE / "FERunup_ref.csv"))
OUTS = ("rotor.probe_x", "rotor.probe_y")
# The run-up scheme's error on this run at h = 1e-4 s, of the peak: measured 8.9e-4 over the
# run-up half (ROSS's Newmark: 1.0e-3 on it) and 2.3e-3 over the coast-down, which passes the
# critical speeds with the run-up's free vibration on top; second order (5.8e-4 at h / 2).
BOUND = 3e-3


@pytest.fixture(scope="module")
def ssp(fmu_dir: Path, tmp_path_factory) -> Path:
    return sspmod.build(fmu_dir, tmp_path_factory.mktemp("ssp") / "FERunup.ssp", RIG)


def _error(t: np.ndarray, values: dict[str, np.ndarray]) -> float:
    """max |value - reference| / max |reference| at the reference's times (which must be
    among t)."""
    idx = np.searchsorted(t, REF["time"] - 1e-9)
    assert np.allclose(t[idx], REF["time"], rtol=0, atol=1e-9)
    scale = max(np.abs(REF[o]).max() for o in OUTS)
    return max(float(np.abs(values[o][idx] - REF[o]).max()) for o in OUTS) / scale


def test_committed_ssd_is_what_the_build_writes(fmu_dir: Path) -> None:
    assert (HERE / "SystemStructure.ssd").read_text(encoding="utf-8") == sspmod.ssd_text(
        fmu_dir, RIG)


def test_the_reference_is_the_stored_dop853_runup_in_its_first_half() -> None:
    """Radau (rtol 1e-8) over the run-up half equals DOP853 (rtol 1e-10, stored with ROSS's
    run-up in ross_reference.json) to 1e-8 of the peak (measured 7e-11 on its first 0.1 s):
    two independent solvers of the same equation."""
    r = json.loads((ROOT / "models" / "fe" / "ross_reference.json").read_text())
    run = r["models"]["rotor_example_with_damping"]["runup"]["runup"]
    assert run["speed_points"] == [[0.0, 0.0], [0.6, 300.0]]
    dt = run["dt"] * run["decimation"]  # 1 ms; the reference CSV: every 2 ms
    t = np.arange(len(run["reference"]["x"])) * dt
    both = np.isin(np.round(t / 2e-3, 6), np.round(REF["time"] / 2e-3, 6))
    sel = REF["time"] <= 0.6 + 1e-12
    ref = np.column_stack([REF["rotor.probe_x"][sel], REF["rotor.probe_y"][sel]])
    dop = np.column_stack([np.asarray(run["reference"]["x"])[both],
                           np.asarray(run["reference"]["y"])[both]])
    assert dop.shape == ref.shape
    assert np.abs(ref - dop).max() <= 1e-8 * np.abs(dop).max()
    # the speed column is the table's: 0 -> 300 -> 0 rad/s
    assert REF["drive.phi_dot"].max() == 300.0 and REF["drive.phi_dot"][-1] == 0.0


def test_libcosim_runs_the_runup_ssp(ssp: Path) -> None:
    """libcosim (every binding applied, the table and the model included) reproduces the
    reference to the scheme's error over the run-up and the coast-down."""
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from test_cosim_libcosim import _run

    T, H = RIG["stop"], RIG["step"]
    ex = CosimExecution.from_ssp_file(str(ssp))
    n = round(T / H)
    lc = _run(ex, list(OUTS) + ["drive.phi_dot"], T, n)
    t = lc[OUTS[0]][0] / NS
    vals = {o: lc[o][1] for o in OUTS}
    assert np.allclose(lc["drive.phi_dot"][1][np.searchsorted(t, REF["time"] - 1e-9)],
                       REF["drive.phi_dot"], rtol=0, atol=1e-9)
    err = _error(t, vals)
    assert err < BOUND, err


def test_fmpy_ssp_runs_the_runup_ssp(ssp: Path, fmu_dir: Path, monkeypatch) -> None:
    """fmpy.ssp (fmpy 0.3.32) applies no binding of the SSD and cannot set a String: the test
    passes the parameters and adds the one missing branch (String) to its set_value; the rest
    is fmpy.ssp's. Its rows hold the end of the step stamped at its start
    (tests/test_cosim_libcosim.py), and its first step runs on zero inputs (no initial
    exchange: at rest, speed 0, the same)."""
    import fmpy.ssp.simulation as sim

    fmpy_ssp_with_strings(monkeypatch)
    ps = fmpy_ssp_parameters(RIG)
    T, H = RIG["stop"], RIG["step"]
    fm = sim.simulate_ssp(str(ssp), stop_time=T, step_size=H, parameter_set=ps)
    t = np.concatenate([[0.0], fm["time"] + H])
    vals = {o: np.concatenate([[0.0], fm[o]]) for o in OUTS}
    err = _error(t[: len(t)], vals)
    assert err < BOUND, err
