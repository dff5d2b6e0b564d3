"""A host without Python: a small C master (tests/c_host/fmi2_host.c) dlopens the FMUs' binaries
(RTLD_NOW | RTLD_LOCAL, as masters do) under ``env -i``: no PATH, no PYTHON*, no LD_PRELOAD.
The FMU starts the Python that built it (resources/georotor_python.cfg) with an isolated
configuration, so the environment cannot steer it; GEOROTOR_PYTHON overrides it for a moved
install; when no Python can be used, fmi2Instantiate returns NULL and logs what it tried.
Misused pointers (double free, calls after free, foreign or garbage FMU states), a logger that
calls back into the FMU, exiting with instances open, two threads and every FMU in one process
are all answered without a crash. Values are compared with the core in-process and with this
project's master through fmpy: bit for bit where the host sees the test process's BLAS
selection (OPENBLAS_* passed on: the same kernels), within the run's rounding work where it
does not (``env -i`` alone: OpenBLAS detects its kernel itself, and a user's
OPENBLAS_CORETYPE may have chosen another, whose sums round differently)."""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.util import read_csv

from georotor.rotor.model import fastest_rate, jeffcott_model

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
MODELS = ("JeffcottRotor", "UnbalanceForcing", "SpeedProfile", "LinearBearing", "FERotor",
          "DCMotor")
LIBPYTHON = Path(sysconfig.get_config_var("LIBDIR") or "") / (
    sysconfig.get_config_var("LDLIBRARY") or "")
# a shared machine: generous, the runs take well under a second each
TIMEOUT = 120
EPS = float(np.finfo(float).eps)


def blas_env() -> dict[str, str]:
    """This process's OpenBLAS selection (kernel, threads): passed on, the host computes with
    the same kernels, so its results can be compared bit for bit."""
    return {k: v for k, v in os.environ.items()
            if k.startswith(("OPENBLAS_", "GOTO_")) or k == "OMP_NUM_THREADS"}


def same_kernel_without(env: dict[str, str]) -> bool:
    """Whether a host with ``env`` picks this process's kernel: it does when neither sets
    OPENBLAS_CORETYPE (one machine, one detection) or both set the same."""
    return env.get("OPENBLAS_CORETYPE") == os.environ.get("OPENBLAS_CORETYPE")


def rounding_bound(steps: int, substeps: int, theta: float, scale: float) -> float:
    """How far two runs of the same steps may differ when their sums round differently: each
    is within 2 W eps (relative, largest entry) of the exact maps (docs/reliability.md), W =
    steps substeps max(1, theta) the run's rounding work, so they differ by at most twice
    that."""
    return 4.0 * steps * substeps * max(1.0, theta) * EPS * scale


def agree(a: np.ndarray, b: np.ndarray, env: dict[str, str], bound: float) -> None:
    """Bit for bit under the same kernels, else within ``bound``."""
    if same_kernel_without(env):
        assert np.array_equal(a, b)
    else:
        assert float(np.max(np.abs(a - b))) <= bound


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    if shutil.which("gcc") is None:
        pytest.skip("gcc not found")
    exe = tmp_path_factory.mktemp("c_host") / "fmi2_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-O1", "-Wall", f"-I{headers}", str(HERE / "c_host" / "fmi2_host.c"),
                    "-o", str(exe), "-ldl", "-lpthread"], check=True)
    return exe


@pytest.fixture(scope="module")
def x(fmu_dir: Path, tmp_path_factory) -> Path:
    """Every FMU extracted into x/<Model>/ (what a master does before dlopen)."""
    where = tmp_path_factory.mktemp("x")
    for m in MODELS:
        fmpy.extract(str(fmu_dir / f"{m}.fmu"), unzipdir=str(where / m))
    return where


def run(host: Path, *args: str, env: dict[str, str] | None = None, cwd: Path | None = None
        ) -> tuple[int, list[str], str]:
    """``env -i [env] host args``: (exit status, stdout lines, stderr)."""
    cmd = ["env", "-i", *[f"{k}={v}" for k, v in (env or {}).items()], str(host), *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT, cwd=cwd)
    return r.returncode, r.stdout.splitlines(), r.stderr


@pytest.mark.parametrize("blas", ["same BLAS", "empty"])
def test_an_empty_environment_runs_the_fmu_as_the_core(host: Path, x: Path, blas: str) -> None:
    """Issue 23: with OPENBLAS_CORETYPE set here, ``env -i`` alone gives the host other
    kernels; bit for bit with this process's selection passed on, within the rounding work
    of the run without it."""
    n, H = 50, 0.1
    env = blas_env() if blas == "same BLAS" else {}
    rc, lines, err = run(host, "basic", str(x / "JeffcottRotor"), str(n), str(H), env=env)
    assert rc == 0, "\n".join(lines) + err
    assert "setReal m=-1 -> 3" in lines and "doStep H=0 -> 3" in lines
    assert any(line.startswith("LOG 3") and "m: must be > 0" in line for line in lines)
    assert any("communicationStepSize must be finite and > 0" in line for line in lines)
    out = np.array([float(line.split()[1]) for line in lines if line.startswith("OUT ")])
    core = jeffcott_model()  # the FMU's defaults
    expected = []
    for k in range(n):
        core.t = k * H  # the FMU follows the host's clock, k H (its own sum differs by ulps)
        expected.append(core.advance(H, (0.0, 0.0))[0])
    expected = np.array(expected)
    assert len(out) == n
    h = core.h
    agree(out, expected, env, rounding_bound(n, round(H / h), h * fastest_rate(core.system),
                                             float(np.abs(core.x).max())))
    assert "terminate -> 0" in lines and lines[-1] == "DONE"


@pytest.mark.parametrize("env", [
    {"PATH": "/usr/bin:/bin"},  # another python3 first on PATH: not used
    {"PYTHONHOME": "/nonexistent", "PYTHONPATH": "/nonexistent", "PYTHONSAFEPATH": "1"},
    {"LD_PRELOAD": str(LIBPYTHON)},  # the same libpython already loaded: used, not doubled
], ids=["PATH", "PYTHON*", "LD_PRELOAD"])
def test_the_environment_cannot_steer_the_interpreter(host: Path, x: Path, env: dict) -> None:
    if "LD_PRELOAD" in env and not LIBPYTHON.is_file():
        pytest.skip(f"this Python has no shared libpython ({LIBPYTHON})")
    rc, lines, err = run(host, "basic", str(x / "JeffcottRotor"), "2", "0.1",
                         env={**env, "HOST_LOGGING": "1"})
    assert rc == 0, "\n".join(lines) + err
    started = [line for line in lines if "fmi2Instantiate: Python" in line]
    assert started and f"sys.prefix {sys.prefix}" in started[0], started
    assert lines[-1] == "DONE"


def test_a_folder_with_a_non_ascii_name(host: Path, x: Path, tmp_path: Path) -> None:
    """Under env -i the locale is C (ASCII); the FMU's interpreter runs in UTF-8 mode, so an
    FMU unpacked below a folder named in another script (and with a blank) still loads."""
    where = tmp_path / "rotors ünï ρ" / "Jeffcott rotor"
    shutil.copytree(x / "JeffcottRotor", where)
    rc, lines, err = run(host, "basic", str(where), "2", "0.1")
    assert rc == 0 and lines[-1] == "DONE", "\n".join(lines) + err


def test_a_wrong_guid_is_refused_before_python(host: Path, x: Path) -> None:
    rc, lines, _ = run(host, "guid", str(x / "JeffcottRotor"))
    assert rc == 0 and "instantiate with a wrong GUID -> NULL" in lines
    assert any("wrong GUID {00000000-0000-0000-0000-000000000000}" in line
               and "JeffcottRotor" in line for line in lines), lines


def test_misused_pointers_give_fmi2error(host: Path, x: Path) -> None:
    """Issue 11, item 6: tagged instances and states, a registry of live pointers."""
    rc, lines, err = run(host, "pointers", str(x / "JeffcottRotor"))
    assert rc == 0, "\n".join(lines) + err
    for call in ("setFMUstate foreign", "getFMUstate garbage *state", "setFMUstate garbage",
                 "freeFMUstate foreign", "setFMUstate freed state", "doStep foreign instance",
                 "getReal NULL instance", "doStep after free", "getReal after free",
                 "terminate after free"):
        assert f"{call} -> 3" in lines, call
    for call in ("getFMUstate new", "doStep", "getFMUstate reuse", "setFMUstate own"):
        assert f"{call} -> 0" in lines, call
    assert "freed twice: no crash" in lines and lines[-1] == "DONE"
    # a valid instance says it through its logger; a dead pointer on stderr (its logger cannot
    # be trusted)
    assert sum("is not an FMU state of this FMU" in line for line in lines) == 5
    assert "was already freed with fmi2FreeInstance" in err
    assert "the instance is NULL" in err


def test_a_logger_calling_back_gets_each_message_once(host: Path, x: Path) -> None:
    """Issue 11, item 1: the logger gets, for each bad call, its one message; the calls it
    makes itself (getReal, a bad setReal) are answered, their messages delivered after it
    returns (logger depth 1); the logger stops calling back after 10 messages."""
    rc, lines, err = run(host, "reenter", str(x / "JeffcottRotor"))
    assert rc == 0, "\n".join(lines) + err
    assert "outer setReal m=-1 -> 3; messages 10, max logger depth 1" in lines
    inside = [line for line in lines if line.startswith("  inside the logger")]
    assert len(inside) == 9
    assert all("getReal q1 -> 0, getReal energy -> 0, setReal m=-2 -> 3" in line
               for line in inside)


@pytest.mark.parametrize("how", ["open", "atexit"])
def test_exiting_with_instances_open(host: Path, x: Path, how: str) -> None:
    rc, lines, err = run(host, "exitopen", str(x / "JeffcottRotor"),
                         *(["atexit"] if how == "atexit" else []))
    assert rc == 0, "\n".join(lines) + err
    if how == "atexit":
        assert lines[-2:] == ["atexit: terminate -> 0", "atexit: freed"]


def test_every_fmu_and_two_threads_in_one_process(host: Path, x: Path) -> None:
    rc, lines, err = run(host, "all", *[str(x / m) for m in MODELS])
    assert rc == 0, "\n".join(lines) + err
    assert all(f"{m}: 10 steps ok" in lines for m in MODELS)
    rc, lines, err = run(host, "threads", str(x / "UnbalanceForcing"), str(x / "JeffcottRotor"),
                         "5000")
    assert rc == 0, "\n".join(lines) + err
    assert "threads: UnbalanceForcing 5000 steps rc 0, JeffcottRotor 5000 steps rc 0" in lines


@pytest.mark.parametrize("pair", [("UnbalanceForcing", "JeffcottRotor"),
                                  ("JeffcottRotor", "JeffcottRotor")])
def test_two_threads_instantiate_at_once_in_a_fresh_process(host: Path, x: Path,
                                                            pair: tuple[str, str]) -> None:
    """Neither thread finds an interpreter; one starts it (under a lock on the libpython
    file, for two different FMUs' loaders), the other waits and uses it. Three fresh
    processes, to give the race a chance."""
    for _ in range(3):
        rc, lines, err = run(host, "parallel", *[str(x / m) for m in pair], "1000")
        assert rc == 0, "\n".join(lines) + err
        assert f"parallel: {pair[0]} rc 0, {pair[1]} rc 0" in lines


@pytest.mark.parametrize("blas", ["same BLAS", "empty"])
def test_the_rig_in_the_c_host_equals_our_master(host: Path, x: Path, fmu_dir: Path,
                                                 blas: str) -> None:
    """The drive-coupled rig (Jacobi, H = 0.2 s, 100 s) in the C host: bit-identical to
    georotor.host.cosim through fmpy under the same BLAS kernels (within the run's rounding
    work under others), and on the reference (exact solution) to 1e-8."""
    from georotor.host.cosim import simulate
    from georotor.host.rig import rig_system

    T, H, h = 100.0, 0.2, 1e-3
    env = blas_env() if blas == "same BLAS" else {}
    rc, lines, err = run(host, "rig", str(x / "UnbalanceForcing"), str(x / "JeffcottRotor"),
                         str(T), "5", env=env)  # H = 1/5
    assert rc == 0, "\n".join(lines) + err
    rows = np.array([[float(v) for v in line.split()[1:]] for line in lines
                     if line.startswith("ROW ")])
    res = simulate(rig_system(fmu_dir / "JeffcottRotor.fmu", {"h": h}), stop_time=T, step=H)
    assert len(rows) == len(res) == 501 and np.array_equal(rows[:, 0], res["time"])
    ours = np.column_stack([res["rotor.q1"], res["rotor.q2"]])
    rate = fastest_rate(jeffcott_model(h=h).system)
    agree(rows[:, 1:3], ours, env, rounding_bound(len(res) - 1, round(H / h), h * rate,
                                                  float(np.abs(ours).max())))
    ref = read_csv(str(ROOT / "models" / "RotorRig" / "RotorRig_ref.csv"))
    k = int(np.searchsorted(ref["time"], T))
    assert abs(rows[-1, 1] - ref["rotor.q1"][k]) < 1e-8


def _moved(x: Path, tmp_path: Path) -> Path:
    """A copy of JeffcottRotor whose recorded Python no longer exists (a moved install)."""
    moved = tmp_path / "moved"
    shutil.copytree(x / "JeffcottRotor", moved)
    cfg = moved / "resources" / "georotor_python.cfg"
    text = cfg.read_text()
    for key in ("executable", "prefix", "exec_prefix", "base_prefix", "base_exec_prefix",
                "libpython", "path"):
        text = text.replace(f"\n{key}=/", f"\n{key}=/gone/")
    cfg.write_text(text)
    return moved


def test_a_moved_install_says_what_it_tried_and_runs_with_georotor_python(
        host: Path, x: Path, tmp_path: Path) -> None:
    moved = _moved(x, tmp_path)
    rc, lines, _ = run(host, "basic", str(moved), "1", "0.1")
    text = "\n".join(lines)
    assert rc == 1 and "instantiate host failed" in lines
    assert "no usable Python for this FMU. Tried:" in text
    assert "dlopen(/gone/" in text and "GEOROTOR_PYTHON=/path/to/bin/python" in text
    rc, lines, err = run(host, "basic", str(moved), "1", "0.1",
                         env={"GEOROTOR_PYTHON": sys.executable})
    assert rc == 0 and lines[-1] == "DONE", "\n".join(lines) + err


def test_georotor_python_that_cannot_work_is_refused(host: Path, x: Path) -> None:
    rc, lines, _ = run(host, "basic", str(x / "JeffcottRotor"), "1", "0.1",
                       env={"GEOROTOR_PYTHON": "/nonexistent/python"})
    text = "\n".join(lines)
    assert rc == 1 and "GEOROTOR_PYTHON=/nonexistent/python:" in text
    assert "not an executable file" in text


def _other_libpython() -> str | None:
    """A libpython of another CPython on this machine, if any."""
    mine = os.path.realpath(LIBPYTHON)
    found = glob.glob("/usr/lib/x86_64-linux-gnu/libpython3.*.so.1.0")
    found += glob.glob(os.path.expanduser("~/.pyenv/versions/3.*/lib/libpython3.*.so.1.0"))
    others = [f for f in found if os.path.realpath(f) != mine]
    return others[0] if others else None


@pytest.mark.parametrize("scope", ["RTLD_LOCAL", "RTLD_GLOBAL"])
def test_another_libpython_in_the_process_is_refused(host: Path, x: Path, scope: str) -> None:
    """Two libpythons in one process cannot work: the FMU says so (and never starts one)."""
    other = _other_libpython()
    if other is None:
        pytest.skip("no other CPython's libpython on this machine")
    env = {"PRELOAD_GLOBAL": "1"} if scope == "RTLD_GLOBAL" else {}
    rc, lines, err = run(host, "preload", other, str(x / "JeffcottRotor"), env=env)
    text = "\n".join(lines)
    assert rc == 0 and "instantiate -> NULL" in lines, text + err
    assert "two libpythons in one process cannot work" in text or "starts Python" in text
