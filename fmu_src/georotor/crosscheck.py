"""Reference results in the FMI cross-check layout: the part that models/*/make_ref.py share.

Each script computes its own reference (closed form or exact solution) and hands the file texts
to :func:`main`, which writes them next to the script or, with ``--check``, compares them with
the stored ones (:func:`same`). Files: ``<Model>_ref.csv`` (and ``<Model>_in.csv``), quoted
header names, comma separated, values as ``repr`` of the float (17 significant digits, round
trip exact); ``<Model>_ref.opt``: StartTime, StopTime, StepSize, RelTol.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np


def csv_text(columns: Sequence[str], data: np.ndarray) -> str:
    """The csv file of data (rows) under the header columns."""
    lines = [",".join(f'"{c}"' for c in columns)]
    lines += [",".join(repr(float(v)) for v in row) for row in data]
    return "\n".join(lines) + "\n"


def opt_text(start: float, stop: float, step: float, rel_tol: float) -> str:
    """The .opt file: the experiment to run the cross-check with."""
    return (f"StartTime,{start!r}\nStopTime,{stop!r}\nStepSize,{step!r}\n"
            f"RelTol,{rel_tol!r}\n")


def _values(lines: list[str]) -> np.ndarray:
    return np.array([[float(v) for v in line.split(",")] for line in lines])


def same(name: str, stored: str, fresh: str, tol: float, *, relative: bool = False,
         exact_time: bool = False) -> bool:
    """Whether a stored file matches a fresh one. Other than csv: the same text. csv: the same
    header and number of rows, and max |stored - fresh| <= tol (relative: tol * max(1, max
    |fresh|)); exact_time: the time column (the first) also equal to the letter."""
    if not name.endswith(".csv"):
        return stored == fresh
    a, b = stored.splitlines(), fresh.splitlines()
    if a[0] != b[0] or len(a) != len(b):
        return False
    da, db = _values(a[1:]), _values(b[1:])
    if exact_time and not np.array_equal(da[:, 0], db[:, 0]):
        return False
    bound = tol * max(1.0, np.abs(db).max()) if relative else tol
    return bool(np.abs(da - db).max() <= bound)


def main(files: Callable[[], dict[str, str]], same: Callable[[str, str, str], bool],
         here: Path, description: str, argv: list[str] | None = None) -> None:
    """The command line of a make_ref.py: write files() into here, or with --check compare
    them with the stored ones (print each, exit 1 at the first that differs)."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--check", action="store_true", help="compare with the stored files")
    args = ap.parse_args(argv)
    for name, text in files().items():
        path = here / name
        if args.check:
            ok = path.is_file() and same(name, path.read_text(encoding="utf-8"), text)
            print(f"{name}: {'up to date' if ok else 'DIFFERS'}")
            if not ok:
                sys.exit(1)
        else:
            path.write_text(text, encoding="utf-8")
            print(f"wrote {path} ({len(text.encode()) // 1024} KiB)")
