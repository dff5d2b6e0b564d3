"""Reference results in the FMI cross-check layout: the part that models/*/make_ref.py share.

Each script computes its own reference (closed form or exact solution, never an FMU) and
hands the files to :func:`main`, which writes them next to the script or, with ``--check``,
compares them with the stored ones. Files: ``<Model>_ref.csv`` (and ``<Model>_in.csv``), written
and read by fmpy.util's write_csv/read_csv (quoted header names, comma separated, shortest
round-trip values); ``<Model>_ref.opt``: StartTime, StopTime, StepSize, RelTol.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

Files = dict[str, "np.ndarray | str"]  # file name -> table (a .csv) or text (a .opt)


def table(columns: Sequence[str], data: np.ndarray) -> np.ndarray:
    """Rows of ``data`` as a structured array with the given column names (time first)."""
    data = np.asarray(data, dtype=float)
    out = np.empty(len(data), dtype=[(c, np.float64) for c in columns])
    for j, c in enumerate(columns):
        out[c] = data[:, j]
    return out


def constant_inputs(names: Sequence[str], start: float, stop: float,
                    values: Sequence[float] | None = None) -> np.ndarray:
    """An ``_in.csv`` table: inputs held at ``values`` (default 0) from start to stop (the
    cross-check runner needs a value for every input of the FMU)."""
    row = [0.0] * len(names) if values is None else [float(v) for v in values]
    return table(("time", *names), np.array([[start, *row], [stop, *row]]))


def grid(start: float, stop: float, step: float) -> np.ndarray:
    """The experiment's communication points start, start + step, ..., stop."""
    return start + step * np.arange(int(round((stop - start) / step)) + 1)


def component_files(model: str, inputs: Sequence[str], input_rows: Sequence[Sequence[float]],
                    outputs: Sequence[str], rows: np.ndarray, start: float, stop: float,
                    step: float, rel_tol: float) -> Files:
    """A component's reference files: ``<model>_in.csv`` (the input table), ``_ref.csv``
    (``rows``: time and the outputs at the grid) and ``_ref.opt``."""
    return {
        f"{model}_in.csv": table(("time", *inputs), np.array(input_rows)),
        f"{model}_ref.csv": table(("time", *outputs), np.asarray(rows)),
        f"{model}_ref.opt": opt_text(start, stop, step, rel_tol),
    }


def opt_text(start: float, stop: float, step: float, rel_tol: float) -> str:
    """The .opt file: the experiment to run the cross-check with."""
    return (f"StartTime,{start!r}\nStopTime,{stop!r}\nStepSize,{step!r}\n"
            f"RelTol,{rel_tol!r}\n")


def same_table(stored: np.ndarray, fresh: np.ndarray, tol: float, *, relative: bool = False,
               exact_time: bool = False) -> bool:
    """The same columns and rows, and max |stored - fresh| <= tol (relative: tol * max(1,
    max |fresh|)); exact_time: the time column also equal to the letter."""
    if stored.dtype.names != fresh.dtype.names or len(stored) != len(fresh):
        return False
    if exact_time and not np.array_equal(stored["time"], fresh["time"]):
        return False
    a = np.column_stack([stored[n] for n in stored.dtype.names])
    b = np.column_stack([fresh[n] for n in fresh.dtype.names])
    bound = tol * max(1.0, float(np.abs(b).max())) if relative else tol
    return bool(np.abs(a - b).max() <= bound)


def differing(files: Files, here: Path, tol: float, *, relative: bool = False,
              exact_time: bool = False) -> list[str]:
    """The names of the files that are missing in ``here`` or differ from the stored ones
    (.opt files as text, tables by :func:`same_table`)."""
    from fmpy.util import read_csv

    out = []
    for name, content in files.items():
        path = here / name
        if not path.is_file():
            ok = False
        elif isinstance(content, str):
            ok = path.read_text(encoding="utf-8") == content
        else:
            ok = same_table(read_csv(str(path)), content, tol, relative=relative,
                            exact_time=exact_time)
        if not ok:
            out.append(name)
    return out


def main(files: Callable[[], Files], here: Path, description: str,
         argv: list[str] | None = None, **options: Any) -> None:
    """The command line of a make_ref.py: write files() into here, or with --check compare
    them with the stored ones (``options``: those of :func:`differing`) and exit 1 if any
    differs."""
    from fmpy.util import write_csv

    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--check", action="store_true", help="compare with the stored files")
    args = ap.parse_args(argv)
    fresh = files()
    if args.check:
        bad = differing(fresh, here, **options)
        for name in fresh:
            print(f"{name}: {'DIFFERS' if name in bad else 'up to date'}")
        if bad:
            sys.exit(1)
        return
    for name, content in fresh.items():
        path = here / name
        if isinstance(content, str):
            path.write_text(content, encoding="utf-8")
        else:
            write_csv(str(path), content)
        print(f"wrote {path} ({path.stat().st_size // 1024} KiB)")
