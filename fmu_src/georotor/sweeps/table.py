"""The result of a sweep: one row per point, in input order, and its CSV."""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

RESULT_COLUMNS = ("max_abs_q1", "max_abs_q2", "max_energy", "wall_s", "error")
# (column, FMU variable, take |.|): the outputs recorded at every communication point
RECORDED = (("max_abs_q1", "q1", True), ("max_abs_q2", "q2", True),
            ("max_energy", "energy", False))


def error_row(message: str, wall: float = math.nan) -> dict[str, Any]:
    """The row of a point that failed: no results, the reason."""
    row: dict[str, Any] = {col: math.nan for col, _, _ in RECORDED}
    row.update(wall_s=wall, error=message)
    return row


@dataclass
class SweepTable:
    """Rows of a sweep (dicts, in input order) with numpy columns: ``table["max_abs_q1"]``."""

    params: tuple[str, ...]
    rows: list[dict[str, Any]]
    total: int = 0  # points planned (len(rows) < total after an interrupt)
    interrupted: bool = False
    meta: dict[str, Any] = field(default_factory=dict)  # fmu, model, t0, t_end, step, starts

    @property
    def columns(self) -> tuple[str, ...]:
        return self.params + RESULT_COLUMNS

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.rows)

    def __getitem__(self, column: str) -> np.ndarray:
        if column not in self.columns:
            raise KeyError(f"no column {column!r}; columns: {', '.join(self.columns)}")
        values = [r[column] for r in self.rows]
        if column in RESULT_COLUMNS[:-1]:
            return np.array(values, dtype=float)
        return np.array(values, dtype=object if column == "error" else None)

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["error"]]

    def to_csv(self, path: str | os.PathLike) -> None:
        """One row per point: the parameters, the results; failed results are empty cells."""
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns)
            for r in self.rows:
                w.writerow([_cell(r[c]) for c in self.columns])


def _cell(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return "" if math.isnan(v) else repr(float(v))  # repr round-trips exactly
    return str(v)


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; ``table`` has the points that finished."""

    def __init__(self, table: SweepTable) -> None:
        super().__init__(f"sweep interrupted: {len(table)} of {table.total} points finished")
        self.table = table
