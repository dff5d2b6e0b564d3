"""What an attack on the command lines and the host tools finds (issue 23), kept as classes of
tests that the next attack starts from: every numeric option at the extremes of double
precision, every cap walked around another way, Ctrl-C sent as a terminal and as a user do.

The contract (docs/cli.md): bad input is one line on stderr naming the option and
its allowed range, exit status 2, before any work starts; a failure while working is one line
and status 1; never a traceback, an "internal error" or a library's own warning; Ctrl-C keeps
what finished, says how many rows in one line and exits with 130. Each case below failed on
the code before these fixes, as its comment says.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import signal
import subprocess
import sys
import time
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from test_analysis import one_node
from test_cli import georotor, one_line_error, read_csv, wait_for_rows

from georotor import cli
from georotor.analysis import unbalance_response
from georotor.analysis.speed import fe_model
from georotor.errors import GeorotorError
from georotor.host import fmu as host_fmu
from georotor.host.cosim import CosimError, System, simulate

# The extremes of a double a user can type: zeros, the smallest subnormal, tiny and huge
# normals, the largest double, the specials, and a whole number beyond 2^64.
EXTREMES = ("0", "-0", "5e-324", "-5e-324", "1e-300", "1e308", "-1e308",
            "1.7976931348623157e308", "inf", "-inf", "nan", "99999999999999999999999")


def run_cli(*args: str) -> tuple[int, str, str, list[str]]:
    """cli.main in this process: (status, stdout, stderr, Python warnings raised). Faster than
    a fresh Python for the many inputs refused before any work; a usage error is status 2."""
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = cli.main(list(args))
            except SystemExit as e:  # argparse
                status = int(e.code)
    return status, out.getvalue(), err.getvalue(), [str(w.message) for w in caught]


def keeps_the_contract(status: int, out: str, err: str, caught: list[str],
                       *words: str) -> list[str]:
    """Status 0 (stderr: only 'warning:' lines of georotor), or 1 or 2 with one line on
    stderr; never a traceback, an internal error or a Python warning. Returns stderr's lines;
    ``words`` must be in the error line."""
    lines = err.strip().splitlines()
    assert "Traceback" not in err + out and "internal error" not in err, err
    assert not caught, caught  # numpy's overflow, matplotlib's log scale, ...
    if status == 0:
        assert all(": warning: " in line for line in lines), err
    else:
        assert status in (1, 2) and len(lines) == 1, (status, err)
        for w in words:
            assert w in lines[0], (w, lines[0])
    return lines


# --- campbell and unbalance at the extremes ------------------------------------------------
CAMPBELL = ("campbell", "--model", "rotor_example")
UNBALANCE = ("unbalance", "--model", "rotor_example", "--node", "2", "--probe", "3")


def _options(v: str) -> list[tuple[str, ...]]:
    return [
        (*CAMPBELL, "--speeds", v),
        (*CAMPBELL, "--speeds", f"0:{v}:3"),
        (*CAMPBELL, "--speeds", "10:100:2", "--method", "midpoint", "--h", v),
        (*CAMPBELL, "--speeds", "10:100:2", "--method", "verlet", "--h", v),
        (*UNBALANCE, "--speeds", "0:100:3", "--me", v),
        (*UNBALANCE, "--speeds", "10:100:3", "--me", "1e-3", "--phase", v),
        (*UNBALANCE, "--speeds", v, "--me", "1e-3"),
    ]


@pytest.mark.parametrize("value", EXTREMES)
def test_every_numeric_option_at_the_extremes(tmp_path: Path, value: str) -> None:
    """Before: --h 1e308 LinAlgError, --h 5e-324 ValueError (both 'internal error', exit 1);
    --speeds 1e308 LinAlgError; a negative number in exponent notation 'expected one
    argument'; numpy's overflow and matplotlib's log-scale and xlim warnings on stderr; a
    usage error four lines of usage."""
    for args in _options(value):
        keeps_the_contract(*run_cli(*args, "--out", str(tmp_path)))


@pytest.mark.parametrize("h", ["1e308", "5e-324", "1e-300", "1e23"])
def test_campbell_h_beyond_what_a_map_shows(tmp_path: Path, h: str) -> None:
    """Refused before any work, naming --h and the range it has on this model."""
    status, out, err, caught = run_cli(*CAMPBELL, "--speeds", "0:100:3", "--method", "midpoint",
                                       "--h", h, "--out", str(tmp_path / "c"))
    keeps_the_contract(status, out, err, caught, "--h", "must be in [2.22e-12, ")
    assert status == 2 and not (tmp_path / "c" / "campbell.csv").exists()


def test_campbell_at_the_ends_of_the_h_range(tmp_path: Path) -> None:
    """The ends of the range run: finite frequencies at the smallest h, no overflow at the
    largest (the range's ends are read from the message of a refused h)."""
    from georotor.analysis.campbell import H_MIN, campbell, check_h

    speeds = np.array([0.0, 100.0])
    with pytest.raises(GeorotorError, match=r"must be in \[") as e:
        check_h(fe_model("rotor_example"), speeds, 1e308)
    top = float(str(e.value).split("[")[1].split("]")[0].split(",")[1])
    for method in ("midpoint", "verlet"):
        for h in (H_MIN, top * (1 - 1e-3)):
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                t = campbell("rotor_example", speeds, 2, method, h)
            assert np.isfinite(t["numerical_rad_s"]).all(), (method, h)


@pytest.mark.parametrize("speeds", ["1e308", "0:1e308:3", "-1e308", "1e200,1"])
def test_speeds_beyond_the_double_range_of_the_model(tmp_path: Path, speeds: str) -> None:
    """Before: LinAlgError (campbell) or every row 'singular' (unbalance)."""
    for cmd in (CAMPBELL, UNBALANCE + ("--me", "1e-3")):
        status, out, err, caught = run_cli(*cmd, "--speeds", speeds, "--out", str(tmp_path))
        keeps_the_contract(status, out, err, caught, "--speeds", "|W| must be at most")
        assert status == 2


def test_unbalance_huge_me_is_not_called_singular() -> None:
    """Before: --me 1e308 gave 'the harmonic matrix is singular' on every row with a force.
    Now the response is the unit one times me (linear): finite where it fits a double, and
    beyond that an error naming me and its limit at that speed."""
    t = unbalance_response("rotor_example", 2, 1e308, [0.0, 50.0, 100.0], 3)
    assert not t.meta["warnings"]
    assert np.isfinite(t["major_axis_m"]).all() and t["major_axis_m"][2] > 1e290
    ref = unbalance_response("rotor_example", 2, 1.0, [50.0, 100.0], 3)
    np.testing.assert_allclose(t["amplitude_x_m"][1:], 1e308 * ref["amplitude_x_m"],
                               rtol=1e-15)
    # a rotor 1e300 times lighter and softer (the same frequencies): 1e300 times the response
    fe = fe_model("rotor_example")
    light = dataclasses.replace(fe, M=fe.M * 1e-300, K=fe.K * 1e-300, G=fe.G * 1e-300)
    with pytest.raises(GeorotorError, match=r"me: the response at 50 rad/s, .* m per kg m, "
                       r"times me is beyond the double range: me must be at most \d"):
        unbalance_response(light, 2, 1e20, [50.0], 3)


def test_an_out_name_too_long(tmp_path: Path) -> None:
    """A 5000-character --out: before, 'internal error: OSError: [Errno 36] File name too
    long' with all 5000 characters; now one line naming --out, the name cut short."""
    for cmd in ((*CAMPBELL, "--speeds", "0:1:2"), ("sweep", "--fmu", "/nonexistent.fmu")):
        status, out, err, caught = run_cli(*cmd, "--out", str(tmp_path / ("x" * 5000)))
        if cmd[0] == "sweep":  # the FMU is checked first
            keeps_the_contract(status, out, err, caught, "fmu", "no such file")
            continue
        keeps_the_contract(status, out, err, caught, "--out", "File name too long")
        assert status == 2 and len(err) < 400


def test_usage_errors_are_one_line() -> None:
    """argparse printed its usage (several lines) before the error."""
    for args in ((*CAMPBELL, "--speeds", "0:1:2", "--modes", "0", "--out", "x"),
                 (*CAMPBELL, "--speeds", "0:1:2", "--h", "inf", "--out", "x"),
                 ("campbell",), ("nosuchcommand",)):
        status, out, err, caught = run_cli(*args)
        keeps_the_contract(status, out, err, caught, "error: ")
        assert status == 2


# --- caps that could be walked around --------------------------------------------------------
@pytest.mark.parametrize("speeds", [",".join(str(i) for i in range(12_000)),
                                    ",".join(["1"] * 20_000), "0:1:10001"])
def test_the_speed_cap_holds_for_lists_too(tmp_path: Path, speeds: str) -> None:
    """Before: only a:b:n was capped; a list of 12 000 speeds, or 20 000 repeats, ran."""
    for cmd in (CAMPBELL, UNBALANCE + ("--me", "1e-3")):
        status, out, err, caught = run_cli(*cmd, "--speeds", speeds, "--out", str(tmp_path))
        keeps_the_contract(status, out, err, caught, "more than the cap of 10000",
                           "--max-speeds")
        assert status == 2 and not list(tmp_path.glob("*.csv"))


@pytest.fixture(scope="module")
def jeffcott(fmu_dir: Path) -> str:
    return str(fmu_dir / "JeffcottRotor.fmu")


@pytest.mark.parametrize("args,words", [
    (("--workers", "100000"), ("--workers", "must be a whole number in 1..")),  # it started
    (("--workers", "0"), ("--workers", "must be a whole number in 1..")),
    (("--scheduler-timeout", "1e308"), ("--scheduler-timeout", "must be in (0, ")),  # Overflow
    (("--scheduler-timeout", "-1"), ("--scheduler-timeout", "must be in (0, ")),
    (("--t-end", "1e308"), ("--t-end / --step", "more than 10000000")),  # numpy's dimension
    (("--step", "5e-324"), ("--t-end / --step", "more than 10000000")),
    (("--t-end", "inf"), ("--t-end", "finite")),
    (("--param", "Omega=" + ",".join(["1"] * 100_001)), ("100001 points", "--max-points")),
], ids=["workers huge", "workers 0", "timeout huge", "timeout negative", "t-end huge",
        "step tiny", "t-end inf", "list past the cap"])
def test_sweep_options_at_their_limits(jeffcott: str, tmp_path: Path, args, words) -> None:
    """Refused before any cluster starts, one line naming the option and its range."""
    base = ["sweep", "--fmu", jeffcott, "--out", str(tmp_path), "--no-progress"]
    if "--param" not in args:
        base += ["--param", "Omega=1"]
    if "--t-end" not in args:
        base += ["--t-end", "1"]
    status, out, err, caught = run_cli(*base, *args)
    keeps_the_contract(status, out, err, caught, *words)
    assert status == 2


def test_as_a_user_meets_them(jeffcott: str, tmp_path: Path) -> None:
    """The same refusals in a fresh Python, as the console script runs (issue 23's runs)."""
    one_line_error(georotor(*CAMPBELL, "--speeds", "0:100:3", "--method", "midpoint", "--h",
                            "1e308", "--out", str(tmp_path)), 2, "--h", "must be in")
    one_line_error(georotor(*CAMPBELL, "--speeds", "0:1:2", "--out",
                            str(tmp_path / ("x" * 5000))), 2, "--out")
    one_line_error(georotor("sweep", "--fmu", jeffcott, "--param", "Omega=1", "--t-end", "1",
                            "--workers", "100000", "--out", str(tmp_path)), 2, "--workers")
    one_line_error(georotor("sweep", "--fmu", jeffcott, "--param", "Omega=1", "--t-end",
                            "1e308", "--out", str(tmp_path)), 2, "--t-end")


# --- the co-simulation master --------------------------------------------------------------
def test_a_device_is_not_read_as_an_fmu(tmp_path: Path) -> None:
    """System().add("r", "/dev/zero") read without bound (gigabytes in seconds); now refused
    before anything is read (the generous timeout is only against a hang)."""
    code = ("from georotor.host.cosim import System\n"
            "try:\n    System().add('r', '/dev/zero')\n"
            "except Exception as e:\n    print(type(e).__name__, e)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.stdout.startswith("CosimError '/dev/zero' is not an FMU (not a regular file"), res
    with pytest.raises(CosimError, match="not a zip archive"):
        System().add("r", "/etc/passwd")
    with pytest.raises(CosimError, match="no such file"):
        System().add("r", tmp_path / "missing.fmu")


def test_a_model_description_beyond_the_bound_is_not_inflated(tmp_path: Path,
                                                              monkeypatch) -> None:
    """A zip whose modelDescription.xml inflates past MD_MAX is refused from its directory
    entry, before a byte of it is inflated (the bound lowered here to keep the file small)."""
    z = tmp_path / "bomb.fmu"
    with zipfile.ZipFile(z, "w", zipfile.ZIP_DEFLATED) as f:
        f.writestr("modelDescription.xml", "<" + " " * 5000 + ">")
    monkeypatch.setattr(host_fmu, "MD_MAX", 4096)
    with pytest.raises(CosimError, match="5002 bytes, more than the 4096 read"):
        System().add("r", z)


@pytest.mark.parametrize("step", [5e-324, 1e-7])
def test_a_step_that_makes_too_many_rows(fmu_dir: Path, step: float) -> None:
    """simulate(s, stop_time=10, step=5e-324) raised a bare OverflowError (and 1e-7 s would
    have allocated 1e8 rows); now a CosimError naming the step and the limit."""
    s = System().add("rotor", fmu_dir / "JeffcottRotor.fmu")
    with pytest.raises(CosimError, match=r"step = .* communication steps, more than "
                       "max_steps = 10000000"):
        simulate(s, stop_time=10.0, step=step)
    assert len(simulate(s, stop_time=1.0, step=0.1, max_steps=10)) == 11


# --- names of the FMU's variables and the model file's keys --------------------------------
@pytest.mark.parametrize("name", ["release_Fx", "release_Fy"])
def test_a_release_force_of_1e308_names_itself(fmu_dir: Path, name: str) -> None:
    """FERotor's release_Fx = 1e308 was refused as 'x0: must be 56 finite numbers', and x0 is
    no variable of the FMU (the solve K q0 = F overflowed inside the LU). Now the deflection
    is finite (it is linear in F) and the FMU refuses its energy, naming the force first."""
    from georotor.host.fmu import FMUInstance

    inst = FMUInstance(fmu_dir / "FERotor.fmu", f"release-{name}")
    try:
        inst.set_start_values({name: -1e308 if name.endswith("y") else 1e308})
        inst.call("setupExperiment", startTime=0.0)
        with pytest.raises(CosimError) as e:
            inst.call("enterInitializationMode")
            inst.call("exitInitializationMode")
    finally:
        inst.close()
    msg = str(e.value)
    assert "x0" not in msg and f"most extreme first: {name} = " in msg, msg


def test_a_release_beyond_the_double_range_names_the_force() -> None:
    """Where K^-1 F itself is beyond the double range (a soft model), the force is named with
    its limit."""
    from georotor.rotor import fe, fedata

    fe_ = fedata.load("rotor_example")
    soft = dataclasses.replace(fe_, K=fe_.K * 1e-300)
    with pytest.raises(GeorotorError, match=r"release_Fy: the static deflection .*"
                       r"\|release_Fy\| must be below \d"):
        fe.FERotorModel(soft, 0.0, force_node=3, release=(0.0, 1e300))


def test_an_all_zero_mass_matrix_is_called_so(tmp_path: Path) -> None:
    """Before: 'must be symmetric' for a zero M."""
    from georotor.rotor.fedata import load

    path = one_node(tmp_path / "disk.npz")
    data = dict(np.load(path))
    data["M"] = np.zeros_like(data["M"])
    np.savez(path, **data)
    with pytest.raises(GeorotorError, match=r"model\['M'\]: is all zero: must be positive "
                       "definite"):
        load(path)


# --- Ctrl-C on georotor sweep --------------------------------------------------------------
def _workers(pid: int) -> list:
    """The dask worker processes (multiprocessing spawn children) of process ``pid``."""
    import psutil

    try:
        return [c for c in psutil.Process(pid).children(recursive=True)
                if "spawn_main" in " ".join(c.cmdline())]
    except psutil.Error:  # a child that ended while we looked
        return []


def _ignores_sigint(pid: int) -> bool:
    """Whether process ``pid`` has SIGINT's disposition at SIG_IGN (/proc's SigIgn mask)."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            mask = next(int(line.split()[1], 16) for line in fh if line.startswith("SigIgn"))
    except (OSError, StopIteration):
        return False
    return bool(mask >> (signal.SIGINT - 1) & 1)


def _interrupted_sweep(jeffcott: str, out: Path, how: str, delay: float
                       ) -> tuple[int, list[str], list[dict]]:
    """A sweep of 40 points interrupted after 4 finished: ``how`` 'group twice' (SIGINT to
    the process group, as a terminal's Ctrl-C, then again after ``delay`` s), 'pid' (SIGINT
    to the process alone, as kill -INT does) or 'start' (to the group while the cluster
    starts: ``delay`` unused). Returns (status, the non-progress lines of stderr, the CSV's
    rows)."""
    cmd = [sys.executable, "-m", "georotor.cli", "sweep", "--fmu", jeffcott,
           "--param", "Omega=0.9:1.1:40", "--param", "method=verlet", "--t-end", "300",
           "--step", "0.1", "--workers", "2", "--no-refine", "--out", str(out)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True,  # its own group, to signal like a terminal
                         env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        if how == "start":  # once both workers are spawned, while they start
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and not (len(_workers(p.pid)) == 2
                                                      and not _ignores_sigint(p.pid)):
                time.sleep(0.01)
            assert all(_ignores_sigint(w.pid) for w in _workers(p.pid))
            os.killpg(p.pid, signal.SIGINT)
        else:
            wait_for_rows(out / "sweep.csv", 4, p)
            if how == "pid":
                os.kill(p.pid, signal.SIGINT)
            else:
                os.killpg(p.pid, signal.SIGINT)
                time.sleep(delay)
                os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=120)  # generous: only against a hang
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:  # no process of the sweep's group outlives it
        try:
            os.killpg(p.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        pytest.fail("processes of the interrupted sweep are still alive")
    lines = err.splitlines()  # (no progress bar: stderr is not a terminal)
    rows = read_csv(out / "sweep.csv") if (out / "sweep.csv").exists() else []
    return p.returncode, lines, rows


@pytest.mark.parametrize("how", ["group twice", "pid"])
def test_ctrl_c_is_quiet_and_truthful(jeffcott: str, tmp_path: Path, how: str) -> None:
    """Three runs each. Before: a double SIGINT to the group printed 'Exception ignored in:
    <function WeakSet...> ... KeyboardInterrupt' (2 of 3 runs), once '[ERROR] fmi2Get:
    AttributeError', once 'interrupted before the sweep started; nothing computed' with 88
    rows in sweep.csv and no picture; SIGINT to the pid alone printed 'fmi2GetReal: instance
    ... was already freed' (2 of 3). Now: status 130, one line with the rows kept, which are
    the CSV's, and the picture of them."""
    for k, delay in enumerate((0.05, 0.4, 1.5)):
        out = tmp_path / f"run{k}"
        status, lines, rows = _interrupted_sweep(jeffcott, out, how, delay)
        assert status == 130, lines
        assert len(lines) == 1, lines
        assert lines[0] == (f"interrupted: {len(rows)} of 40 points finished; wrote "
                            f"{out / 'sweep.csv'} and {out / 'sweep.png'}"), lines
        assert 4 <= len(rows) <= 40 and all(r["error"] == "" for r in rows)
        omegas = [float(r["Omega"]) for r in rows]
        assert omegas == sorted(omegas)  # the final CSV, in input order
        assert (out / "sweep.png").stat().st_size > 10_000


def test_ctrl_c_while_the_cluster_starts(jeffcott: str, tmp_path: Path) -> None:
    """SIGINT to the group while the local cluster's workers start: it used to be ignored
    there (the workers were spawned under SIG_IGN, and this process ignored it for the whole
    start; 100000 workers did not stop within 60 s). Now this process ignores it only while
    the workers are spawned (they inherit SIG_IGN, checked here), holds it back while they
    start and then stops: status 130, one line, no process left."""
    status, lines, rows = _interrupted_sweep(jeffcott, tmp_path, "start", 0.0)
    assert status == 130, lines
    assert lines == ["interrupted before the sweep started; nothing computed"], lines
    assert rows == []
