"""Python hosts as masters this project did not write use them: the interpreter's lifetime
(a C master inside Python that frees its FMUs after Python's shutdown, libcosim's execution
left open at exit), Ctrl-C during a long call, any sequence of FMUs and builds in one process
(each runs its own code, the host's sys.path and modules untouched, a wrong GUID refused), and
the GUID derived from the content (the same sources built twice give the same GUID).

Each scenario that ends a process runs in a fresh Python (subprocess), as a user's would."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import zipfile
from collections.abc import Iterator
from pathlib import Path

import fmpy
import pytest
from fmpy import read_model_description
from fmuhelp import Unzipped

from georotor.build.fmu import all_models

ROOT = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent
MODELS = tuple(all_models())  # every FMU the build makes (a new one is covered at once)
TIMEOUT = 300  # a shared 2-core machine: generous; each script takes a few seconds


def python(script: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(script), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=TIMEOUT)


# --- the interpreter's lifetime ------------------------------------------------------------
SHUTDOWN = """
    import ctypes, sys
    from pathlib import Path
    d = Path(sys.argv[2])
    md = (d / "modelDescription.xml").read_text()
    guid = md.split('guid="')[1].split('"')[0]
    lib = ctypes.CDLL(sys.argv[1])
    rc = lib.open_and_leave(str(d / "binaries/linux64/JeffcottRotor.so").encode(),
                            (d / "resources").as_uri().encode(), guid.encode())
    print("opened", rc, flush=True)
"""


def test_a_master_that_frees_after_python_shut_down(fmu_dir: Path, tmp_path: Path) -> None:
    """As OMSimulator's and libcosim's Python packages do (C++ static destructors, atexit):
    calls after Py_FinalizeEx return fmi2Error without touching Python, the free returns, the
    process exits cleanly."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not found")
    so = tmp_path / "atexit_master.so"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O1", f"-I{headers}",
                    str(HERE / "c_host" / "atexit_master.c"), "-o", str(so), "-ldl"], check=True)
    where = Path(fmpy.extract(str(fmu_dir / "JeffcottRotor.fmu"), unzipdir=str(tmp_path / "x")))
    r = python(SHUTDOWN, str(so), str(where), cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert "doStep in Python's lifetime -> 0" in lines
    assert "atexit (after Py_FinalizeEx): doStep -> 3" in lines
    assert "atexit: terminate -> 3" in lines
    assert lines[-1] == "atexit: freeInstance ... returned"
    assert "called after the Python interpreter shut down" in r.stderr


LEFT_OPEN = """
    import sys
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(sys.argv[1])
    rotor = ex.slave_index_from_instance_name("rotor")
    q1 = {v.name.decode(): v.reference for v in ex.slave_variables(rotor)}["q1"]
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    ex.simulate_until(int(10e9))
    print("q1", repr(obs.last_real_values(rotor, [q1])[0]), flush=True)
    KEEP = (ex, obs)  # left open: libcosim frees the FMUs while Python shuts down
"""


def test_libcosim_left_open_at_exit(fmu_dir: Path, tmp_path: Path) -> None:
    pytest.importorskip("libcosimpy")
    r = python(LEFT_OPEN, str(fmu_dir / "RotorRig.ssp"), cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.startswith("q1 ")


CTRL_C = """
    import json, os, signal, sys, threading, time
    from fmuhelp import Unzipped
    from fmpy.fmi1 import FMICallException
    u = Unzipped(sys.argv[1])
    inst = u.instance()
    # 1.5e6 rows: about a second of Python in the FMU's fmi2SetString (the table is parsed
    # and checked), below the table's maximum length (16 Mi characters)
    table = ";".join(f"{i} 1" for i in range(1_500_000))
    assert len(table) < 16 * 2**20
    threading.Timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    t0 = time.perf_counter()
    seen = []
    try:
        for attempt in range(3):  # a master loop that goes on after an FMU error (a sweep)
            try:
                inst.set(table=table)
                seen.append("ok")
            except FMICallException as e:
                seen.append(f"fmi2 status {e.status}")
        seen.append("loop ended: the interrupt was lost")
    except KeyboardInterrupt:
        seen.append("KeyboardInterrupt")
    print(json.dumps({"seen": seen, "after": time.perf_counter() - t0,
                      "log": [m for _, _, m in inst.log]}))
"""


def test_ctrl_c_in_a_python_host_reaches_the_host(fmu_dir: Path, tmp_path: Path) -> None:
    """Issue 11, item 5: Ctrl-C during a long call gives fmi2Error and is handed back to the
    host's interpreter, so the host stops as the user asked (not one more call)."""
    # (SIGINT's default in the child, as in a terminal: a suite started in the background
    # by a shell without job control inherits SIGINT ignored)
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(CTRL_C),
                        str(fmu_dir / "SpeedProfile.fmu")], cwd=HERE, capture_output=True,
                       text=True, timeout=TIMEOUT,
                       preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert r.returncode == 0, r.stdout + r.stderr
    out = json.loads(r.stdout.splitlines()[-1])
    assert out["seen"][-1] == "KeyboardInterrupt" and "ok" not in out["seen"], out
    assert len(out["seen"]) <= 2, out  # at most the refused call itself, then the interrupt
    assert any("interrupted (KeyboardInterrupt)" in m for m in out["log"]), out["log"]


# --- many FMUs and builds in one process ----------------------------------------------------
SEQUENCE = """
    import json, sys
    import pythonfmu  # a host module the FMUs must leave alone
    from fmpy import simulate_fmu
    path0, mods0 = list(sys.path), dict(sys.modules)
    runs = []
    for fmu in sys.argv[1:]:
        r = simulate_fmu(fmu, stop_time=0.5, output_interval=0.1)
        runs.append([fmu.rsplit("/", 1)[1], len(r), r.dtype.names[1]])
    changed = [n for n, m in mods0.items() if sys.modules.get(n) is not m]
    import pythonfmu as again
    print(json.dumps({"runs": runs, "path_same": sys.path == path0, "changed": changed,
                      "pythonfmu_same": again is mods0["pythonfmu"],
                      "added": sorted({n.split(".")[0] for n in sys.modules} - {
                          n.split(".")[0] for n in mods0})}))
"""


def test_any_sequence_of_fmus_in_one_process(fmu_dir: Path, tmp_path: Path) -> None:
    """simulate_fmu of every FMU, one after the other, then the first two again (fmpy extracts
    each into a new folder and deletes it after): all run, the host's sys.path and modules are
    untouched; the FMUs add their own packages (georotor_<hash>, one per FMU), never georotor."""
    fmus = [str(fmu_dir / f"{m}.fmu") for m in MODELS + MODELS[:2]]
    r = python(SEQUENCE, *fmus, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.splitlines()[-1])
    assert [run[0] for run in out["runs"]] == [f"{m}.fmu" for m in MODELS + MODELS[:2]]
    assert all(run[1] == 6 for run in out["runs"])
    assert out["path_same"] and out["changed"] == [] and out["pythonfmu_same"]
    ours = [n for n in out["added"] if n.startswith("georotor")]
    assert len(ours) == len(MODELS) and all(n.startswith("georotor_") for n in ours), ours


def test_a_wrong_guid_is_refused_with_a_message(fmu_dir: Path) -> None:
    u = Unzipped(fmu_dir / "UnbalanceForcing.fmu")
    try:
        from fmpy.fmi2 import FMU2Slave

        from georotor.host import fmulog

        log = fmulog.register("wrongguid")
        slave = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=u.dir,
                          modelIdentifier="UnbalanceForcing", instanceName="wrongguid")
        with pytest.raises(Exception, match="[Ff]ailed to instantiate"):
            slave.instantiate(callbacks=fmulog.callbacks())
        fmulog.unregister("wrongguid", log)
        assert any("wrong GUID {00000000-0000-0000-0000-000000000000}" in m
                   for _, _, m in log), log
    finally:
        u.cleanup()


def _build(out: Path, pkg: Path | None = None, model: str = "JeffcottRotor") -> Path:
    """build_fmu.py's build of one model, from the checkout or from another package tree."""
    import build_fmu

    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="georotor_build_") as td:
        tmp = Path(td)
        return build_fmu.build_one(model, out, build_fmu.compile_c(tmp),
                                   build_fmu.python_facts(), tmp, pkg or build_fmu.PKG)


@pytest.fixture(scope="module")
def rebuilt(tmp_path_factory) -> Iterator[Path]:
    """JeffcottRotor built from a changed copy of the sources (its omega_h output is -1)."""
    import build_fmu

    where = tmp_path_factory.mktemp("rebuilt")
    pkg = where / "src" / "georotor"
    shutil.copytree(build_fmu.PKG, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    slave = pkg / "fmi" / "slaves" / "JeffcottRotor.py"
    text = slave.read_text()
    assert 'self.values["omega_h"] = model.omega_h()' in text
    slave.write_text(text.replace('self.values["omega_h"] = model.omega_h()',
                                  'self.values["omega_h"] = -1.0'))
    yield _build(where / "fmu", pkg)


def omega_h(fmu: Path) -> float:
    u = Unzipped(fmu)
    try:
        with u.instance() as inst:
            inst.init()
            return inst.real("omega_h")
    finally:
        u.cleanup()


def test_a_rebuilt_fmu_runs_its_own_code(fmu_dir: Path, rebuilt: Path) -> None:
    """The first build, the rebuilt one, the first again, in this one process: each its own."""
    first = fmu_dir / "JeffcottRotor.fmu"
    assert read_model_description(str(first)).guid != read_model_description(str(rebuilt)).guid
    a = omega_h(first)
    assert 0.99 < a < 1.01  # exp-strang at h = 0.01: omega_h close to omega = 1
    assert omega_h(rebuilt) == -1.0
    assert omega_h(first) == a


def test_the_same_sources_built_twice_give_the_same_guid(fmu_dir: Path, tmp_path: Path) -> None:
    again = _build(tmp_path / "again")
    first = fmu_dir / "JeffcottRotor.fmu"
    assert read_model_description(str(again)).guid == read_model_description(str(first)).guid
    with zipfile.ZipFile(again) as a, zipfile.ZipFile(first) as b:
        assert a.read("resources/slavemodule.txt") == b.read("resources/slavemodule.txt")
        assert a.read("resources/georotor_python.cfg") == b.read("resources/georotor_python.cfg")
