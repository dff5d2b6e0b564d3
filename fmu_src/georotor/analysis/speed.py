"""What the frequency-domain tools share: the model (a bundled name, a path or an FEModel),
the speeds, and the model at a speed W with its bearings' K(W), C(W)."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import GeorotorError
from ..rotor.fedata import FEModel, load


def fe_model(model: str | Path | FEModel) -> FEModel:
    """A bundled model name or an .npz path loaded (checked key by key), or the FEModel."""
    return model if isinstance(model, FEModel) else load(model)


# The model's matrices at a speed W (W G M^-1 in the state matrix, W^2 M, W^2 G and W C in the
# harmonic one) are kept within the square root of the double range: LAPACK's eigensolvers and
# norms multiply entries with each other, and no shaft turns at 1e150 rad/s.
ROOT_MAX = math.sqrt(sys.float_info.max)


def speed_limit(fe: FEModel) -> float:
    """The largest |W| [rad/s] at which the model's matrices at W stay within ROOT_MAX."""
    M = fe.M
    C = max([float(np.abs(fe.C).max())] + [float(np.abs(fe.grid_matrix(i)[1]).max())
                                           for i in range(fe.speed_grid.size)])
    gm = float(np.abs(np.linalg.solve(M, fe.G)).max())  # |G M^-1| = |M^-1 G| (G skew, M sym)
    limits = [math.sqrt(ROOT_MAX / float(np.abs(M).max()))]
    limits += [ROOT_MAX / v for v in (gm, C) if v > 0]
    limits += [math.sqrt(ROOT_MAX / v) for v in (float(np.abs(fe.G).max()),) if v > 0]
    return min(limits)


def check_speeds(speeds: Sequence[float] | np.ndarray, name: str = "speeds",
                 fe: FEModel | None = None) -> np.ndarray:
    """The speeds as a float array: at least one, all finite [rad/s] (with ``fe``: within its
    :func:`speed_limit`)."""
    try:
        s = np.array(speeds, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise GeorotorError(name, f"must be numbers [rad/s], got {speeds!r}") from None
    if s.size == 0:
        raise GeorotorError(name, "needs at least one speed")
    if not np.all(np.isfinite(s)):
        raise GeorotorError(name, "must be finite numbers [rad/s]")
    if fe is not None:
        top = speed_limit(fe)
        if np.abs(s).max() > top:
            raise GeorotorError(name, f"|W| must be at most {top:.3g} rad/s for {fe.name!r} (the "
                                f"square root of the double range over its M, G and C), got "
                                f"{float(np.abs(s).max()):g}")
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

