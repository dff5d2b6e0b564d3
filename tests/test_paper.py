"""The paper's figure and table: the beat-period measurement, the geometric methods' beats
against backward error analysis, the table's contents and the command line."""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import numpy as np
import pytest

from georotor import GEOMETRIC, PAPER, simulate
from georotor.core import bea
from georotor.paper import (
    COLUMNS,
    measure_beat_period,
    paper_problem,
    paper_table,
    run_method,
)

OM = PAPER["Omega"]
PEAK = 2 * PAPER["epsilon"] * OM**2 / (OM**2 - 1.0)  # 5.1505 m (closed form, test_exact.py)
BEAT = 2 * math.pi / (OM - 1.0)  # 314.16 s


# --- the measurement on signals with a known answer -----------------------------------
@pytest.mark.parametrize("w,B", [(1.0, 1.0), (1.003788, 1.2), (0.9926, 0.7)])
def test_measure_beat_period_of_two_cosines(w: float, B: float) -> None:
    t = np.arange(0.0, 2500.0, 0.25)
    q = np.cos(OM * t) - B * np.cos(w * t + 0.3)
    period = 2 * math.pi / abs(OM - w)
    # the squared envelope is a pure sinusoid, its mid-level crossings are located to far
    # better than the 0.1 % asked here
    assert measure_beat_period(t, q) == pytest.approx(period, rel=1e-3)


def test_measure_beat_period_rejects_growth_decay_and_pure_tones() -> None:
    t = np.arange(0.0, 2000.0, 0.25)
    grow = np.cos(OM * t) - np.exp(t / 300.0) * np.cos(1.01 * t)  # Heun-like anti-damping
    decay = np.cos(OM * t) - np.exp(-t / 300.0) * np.cos(1.01 * t)  # extrapolation-like
    assert measure_beat_period(t, grow) is None
    assert measure_beat_period(t, decay) is None
    assert measure_beat_period(t, np.cos(OM * t)) is None
    assert measure_beat_period(t[:200], np.cos(OM * t[:200]) - np.cos(t[:200])) is None


# --- geometric methods beat with the period BEA predicts --------------------------------
@pytest.mark.parametrize("method", GEOMETRIC)
def test_geometric_beat_period_matches_omega_h(method: str) -> None:
    h, T = 0.25, 2500.0  # >= 5 beats of <= 400 s for every geometric method at theta = 0.25
    r, f, x0 = paper_problem()
    run = simulate(r, method, h, x0, f, T, h)
    predicted = bea.beat_period(OM, bea.omega_h(r, method, h))
    measured = measure_beat_period(run.t, run.x[:, 0])
    assert measured is not None
    assert measured == pytest.approx(predicted, rel=0.01)  # the 1 %


# --- the table ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def table() -> dict[str, dict]:
    return {row["method"]: row for row in paper_table(0.25, 2000.0)}


def test_table_has_the_papers_methods(table: dict) -> None:
    assert {"exact", "midpoint", "verlet", "heun", "extrapolation"} <= set(table)
    assert all(set(row) == set(COLUMNS) for row in table.values())


def test_table_exact_row(table: dict) -> None:
    ex = table["exact"]
    assert ex["max_abs_q1"] == pytest.approx(PEAK, rel=1e-4)
    assert ex["beat_period"] == pytest.approx(BEAT, rel=1e-3)
    assert ex["predicted_beat_period"] == pytest.approx(BEAT, rel=1e-12)
    assert abs(ex["relative_energy_drift"]) <= 1e-12


def test_table_geometric_rows(table: dict) -> None:
    for name in ("midpoint", "verlet"):
        row = table[name]
        assert row["geometric"]
        assert row["beat_period"] == pytest.approx(row["predicted_beat_period"], rel=0.01)
        # mean energies over 200 s windows (>= 60 periods pi s of the energy oscillation of
        # relative size <= theta^2/4 = 0.016) differ by <= 0.016 * pi / 200 = 2.5e-4
        assert abs(row["relative_energy_drift"]) <= 1e-3
    # closed forms: midpoint's omega_h < omega shortens the beat, verlet's > omega lengthens it
    h = 0.25
    assert table["midpoint"]["predicted_beat_period"] == pytest.approx(
        2 * math.pi / (OM - 2 / h * math.atan(h / 2)), rel=1e-9)
    assert table["verlet"]["predicted_beat_period"] == pytest.approx(
        2 * math.pi / abs(OM - 2 / h * math.asin(h / 2)), rel=1e-9)


def _energy_drift_closed_form(rho2: float, T: float = 2000.0, h: float = 0.25) -> float:
    """E_n = E_0 rho2^n (m = k = 1, see test_methods.py): mean of the last tenth over the
    mean of the first tenth of the N + 1 samples is rho2^(N + 1 - w), w = (N + 1) // 10."""
    N = int(round(T / h))
    w = (N + 1) // 10
    return rho2 ** (N + 1 - w) - 1.0


def test_table_non_geometric_rows(table: dict) -> None:
    th = 0.25
    heun_rho2 = 1 + th**4 / 4  # |1 + z + z^2/2|^2 at z = i theta
    z = 1j * th
    extra_rho2 = abs(2 / (1 - z / 2) ** 2 - 1 / (1 - z)) ** 2
    assert table["heun"]["beat_period"] is None  # grows: no beating
    assert table["extrapolation"]["beat_period"] is None  # free oscillation decays
    assert table["heun"]["relative_energy_drift"] == pytest.approx(
        _energy_drift_closed_form(heun_rho2), rel=1e-8)
    assert table["extrapolation"]["relative_energy_drift"] == pytest.approx(
        _energy_drift_closed_form(extra_rho2), rel=1e-8)
    assert table["heun"]["max_abs_q1"] > 10 * PEAK
    assert not table["heun"]["geometric"] and not table["extrapolation"]["geometric"]
    for name in ("sdirk2", "rk4"):
        assert table[name]["relative_energy_drift"] < 0


def test_run_method_exact_is_the_closed_form() -> None:
    run = run_method("exact", 0.25, 50.0)
    C = PAPER["epsilon"] * OM**2 / (OM**2 - 1.0)
    assert np.abs(run.q1 - C * (np.cos(OM * run.t) - np.cos(run.t))).max() <= 1e-12


# --- the command line -------------------------------------------------------------------------
def test_command_line_writes_figure_and_table(tmp_path) -> None:
    out = tmp_path / "paper"
    res = subprocess.run([sys.executable, "-m", "georotor.paper", "--out", str(out),
                          "--T", "1000", "--sweep"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    for name in ("paper_figure.png", "resonance.png"):
        png = (out / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000, name
    with open(out / "paper_table.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == COLUMNS
    by = {r["method"]: r for r in rows}
    assert {"exact", "midpoint", "verlet", "heun", "extrapolation"} <= set(by)
    assert float(by["exact"]["max_abs_q1"]) == pytest.approx(PEAK, abs=1e-4)
    assert by["heun"]["beat_period"] == ""
    assert float(by["exact"]["beat_period"]) == pytest.approx(BEAT, rel=1e-3)  # 3 beats in 1000 s
    assert by["exact"]["h"] == "" and float(by["verlet"]["h"]) == 0.25
