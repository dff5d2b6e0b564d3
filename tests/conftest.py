"""Shared fixtures: the FMUs are built once per test session, fresh, into a temporary folder."""

from __future__ import annotations

import os
import sys
from pathlib import Path

# Small matrices (4x4 to 20x20) are slower, not faster, with threaded BLAS on a shared 2-core
# machine (measured: 400 expm calls 2.35 s threaded against 0.02 s single-threaded).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Every FMU of the project, built by build_fmu.py exactly as a user builds them."""
    import build_fmu

    out = tmp_path_factory.mktemp("fmus")
    build_fmu.build_all(out)
    return out


@pytest.fixture(scope="session")
def fmu3_dir(tmp_path_factory) -> Path:
    """The same FMUs as FMI 3.0 (``build_fmu.py --fmi-version 3``: into <out>/fmi3/)."""
    import build_fmu

    out = tmp_path_factory.mktemp("fmus3")
    build_fmu.build_all(out, fmi_version=3)
    return out / "fmi3"


# Hypothesis: the same examples on every run (CI included), derived from each test's name;
# GEOROTOR_HYPOTHESIS=random draws new ones (and prints the seed to reproduce a failure).
from hypothesis import settings  # noqa: E402

settings.register_profile("fixed", derandomize=True, database=None, print_blob=True)
settings.register_profile("random", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("GEOROTOR_HYPOTHESIS", "fixed"))
