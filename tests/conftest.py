"""Shared fixtures: the FMUs are built once per test session, fresh, into a temporary folder."""

from __future__ import annotations

import sys
from pathlib import Path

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
