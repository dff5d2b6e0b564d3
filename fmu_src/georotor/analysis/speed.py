"""What the frequency-domain tools share: the model (a bundled name, a path or an FEModel),
the speeds, and the model at a speed W with its bearings' K(W), C(W)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import GeorotorError
from ..rotor.fedata import FEModel, load


def fe_model(model: str | Path | FEModel) -> FEModel:
    """A bundled model name or an .npz path loaded (checked key by key), or the FEModel."""
    return model if isinstance(model, FEModel) else load(model)


def check_speeds(speeds: Sequence[float] | np.ndarray, name: str = "speeds") -> np.ndarray:
    """The speeds as a float array: at least one, all finite [rad/s]."""
    try:
        s = np.array(speeds, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise GeorotorError(name, f"must be numbers [rad/s], got {speeds!r}") from None
    if s.size == 0:
        raise GeorotorError(name, "needs at least one speed")
    if not np.all(np.isfinite(s)):
        raise GeorotorError(name, "must be finite numbers [rad/s]")
    return s


def outside_grid(fe: FEModel, speeds: np.ndarray) -> list[float]:
    """The speeds outside the model's coefficient grid (where K and C are held)."""
    return [float(W) for W in speeds if not fe.inside(W)]


def grid_note(fe: FEModel, speeds: np.ndarray) -> str:
    """A one-line warning for speeds outside the coefficient grid, or ''."""
    out = outside_grid(fe, speeds)
    if not out:
        return ""
    return (f"{len(out)} of {len(speeds)} speeds lie outside the bearing coefficient grid "
            f"{fe.grid_text()} of {fe.name!r}: there K and C are held at the end values")

