"""Fixed-step runs of a method: the in-process driver (the FMUs use the same Stepper)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import GeorotorError, check_positive
from .forcing import ExoForcing
from .grid import count_steps, sample_times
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
    outputs: np.ndarray | None = None,
) -> Run:
    """Run ``method`` from t0 to t_end, output every dt_out (default h).

    Each output interval is divided into ceil(dt_out / h) equal substeps. With
    ``compose=True`` the substeps of one interval are applied as one matrix, the power of
    the extended one-step matrix (the same map, up to rounding; for ``exact`` the exponential
    at dt_out); with ``compose=False`` every substep is run through the stepper.

    ``outputs``: a matrix C (p x n); ``Run.x`` then holds y = C x (nt x p) of the composed
    run, computed b output points at a time (:func:`_outputs_in_blocks`), the fast path for
    many output points.
    """
    h = check_positive("h", h)
    dt_out = h if dt_out is None else check_positive("dt_out", dt_out)
    if t_end <= t0:
        raise GeorotorError("t_end", f"must be > t0 = {t0}, got {t_end}")
    t = sample_times(t0, t_end, dt_out)
    nout = len(t) - 1
    N = substeps(dt_out, h)
    hs = dt_out / N
    st = Stepper(system, method, hs)
    n = system.n
    if outputs is not None:
        C = np.atleast_2d(np.asarray(outputs, float))
        if C.shape[1] != n:
            raise GeorotorError("outputs", f"must have {n} columns (the state), got shape "
                                f"{C.shape}")
        fz = forcing.at(t0)
        z0 = np.concatenate([np.asarray(x0, float), fz.u0()])
        Y = _outputs_in_blocks(st.extended_power(fz, N), C, z0, nout)
        return Run(t, Y, st.method.name, hs)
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


def _outputs_in_blocks(Phi: np.ndarray, C: np.ndarray, z: np.ndarray, nout: int) -> np.ndarray:
    """y_k = C x_k, k = 0 .. nout, for Z_{k+1} = Phi Z_k, Z_0 = z, b points at a time.

    The outputs of points k + 1 .. k + b are the rows C Phi^1 .. C Phi^b (built once, by
    doubling) applied to Z_k, and Z advances by Phi^b: per output point p s + s^2 / b
    multiply-adds instead of the stepwise n s (s = n + m). b, a power of 2 near
    sqrt(nout / p), balances the state advances, (nout / b) s^2, against building the rows,
    p b s^2 (the log2 b squarings of s^3 change slowly with b). Every output is C Phi^k Z_0
    with Phi^k a product of powers of Phi (binary powering): the stepwise run's map up to
    rounding, within the composed path's bound (georotor.rotor.model.ROUNDING_WORK_MAX).
    """
    (p, n), s = C.shape, Phi.shape[0]
    Cz = np.zeros((p, s))
    Cz[:, :n] = C
    most = max(nout, 1)
    b = 2 ** min(max(0, round(0.5 * math.log2(most / p))), int(math.log2(most)))
    Q, P = Cz @ Phi, Phi  # rows C Phi^1 .. C Phi^k and Phi^k, k = 1
    while Q.shape[0] < p * b:
        Q, P = np.vstack([Q, Q @ P]), P @ P  # k -> 2k
    Y = np.empty((nout + 1, p))
    Y[0] = C @ z[:n]
    k = 0
    while k < nout:
        r = min(b, nout - k)
        Y[k + 1:k + 1 + r] = (Q[:p * r] @ z).reshape(r, p)
        k += r
        if k < nout:
            z = P @ z
    return Y
