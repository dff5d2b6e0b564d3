"""Sweeps on dask (georotor.sweep, the georotor CLI) and the resonance picture helper.

One small sweep (12 points, 6 of them refused by the FMU) is run once on a local cluster of 2
processes and compared with independent single fmpy runs, with the same sweep on an external
LocalCluster given by address, and its failures are checked; the CLI's parsing and its Ctrl-C
handling are checked; the resonance helper's measured peaks are checked against backward
error analysis.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from test_cli import wait_for_rows

from georotor import cli, jeffcott, unbalance
from georotor.core import bea
from georotor.core.grid import Grid
from georotor.errors import GeorotorError
from georotor.paper.resonance import peak_law, resonance_curves, resonance_figure
from georotor.sweeps import (
    RESULT_COLUMNS,
    SweepTable,
    clear_instances,
    fmu_info,
    grid,
    parse_params,
    parse_values,
    run_point,
    sweep,
)

PARAMS = {"method": ["verlet", "heun", "bogus"], "m": [1.0, -1.0], "Omega": [0.97, 1.03]}
T_END, STEP = 20.0, 0.1
RESULTS = ("max_abs_q1", "max_abs_q2", "max_abs_energy")


@pytest.fixture(scope="module")
def fmu(fmu_dir: Path) -> str:
    return str(fmu_dir / "JeffcottRotor.fmu")


def _workers_alive() -> list[psutil.Process]:
    """This process's dask worker processes (multiprocessing spawn children) still running."""
    return [p for p in psutil.Process().children(recursive=True)
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE
            and "spawn_main" in " ".join(p.cmdline())]


@pytest.fixture(scope="module")
def small(fmu: str) -> SweepTable:
    table = sweep(fmu, PARAMS, T_END, step=STEP, workers=2, progress=False)
    deadline = time.monotonic() + 10
    while _workers_alive() and time.monotonic() < deadline:  # the nanny ends them promptly
        time.sleep(0.1)
    assert not _workers_alive(), "the local cluster's worker processes outlived the sweep"
    return table


def single_run(fmu: str, point: dict, t_end: float, step: float) -> dict:
    """One plain fmpy run of a point: fresh extraction and instance, fixed steps."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(fmu)
    d = extract(fmu)
    vr = {v.name: v for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=d,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="single")
    s.instantiate()
    try:
        s.setupExperiment(startTime=0.0, stopTime=t_end)
        for name, value in point.items():
            v = vr[name]
            {"Real": s.setReal, "String": s.setString, "Integer": s.setInteger,
             "Boolean": s.setBoolean}[v.type]([v.valueReference], [value])
        s.enterInitializationMode()
        s.exitInitializationMode()
        refs = [vr[n].valueReference for n in ("q1", "q2", "energy")]
        rec = [s.getReal(refs)]
        g = Grid(0.0, t_end, step)  # the communication points every georotor master uses
        for k in range(g.n):
            s.doStep(g.point(k), g.point(k + 1) - g.point(k))
            rec.append(s.getReal(refs))
        s.terminate()
    finally:
        s.freeInstance()
        shutil.rmtree(d, ignore_errors=True)
    a = np.array(rec)
    return {"max_abs_q1": np.abs(a[:, 0]).max(), "max_abs_q2": np.abs(a[:, 1]).max(),
            "max_abs_energy": np.abs(a[:, 2]).max()}


def test_rows_equal_single_fmpy_runs(small: SweepTable, fmu: str) -> None:
    assert len(small) == small.total == 12
    assert [{k: r[k] for k in PARAMS} for r in small] == grid(PARAMS)  # input order
    ok = [r for r in small if not r["error"]]
    assert len(ok) == 4
    for r in ok:
        ref = single_run(fmu, {k: r[k] for k in PARAMS}, T_END, STEP)
        for k in RESULTS:
            assert r[k] == ref[k], (r, k, ref[k])  # bitwise: same FMU, same steps
        assert r["wall_s"] > 0
    assert small["max_abs_q1"].shape == (12,)
    assert small.columns == tuple(PARAMS) + RESULT_COLUMNS


def test_failing_points_are_reported_and_the_rest_completes(small: SweepTable) -> None:
    for r in small:
        bad_m, bad_method = r["m"] <= 0, r["method"] == "bogus"
        if bad_m or bad_method:
            assert all(math.isnan(r[k]) for k in RESULTS)
            assert "fmi2Set" in r["error"] and "status 3" in r["error"]
            # the FMU's own log message says which variable and why (start values are set in
            # the model description's order, as fmpy does: m before method)
            why = "m: must be > 0, got -1.0" if bad_m else "unknown method 'bogus'"
            assert why in r["error"]
        else:
            assert r["error"] == "" and np.isfinite([r[k] for k in RESULTS]).all()
    assert len(small.failed) == 8


def test_reset_between_points_leaves_no_trace(fmu: str) -> None:
    """In-process (the worker's code path): a point after one with m = 2 and after a refused
    one sees the FMU's start values, like a fresh instance."""
    import hashlib

    digest = hashlib.sha256(Path(fmu).read_bytes()).hexdigest()
    try:
        fresh = run_point({"Omega": 1.01}, fmu, digest, T_END, STEP)
        run_point({"Omega": 1.01, "m": 2.0, "c": 0.3}, fmu, digest, T_END, STEP)
        refused = run_point({"h": -1.0}, fmu, digest, T_END, STEP)
        again = run_point({"Omega": 1.01}, fmu, digest, T_END, STEP)
    finally:
        clear_instances()
    assert "h: must be > 0" in refused["error"]
    assert {k: again[k] for k in RESULTS} == {k: fresh[k] for k in RESULTS}


def _read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_cli_on_an_external_scheduler_gives_identical_results(
    small: SweepTable, fmu: str, tmp_path: Path
) -> None:
    from distributed import LocalCluster

    mine = tmp_path / "mine.csv"
    small.to_csv(mine)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster:
        rc = cli.main(["sweep", "--fmu", fmu, "--param", "method=verlet,heun,bogus",
                       "--param", "m=1,-1", "--param", "Omega=0.97,1.03",
                       "--t-end", str(T_END), "--step", str(STEP),
                       "--scheduler", cluster.scheduler_address, "--out", str(tmp_path),
                       "--no-progress"])
        assert rc == 0
        assert len(cluster.scheduler.workers) == 2  # the given cluster is left running
    theirs = _read_csv(tmp_path / "sweep.csv")
    ours = _read_csv(mine)
    assert list(theirs[0]) == list(PARAMS) + list(RESULT_COLUMNS)
    drop = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]  # noqa: E731
    assert drop(theirs) == drop(ours)  # the CSV text: every digit identical
    assert (tmp_path / "sweep.png").stat().st_size > 10_000


def test_parse_values_ranges_lists_and_types() -> None:
    v = parse_values("0.9:1.1:41", "Real")
    assert len(v) == 41 and v[0] == 0.9 and v[-1] == 1.1 and v[20] == pytest.approx(1.0)
    assert all(type(x) is float for x in v)
    assert parse_values("2.5", "Real") == [2.5]
    assert parse_values("3:3:1", "Real") == [3.0]
    assert parse_values("1:5:5", "Integer") == [1, 2, 3, 4, 5]
    assert parse_values("1,4", "Integer") == [1, 4]
    assert parse_values("true,false,1,0", "Boolean") == [True, False, True, False]
    assert parse_values("verlet, exp-strang", "String") == ["verlet", "exp-strang"]
    assert parse_values("a:b:c", "String") == ["a:b:c"]  # no ranges of strings
    for spec, typ in (("1:2:3", "Integer"), ("0:1:0", "Real"), ("x", "Real"), ("1:2", "Real"),
                      ("maybe", "Boolean"), ("1.5", "Integer"), ("", "Real")):
        with pytest.raises(GeorotorError):
            parse_values(spec, typ)


def test_parse_params_checks_names_against_the_fmu(fmu: str, capsys) -> None:
    info = fmu_info(fmu)
    p = parse_params(["Omega=0.9:1.1:3", "method=verlet,heun", "drive=false"],
                         info.variables)
    assert p == {"Omega": [0.9, 1.0, 1.1], "method": ["verlet", "heun"], "drive": [False]}
    with pytest.raises(GeorotorError, match=r"no settable variable 'Omgea'.*Omega.*method"):
        parse_params(["Omgea=1"], info.variables)
    with pytest.raises(GeorotorError, match="given twice"):
        parse_params(["m=1", "m=2"], info.variables)
    with pytest.raises(GeorotorError, match="NAME=VALUES"):
        parse_params(["Omega"], info.variables)
    assert cli.main(["sweep", "--fmu", fmu, "--out", "unused", "--t-end", "1",
                     "--param", "energy=1"]) == 2
    err = capsys.readouterr().err
    assert "no settable variable 'energy'" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(SystemExit) as e:  # argparse's own usage error
        cli.main(["sweep", "--fmu", fmu, "--out", "unused", "--t-end", "1", "--param",
                  "Omega=1", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"])
    assert e.value.code == 2
    with pytest.raises(GeorotorError, match="no settable variable"):
        sweep(fmu, {"omega_h": [1.0]}, 1.0)


def test_rig_points_equal_direct_rig_runs(fmu: str) -> None:
    """--rig: each point is the drive-coupled rig (UnbalanceForcing -> rotor) run by
    georotor.host.cosim; the rows equal direct master runs, and a bad point is reported."""
    from georotor.host.cosim import System, simulate
    from georotor.host.rig import RIG_DRIVE

    table = sweep(fmu, {"Omega": [0.95, 1.05], "m": [1.0, -1.0]}, 20.0, step=0.1, rig=True,
                  workers=1, progress=False)
    assert len(table) == 4 and len(table.failed) == 2
    assert all("m: must be > 0" in r["error"] for r in table.rows if r["m"] < 0)
    forcing = str(Path(fmu).with_name("UnbalanceForcing.fmu"))
    for row in (r for r in table.rows if not r["error"]):
        s = (System().add("forcing", forcing, {"Omega": row["Omega"]})
             .add("rotor", fmu, {"drive": True, "m": row["m"], "Omega": row["Omega"]}))
        res = simulate(s.connect_all(RIG_DRIVE), 20.0, 0.1, outputs=["rotor.q1"])
        assert row["max_abs_q1"] == float(np.abs(res["rotor.q1"]).max())


def test_importing_georotor_loads_no_host_tool() -> None:
    """Importing georotor (as every FMU imports its copy) loads no dask, fmpy or matplotlib;
    georotor.sweeps does, on demand."""
    code = ("import sys, georotor; assert not {'dask', 'fmpy', 'matplotlib'} & set(sys.modules);"
            " from georotor.sweeps import sweep; assert 'dask' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_ctrl_c_stops_cleanly_and_keeps_what_finished(fmu: str, tmp_path: Path) -> None:
    """SIGINT to the whole process group, as a terminal's Ctrl-C does."""
    cmd = [sys.executable, "-m", "georotor.cli", "sweep", "--fmu", fmu,
           "--param", "Omega=0.9:1.1:40", "--param", "method=verlet", "--t-end", "300",
           "--step", "0.1", "--workers", "2", "--no-refine", "--out", str(tmp_path)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True,  # its own group, to signal like a terminal
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        wait_for_rows(tmp_path / "sweep.csv", 4, p)
        os.killpg(p.pid, signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert "Traceback" not in err and "interrupted: " in err
    rows = _read_csv(tmp_path / "sweep.csv")
    assert 4 <= len(rows) < 40
    omegas = [float(r["Omega"]) for r in rows]
    assert omegas == sorted(omegas) and all(r["error"] == "" for r in rows)
    assert (tmp_path / "sweep.png").exists()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:  # no process of the sweep's group outlives it
        try:
            os.killpg(p.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail("processes of the interrupted sweep are still alive")


def test_peak_law_limits() -> None:
    eps, m, T = 0.1, 1.0, 1500.0
    assert peak_law(1.0, 1.0, eps, m, T) == pytest.approx(eps * T / 2)  # linear growth
    assert peak_law(1.0 + 1e-9, 1.0, eps, m, T) == pytest.approx(eps * T / 2, rel=1e-6)
    # past the first envelope crest the finite-T law is the infinite-T one
    assert peak_law(1.1, 1.0, eps, m, T) == pytest.approx(2 * eps * 1.21 / 0.21)
    assert peak_law(1.1, 1.0, eps, m, math.inf) == pytest.approx(2 * eps * 1.21 / 0.21)


def test_resonance_prediction_matches_measured_away_from_resonance() -> None:
    h, T = 0.3, 600.0
    Om = [0.9, 0.95, 1.05, 1.1]
    cur = resonance_curves(h, Om, T, methods=("verlet", "midpoint"))
    r = jeffcott(1.0, 1.0, 0.0)
    for name in ("verlet", "midpoint"):
        assert cur.omega_h[name] == bea.omega_h(r, name, h)
        discrete = np.array([bea.predicted_peak(r, name, h, unbalance(4, (2, 3), 0.1, O),
                                                np.zeros(4))[1] for O in Om])
        law = cur.predicted(name)
        np.testing.assert_allclose(cur.peaks[name], discrete, rtol=0.01)
        np.testing.assert_allclose(law, discrete, rtol=0.03)  # O(h^2) forcing amplitude
        np.testing.assert_allclose(law, cur.peaks[name], rtol=0.03)
    # the geometric resonances are shifted to omega_h: verlet up, midpoint down
    assert cur.omega_h["verlet"] > 1.0 > cur.omega_h["midpoint"]


def test_resonance_figure_is_written(tmp_path: Path) -> None:
    png = tmp_path / "resonance.png"
    cur = resonance_figure(str(png), h=0.3, Omegas=np.linspace(0.95, 1.05, 11), T=300.0)
    assert png.stat().st_size > 20_000
    assert set(cur.peaks) == {"exact", "midpoint", "verlet", "exp-strang", "heun",
                              "extrapolation"}
    assert cur.peaks["heun"].min() > cur.peaks["exact"].min()  # Heun's growth lifts it all
