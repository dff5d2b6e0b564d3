"""A new user's frictions (issue 24): ``georotor --version`` and the command list, progress on
a terminal only, the BLAS threads the commands choose (and an FMU leaves alone), a missing
extra as bad input, stdout kept for the command's own output after importing ROSS, the
examples' temporary files removed, close Campbell modes told apart."""

from __future__ import annotations

import contextlib
import fcntl
import io
import json
import os
import struct
import subprocess
import sys
import termios
import warnings
from pathlib import Path

import numpy as np
import pytest

import georotor
from georotor import cli

ROOT = Path(__file__).resolve().parent.parent


def _ross():
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()), \
                contextlib.redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore")
            import ross  # noqa: F401
        return True
    except ImportError:
        return False


needs_ross = pytest.mark.skipif(not _ross(), reason="ROSS (ross-rotordynamics 2.3.0) is not "
                                "installed: pip install -e '.[ross]'")


def _env(**extra: str) -> dict[str, str]:
    env = {**os.environ, **extra}
    env.pop("GEOROTOR_TRACEBACK", None)
    return env


def on_a_terminal(argv: list[str], env: dict[str, str] | None = None, timeout: float = 300
                  ) -> tuple[int, str, str]:
    """``argv`` with its stderr on a pseudo-terminal of 100 columns (a user's shell) and stdout
    a pipe: (status, stdout, what the terminal got)."""
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    p = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=slave,
                         env=env or _env())
    os.close(slave)
    shown = bytearray()
    try:
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # EIO: every writer of the terminal has closed it
                break
            if not chunk:
                break
            shown += chunk
        out = p.communicate(timeout=timeout)[0]
    finally:
        os.close(master)
        if p.poll() is None:
            p.kill()
    return p.returncode, out.decode(), shown.decode(errors="replace")


def in_a_pipe(argv: list[str], env: dict[str, str] | None = None, timeout: float = 300
              ) -> subprocess.CompletedProcess:
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout,
                          env=env or _env())


GEOROTOR = [sys.executable, "-m", "georotor.cli"]


# --- --version and the command list --------------------------------------------------------
def test_version() -> None:
    from importlib.metadata import version

    r = in_a_pipe([*GEOROTOR, "--version"])
    assert r.returncode == 0 and r.stdout.strip() == f"georotor {georotor.__version__}"
    assert georotor.__version__ == version("georotor")  # the package's own, not a copy


def test_no_command_lists_every_command_with_its_summary() -> None:
    """Before: 'error: the following arguments are required: command'."""
    r = in_a_pipe(GEOROTOR)
    assert r.returncode == 2 and r.stdout == ""
    ap, parsers = cli._parsers()
    lines = r.stderr.splitlines()
    for name, _, _ in cli.COMMANDS:
        summary = next(a.help for a in ap._subparsers._group_actions[0]._choices_actions
                       if a.dest == name)
        assert summary and any(line.split() == [name, *summary.split()] for line in lines), \
            (name, r.stderr)
    assert "--help" in r.stderr and "--version" in r.stderr


# --- progress: on a terminal, not in a pipe, not with --no-progress --------------------------
def _unbalance(out: Path, n: int) -> list[str]:
    return [*GEOROTOR, "unbalance", "--model", "rotor_example", "--node", "3", "--me", "1e-3",
            "--probe", "3", "--speeds", f"10:1200:{n}", "--out", str(out)]


def test_unbalance_shows_progress_on_a_terminal_only(tmp_path: Path) -> None:
    """Before: 25 s without a sign of life on README's example (400 speeds)."""
    n = 12
    status, out, shown = on_a_terminal(_unbalance(tmp_path / "tty", n))
    assert status == 0, shown
    assert f"/{n}" in shown and "unbalance" in shown and "speed" in shown, shown
    assert out.startswith(f"{n} speeds of rotor_example;") and "wrote" in out
    r = in_a_pipe(_unbalance(tmp_path / "pipe", n))
    assert r.returncode == 0 and r.stderr == "", r.stderr
    status, out, shown = on_a_terminal([*_unbalance(tmp_path / "quiet", n), "--no-progress"])
    assert status == 0 and shown == "", shown


def test_campbell_shows_progress_on_a_terminal(tmp_path: Path) -> None:
    status, out, shown = on_a_terminal([*GEOROTOR, "campbell", "--model", "rotor_example",
                                        "--speeds", "0:1000:12", "--out", str(tmp_path)])
    assert status == 0, shown
    assert "campbell" in shown and "/12" in shown, shown


def test_sweep_shows_progress_on_a_terminal_only(fmu_dir: Path, tmp_path: Path) -> None:
    args = [*GEOROTOR, "sweep", "--fmu", str(fmu_dir / "JeffcottRotor.fmu"), "--param",
            "Omega=0.9:1.1:3", "--t-end", "5", "--workers", "1", "--no-refine"]
    status, out, shown = on_a_terminal([*args, "--out", str(tmp_path / "tty")])
    assert status == 0 and "/3" in shown, shown
    r = in_a_pipe([*args, "--out", str(tmp_path / "pipe")])
    assert r.returncode == 0 and r.stderr == "", r.stderr


def test_the_paper_shows_progress_on_a_terminal_only(tmp_path: Path) -> None:
    """Before: its table's runs and --sweep's 1206 runs (45 s) without a sign of life."""
    from georotor.paper.figure import PAPER_RUNS

    args = [sys.executable, "-m", "georotor.paper", "--T", "300"]
    status, out, shown = on_a_terminal([*args, "--out", str(tmp_path / "tty")])
    assert status == 0 and "the paper's runs" in shown, shown
    assert f"/{len(PAPER_RUNS)}" in shown, shown
    r = in_a_pipe([*args, "--out", str(tmp_path / "pipe")])
    assert r.returncode == 0 and r.stderr == "", r.stderr


# --- BLAS threads ------------------------------------------------------------------------
_SPY = """
import json, sys
import numpy, scipy.linalg
from threadpoolctl import threadpool_info

def blas():
    return sorted({i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"})

import georotor.analysis.unbalance as u
seen, original = [], u.unbalance_response

def spy(*args, **kwargs):
    seen.append(blas())
    return original(*args, **kwargs)

u.unbalance_response = spy
from georotor.cli import main
before = blas()
for extra in ([], ["--blas-threads", "2"], ["--blas-threads", "0"]):
    assert main(["unbalance", "--model", "rotor_example", "--node", "3", "--me", "1e-3",
                 "--probe", "3", "--speeds", "10:100:2", "--out", sys.argv[1], *extra]) == 0
after = blas()
from georotor.sweeps.worker import _worker_blas_threads
_worker_blas_threads(1)
print(json.dumps({"before": before, "seen": seen, "after": after, "worker": blas()}))
"""


def test_commands_choose_their_blas_threads(tmp_path: Path) -> None:
    """The host's BLAS at 2 threads (OPENBLAS_NUM_THREADS=2): the command computes with 1 by
    default, with N under --blas-threads N, with the host's under 0, and gives them back; a
    sweep's worker sets its own once."""
    r = in_a_pipe([sys.executable, "-c", _SPY, str(tmp_path)],
                  env=_env(OPENBLAS_NUM_THREADS="2"))
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    if got["before"] != [2]:
        pytest.skip(f"OpenBLAS does not run 2 threads here ({got['before']})")
    assert got["seen"] == [[1], [2], [2]]
    assert got["after"] == [2] and got["worker"] == [1]


_FMU_HOST = """
import json, sys
import numpy, scipy.linalg
from fmpy import simulate_fmu
from threadpoolctl import threadpool_info, threadpool_limits

def threads():
    return {i["filepath"]: i["num_threads"] for i in threadpool_info()}

def run():
    simulate_fmu(sys.argv[1] + "/JeffcottRotor.fmu", stop_time=1.0, output_interval=0.1)
    simulate_fmu(sys.argv[1] + "/FERotor.fmu", stop_time=1e-3, output_interval=1e-4,
                 start_values={"h": 1e-4})

before = threads()
run()
after = threads()
with threadpool_limits(limits=1, user_api="blas"):
    limited = threads()
    run()
    limited_after = threads()
print(json.dumps({"before": before, "after": after, "limited": limited,
                  "limited_after": limited_after,
                  "host_tools": sorted({"tqdm", "dask"} & set(sys.modules))}))
"""


def test_an_fmu_leaves_the_hosts_blas_threads(fmu_dir: Path) -> None:
    """JeffcottRotor.fmu and FERotor.fmu run in the host's process (fmpy): the BLAS threads of
    every library threadpoolctl sees are the host's before and after, whether the host left
    them at OpenBLAS's default or limited them to 1; the FMUs load no host tool."""
    r = in_a_pipe([sys.executable, "-c", _FMU_HOST, str(fmu_dir)],
                  env=_env(OPENBLAS_NUM_THREADS="2"))
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["before"] and got["after"] == got["before"]
    assert set(got["limited"].values()) == {1} and got["limited_after"] == got["limited"]
    assert got["host_tools"] == []


def test_the_fmu_code_imports_no_host_dependency() -> None:
    """tqdm and threadpoolctl are georotor's (host) dependencies, not an FMU's: importing the
    slaves and what they use loads neither."""
    code = ("import sys, georotor.fmi.slaves as s, pkgutil, importlib\n"
            "for m in pkgutil.iter_modules(s.__path__):\n"
            "    importlib.import_module('georotor.fmi.slaves.' + m.name)\n"
            "assert not {'tqdm', 'threadpoolctl'} & set(sys.modules), sys.modules.keys()")
    r = in_a_pipe([sys.executable, "-c", code])
    assert r.returncode == 0, r.stderr


# --- a missing extra is bad input ----------------------------------------------------------
_BLOCKED = """
import sys

class Blocked:
    def find_spec(self, name, path=None, target=None):
        if name == {module!r} or name.startswith({module!r} + "."):
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)

sys.meta_path.insert(0, Blocked())
from georotor.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("extra,module,args", [
    ("sweep", "distributed", ["sweep", "--fmu", "models/JeffcottRotor.fmu", "--param",
                              "Omega=1", "--t-end", "1"]),
    ("ross", "ross", ["export-ross", "ross:rotor_example"]),
])
def test_a_missing_extra_is_bad_input_naming_it(tmp_path: Path, extra: str, module: str,
                                                args: list[str]) -> None:
    """Before: 'georotor sweep: scheduler: sweeps need dask.distributed', exit 1, although no
    scheduler was given. Now exit 2 (bad input) and one line naming the extra and the pip
    command."""
    out = ["--out", str(tmp_path / ("m.npz" if extra == "ross" else "out"))]
    r = in_a_pipe([sys.executable, "-c", _BLOCKED.format(module=module), *args, *out])
    assert r.returncode == 2 and r.stdout == "", (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert f"extra '{extra}'" in lines[0] and f"pip install 'georotor[{extra}]'" in lines[0]
    assert "scheduler" not in lines[0]


# --- ROSS: stdout, the example's files -----------------------------------------------------
@needs_ross
def test_export_ross_stdout_is_its_own_line(tmp_path: Path) -> None:
    """Before: 14 lines on stdout for one 'wrote ...': CoolProp's C++ prints a 13-line
    REFPROP banner to the C library's stdout while ROSS is imported (Python's redirection does
    not see it; a pipe buffers it until exit)."""
    r = in_a_pipe([*GEOROTOR, "export-ross", "ross:rotor_example", "--out",
                   str(tmp_path / "m.npz")])
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"wrote {tmp_path / 'm.npz'}"), r.stdout


@needs_ross
def test_ross_rotor_example_leaves_no_files(fmu_dir: Path, tmp_path: Path) -> None:
    """Before: its ross_rotor_* folder (the .npz) stayed in the temporary folder, and it printed
    'bearings at nodes [np.int64(0), np.int64(6)]'. TMPDIR points at a folder of its own: empty
    after the run (fmpy's extraction included)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    r = in_a_pipe([sys.executable, str(ROOT / "examples" / "ross_rotor.py"), "--fmu-dir",
                   str(fmu_dir)], env=_env(TMPDIR=str(tmp)), timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "bearings at nodes 0, 6," in r.stdout and "np." not in r.stdout, r.stdout
    assert "largest difference" in r.stdout and "Warning" not in r.stdout, r.stdout
    assert list(tmp.iterdir()) == []


# --- Campbell: close modes told apart ----------------------------------------------------
def test_close_modes_get_a_zoom() -> None:
    from georotor.analysis import campbell
    from georotor.analysis.plot import CLOSE_FRACTION, close_modes

    x = np.linspace(0.0, 10.0, 5)
    span = 100.0
    near = CLOSE_FRACTION * span
    curves = {1: (x, 10 + 0 * x), 2: (x, 10 + 0.5 * near + 0 * x), 3: (x, 50 + 0 * x),
              4: (x, 80 + 0 * x), 5: (x, 80 + 0.9 * near + 0.1 * x)}
    assert close_modes(curves, span) == [1, 2]  # the tighter of the two clusters
    curves[6] = (x, 10 + 0.8 * near + 0 * x)  # a third mode next to the pair joins it
    assert close_modes(curves, span) == [1, 2, 6]
    assert close_modes({1: (x, 10 + 0 * x), 2: (x, 10 + 1.5 * near + 0 * x)}, span) == []
    # README's picture: rotor_example's modes 1 and 2 (about 92 and 96 rad/s) on a 1080 rad/s
    # axis were one band
    t = campbell("rotor_example", np.linspace(0.0, 1000.0, 11), modes=6)
    rows = t.rows
    modes = sorted({r["mode"] for r in rows})
    got = {m: (np.array([r["speed_rad_s"] for r in rows if r["mode"] == m]),
               np.array([r["exact_rad_s"] for r in rows if r["mode"] == m])) for m in modes}
    top = 1.08 * max(1000.0, max(float(y.max()) for _, y in got.values()))
    assert close_modes(got, top) == [1, 2]
