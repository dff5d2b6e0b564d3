"""The exact solution of x' = A x + f(t) for exosystem forcing: the reference run.

For Fourier (harmonic plus constant) forcing and A without eigenvalues at the forcing
frequencies, x(t) = e^{A (t - t0)} (x0 - x_p(t0)) + x_p(t) with the phasor particular
solution x_p(t) = Re(sum_k X_k e^{i w_k t}), (i w_k I - A) X_k = F_k. At resonance (or for a
ramp) the particular solution does not exist in that form; then the augmented exponential
exp([[A, E], [0, S]] (t - t0)) (x0, u0) is used, which is exact for every exosystem.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from .forcing import ExoForcing
from .systems import LinearSystem


def _expm_times(A: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """e^{A tau} for many tau: by eigen-decomposition when it is well conditioned."""
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e6:
        Vinv = np.linalg.inv(V)
        E = np.exp(np.multiply.outer(taus, lam))  # (nt, n)
        out = np.einsum("ij,tj,jk->tik", V, E, Vinv)
        return out.real if np.isrealobj(A) else out
    return np.stack([expm(A * tau) for tau in taus])


def _augmented_flow(big: np.ndarray, z0: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """exp(big tau) z0 for every tau. On a uniform grid: steps of exp(big dt), re-anchored by
    a fresh exp(big tau) every 256 points so rounding cannot pile up (one expm per point is
    orders of magnitude slower on long grids)."""
    d = np.diff(taus)
    if len(taus) < 3 or not np.allclose(d, d[0], rtol=1e-12, atol=0.0):
        return np.stack([expm(big * tau) @ z0 for tau in taus])
    step = expm(big * d[0])
    out = np.empty((len(taus), len(z0)))
    for i, tau in enumerate(taus):
        out[i] = expm(big * tau) @ z0 if i % 256 == 0 else step @ out[i - 1]
    return out


def particular_phasors(A: np.ndarray, forcing: ExoForcing):
    """[(w, X)] with x_p(t0 + tau) = Re(sum X e^{i w tau}); None if resonant or a ramp."""
    n = A.shape[0]
    out = []
    for b in forcing.blocks:
        if b.kind == "ramp":
            return None
        # y cos + z sin = Re((y - i z) e^{i w tau}); a constant block is y alone, w = 0
        amp = b.amplitudes[0] - (1j * b.amplitudes[1] if b.kind == "harmonic" else 0.0)
        w = b.omega if b.kind == "harmonic" else 0.0
        F = np.zeros(n, complex)
        if b.B is None:
            F[list(forcing.dofs)] = amp
        else:
            F += b.B @ amp
        Mres = 1j * w * np.eye(n) - A
        if np.linalg.cond(Mres) > 1e12:
            return None
        out.append((w, np.linalg.solve(Mres, F)))
    return out


def exact_solution(
    system: LinearSystem, forcing: ExoForcing, x0: np.ndarray, t: np.ndarray
) -> np.ndarray:
    """x(t) for x(t[0]) = x0, shape (len(t), n); forcing referenced at its own t0."""
    A = system.A
    t = np.asarray(t, float)
    t_start = float(t[0])
    x0 = np.asarray(x0, float)
    fz = forcing.at(t_start)
    taus = t - t_start
    ph = particular_phasors(A, fz)
    if ph is not None:
        xp = np.zeros((len(t), A.shape[0]))
        for w, X in ph:
            xp += (np.exp(1j * w * taus)[:, None] * X[None, :]).real
        Et = _expm_times(A, taus)
        return xp + Et @ (x0 - xp[0])
    z0 = np.concatenate([x0, fz.u0()])
    return _augmented_flow(fz.augmented(A), z0, taus)[:, :A.shape[0]]
