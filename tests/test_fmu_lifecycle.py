"""JeffcottRotor.fmu end to end through fmpy, the FMI C layer included: what the in-process
tests (tests/test_fmi_slave.py, which drive the slave directly) cannot show. The same call
sequence gives the same values, statuses and messages through the FMU as in-process; the
calls the C layer answers itself; instantiate/free cycles; a host without numpy; the FMU's own
copy of the package."""

from __future__ import annotations

import gc
import json
import math
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest
from fmpy.fmi1 import FMICallException
from fmuhelp import ERROR, InProcess, Instance, Unzipped, in_process_session, unzip_session

SETTINGS = dict(m=1.5, k=2.0, c=0.02, Omega=1.1, epsilon=0.1, method="verlet", h=0.05,
                input_mode="extrapolate")
OUT = ("q1", "q2", "p1", "p2", "energy", "v1", "v2")


@pytest.fixture(scope="module")
def rotor(fmu_dir: Path) -> Iterator[Unzipped]:
    yield from unzip_session(fmu_dir)


@pytest.fixture(scope="module")
def slave() -> Iterator[InProcess]:
    yield from in_process_session()


def drive(inst: Instance, i0: int, n: int, H: float = 0.1) -> list[list[float]]:
    rows = []
    for i in range(i0, i0 + n):
        inst.set(F1=0.1 * math.sin(0.05 * i), F2=0.05 * math.cos(0.03 * i))
        inst.slave.doStep(i * H, H)
        rows.append(inst.get(*OUT))
    return rows


def scenario(model: Unzipped | InProcess) -> tuple[list, list]:
    """A sequence with refused calls, a state round trip and a serialized state continued in
    a second instance: (what it read, the statuses and messages logged)."""
    seen: list = []
    with model.instance() as a, model.instance() as b:
        for call in (lambda: a.set(m=-1.0), lambda: a.slave.doStep(0.0, 0.1)):
            with pytest.raises(FMICallException) as e:
                call()
            seen.append(e.value.status)
        a.init(**SETTINGS)
        seen += drive(a, 0, 30)
        state = a.slave.getFMUstate()
        blob = a.slave.serializeFMUstate(state)
        seen += drive(a, 30, 10)
        a.slave.setFMUstate(state)
        a.slave.freeFMUstate(state)
        seen += drive(a, 30, 10)
        restored = b.slave.deSerializeFMUstate(blob)
        b.slave.setFMUstate(restored)
        b.slave.freeFMUstate(restored)
        seen += drive(b, 30, 10) + [json.loads(blob)["values"]]
        with pytest.raises(FMICallException):
            b.slave.deSerializeFMUstate(b"not a state")
        logs = [(s, m) for s, _, m in a.log + b.log]
    return seen, logs


def test_the_fmu_behaves_as_the_slave_in_process(rotor: Unzipped, slave: InProcess) -> None:
    """What the in-process tests see is what a host sees through the FMU: bit-identical
    values, the same statuses, the same log messages."""
    fmu_seen, fmu_logs = scenario(rotor)
    py_seen, py_logs = scenario(slave)
    assert fmu_seen == py_seen
    assert fmu_logs == py_logs and len(fmu_logs) == 3
    assert all(s == ERROR for s, _ in fmu_logs)


@pytest.mark.parametrize("call, text", [
    (lambda i: i.slave.cancelStep(), "nothing to cancel"),
    (lambda i: i.slave.setRealInputDerivatives([i.fmu.vars["F1"].valueReference], [1], [0.5]),
     "canInterpolateInputs=false"),
])
def test_calls_the_c_layer_answers(rotor: Unzipped, call, text: str) -> None:
    with rotor.instance() as inst:
        inst.init(**SETTINGS)
        before = drive(inst, 0, 5)
        inst.refused(call, inst, match=text)
        assert inst.get(*OUT) == before[-1]
        drive(inst, 5, 5)


def test_instantiate_free_cycles_do_not_grow_memory(rotor: Unzipped) -> None:
    """100 instantiate / initialize / step / state / free cycles in one process.

    An instance (slave object, core, cached step maps, the loaded library) holds about 50 KiB
    (5 MiB seen for 100 kept alive), so a leak of one per cycle would show as ~5 MiB. Slack
    1 MiB: the allocators (pymalloc arenas of 256 KiB, glibc) keep freed memory in pools and
    the RSS moves by their granularity (128 KiB seen over 100 clean cycles).
    """
    proc = psutil.Process()

    def cycle() -> None:
        with rotor.instance() as inst:
            inst.init(method="verlet", h=0.05)
            drive(inst, 0, 10)
            state = inst.slave.getFMUstate()
            inst.slave.serializeFMUstate(state)
            inst.slave.freeFMUstate(state)
            inst.slave.terminate()

    def slaves() -> int:  # slave objects alive (other tests' instances may be among them)
        return sum(type(o).__name__ == "JeffcottRotor" for o in gc.get_objects())

    for _ in range(20):  # warm-up: first-call caches, imports, allocator pools
        cycle()
    gc.collect()
    alive = slaves()
    rss0 = proc.memory_info().rss
    for _ in range(100):
        cycle()
    gc.collect()
    growth = proc.memory_info().rss - rss0
    assert growth <= 1 << 20, f"RSS grew by {growth / 1024:.0f} KiB over 100 cycles"
    assert slaves() == alive  # no slave object survives its fmi2FreeInstance


NO_NUMPY = textwrap.dedent("""
    import importlib.util, json, sys
    # fmpy needs numpy itself: load it first, then make every later 'import numpy' fail,
    # as in a host Python without numpy (a C host with libpython, say)
    from ctypes import byref
    from fmpy import calloc, extract, free, read_model_description
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE,
                           fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy
    md = read_model_description(sys.argv[1])
    unzipped = extract(sys.argv[1])
    for name in [n for n in sys.modules if n == "numpy" or n.startswith("numpy.")]:
        sys.modules[name] = None
    # georotor only from the FMU's resources, never from the host (editable install, cwd)
    sys.path[:] = [p for p in sys.path if p and "fmu_src" not in p]
    sys.meta_path[:] = [f for f in sys.meta_path  # a setuptools editable-install finder
                        if "editable" not in getattr(f, "__module__", "").lower()]
    assert importlib.util.find_spec("georotor") is None, "georotor importable from the host"
    log = []
    def logger(env, name, status, category, message):
        log.append([status, message.decode()])
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="nonumpy")
    try:
        slave.instantiate(callbacks=cb)
        result = "instantiated"
    except Exception as e:
        result = "failed: " + str(e)
    print(json.dumps({"result": result, "log": log}))
""")


def test_instantiation_without_numpy_fails_with_a_clear_message(fmu_dir: Path,
                                                               tmp_path: Path) -> None:
    script = tmp_path / "no_numpy.py"
    script.write_text(NO_NUMPY, encoding="utf-8")
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}  # no PYTHONPATH
    proc = subprocess.run([sys.executable, str(script), str(fmu_dir / "JeffcottRotor.fmu")],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr  # the host survives
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["result"].startswith("failed"), out
    errors = [m for s, m in out["log"] if s == ERROR]
    assert errors, out
    assert "requirements.txt" in errors[-1] and "numpy" in errors[-1], errors


def test_the_fmu_runs_its_own_bundled_package(rotor: Unzipped) -> None:
    """Inside a Python host the FMU uses its bundled copy (georotor_<hash>, named in
    resources/slavemodule.txt), never the host's georotor, even when the host imported georotor
    first (as this test process did); it is loaded through its own import spec, so the host's
    sys.path is untouched."""
    import georotor

    alias = (Path(rotor.dir) / "resources" / "slavemodule.txt").read_text().split(".")[0]
    path_before = list(sys.path)
    inst = Instance(rotor)
    try:
        bundled = sys.modules[alias]
        assert bundled is not georotor and alias.startswith("georotor_")
        # from an extraction of this FMU (the first one this process instantiated)
        (where,) = bundled.__path__
        assert Path(where).name == alias and Path(where).parent.name == "resources"
        assert str(Path(georotor.__file__).parent) not in bundled.__path__
        assert sys.path == path_before
    finally:
        inst.free()
