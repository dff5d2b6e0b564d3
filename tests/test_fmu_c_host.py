"""A non-Python host: a small C master (tests/c_host/fmi2_host.c) loads JeffcottRotor.fmu's
binary with dlopen, Python coming from LD_PRELOAD of libpython as the README says. The FMU
starts the interpreter itself, steps like the core does, and answers bad input with fmi2Error
(status 3) and a log message, without a crash."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description

from georotor.rotor.model import jeffcott_model

HERE = Path(__file__).resolve().parent
LIBPYTHON = Path(sysconfig.get_config_var("LIBDIR") or "") / (
    sysconfig.get_config_var("LDLIBRARY") or "")


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    if shutil.which("gcc") is None:
        pytest.skip("gcc not found")
    if not LIBPYTHON.name.endswith(".so") and ".so." not in LIBPYTHON.name:
        pytest.skip(f"this Python has no shared libpython ({LIBPYTHON})")
    exe = tmp_path_factory.mktemp("c_host") / "fmi2_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-O1", "-Wall", f"-I{headers}", str(HERE / "c_host" / "fmi2_host.c"),
                    "-o", str(exe), "-ldl"], check=True)
    return exe


def test_a_c_host_runs_the_fmu(host: Path, fmu_dir: Path, tmp_path: Path) -> None:
    fmu = fmu_dir / "JeffcottRotor.fmu"
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    where = Path(extract(str(fmu), unzipdir=str(tmp_path / "fmu")))
    binary = where / "binaries" / "linux64" / "JeffcottRotor.so"
    n, H = 50, 0.1
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    # the embedded interpreter finds numpy where this test's Python has it
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p.endswith("site-packages"))
    env["LD_PRELOAD"] = str(LIBPYTHON)
    res = subprocess.run([str(host), str(binary), (where / "resources").as_uri(), md.guid,
                          str(n), str(H), str(vr["q1"]), str(vr["m"])],
                         capture_output=True, text=True, env=env, timeout=120, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    lines = res.stdout.splitlines()
    assert "setReal bad -> 3" in lines and "doStep H=0 -> 3" in lines
    assert any(line.startswith("LOG 3") and "m: must be > 0" in line for line in lines)
    assert any("communicationStepSize must be finite and > 0" in line for line in lines)
    out = np.array([float(line.split()[1]) for line in lines if line.startswith("OUT ")])
    core = jeffcott_model()  # the FMU's defaults
    expected = []
    for k in range(n):
        core.t = k * H  # the FMU follows the host's clock, k H (its own sum differs by ulps)
        expected.append(core.advance(H, (0.0, 0.0))[0])
    expected = np.array(expected)
    assert len(out) == n and np.array_equal(out, expected)
    assert lines[-1] == "DONE"
