"""The command lines as a user meets them: ``georotor sweep``, ``campbell``, ``unbalance`` and
``python -m georotor.paper``.

What they guarantee (docs/cli.md): bad input is one line and a non-zero exit,
never a traceback, before any work starts (an unreadable FMU, an output directory that cannot
be written, a malformed or silent scheduler, a grid beyond the cap, a step or horizon beyond
the paper's limits); rows reach the CSV as they finish, so a kill keeps them; the outputs of
any FMU can be swept. Each case below was first run against the code before these guarantees
(where it failed as the test says), then fixed.
"""

from __future__ import annotations

import csv
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from test_analysis import one_node

from georotor.analysis import unbalance_response
from georotor.errors import GeorotorError
from georotor.sweeps import SweepTable, parse_params, result_columns
from georotor.sweeps.cluster import bounded, check_address

ROOT = Path(__file__).resolve().parent.parent


def georotor(*args: str, timeout: float = 300, cmd: str = "georotor.cli"
             ) -> subprocess.CompletedProcess:
    """The command in a fresh Python, as a user runs it."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    env.pop("GEOROTOR_TRACEBACK", None)
    return subprocess.run([sys.executable, "-m", cmd, *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


def one_line_error(res: subprocess.CompletedProcess, status: int, *words: str) -> None:
    """Exit status ``status``, no traceback, and a single line on stderr with ``words``."""
    assert res.returncode == status, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr and "Traceback" not in res.stdout, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def wait_for_rows(path: Path, n: int, proc: subprocess.Popen, timeout: float = 120) -> int:
    """Wait until the CSV a running command appends to has ``n`` rows (the command's
    journal flushes each row as it finishes; progress is shown on a terminal only); returns
    how many it had. Fails if the command ends or the time runs out first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            with open(path, "rb") as fh:
                rows = fh.read().count(b"\n") - 1  # complete lines after the header
            if rows >= n:
                return rows
        if proc.poll() is not None:
            pytest.fail(f"the command ended (status {proc.returncode}) before {n} rows")
        time.sleep(0.02)
    pytest.fail(f"no {n} rows in {path} within {timeout} s")


@pytest.fixture(scope="module")
def jeffcott(fmu_dir: Path) -> str:
    return str(fmu_dir / "JeffcottRotor.fmu")


@pytest.fixture(scope="module")
def ferotor(fmu_dir: Path) -> str:
    return str(fmu_dir / "FERotor.fmu")


SWEEP = ["--param", "Omega=0.95,1.05", "--t-end", "5", "--step", "0.5", "--workers", "1",
         "--no-progress"]


# --- georotor sweep: bad input, one line, before any point runs ---------------------------
def test_a_file_that_is_not_an_fmu(tmp_path: Path) -> None:
    """/etc/passwd (zipfile.BadZipFile before) and a zip without modelDescription.xml
    (KeyError before)."""
    one_line_error(georotor("sweep", "--fmu", "/etc/passwd", "--out", str(tmp_path), *SWEEP),
                   2, "fmu", "not an FMU (not a zip archive)")
    z = tmp_path / "empty.fmu"
    with zipfile.ZipFile(z, "w") as f:
        f.writestr("readme.txt", "no model description here")
    one_line_error(georotor("sweep", "--fmu", str(z), "--out", str(tmp_path), *SWEEP), 2,
                   "no modelDescription.xml")


@pytest.mark.parametrize("out", ["FILE", "", "/proc/georotor-out"])
def test_an_output_directory_that_cannot_be_written(jeffcott: str, tmp_path: Path,
                                                    out: str) -> None:
    """--out naming a file, '' or a path under /proc: refused before any point runs (before,
    the whole sweep ran and then ended in a traceback writing sweep.csv)."""
    if out == "FILE":
        out = str(tmp_path / "a_file")
        Path(out).write_text("x")
    t0 = time.monotonic()
    res = georotor("sweep", "--fmu", jeffcott, "--out", out, *SWEEP)
    one_line_error(res, 2, "--out")
    assert time.monotonic() - t0 < 30  # no cluster was started


@pytest.mark.parametrize("address,status,words", [
    ("tcp://[::1", 2, ("not an address",)),
    ("tls://127.0.0.1:8786", 2, ("only tcp://",)),
    ("notanaddress", 1, ("cannot connect to tcp://notanaddress:8786",)),
])
def test_a_malformed_scheduler_address(jeffcott: str, tmp_path: Path, address: str,
                                       status: int, words: tuple[str, ...]) -> None:
    res = georotor("sweep", "--fmu", jeffcott, "--out", str(tmp_path), "--param",
                   "Omega=1", "--t-end", "1", "--scheduler", address, "--no-progress")
    one_line_error(res, status, *words)


class _Server:
    """A TCP server on localhost that accepts and then stays silent, or answers HTTP."""

    def __init__(self, http: bool) -> None:
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.http, self.conns = http, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.http:
                c.sendall(b"HTTP/1.0 400 Bad Request\r\nContent-Type: text/html\r\n\r\n<h1>no</h1>")

    def close(self) -> None:
        self.sock.close()
        for c in self.conns:
            c.close()


@pytest.mark.parametrize("http,words", [(False, "no dask scheduler answered"),
                                        (True, "does not speak dask's protocol")])
def test_a_scheduler_port_that_never_answers_or_speaks_http(jeffcott: str, tmp_path: Path,
                                                            http: bool, words: str) -> None:
    """A port that accepts TCP and stays silent hung the sweep forever (the 30 s timeout
    covered only the connect); an HTTP server there gave 'Unable to allocate 3.01 EiB'."""
    server = _Server(http)
    try:
        t0 = time.monotonic()
        res = georotor("sweep", "--fmu", jeffcott, "--out", str(tmp_path), "--param",
                       "Omega=1", "--t-end", "1", "--scheduler",
                       f"tcp://127.0.0.1:{server.port}", "--scheduler-timeout", "2",
                       "--no-progress", timeout=120)
        assert time.monotonic() - t0 < 60
    finally:
        server.close()
    one_line_error(res, 1, words)


def test_a_scheduler_that_stops_answering_mid_sweep(jeffcott: str, tmp_path: Path) -> None:
    """A running scheduler frozen (SIGSTOP) while points run: the heartbeat ends the sweep
    within HEARTBEAT + --scheduler-timeout, one line, exit 1, the finished rows kept."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    dask = str(Path(sys.executable).with_name("dask"))
    port = _free_port()
    sched = subprocess.Popen([dask, "scheduler", "--port", str(port), "--no-dashboard"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    worker = subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nthreads", "1",
                               "--no-dashboard"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, env=env)
    p = None
    try:
        from distributed import Client

        with Client(f"tcp://127.0.0.1:{port}", timeout="60s") as c:  # the worker is in
            c.wait_for_workers(1, timeout=60)
        cmd = [sys.executable, "-m", "georotor.cli", "sweep", "--fmu", jeffcott, "--param",
               "Omega=0.9:1.1:40", "--t-end", "3000", "--step", "0.1", "--scheduler",
               f"tcp://127.0.0.1:{port}", "--scheduler-timeout", "3", "--no-refine",
               "--out", str(tmp_path)]
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=env)
        wait_for_rows(tmp_path / "sweep.csv", 2, p)
        sched.send_signal(signal.SIGSTOP)
        t0 = time.monotonic()
        out, err = p.communicate(timeout=120)
        assert time.monotonic() - t0 < 10 + 3 + 20
    finally:
        sched.send_signal(signal.SIGCONT)
        for proc in (p, worker, sched):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait(timeout=30)
    assert p.returncode == 1, err
    assert "Traceback" not in err
    assert "heartbeat" in err and "points finished" in err
    rows = read_csv(tmp_path / "sweep.csv")
    assert 2 <= len(rows) < 40 and all(r["error"] == "" for r in rows)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_scheduler_addresses_are_checked() -> None:
    assert check_address("10.0.0.5")[0] == "tcp://10.0.0.5:8786"
    assert check_address("tcp://[::1]:9000")[1:] == ("::1", 9000)
    for bad in ("", "tcp://h:x", "tcp://:8786", "tcp://h:70000", "ws://h:1"):
        with pytest.raises(GeorotorError, match="scheduler"):
            check_address(bad)


def test_every_scheduler_call_is_bounded() -> None:
    t0 = time.monotonic()
    with pytest.raises(GeorotorError, match="scheduler: sleeping: no answer within 0.2 s"):
        bounded("sleeping", lambda: time.sleep(30), 0.2)
    assert time.monotonic() - t0 < 5
    with pytest.raises(GeorotorError, match="failing failed: ZeroDivisionError"):
        bounded("failing", lambda: 1 / 0, 1.0)
    assert bounded("fine", lambda: 42, 1.0) == 42


def test_the_grid_is_capped_before_it_exists(jeffcott: str, tmp_path: Path) -> None:
    """1e6 points took 279 MB before dask started; now they are refused with the cap and the
    flag that goes past it (and a capped range never builds its values)."""
    res = georotor("sweep", "--fmu", jeffcott, "--out", str(tmp_path), "--param",
                   "Omega=0:1:1000000", "--t-end", "1", "--no-progress")
    one_line_error(res, 2, "1000000 points", "give --max-points 1000000")
    res = georotor("sweep", "--fmu", jeffcott, "--out", str(tmp_path), "--param",
                   "Omega=0:1:1000", "--param", "m=1:2:1000", "--t-end", "1", "--no-progress")
    one_line_error(res, 2, "1000000 points")
    from georotor.sweeps import fmu_info

    info = fmu_info(jeffcott)
    with pytest.raises(GeorotorError, match="more than the cap"):
        parse_params(["Omega=0:1:1000000000000"], info.variables)
    p = parse_params(["Omega=0:1:200001"], info.variables, max_points=300_000)
    assert len(p["Omega"]) == 200_001


def test_rows_reach_the_csv_as_they_finish(jeffcott: str, tmp_path: Path) -> None:
    """A kill (SIGKILL, no chance to clean up) keeps every finished row: each is appended to
    sweep.csv when it is in (before, a crash or kill lost the whole sweep)."""
    cmd = [sys.executable, "-m", "georotor.cli", "sweep", "--fmu", jeffcott,
           "--param", "Omega=0.9:1.1:40", "--param", "method=verlet", "--t-end", "300",
           "--step", "0.1", "--workers", "2", "--no-refine", "--out", str(tmp_path)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True,
                         env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    try:
        done = wait_for_rows(tmp_path / "sweep.csv", 8, p)
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    rows = read_csv(tmp_path / "sweep.csv")
    assert 8 <= done <= len(rows) < 40
    assert all(r["error"] == "" and float(r["max_abs_q1"]) > 0 for r in rows)
    assert len({r["Omega"] for r in rows}) == len(rows)


def test_when_every_point_fails_it_says_so(jeffcott: str, tmp_path: Path) -> None:
    """Before: matplotlib's 'No artists with labels found to put in legend' and an empty
    picture. Now: one line with the first reason, the CSV with the reasons, exit 1."""
    res = georotor("sweep", "--fmu", jeffcott, "--out", str(tmp_path), "--param", "m=-1,-2",
                   "--t-end", "1", "--workers", "1", "--no-progress")
    one_line_error(res, 1, "every point failed (2 of 2)", "m: must be > 0")
    assert "No artists" not in res.stderr + res.stdout
    rows = read_csv(tmp_path / "sweep.csv")
    assert len(rows) == 2 and all("m: must be > 0" in r["error"] for r in rows)
    assert not (tmp_path / "sweep.png").exists()


def test_an_output_empty_on_every_row_is_an_error() -> None:
    cols = result_columns(("a", "b"))
    rows = [{"x": 1.0, "max_abs_a": 1.0, "max_abs_b": math.nan, "wall_s": 0.1, "error": ""},
            {"x": 2.0, "max_abs_a": 2.0, "max_abs_b": math.nan, "wall_s": 0.1, "error": ""}]
    t = SweepTable.of(("x",), rows, 2, results=cols)
    assert t.empty_columns() == ["max_abs_b"]
    with pytest.raises(GeorotorError, match="no finite value on any row in max_abs_b"):
        t.check()


# --- georotor sweep: any output -----------------------------------------------------------
def test_a_ferotor_sweep_records_its_own_outputs(ferotor: str, tmp_path: Path) -> None:
    """Before: empty max_abs_q1/q2 columns and an empty sweep.png, no warning. Now the
    default records every output of FERotor, equal to an independent fmpy run's maxima."""
    from fmpy import simulate_fmu

    res = georotor("sweep", "--fmu", ferotor, "--out", str(tmp_path), "--param",
                   "Omega=300,400", "--t-end", "0.02", "--step", "1e-3", "--workers", "1",
                   "--no-progress")
    assert res.returncode == 0, res.stderr
    rows = read_csv(tmp_path / "sweep.csv")
    outs = ("probe_x", "probe_y", "bearing1_Fx", "bearing1_Fy", "bearing2_Fx", "bearing2_Fy",
            "support_Fx", "support_Fy", "shaft_angle", "shaft_speed", "energy")
    assert list(rows[0]) == ["Omega", *(f"max_abs_{n}" for n in outs), "wall_s", "error"]
    for r in rows:
        ref = simulate_fmu(ferotor, start_values={"Omega": float(r["Omega"])}, stop_time=0.02,
                           output_interval=1e-3, output=list(outs))
        for n in outs:
            want = float(np.abs(ref[n]).max())
            assert float(r[f"max_abs_{n}"]) == pytest.approx(want, rel=1e-9), n
    assert (tmp_path / "sweep.png").stat().st_size > 20_000


@pytest.mark.parametrize("model", ["rotor_example", "rotor_example_with_damping",
                                   "compressor_example", "USER"])
def test_output_on_every_bundled_model_and_a_users_npz(ferotor: str, tmp_path: Path,
                                                        model: str) -> None:
    """--output probe_x,support_Fx on FERotor running each bundled model and a user's .npz:
    finite values in both columns, the picture written."""
    nodes = {"rotor_example": (3, 2), "rotor_example_with_damping": (18, 12),
             "compressor_example": (28, 29)}.get(model, (0, 0))
    if model == "USER":
        model = str(one_node(tmp_path / "disk.npz"))
    res = georotor("sweep", "--fmu", ferotor, "--out", str(tmp_path), "--param",
                   "Omega=300,400", "--param", f"model={model}", "--param",
                   f"probe_node={nodes[0]}", "--param", f"unbalance_node={nodes[1]}", "--param",
                   f"force_node={nodes[0]}", "--output", "probe_x,support_Fx", "--t-end",
                   "0.01", "--step", "1e-3", "--workers", "1", "--no-progress")
    assert res.returncode == 0, res.stderr
    rows = read_csv(tmp_path / "sweep.csv")
    assert len(rows) == 2
    for r in rows:
        assert r["error"] == "" and float(r["max_abs_probe_x"]) > 0
        assert math.isfinite(float(r["max_abs_support_Fx"]))
    assert (tmp_path / "sweep.png").stat().st_size > 20_000


def test_output_and_stats_against_the_harmonic_solution(ferotor: str, tmp_path: Path) -> None:
    """--output probe_x,probe_y --stat amplitude,rms on the compressor at its export speed:
    amp_ is the steady amplitude of the harmonic solution (the transient is below 1e-6 after
    0.19 s, the fit window is the second half of 0.6 s; midpoint at h = 2.5e-5: to 2e-3, as
    in test_analysis), rms_ the root mean square of the run's own samples."""
    W = 1047.1975511965977
    res = georotor("sweep", "--fmu", ferotor, "--out", str(tmp_path), "--param", f"Omega={W}",
                   "--param", "model=compressor_example", "--param", "probe_node=28",
                   "--param", "unbalance_node=29", "--param", "h=2.5e-5", "--output",
                   "probe_x,probe_y", "--stat", "amplitude,rms", "--t-end", "0.6", "--step",
                   "1.5e-4", "--workers", "1", "--no-progress")
    assert res.returncode == 0, res.stderr
    (row,) = read_csv(tmp_path / "sweep.csv")
    assert [c for c in row if c.startswith(("max_abs", "amp", "rms"))] == [
        "max_abs_probe_x", "max_abs_probe_y", "amp_probe_x", "amp_probe_y", "rms_probe_x",
        "rms_probe_y"]
    u = unbalance_response("compressor_example", 29, 1e-3, [W], 28).rows[0]
    assert float(row["amp_probe_x"]) == pytest.approx(u["amplitude_x_m"], rel=2e-3)
    assert float(row["amp_probe_y"]) == pytest.approx(u["amplitude_y_m"], rel=2e-3)
    # the rms of a run that is sinusoidal after a short transient: close to amp / sqrt(2)
    assert float(row["rms_probe_x"]) == pytest.approx(u["amplitude_x_m"] / math.sqrt(2),
                                                      rel=0.05)


def test_a_bad_output_or_stat_is_refused(ferotor: str, jeffcott: str, tmp_path: Path) -> None:
    one_line_error(georotor("sweep", "--fmu", ferotor, "--out", str(tmp_path), "--param",
                            "Omega=300", "--t-end", "0.01", "--output", "q1"), 2,
                   "no Real output 'q1'", "probe_x")
    one_line_error(georotor("sweep", "--fmu", ferotor, "--out", str(tmp_path), "--param",
                            "Omega=300", "--t-end", "0.01", "--stat", "median"), 2,
                   "unknown statistic 'median'")
    one_line_error(georotor("sweep", "--fmu", jeffcott, "--out", str(tmp_path), "--param",
                            "Omega=1", "--t-end", "10", "--step", "4", "--stat", "amplitude"),
                   2, "Nyquist")


# --- georotor campbell / unbalance --------------------------------------------------------
@pytest.mark.parametrize("model", ["rotor_example", "rotor_example_with_damping",
                                   "compressor_example", "USER"])
def test_campbell_and_unbalance_commands(model: str, tmp_path: Path) -> None:
    """Both commands on the three bundled models and a user's .npz: the CSV columns, a row
    per speed and mode, the picture."""
    if model == "USER":
        model = str(one_node(tmp_path / "disk.npz"))
        nodes, speeds = ("--node", "0", "--probe", "0"), "0:400:5"
    else:
        u = {"rotor_example": (2, 3), "rotor_example_with_damping": (12, 18),
             "compressor_example": (29, 28)}[Path(model).stem]
        nodes = ("--node", str(u[0]), "--probe", str(u[1]))
        speeds = "420:1150:4" if model == "compressor_example" else "0:800:5"
    out = tmp_path / "out"
    res = georotor("campbell", "--model", model, "--speeds", speeds, "--modes", "2",
                   "--method", "midpoint", "--h", "1e-3", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "critical speeds" in res.stdout
    rows = read_csv(out / "campbell.csv")
    assert list(rows[0]) == ["speed_rad_s", "mode", "whirl", "exact_rad_s", "log_dec",
                             "numerical_rad_s"]
    assert len(rows) == 2 * int(speeds.split(":")[2])
    assert all(r["whirl"] in ("forward", "backward", "mixed", "planar") for r in rows)
    assert all(float(r["numerical_rad_s"]) < float(r["exact_rad_s"]) for r in rows)  # atan
    res = georotor("unbalance", "--model", model, *nodes, "--me", "1e-4", "--speeds", speeds,
                   "--out", str(out))
    assert res.returncode == 0, res.stderr
    rows = read_csv(out / "unbalance.csv")
    assert list(rows[0]) == ["speed_rad_s", "amplitude_x_m", "phase_x_rad", "amplitude_y_m",
                             "phase_y_rad", "major_axis_m"]
    for name in ("campbell.png", "unbalance.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (out / name).stat().st_size > 20_000


@pytest.mark.parametrize("args,words", [
    (("campbell", "--model", "nosuchmodel", "--speeds", "0:1:2"), ("no bundled model",)),
    (("campbell", "--model", "rotor_example", "--speeds", "0:1"), ("--speeds", "a:b:n")),
    (("campbell", "--model", "rotor_example", "--speeds", "0:1:2", "--method", "midpoint"),
     ("--h", "both")),
    (("campbell", "--model", "rotor_example", "--speeds", "0:1:2", "--method", "bogus",
      "--h", "1e-3"), ("unknown method 'bogus'",)),
    (("campbell", "--model", "rotor_example", "--speeds", "0:1:20000"), ("--max-speeds",)),
    (("unbalance", "--model", "rotor_example", "--speeds", "1:2:2", "--me", "1e-3",
      "--node", "99", "--probe", "3"), ("--node", "0..6")),
    (("unbalance", "--model", "USER", "--speeds", "1:2:2", "--me", "1e-3"),
     ("--node", "is needed")),  # a user's file: no default nodes
    (("unbalance", "--model", "rotor_example", "--speeds", "1:2:2", "--me", "0",
      "--node", "2", "--probe", "3"), ("--me",)),
])
def test_campbell_and_unbalance_refuse_bad_input(tmp_path: Path, args, words) -> None:
    if "USER" in args:  # a user's file without default nodes
        args = tuple(str(one_node(tmp_path / "disk.npz")) if a == "USER" else a for a in args)
    one_line_error(georotor(*args, "--out", str(tmp_path)), 2, *words)


def test_campbell_refuses_an_output_that_cannot_be_written(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    for out in (str(f), "", "/proc/georotor-out"):
        one_line_error(georotor("campbell", "--model", "rotor_example", "--speeds", "0:1:2",
                                "--out", out), 2, "--out")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_campbell_rows_survive_a_kill_or_ctrl_c(tmp_path: Path, sig: int) -> None:
    """Each speed's rows are appended to campbell.csv as they exist: a SIGKILL keeps them; a
    Ctrl-C (SIGINT) too, with exit status 130 and one line saying so."""
    cmd = [sys.executable, "-m", "georotor.cli", "campbell", "--model", "compressor_example",
           "--speeds", "420:1150:400", "--out", str(tmp_path)]
    # (SIGINT's default in the child, as in a terminal: a suite started in the background
    # by a shell without job control inherits SIGINT ignored)
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    path = tmp_path / "campbell.csv"
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if path.exists() and len(path.read_text().splitlines()) > 13:
                break
            time.sleep(0.2)
        p.send_signal(sig)
        _, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    rows = read_csv(path)
    assert 12 <= len(rows) < 2400
    assert all(r["exact_rad_s"] and r["whirl"] for r in rows)
    if sig == signal.SIGINT:
        assert p.returncode == 130 and "Traceback" not in err
        assert f"interrupted: {len(rows)} rows kept in" in err


# --- python -m georotor.paper ---------------------------------------------------------------
@pytest.mark.parametrize("args,words", [
    (("--out", "FILE"), ("--out", "is a file")),
    (("--out", ""), ("--out",)),
    (("--out", "/proc/georotor-paper"), ("--out",)),
    (("--T", "inf"), ("--T", "finite")),
    (("--h", "1e-300"), ("--h", "samples per run")),
    (("--T", "1e9"), ("--T", "samples per run")),
    (("--h", "5"), ("--h", "(0, 0.9956]")),
    (("--h", "nan"), ("--h",)),
])
def test_paper_command_line_limits(tmp_path: Path, args, words) -> None:
    """Before: tracebacks or runs that never end (T = 1e9: 1e11 samples)."""
    args = list(args)
    if "FILE" in args:
        f = tmp_path / "file"
        f.write_text("x")
        args[args.index("FILE")] = str(f)
    if "--out" not in args:
        args += ["--out", str(tmp_path / "paper")]
    t0 = time.monotonic()
    one_line_error(georotor(*args, cmd="georotor.paper"), 2, *words)
    assert time.monotonic() - t0 < 30


def test_paper_reports_an_overflowing_run(tmp_path: Path) -> None:
    """Heun at its limit grows by 2x per natural period: over 9000 s (1432 periods) beyond
    the largest float. One line naming it, exit 1, nothing drawn."""
    res = georotor("--h", "0.99", "--T", "9000", "--out", str(tmp_path / "p"),
                   cmd="georotor.paper")
    one_line_error(res, 1, "heun", "overflows")
    assert not (tmp_path / "p" / "paper_figure.png").exists()


# --- build-fmu ---------------------------------------------------------------------------
@pytest.mark.parametrize("args, words", [
    (["--model", "rotor_example", "--ports", "3,3"], ["ports", "3", "repeated"]),
    (["--model", "rotor_example", "--ports", "9"], ["ports", "node 9 out of range", "0..6"]),
    (["--model", "rotor_example", "--ports", "a,b"], ["ports", "'bearings' or node numbers"]),
    (["--model", "rotor_example", "--ports", "bearings", "--name", "2fast"], ["name", "2fast"]),
    (["--model", "rotor_example", "--ports", "bearings", "--name", "FERotor"],
     ["name", "standard"]),
    (["--model", "no_such_model", "--ports", "1"], ["model", "no bundled model"]),
    (["--ports", "1"], ["--ports needs --model"]),
    (["--name", "X"], ["--name names a --model's FMU"]),
], ids=["repeated", "out of range", "not nodes", "bad name", "taken name", "no model",
        "ports alone", "name alone"])
def test_build_fmu_refuses_bad_ports(tmp_path: Path, args: list[str], words: list[str]) -> None:
    """Issue 19: one line naming the option and the allowed values, exit 2, nothing built."""
    res = georotor("build-fmu", *args, "--out", str(tmp_path / "out"))
    one_line_error(res, 2, *words)
    assert not list(tmp_path.glob("out/*.fmu"))


def test_build_fmu_bearings_on_a_model_without_bearings(tmp_path: Path) -> None:
    one_node(tmp_path / "bare.npz")  # a model file without bearing data
    res = georotor("build-fmu", "--model", str(tmp_path / "bare.npz"), "--ports", "bearings",
                   "--out", str(tmp_path / "out"))
    one_line_error(res, 2, "ports", "'bearings'", "has no bearings")


def test_the_ssp_writer_takes_a_folder_and_names_bad_input(fmu_dir: Path, tmp_path: Path) -> None:
    """``python -m georotor.build.ssp SYSTEM --out DIR`` writes DIR/SYSTEM.ssp (a folder gave
    IsADirectoryError, a traceback); a missing folder or missing FMUs are one line naming the
    option, exit 2."""
    cmd = "georotor.build.ssp"
    res = georotor("BearingPorts", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path), cmd=cmd)
    assert res.returncode == 0, res.stderr
    with zipfile.ZipFile(tmp_path / "BearingPorts.ssp") as z:
        assert "SystemStructure.ssd" in z.namelist()
    one_line_error(georotor("BearingPorts", "--fmu-dir", str(fmu_dir), "--out",
                            str(tmp_path / "no" / "x.ssp"), cmd=cmd), 2, "--out", "does not exist")
    one_line_error(georotor("BearingPorts", "--fmu-dir", str(tmp_path), cmd=cmd), 2,
                   "--fmu-dir", "missing")
