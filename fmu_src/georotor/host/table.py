"""Result tables of the host tools (sweeps, Campbell diagrams, unbalance responses): rows of
named values with numpy columns, written as CSV so that nothing finished is lost.

:class:`Table` holds the rows; :meth:`Table.to_csv` replaces the file atomically (a temporary
file in the same folder, then ``os.replace``: a reader or a crash never sees half a file);
:class:`RowJournal` appends each row to the CSV as soon as it exists (flushed), so a crash or a
kill keeps every finished row; the final ``to_csv`` then rewrites the file in input order.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
import tempfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ..errors import GeorotorError, shown


def cell(v: Any) -> str:
    """A value as CSV text: NaN and None empty, floats round-trip exactly (repr)."""
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return "" if math.isnan(v) else repr(float(v))
    if isinstance(v, np.integer):
        return str(int(v))
    return str(v)


@dataclass
class Table:
    """Rows (dicts) with fixed columns; ``table["name"]`` is a numpy column (float for
    numbers, NaN for empty cells)."""

    columns: tuple[str, ...]
    rows: list[dict[str, Any]]
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.rows)

    def __getitem__(self, column: str) -> np.ndarray:
        if column not in self.columns:
            raise KeyError(f"no column {column!r}; columns: {', '.join(self.columns)}")
        values = [r[column] for r in self.rows]
        if values and all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
                          for v in values):
            return np.array(values, dtype=float)
        return np.array(values, dtype=object)

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write (or atomically replace) ``path``: a header, then one line per row."""
        write_csv(path, self.columns, self.rows)


def write_csv(path: str | os.PathLike, columns: Iterable[str],
              rows: Iterable[dict[str, Any]]) -> None:
    """The rows as CSV at ``path``, replaced atomically (temporary file, then os.replace)."""
    path = Path(path)
    columns = tuple(columns)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(columns)
            for r in rows:
                w.writerow([cell(r.get(c)) for c in columns])
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's file is 0600; a CSV is for everyone
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class RowJournal:
    """Appends rows to a CSV as they finish (a header first; each row flushed to the OS), so a
    crash or a kill of the process keeps every finished row. ``close()`` closes the file; the
    owner then normally replaces it by the complete table in input order (``Table.to_csv``)."""

    def __init__(self, path: str | os.PathLike, columns: Iterable[str]) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        self.count = 0  # rows written
        self._fh: TextIO | None = open(self.path, "w", newline="")
        self._w = csv.writer(self._fh)
        self._w.writerow(self.columns)
        self._fh.flush()

    def append(self, row: dict[str, Any]) -> None:
        if self._fh is None:
            return
        self._w.writerow([cell(row.get(c)) for c in self.columns])
        self._fh.flush()
        self.count += 1

    def extend(self, rows: Iterable[dict[str, Any]]) -> None:
        for row in rows:
            self.append(row)

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def writable_dir(path: str | os.PathLike | None, option: str = "--out") -> Path:
    """``path`` as an existing, writable directory (created if missing), checked by writing a
    file there; else GeorotorError naming ``option``. Called before any work starts, so that
    no result is computed that cannot be kept."""
    text = "" if path is None else os.fspath(path)
    if not text.strip():
        raise GeorotorError(option, "must name an output directory, got an empty path")
    p = Path(text).expanduser()
    try:  # every look at the path may fail: a name too long, a component that is a file, ...
        if p.exists() and not p.is_dir():
            raise GeorotorError(option, f"{shown(text)} is a file, not a directory")
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".georotor-write-check.", dir=p)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise GeorotorError(option, f"cannot write into {shown(text)}: "
                            f"{e.strerror or e}") from None
    return p
