"""The result of a sweep: one row per point, in input order, and its CSV.

For each recorded output NAME a row has ``max_abs_NAME`` (the largest |value| over every
communication point, the start included) and per chosen statistic ``rms_NAME`` (root mean
square over the same points) or ``amp_NAME`` (the amplitude of the harmonic at the forcing
frequency Omega fitted over the steady window, :func:`georotor.sweeps.worker.summarize`),
then ``wall_s`` (the point's run) and ``error`` (empty, or why the point failed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import GeorotorError
from ..host.table import Table
from .spec import DEFAULT_OUTPUTS

# --stat NAME -> column prefix
STATS = {"rms": "rms", "amplitude": "amp"}


def result_columns(outputs: Sequence[str] = DEFAULT_OUTPUTS,
                   stats: Sequence[str] = ()) -> tuple[str, ...]:
    """The result columns of a sweep recording ``outputs`` with ``stats``."""
    cols = [f"max_abs_{n}" for n in outputs]
    cols += [f"{STATS[s]}_{n}" for s in stats for n in outputs]
    return (*cols, "wall_s", "error")


# the columns of a sweep with the default outputs and no statistic (JeffcottRotor)
RESULT_COLUMNS = result_columns()


def error_row(message: str, wall: float = math.nan,
              columns: Sequence[str] = RESULT_COLUMNS) -> dict[str, Any]:
    """The row of a point that failed: no results, the reason."""
    row: dict[str, Any] = {col: math.nan for col in columns[:-2]}
    row.update(wall_s=wall, error=message)
    return row


@dataclass
class SweepTable(Table):
    """Rows of a sweep (dicts, in input order) with numpy columns: ``table["max_abs_q1"]``."""

    params: tuple[str, ...] = ()
    total: int = 0  # points planned (len(rows) < total after an interrupt)
    interrupted: bool = False
    results: tuple[str, ...] = RESULT_COLUMNS  # meta: fmu, model, t0, t_end, step, ...

    @classmethod
    def of(cls, params: Sequence[str], rows: list[dict[str, Any]], total: int = 0,
           interrupted: bool = False, meta: dict[str, Any] | None = None,
           results: Sequence[str] = RESULT_COLUMNS) -> SweepTable:
        return cls(tuple(params) + tuple(results), rows, meta or {}, tuple(params), total,
                   interrupted, tuple(results))

    def __getitem__(self, column: str) -> np.ndarray:
        if column not in self.columns:
            raise KeyError(f"no column {column!r}; columns: {', '.join(self.columns)}")
        values = [r[column] for r in self.rows]
        if column in self.results[:-1]:
            return np.array(values, dtype=float)
        return np.array(values, dtype=object if column == "error" else None)

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["error"]]

    def empty_columns(self) -> list[str]:
        """Result columns without a single value (NaN on every row that did not fail)."""
        ok = [r for r in self.rows if not r["error"]]
        if not ok:
            return []
        return [c for c in self.results[:-2]
                if all(not math.isfinite(r[c]) for r in ok)]

    def check(self) -> None:
        """GeorotorError when every point failed (with the first reason) or when a result
        column is empty on every row (an output that never had a finite value)."""
        if self.rows and len(self.failed) == len(self.rows):
            raise GeorotorError("sweep", f"every point failed ({len(self.rows)} of "
                                f"{len(self.rows)}); the first: {self.rows[0]['error']}")
        empty = self.empty_columns()
        if empty:
            raise GeorotorError("sweep", f"no finite value on any row in {', '.join(empty)}")


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; ``table`` has the points that finished."""

    def __init__(self, table: SweepTable) -> None:
        super().__init__(f"sweep interrupted: {len(table)} of {table.total} points finished")
        self.table = table
