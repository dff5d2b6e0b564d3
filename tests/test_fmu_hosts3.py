"""FMI 3.0 in Python hosts, as tests/test_fmu_hosts.py has FMI 2.0: the interpreter-lifetime
rules (a C master in a Python process that steps, terminates and frees its FMI 3.0 instance
after Py_FinalizeEx is answered with fmi3Error and exits cleanly), and the FMI 2.0 and FMI 3.0
builds of one model side by side in one process (they share the runtime package, which is the
same code): instances of both, stepped alternately, give the same values bit for bit."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import fmpy
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

HERE = Path(__file__).resolve().parent
TIMEOUT = 300

SHUTDOWN = """
    import ctypes, sys
    from pathlib import Path
    d = Path(sys.argv[2])
    md = (d / "modelDescription.xml").read_text()
    token = md.split('instantiationToken="')[1].split('"')[0]
    lib = ctypes.CDLL(sys.argv[1])
    rc = lib.open_and_leave(str(d / "binaries/x86_64-linux/JeffcottRotor.so").encode(),
                            (str(d / "resources") + "/").encode(), token.encode())
    print("opened", rc, flush=True)
"""


def test_a_master_that_frees_after_python_shut_down(fmu3_dir: Path, tmp_path: Path) -> None:
    if shutil.which("gcc") is None:
        pytest.skip("gcc not found")
    so = tmp_path / "atexit_master3.so"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O1", f"-I{headers}",
                    str(HERE / "c_host" / "atexit_master3.c"), "-o", str(so), "-ldl"],
                   check=True)
    where = Path(extract(str(fmu3_dir / "JeffcottRotor.fmu"), unzipdir=str(tmp_path / "x")))
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(SHUTDOWN), str(so), str(where)],
                       cwd=tmp_path, capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert "doStep in Python's lifetime -> 0" in lines
    assert "atexit (after Py_FinalizeEx): doStep -> 3" in lines
    assert "atexit: terminate -> 3" in lines
    assert lines[-1] == "atexit: freeInstance ... returned"
    assert "fmi3DoStep called after the Python interpreter shut down: nothing done (fmi3Error)" \
        in r.stderr


def test_fmi2_and_fmi3_builds_side_by_side(fmu_dir: Path, fmu3_dir: Path,
                                           tmp_path: Path) -> None:
    slaves = []
    for v, fmu in ((2, fmu_dir / "JeffcottRotor.fmu"), (3, fmu3_dir / "JeffcottRotor.fmu")):
        md = read_model_description(str(fmu))
        d = extract(str(fmu), unzipdir=str(tmp_path / f"x{v}"))
        s = (FMU2Slave if v == 2 else FMU3Slave)(
            guid=md.guid, unzipDirectory=d, modelIdentifier="JeffcottRotor",
            instanceName=f"side{v}")
        s.instantiate()
        if v == 2:
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
        else:
            s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
        vr = {x.name: x.valueReference for x in md.modelVariables}
        outs = [vr[n] for n in ("q1", "q2", "p1", "p2", "energy")]
        get = s.getReal if v == 2 else s.getFloat64
        slaves.append((s, get, outs))
    try:
        t, h = 0.0, 0.1
        for _ in range(100):
            values = []
            for s, get, outs in slaves:  # alternately, in one process
                s.doStep(t, h)
                values.append(get(outs))
            assert values[0] == values[1]
            t += h
        assert values[0] != [0.0] * 5
    finally:
        for s, _, _ in slaves:
            s.terminate()
            s.freeInstance()
