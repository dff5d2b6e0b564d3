"""ecos (the C++ co-simulation master of the ``ecospy`` package: its binary ecospy/binaries/ecos)
runs the rig's SSP and a single FMU under ``env -i``, as a user runs it from a shell with
nothing set up: ``ecos simulate --path models/RotorRig.ssp --stopTime T --stepSize H
--parameterSet RotorRig``. Its CSV (6 decimals) is compared with the cross-check references
(exact solutions, models/*/make_ref.py), and the parameter columns it records show that every
binding of the SSD's one parameter set was applied.

Skipped, with the reason, only where ecos cannot run: ecospy not installed, or its binary
missing a shared library (Debian's libtbb12; .ci/run installs it)."""

from __future__ import annotations

import csv
import importlib.util
import os
import re
import stat
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

ROOT = Path(__file__).resolve().parent.parent
TIMEOUT = 600  # a shared 2-core machine; each run takes about a second
# ecos writes 6 decimals: half a unit of the last place, plus the integrator's own error
# (exp-strang at h = 1e-3 in the rig: below 1e-8 over 100 s; at h = 0.01 alone: below 1e-7)
CSV_ROUNDING = 0.5e-6


@pytest.fixture(scope="module")
def ecos() -> Path:
    return ecos_binary()


def ecos_binary() -> Path:
    """ecospy's ecos binary, executable, with its libraries; else pytest.skip saying why."""
    spec = importlib.util.find_spec("ecospy")
    if spec is None or spec.origin is None:
        pytest.skip("ecospy is not installed (pip install ecospy)")
    binaries = Path(spec.origin).parent / "binaries"
    exe = binaries / "ecos"
    if not exe.is_file():
        pytest.skip(f"ecospy has no Linux binary {exe}")
    for name in ("ecos", "proxyfmu"):  # the wheel ships them without the execute bit
        f = binaries / name
        if f.is_file() and not os.access(f, os.X_OK):
            try:
                f.chmod(f.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
            except OSError as e:
                pytest.skip(f"cannot make {f} executable: {e}")
    missing = [line.split()[0] for line in subprocess.run(
        ["ldd", str(exe)], capture_output=True, text=True).stdout.splitlines()
        if "not found" in line]
    if missing:
        pytest.skip(f"ecos needs {', '.join(missing)} (Debian: apt-get install libtbb12)")
    return exe


def simulate(ecos: Path, model: Path, where: Path, T: float, H: float, *options: str
             ) -> dict[str, np.ndarray]:
    """``env -i ecos simulate`` in a folder of its own; the CSV's columns by name (``rotor.q1``;
    a single FMU's ``q1``), as floats where they are numbers."""
    where.mkdir()
    local = where / model.name
    local.write_bytes(model.read_bytes())
    # TMPDIR: ecos unpacks an SSP into the temporary folder under a name of its own, so two
    # ecos runs at once (suites in parallel) could share it; each run gets its own folder
    tmp = where / "tmp"
    tmp.mkdir()
    r = subprocess.run(["env", "-i", f"TMPDIR={tmp}", str(ecos), "simulate", "--path",
                        local.name, "--stopTime",
                        repr(T), "--stepSize", repr(H), "-l", "warn", *options],
                       cwd=where, capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, r.stdout + r.stderr
    (result,) = where.glob("*.csv")
    with open(result, newline="") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    head = [re.sub(r"\[.*\]$", "", h.strip()).replace("::", ".") for h in rows[0]]
    cols = {}
    for j, name in enumerate(head):
        values = [r[j] for r in rows[1:] if r]
        try:
            cols[name] = np.array([float(v) for v in values])
        except ValueError:
            cols[name] = np.array(values)
    return cols


def deviation(cols: dict[str, np.ndarray], ref: np.ndarray, names: dict[str, str]
              ) -> tuple[int, float]:
    """(common time points, max |ecos - reference| over the named columns)."""
    ref_at = {round(float(t), 9): i for i, t in enumerate(ref["time"])}
    rows = [(i, ref_at[round(float(t), 9)]) for i, t in enumerate(cols["time"])
            if round(float(t), 9) in ref_at]
    worst = max(abs(cols[mine][i] - ref[theirs][k]) for mine, theirs in names.items()
                for i, k in rows)
    return len(rows), float(worst)


def test_ecos_runs_the_rig_ssp_with_every_parameter(ecos: Path, fmu_dir: Path,
                                                    tmp_path: Path) -> None:
    T, H = 100.0, 0.2
    cols = simulate(ecos, fmu_dir / "RotorRig.ssp", tmp_path / "rig", T, H,
                    "--parameterSet", "RotorRig")
    from georotor.build.systems import ROTOR_RIG as rig
    for comp, (_, params) in rig["components"].items():
        for name, value in params.items():
            got = cols[f"{comp}.{name}"]
            want = {"true": 1.0, "false": 0.0}.get(str(value).lower(), value)
            if isinstance(want, str):
                assert set(got) == {want}, (comp, name)
            else:
                assert np.all(got == float(want)), (comp, name, got[:3])
    ref = read_csv(str(ROOT / "models" / "RotorRig" / "RotorRig_ref.csv"))
    n, worst = deviation(cols, ref, {f"rotor.{v}": f"rotor.{v}" for v in ("q1", "q2", "p1",
                                                                          "p2")})
    assert n >= 99  # every second of 0..100 s (ecos leaves out the last point)
    assert worst <= CSV_ROUNDING + 1e-8, worst


def test_ecos_runs_a_single_fmu(ecos: Path, fmu_dir: Path, tmp_path: Path) -> None:
    """JeffcottRotor.fmu at its defaults (exp-strang, h = 0.01): what fmpy gets from the same
    FMU up to the CSV's rounding, and the exact solution up to that and the method's error
    (8.7e-7 m at h = 0.01, docs/fmus/jeffcott.md)."""
    from fmpy import simulate_fmu

    T, H = 100.0, 0.1
    fmu = fmu_dir / "JeffcottRotor.fmu"
    cols = simulate(ecos, fmu, tmp_path / "one", T, H)
    states = ("q1", "q2", "p1", "p2")
    prefix = next(k.split(".")[0] for k in cols if k.endswith(".q1"))
    mine = simulate_fmu(str(fmu), stop_time=T, output_interval=H, output=list(states))
    n, worst = deviation(cols, mine, {f"{prefix}.{v}": v for v in states})
    assert n >= 999 and worst <= CSV_ROUNDING * (1 + 1e-9), worst
    ref = read_csv(str(ROOT / "models" / "JeffcottRotor" / "JeffcottRotor_ref.csv"))
    n, worst = deviation(cols, ref, {f"{prefix}.{v}": v for v in states})
    assert n >= 199 and worst <= CSV_ROUNDING + 8.8e-7, worst
