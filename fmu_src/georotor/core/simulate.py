"""Fixed-step runs of a method: the in-process driver (the FMUs use the same Stepper)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GeorotorError, check_positive
from .forcing import ExoForcing
from .grid import count_steps
from .methods import Stepper
from .systems import LinearSystem


@dataclass
class Run:
    t: np.ndarray  # (nt,)
    x: np.ndarray  # (nt, n)
    method: str
    h: float  # the step actually used (dt_out / substeps)


def substeps(H: float, h: float) -> int:
    """The number of equal substeps of at most h in a communication step H (core.grid)."""
    return count_steps(H, h)


def simulate(
    system: LinearSystem,
    method: str,
    h: float,
    x0: np.ndarray,
    forcing: ExoForcing,
    t_end: float,
    dt_out: float | None = None,
    t0: float = 0.0,
    compose: bool = True,
) -> Run:
    """Run ``method`` from t0 to t_end, output every dt_out (default h).

    Each output interval is divided into ceil(dt_out / h) equal substeps. With
    ``compose=True`` the substeps of one interval are applied as one matrix, the power of
    the extended one-step matrix (the same map, up to rounding); with ``compose=False``
    every substep is run through the stepper.
    """
    h = check_positive("h", h)
    dt_out = h if dt_out is None else check_positive("dt_out", dt_out)
    if t_end <= t0:
        raise GeorotorError("t_end", f"must be > t0 = {t0}, got {t_end}")
    nout = int(round((t_end - t0) / dt_out))
    N = substeps(dt_out, h)
    hs = dt_out / N
    st = Stepper(system, method, hs)
    n = system.n
    t = t0 + dt_out * np.arange(nout + 1)
    X = np.empty((nout + 1, n))
    X[0] = x0
    if compose:
        fz = forcing.at(t0)
        Phi = st.extended_power(fz, N)
        z = np.concatenate([np.asarray(x0, float), fz.u0()])
        for i in range(1, nout + 1):
            z = Phi @ z
            X[i] = z[:n]
    else:
        x = np.asarray(x0, float).copy()
        for i in range(1, nout + 1):
            tk = t[i - 1]
            for j in range(N):
                x = st.step(x, tk + j * hs, forcing)
            X[i] = x
    return Run(t, X, st.method.name, hs)
