"""The steady unbalance response of a finite-element rotor over speed (a Bode plot's data).

At each speed W an unbalance me at ``node`` (ROSS's force: Fx = me W^2 cos(W t + phase),
Fy = me W^2 sin(W t + phase), :meth:`FEModel.unbalance_phasor`) drives the steady response
q(t) = Re(Q e^{iWt}) of the harmonic equation

    (K(W) - W^2 M + i W (C(W) + W G)) Q = F

(:meth:`FEModel.harmonic_matrix` of the model at W, :func:`.speed.model_at`: the bearings'
and seals' K(W), C(W) on a model with a speed grid; one LU factorization a speed). At the
probe node x(t) = Re(X e^{iWt}), y(t) = Re(Y e^{iWt}): amplitudes |X|, |Y|, phases arg X,
arg Y [rad, in (-pi, pi]], and the orbit's semi-major axis (the largest displacement over
a revolution) |X + iY|/2 + |X - iY|/2 (the forward and the backward circle of the orbit
added, :mod:`.campbell`).

An undamped model at one of its natural frequencies has no steady response: where the
solution's relative error bound cond(Z) eps exceeds SINGULAR the row is empty and
``meta["warnings"]`` says so (a finite but meaningless 1e11 m is never shown).
"""

from __future__ import annotations

import math
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack

from ..errors import GeorotorError, Range
from ..host.table import Table
from ..rotor.fedata import FEModel
from .speed import check_speeds, fe_model, grid_note

COLUMNS = ("speed_rad_s", "amplitude_x_m", "phase_x_rad", "amplitude_y_m", "phase_y_rad",
           "major_axis_m")
ME = Range(0.0, low_open=True)  # an unbalance of 0 has no response to show
# Rows with fewer than 3 correct digits (cond(Z) eps > 1e-3) are left empty: that is an
# undamped resonance (the bundled models have cond(Z) eps <= 4e-7 between their resonances).
SINGULAR = 1e-3
_EPS = float(np.finfo(float).eps)
# The largest response amplitude [m] kept: a quarter of the double range, so that the orbit's
# axes (|X + iY| / 2 + |X - iY| / 2, sums of two amplitudes) stay finite.
RESPONSE_MAX = sys.float_info.max / 4


def solve_harmonic(Z: np.ndarray, F: np.ndarray) -> np.ndarray | None:
    """Z^-1 F by LU, or None when Z is singular to working precision (SINGULAR)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sla.LinAlgWarning)  # judged by rcond below
        lu, piv = sla.lu_factor(Z, check_finite=False)
    anorm = float(np.abs(Z).sum(axis=0).max())
    rcond, info = lapack.zgecon(lu, anorm, norm="1")
    if info != 0 or not rcond * SINGULAR > _EPS:
        return None
    return sla.lu_solve((lu, piv), F, check_finite=False)


class UnbalanceTable(Table):
    """Rows ``speed_rad_s, amplitude_x_m, phase_x_rad, amplitude_y_m, phase_y_rad,
    major_axis_m``; ``meta``: model, node, me, phase, probe, warnings."""


def major_axis(X: complex, Y: complex) -> float:
    """Semi-major axis of the orbit x = Re(X e^{iWt}), y = Re(Y e^{iWt})."""
    return 0.5 * (abs(X + 1j * Y) + abs(X - 1j * Y))


def unbalance_response(model: str | Path | FEModel, node: int, me: float,
                       speeds: Sequence[float] | np.ndarray, probe: int,
                       phase: float = 0.0,
                       on_rows: Callable[[list[dict]], None] | None = None) -> UnbalanceTable:
    """The steady response at ``probe`` to the unbalance ``me`` [kg m] at ``node`` (phase
    [rad]) at each of ``speeds`` [rad/s] (module doc); rows in speed order as given;
    ``on_rows`` sees each row as soon as it exists."""
    fe = fe_model(model)
    node = fe.check_node("node", node)
    probe = fe.check_node("probe", probe)
    me = ME.check("me", me)
    phase = Range().check("phase", phase)
    speeds = check_speeds(speeds, fe=fe)
    notes = [w for w in (grid_note(fe, speeds),) if w]
    ix, iy = fe.dof(probe, 0), fe.dof(probe, 1)
    rows, singular = [], []
    for W in speeds:
        fe_W, _ = fe.at(float(W))
        # the response to a unit unbalance, times me (linear): me enters no solve, so a large
        # me is never taken for a singular matrix
        F = fe.unbalance_phasor(node, 1.0, phase, float(W))
        Q = solve_harmonic(fe_W.harmonic_matrix(float(W)), F)
        X, Y = (math.nan, math.nan) if Q is None else (complex(Q[ix]), complex(Q[iy]))
        if Q is not None and np.isfinite(X) and np.isfinite(Y):
            unit = max(abs(X), abs(Y), major_axis(X, Y))
            if not me * unit <= RESPONSE_MAX:
                raise GeorotorError("me", f"the response at {W:g} rad/s, {unit:.3g} m per kg m, "
                                    f"times me is beyond the double range: me must be at most "
                                    f"{RESPONSE_MAX / unit:.3g} kg m at this speed, got {me:g}")
            X, Y = me * X, me * Y
        if Q is not None and np.isfinite(X) and np.isfinite(Y):
            row = {"speed_rad_s": float(W), "amplitude_x_m": abs(X),
                   "phase_x_rad": math.atan2(X.imag, X.real), "amplitude_y_m": abs(Y),
                   "phase_y_rad": math.atan2(Y.imag, Y.real), "major_axis_m": major_axis(X, Y)}
        else:
            singular.append(float(W))
            row = {"speed_rad_s": float(W), **{c: math.nan for c in COLUMNS[1:]}}
        rows.append(row)
        if on_rows is not None:
            on_rows([row])
    if singular:
        notes.append(f"no steady response at {', '.join(f'{w:g}' for w in singular)} rad/s "
                     "(the harmonic matrix is singular to working precision: a natural "
                     "frequency of an undamped model): rows left empty")
    meta = {"model": fe.name, "ndof": fe.ndof, "node": node, "me": me, "phase": phase,
            "probe": probe, "warnings": notes}
    return UnbalanceTable(COLUMNS, rows, meta)


def check_unbalance(table: UnbalanceTable) -> None:
    """GeorotorError when no speed has a steady response (every row empty)."""
    if table.rows and all(math.isnan(r["amplitude_x_m"]) for r in table.rows):
        raise GeorotorError("speeds", "no speed has a steady response: "
                            + "; ".join(table.meta["warnings"]))
