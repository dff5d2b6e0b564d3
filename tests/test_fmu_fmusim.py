"""The Reference-FMUs' fmusim (C; FMI 2.0 and 3.0) runs the FMI 3.0 build: each model's
cross-check experiment (models/<Model>/: stop time, step, input file) under ``env -i``, FMI 3.0
and FMI 2.0 alike. Its FMI 3.0 output file is its FMI 2.0 output file character for character
(FERotor's with the FMI 3.0 array q after the same columns); for the
models without inputs it is fmpy's run of the same FMU to the digits fmusim prints (with inputs
the two hosts interpolate them with their own arithmetic, and their clocks round differently:
an output that cancels, such as a bearing force through zero, then differs beyond the printed
digits). fmusim is not part of
this project (build it as /work/shared/reference/hosts.md tells); these tests skip without it:
GEOROTOR_FMUSIM=/path/to/fmusim, or fmusim on PATH."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.util import read_csv
from test_fmu_c_host import blas_env
from test_fmu_fmi3 import run_options

from georotor.rotor.events import AT_EVENT_ULPS
from georotor.rotor.fedata import load

ROOT = Path(__file__).resolve().parent.parent
MODELS = ("DCMotor", "FERotor", "JeffcottRotor", "LinearBearing", "SpeedProfile",
          "UnbalanceForcing")
FMUSIM = os.environ.get("GEOROTOR_FMUSIM") or shutil.which("fmusim")
# fmusim writes a Float64 with "%.16g" (its FMIRecorder.c): 16 significant digits, a relative
# error of at most 5e-16; reading it back rounds once more, by half an ulp (2^-53)
PRINTED = 0.5e-15 + 2.0 ** -53

pytestmark = pytest.mark.skipif(FMUSIM is None, reason="fmusim not found (GEOROTOR_FMUSIM)")


def fmusim(fmu: Path, model: str, out: Path) -> Path:
    kw = run_options(model, fmu)
    args = [FMUSIM, "--interface-type", "cs", "--start-time", repr(kw["start_time"]),
            "--stop-time", repr(kw["stop_time"]), "--output-interval", repr(kw["step_size"])]
    inp = ROOT / "models" / model / f"{model}_in.csv"
    if inp.is_file():
        args += ["--input-file", str(inp)]
    env = {"PATH": "/usr/bin:/bin", "HOME": str(out.parent), **blas_env()}
    r = subprocess.run(["env", "-i", *[f"{k}={v}" for k, v in env.items()], *args,
                        "--output-file", str(out), str(fmu)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return out


@pytest.mark.parametrize("model", MODELS)
def test_fmusim_runs_fmi3_as_fmi2_and_as_fmpy(fmu_dir: Path, fmu3_dir: Path, model: str,
                                              tmp_path: Path) -> None:
    out3 = fmusim(fmu3_dir / f"{model}.fmu", model, tmp_path / "fmi3.csv")
    out2 = fmusim(fmu_dir / f"{model}.fmu", model, tmp_path / "fmi2.csv")
    # the FMI 2.0 file's columns, as printed, and FMI 3.0's array q after them (FERotor)
    rows2 = out2.read_text().splitlines()
    rows3 = out3.read_text().splitlines()
    assert len(rows3) == len(rows2)
    if model.startswith("FERotor"):  # fmusim prints an array as one column, space-separated
        ndof = int(read_model_description(str(fmu3_dir / f"{model}.fmu")).modelVariables[
            -1].dimensions[0].start)
        assert rows3[0] == rows2[0] + ',"q"'
        assert all(len(r.rsplit(",", 1)[1].split()) == ndof for r in rows3[1:])
        rows3 = [r.rsplit(",", 1)[0] for r in rows3]
    assert rows3 == rows2
    if (ROOT / "models" / model / f"{model}_in.csv").is_file():
        return
    got = read_csv(str(out3))
    ref = simulate_fmu(str(fmu3_dir / f"{model}.fmu"), **run_options(model, fmu3_dir /
                                                                       f"{model}.fmu"))
    assert len(got) == len(ref) > 10
    for name in got.dtype.names:
        a, b = got[name], ref[name]
        assert np.all(np.abs(a - b) <= PRINTED * np.abs(b)), name


def test_fmusim_takes_the_early_return(fmu3_dir: Path, tmp_path: Path) -> None:
    """--early-return-allowed: fmusim records the torque shaft's speed event (closed form:
    W = W0 + T t / J) between its grid points, as fmpy does (tests/test_early_return.py)."""
    W0, T, target = 100.0, 2.0, 100.4
    J = float(load("rotor_example").Ip)
    t_event = (target - W0) * J / T
    out = tmp_path / "early.csv"
    start = {"shaft": "torque", "Omega": W0, "unbalance_me": 0, "torque": T,
             "event_speed": target}
    args = [FMUSIM, "--interface-type", "cs", "--early-return-allowed", "--stop-time", "0.3",
            "--output-interval", "0.01", "--output-variable", "shaft_speed"]
    for name, value in start.items():
        args += ["--start-value", name, str(value)]
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), **blas_env()}
    r = subprocess.run(["env", "-i", *[f"{k}={v}" for k, v in env.items()], *args,
                        "--output-file", str(out), str(fmu3_dir / "FERotor.fmu")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    got = read_csv(str(out))
    assert len(got) == 32  # the 31 grid points and the event
    i = int(np.argmin(abs(got["time"] - t_event)))
    # test_early_return's bound (the speed's rounding over the substeps), and the printing
    tol = math.ceil(0.01 / 1e-4) * AT_EVENT_ULPS * math.ulp(target) + PRINTED * target
    assert got["time"][i] == pytest.approx(t_event, abs=tol * J / T + PRINTED * t_event)
    assert got["shaft_speed"][i] == pytest.approx(target, abs=tol)
