"""What the command lines and the scripts beside the package share: progress on a terminal,
the BLAS threads they compute with, a missing optional extra as bad input, and a --help
description that is a whole sentence.

Host side only (tqdm and threadpoolctl are georotor's dependencies, not an FMU's): an FMU
runs in its host's process and leaves that host's BLAS threads as it finds them.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TextIO

from ..errors import GeorotorError

# The BLAS threads of the commands and scripts, unless --blas-threads says otherwise. Their
# matrices are small: 4x4 to 8x8 for the Jeffcott rotor and the rig, and 2 ndof = 448 rows for
# the largest bundled FE model (the 224-DOF compressor), factored or decomposed once per speed
# or step. OpenBLAS splits a call over its threads at every size; for these sizes the threads'
# hand-over costs more than the work they share, and an idle OpenBLAS thread spins on a core
# that other processes (dask workers, other users) need. One thread per process is the
# setting dask gives its own workers (distributed's nanny pre-spawn environment sets
# OPENBLAS_NUM_THREADS=1). benchmarks/blas_threads.py prints the ratio of the two settings on
# these workloads.
BLAS_THREADS = 1

# The extras of pyproject.toml a command may need: extra -> (module imported, what it is).
EXTRAS = {
    "sweep": ("distributed", "dask.distributed"),
    "ross": ("ross", "ROSS, ross-rotordynamics 2.3.0"),
    "cosim": ("libcosimpy", "libcosim's Python binding"),
}


class MissingExtra(GeorotorError):
    """An optional extra of georotor that is not installed: bad input (exit status 2) naming
    the extra and the pip command that installs it."""

    def __init__(self, extra: str, purpose: str, reason: str = "") -> None:
        what = EXTRAS[extra][1]
        why = f" ({reason})" if reason else ""
        super().__init__(f"extra '{extra}'", f"{purpose} needs {what}, which is not "
                         f"importable here{why}; install the extra: pip install "
                         f"'georotor[{extra}]'")
        self.extra = extra


def require_extra(extra: str, purpose: str) -> Any:
    """The extra's module, imported; :class:`MissingExtra` if it cannot be (not installed, or
    failing while it is imported)."""
    try:
        return importlib.import_module(EXTRAS[extra][0])
    except Exception as e:
        raise MissingExtra(extra, purpose, f"{type(e).__name__}: {e}") from None


def first_sentence(doc: str | None) -> str:
    """A docstring's first sentence, its lines joined: what ``--help`` describes a script with
    (its first line alone stopped mid-sentence where the sentence went on)."""
    text = " ".join((doc or "").strip().split("\n\n")[0].split())
    m = re.search(r"[.!?](?=\s+[A-Z]|$)", text)
    return text[: m.start() + 1] if m else text


def add_run_options(ap: argparse.ArgumentParser, progress: bool = True) -> None:
    """``--blas-threads N`` and, for a run long enough to show one, ``--no-progress``."""
    ap.add_argument("--blas-threads", type=_threads, default=BLAS_THREADS, metavar="N",
                    help=f"BLAS threads of this process (default {BLAS_THREADS}: the small "
                    "matrices here run faster on one; 0 keeps the BLAS library's own setting)")
    if progress:
        ap.add_argument("--no-progress", action="store_true",
                        help="no progress bar (there is none unless stderr is a terminal)")


def whole_number(least: int, note: str = "") -> Callable[[str], int]:
    """An argparse type: a whole number >= ``least`` (``note`` says what the least means)."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if n < least:
            raise argparse.ArgumentTypeError(f"must be >= {least}{note}, got {n}")
        return n

    return parse


_threads = whole_number(0, " (0: the library's own)")


@contextmanager
def blas_threads(n: int | None = BLAS_THREADS) -> Iterator[None]:
    """The BLAS libraries loaded in this process (numpy's, scipy's) limited to ``n`` threads
    inside the block, restored after it; ``n`` 0 or None leaves them as they are."""
    if not n:
        yield
        return
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=int(n), user_api="blas"):
        yield


def set_blas_threads(n: int | None) -> None:
    """As :func:`blas_threads`, for the rest of the process (a script's ``main``)."""
    if n:
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=int(n), user_api="blas")


def progress(total: float, desc: str = "", enabled: bool = True, unit: str = "it",
             stream: TextIO | None = None, **options: Any) -> Any:
    """A tqdm bar on ``stream`` (default stderr) that shows only when it is a terminal and
    ``enabled``: a pipe, a log file or ``--no-progress`` get nothing."""
    from tqdm import tqdm

    stream = sys.stderr if stream is None else stream
    on = enabled and _isatty(stream)
    options = {"dynamic_ncols": True, "leave": False, **options}  # gone once done
    return tqdm(total=total, desc=desc or None, unit=unit, file=stream, disable=not on,
                **options)


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a closed or a file-like stream
        return False
