"""Cross-check completeness: the FMUs with models/<Model>/ laid out as an FMI cross-check vendor
tree (fmus/2.0/cs/linux64/georotor/<version>/<Model>/): fmpy's validate_test_fmu finds no
problem, each reference carries every output in at most 1000 rows (and an input file with
every input where the model has inputs), and fmpy's cross-check runner passes every model in
one process. FERotor's reference (the exact solution of its FE model) is checked against what
models/fe/ross_reference.json stored from ROSS, and converges with the FMU."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.cross_check.validate_vendor_repo import validate_test_fmu
from fmpy.util import read_csv, read_ref_opt_file, validate_result

import georotor
from georotor.build.fmu import all_models
from georotor.host import crosscheck

ROOT = Path(__file__).resolve().parent.parent
MODELS = tuple(all_models())  # every FMU the build makes
MAX_ROWS = 1000  # fmpy's cross-check report marks a larger reference


@pytest.fixture(scope="module")
def vendor(fmu_dir: Path, tmp_path_factory) -> Path:
    """fmus/2.0/cs/linux64/georotor/<version>/<Model>/ with the FMU, its reference files and
    its ReadMe.md (models/<Model>/README.md)."""
    root = tmp_path_factory.mktemp("crosscheck")
    tree = root / "fmus" / "2.0" / "cs" / "linux64" / "georotor" / georotor.__version__
    for m in MODELS:
        d = tree / m
        d.mkdir(parents=True)
        shutil.copy(fmu_dir / f"{m}.fmu", d)
        for f in (ROOT / "models" / m).glob(f"{m}_*"):
            shutil.copy(f, d)
        shutil.copy(ROOT / "models" / m / "README.md", d / "ReadMe.md")
    return root


@pytest.mark.parametrize("model", MODELS)
def test_validate_test_fmu_finds_no_problem(vendor: Path, model: str) -> None:
    d = next(vendor.rglob(f"georotor/*/{model}"))
    assert validate_test_fmu(str(d)) == []


@pytest.mark.parametrize("model", MODELS)
def test_each_reference_has_every_output(fmu_dir: Path, model: str) -> None:
    md = read_model_description(str(fmu_dir / f"{model}.fmu"))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    here = ROOT / "models" / model
    ref = read_csv(str(here / f"{model}_ref.csv"), variable_names=outputs)
    assert set(ref.dtype.names[1:]) == set(outputs) and ref.size <= MAX_ROWS
    if inputs:
        inp = read_csv(str(here / f"{model}_in.csv"), variable_names=inputs)
        assert set(inp.dtype.names[1:]) == set(inputs) and inp.size <= MAX_ROWS
    # and it is what the model's make_ref.py computes (independently of the FMU)
    spec = importlib.util.spec_from_file_location(f"make_ref_{model}", here / "make_ref.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert crosscheck.differing(mod.files(), here, **mod.OPTIONS) == []


RUNNER = """
    import json, os, sys
    import fmpy
    from fmpy.cross_check import cross_check as cc
    from fmpy.util import read_csv, read_ref_opt_file, validate_result
    cc.plot_result = lambda *a, **k: None  # result.png needs plotly, not a test dependency

    def simulate(options):
        inp = read_csv(options["input_filename"]) if "input_filename" in options else None
        return fmpy.simulate_fmu(filename=options["fmu_filename"], validate=False,
                                 output_interval=options["step_size"],
                                 stop_time=options["stop_time"], input=inp,
                                 output=options["output_variable_names"])

    root = sys.argv[1]
    cc.cross_check(fmus_dir=os.path.join(root, "fmus"), report=os.path.join(root, "report.html"),
                   result_dir=os.path.join(root, "results"), simulate=simulate,
                   tool_name="FMPy", tool_version=fmpy.__version__, skip=lambda o: False,
                   readme=lambda: "fmpy's cross-check runner, one process")
    found = {}
    for dirpath, _, files in os.walk(os.path.join(root, "results")):
        for f in files:
            if f in ("passed", "failed", "rejected"):
                found[os.path.basename(dirpath)] = f
    print(json.dumps(found))
"""


def test_the_cross_check_runner_passes_every_model_in_one_process(vendor: Path) -> None:
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(RUNNER), str(vendor)],
                       capture_output=True, text=True, timeout=600, cwd=vendor)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.splitlines()[-1]) == {m: "passed" for m in MODELS}
    report = (vendor / "report.html").read_text()
    assert "label label-danger" not in report and "label label-warning" not in report


# --- FERotor's reference ----------------------------------------------------------------
@pytest.fixture(scope="module")
def fe_ref() -> np.ndarray:
    return read_csv(str(ROOT / "models" / "FERotor" / "FERotor_ref.csv"))


def test_fe_reference_is_what_ross_stored(fe_ref: np.ndarray) -> None:
    """The probe equals the exact response models/fe/export_ross.py stored with ROSS's runs
    (every 1 ms; ours every 2 ms) to 1e-12 of its peak, and ROSS's default time_response
    (scipy.signal.lsim at dt = 1e-4, linearly interpolated input) to 1e-3 (seen 2.1e-4)."""
    data = json.loads((ROOT / "models" / "fe" / "ross_reference.json").read_text())
    tr = data["models"]["rotor_example"]["time_response"]
    assert (tr["speed"], tr["unbalance_node"], tr["unbalance_magnitude"], tr["probe_node"]) == (
        500.0, 2, 1e-3, 3)  # the FMU's defaults, as make_ref.py takes them
    t = np.array(tr["t_out"])
    assert np.allclose(t[::2], fe_ref["time"], rtol=0, atol=1e-12)
    for axis in ("x", "y"):
        ours = fe_ref[f"probe_{axis}"]
        exact = np.array(tr["exact"][axis])[::2]
        lsim = np.array(tr["default"][axis])[::2]
        peak = np.abs(exact).max()
        assert np.abs(ours - exact).max() <= 1e-12 * peak
        assert np.abs(ours - lsim).max() <= 1e-3 * peak


# The acceptance bound: the FMU at its defaults, every output within this fraction of
# its peak of the exact reference (exact, the default at constant speed, is round-off: the
# stored solution's 1e-12 and the exact flow's 2 W eps, tests/test_fmu_ferotor.py).
DEFAULT_BOUND = 1e-6


def test_the_default_run_is_the_fe_reference(fmu_dir: Path, fe_ref: np.ndarray) -> None:
    """The cross-check run at the defaults (the DefaultExperiment of FERotor_ref.opt, the
    inputs of FERotor_in.csv, no start value set): fmpy's validate_result finds no point
    outside its band, and every output is within DEFAULT_BOUND of its peak."""
    here = ROOT / "models" / "FERotor"
    opt = read_ref_opt_file(str(here / "FERotor_ref.opt"))
    md = read_model_description(str(fmu_dir / "FERotor.fmu"))
    de = md.defaultExperiment
    assert (opt["StartTime"], opt["StopTime"], opt["StepSize"]) == (
        float(de.startTime), float(de.stopTime), float(de.stepSize))
    names = list(fe_ref.dtype.names[1:])
    res = simulate_fmu(str(fmu_dir / "FERotor.fmu"), validate=False,
                       output_interval=opt["StepSize"], stop_time=opt["StopTime"],
                       input=read_csv(str(here / "FERotor_in.csv")), output=names)
    assert validate_result(res, fe_ref) == 0
    idx = np.searchsorted(res["time"], fe_ref["time"] - 1e-12)
    assert np.allclose(res["time"][idx], fe_ref["time"], rtol=0, atol=1e-9)
    for n in names:
        assert (np.abs(res[n][idx] - fe_ref[n]).max()
                <= DEFAULT_BOUND * np.abs(fe_ref[n]).max()), n


def test_the_fmu_converges_to_the_fe_reference(fmu_dir: Path, fe_ref: np.ndarray) -> None:
    """gauss4 at h = 1e-5: every output to 1e-4 of its peak (seen 3.4e-5): the reference's
    bearing reactions, sum and energy mean what the FMU's outputs mean."""
    names = list(fe_ref.dtype.names[1:])
    res = simulate_fmu(str(fmu_dir / "FERotor.fmu"), stop_time=1.0, output_interval=2e-3,
                       start_values={"method": "gauss4", "h": 1e-5}, output=names)
    assert np.allclose(res["time"], fe_ref["time"], rtol=0, atol=1e-9)
    for n in names:
        assert np.abs(res[n] - fe_ref[n]).max() <= 1e-4 * np.abs(fe_ref[n]).max(), n
