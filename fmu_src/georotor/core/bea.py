"""Backward error analysis as something to compute.

For a linear method the step is a matrix: R on x (unforced), and the extended matrix
S_h on Z = (x, u) for exosystem forcing (:meth:`georotor.core.methods.Stepper.extended_matrix`).
Its logarithm divided by h is the modified (backward-error) vector field: the numerical
solution is the exact solution of Z' = L_h Z at the grid points. The paper's claim, made
checkable: for a geometric method L_h has the block form [[A_h, E_h], [0, S]] with A_h in
sp(2n), i.e. the modified system lies in the same finite sub-algebra L_{Omega,k,0}(R^n, sp(n))
as the original (:func:`modified_system`); for Heun or extrapolation A_h leaves sp(2n).

The modified natural frequencies omega_h are read off R's eigenvalues
(lambda = rho e^{i omega_h h}), not from the closed forms (verlet (2/h) asin(omega h/2),
midpoint (2/h) atan(omega h/2)), which the tests use as independent checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import logm, solve_sylvester

from .forcing import ExoForcing
from .methods import Stepper
from .systems import LinearSystem, sp_defect, symplectic_J


def one_step_matrix(system: LinearSystem, method: str, h: float) -> np.ndarray:
    """R with x_{n+1} = R x_n for the unforced system ("exact": e^{hA})."""
    return Stepper(system, method, h).one_step_matrix()


def extended_matrix(
    system: LinearSystem, method: str, h: float, forcing: ExoForcing
) -> np.ndarray:
    """The step on Z = (x, u) ("exact": exp(h [[A, E], [0, S]]))."""
    return Stepper(system, method, h).extended_matrix(forcing)


def symplecticity_defect(R: np.ndarray) -> float:
    """|R^T J R - J| (max norm): zero for a symplectic map."""
    J = symplectic_J(R.shape[0] // 2)
    return float(np.abs(R.T @ J @ R - J).max())


def modified_generator(system: LinearSystem, method: str, h: float) -> np.ndarray:
    """log(R) / h: the modified (autonomous part of the) vector field."""
    return np.real(logm(one_step_matrix(system, method, h))) / h


@dataclass(frozen=True)
class ModifiedSystem:
    A_h: np.ndarray  # modified system matrix
    E_h: np.ndarray  # modified forcing coupling
    S_h: np.ndarray  # modified exosystem (time) generator
    sp_defect: float  # |A_h^T J + J A_h|: 0 iff A_h in sp(2n)
    lower_left: float  # |block (u <- x)|: 0 for any method that advances t exactly
    time_defect: float  # |S_h - S|: 0 when the time flow is exact

    def in_sub_algebra(self, tol: float = 1e-10) -> bool:
        """Whether the modified system lies in L_{Omega,k,0}(R^n, sp(n)) (tolerance relative)."""
        scale = max(1.0, float(np.abs(self.A_h).max()))
        return max(self.sp_defect, self.lower_left, self.time_defect) <= tol * scale


def modified_system(
    system: LinearSystem, method: str, h: float, forcing: ExoForcing
) -> ModifiedSystem:
    """The modified vector field in the extended space, split into its blocks."""
    n = system.n
    L = np.real(logm(extended_matrix(system, method, h, forcing))) / h
    S, _ = forcing.generator()
    A_h = L[:n, :n]
    return ModifiedSystem(
        A_h=A_h, E_h=L[:n, n:], S_h=L[n:, n:], sp_defect=sp_defect(A_h),
        lower_left=float(np.abs(L[n:, :n]).max()) if forcing.m else 0.0,
        time_defect=float(np.abs(L[n:, n:] - S).max()) if forcing.m else 0.0,
    )


def modified_frequencies(
    system: LinearSystem, method: str, h: float
) -> tuple[np.ndarray, np.ndarray]:
    """(omega_h, decay) per oscillating mode: lambda = exp((-decay + i omega_h) h), ascending,
    one entry per conjugate pair (repeated frequencies are kept: the Jeffcott rotor has two)."""
    lam = np.linalg.eigvals(one_step_matrix(system, method, h))
    lam = lam[lam.imag > 0] if np.any(lam.imag > 0) else lam
    w = np.abs(np.angle(lam)) / h
    d = -np.log(np.abs(lam)) / h
    order = np.argsort(w)
    return w[order], d[order]


def omega_h(system: LinearSystem, method: str, h: float) -> float:
    """The modified frequency of the lowest mode (the Jeffcott rotor's single omega_h)."""
    return float(modified_frequencies(system, method, h)[0][0])


def beat_period(Omega: float, omega: float) -> float:
    """2 pi / |Omega - omega|: the beat of a resonant response with natural frequency omega."""
    diff = abs(Omega - omega)
    return 2.0 * math.pi / diff if diff > 0 else math.inf


def predicted_peak(
    system: LinearSystem,
    method: str,
    h: float,
    forcing: ExoForcing,
    x0: np.ndarray,
    component: int = 0,
) -> tuple[float, float]:
    """(steady amplitude, peak bound) of x[component] for the discrete map (or "exact").

    The particular solution of Z_{n+1} = S_h Z_n is x_n = Y u_n with R Y - Y U = -P
    (a Sylvester equation: R, P, U the blocks of S_h); its amplitude is the maximum over
    the forcing phase. The homogeneous rest x0 - Y u0 adds, for undamped modes, at most
    the sum of its modal amplitudes: with the beat the two align, so the peak of the
    response is their sum (exact Jeffcott data: 2.5752 + 2.5752 = 5.1505 m).
    """
    n = system.n
    fz = forcing.at(0.0)
    Z = extended_matrix(system, method, h, fz)
    R, P, U = Z[:n, :n], Z[:n, n:], Z[n:, n:]
    Y = solve_sylvester(R, -U, -P)
    u0 = fz.u0()
    freqs = [w for w in fz.frequencies() if w > 0]
    period = 2 * math.pi / min(freqs) if freqs else 1.0
    phases = np.linspace(0.0, period, 720, endpoint=False)
    amp = max(abs((Y @ (fz.u_propagator(tau) @ u0))[component]) for tau in phases)
    xh = np.asarray(x0, float) - Y @ u0
    lam, V = np.linalg.eig(R)
    c = np.linalg.solve(V, xh)
    contrib = V[component] * c
    # group (numerically) repeated eigenvalues: their modal parts oscillate together
    groups: list[list[int]] = []
    for i in range(len(lam)):
        for g in groups:
            if abs(lam[g[0]] - lam[i]) < 1e-8:
                g.append(i)
                break
        else:
            groups.append([i])
    hom = sum(abs(sum(contrib[i] for i in g)) for g in groups)
    return float(amp), float(amp + hom)
