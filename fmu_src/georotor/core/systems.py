"""Linear systems x' = A x + f(t) and rotors M q'' + (C + Omega G) q' + K q = F(t).

A rotor is stepped in the state x = (q, p) with p = M q' (for G present this is the
kinematic, not the canonical, momentum: the gyroscopic term stays in the momentum flow), so

    q' = M^-1 p,     p' = -K q - (C + Omega G) M^-1 p + F(t),

i.e. A = [[0, M^-1], [-K, -(C + Omega G) M^-1]] and f(t) = (0, F(t)).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import GeorotorError, check_finite, check_nonnegative, check_positive


def symplectic_J(n: int) -> np.ndarray:
    """Canonical J = [[0, I], [-I, 0]] of size 2n."""
    eye = np.eye(n)
    zero = np.zeros((n, n))
    return np.block([[zero, eye], [-eye, zero]])


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """x' = A x + f(t): the generic form; only exact-flow and Runge-Kutta methods apply."""

    A: np.ndarray

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def is_rotor(self) -> bool:
        return False


@dataclass(frozen=True, eq=False)
class Rotor(LinearSystem):
    """M q'' + (C + Omega G) q' + K q = F(t), stepped in x = (q, p), p = M q'."""

    M: np.ndarray = field(default=None)  # type: ignore[assignment]
    K: np.ndarray = field(default=None)  # type: ignore[assignment]
    C: np.ndarray = field(default=None)  # type: ignore[assignment]
    G: np.ndarray = field(default=None)  # type: ignore[assignment]
    Omega: float = 0.0
    Minv: np.ndarray = field(default=None)  # type: ignore[assignment]
    D: np.ndarray = field(default=None)  # type: ignore[assignment]  # (C + Omega G) M^-1

    @property
    def is_rotor(self) -> bool:
        return True

    @property
    def ndof(self) -> int:
        return self.M.shape[0]

    @property
    def has_momentum_flow(self) -> bool:
        """True when damping or gyroscopic terms are present (D != 0)."""
        return bool(np.any(self.D != 0.0))

    def energy(self, x: np.ndarray) -> np.ndarray:
        """Kinetic plus potential energy p^T M^-1 p / 2 + q^T K q / 2 (K's symmetric part)."""
        n = self.ndof
        q, p = x[:n], x[n:]
        ks = 0.5 * (self.K + self.K.T)
        return 0.5 * np.einsum("i...,ij,j...->...", p, self.Minv, p) + 0.5 * np.einsum(
            "i...,ij,j...->...", q, ks, q
        )

    def natural_frequencies(self) -> np.ndarray:
        """Undamped, non-rotating natural frequencies sqrt(eig(M^-1 K)), ascending [rad/s]."""
        lam = np.linalg.eigvals(self.Minv @ self.K)
        return np.sort(np.sqrt(np.abs(lam.real)))

    @property
    def omega_max(self) -> float:
        return float(self.natural_frequencies()[-1])


def rotor(
    M: np.ndarray,
    K: np.ndarray,
    C: np.ndarray | None = None,
    G: np.ndarray | None = None,
    Omega: float = 0.0,
) -> Rotor:
    """Build a :class:`Rotor`, checking shapes, symmetry and definiteness of M."""
    M = np.atleast_2d(np.asarray(M, dtype=float))
    n = M.shape[0]
    K = np.atleast_2d(np.asarray(K, dtype=float))
    C = np.zeros((n, n)) if C is None else np.atleast_2d(np.asarray(C, dtype=float))
    G = np.zeros((n, n)) if G is None else np.atleast_2d(np.asarray(G, dtype=float))
    Omega = check_finite("Omega", Omega)
    for name, mat in (("M", M), ("K", K), ("C", C), ("G", G)):
        if mat.shape != (n, n):
            raise GeorotorError(name, f"must have shape ({n}, {n}) like M, got {mat.shape}")
        if not np.all(np.isfinite(mat)):
            raise GeorotorError(name, "must contain only finite numbers")
    scale = max(np.abs(M).max(), 1e-300)
    if np.abs(M - M.T).max() > 1e-10 * scale:
        raise GeorotorError("M", "must be symmetric")
    if np.linalg.eigvalsh(0.5 * (M + M.T)).min() <= 0.0:
        raise GeorotorError("M", "must be positive definite")
    Minv = np.linalg.inv(M)
    D = (C + Omega * G) @ Minv
    zero = np.zeros((n, n))
    A = np.block([[zero, Minv], [-K, -D]])
    return Rotor(A=A, M=M, K=K, C=C, G=G, Omega=Omega, Minv=Minv, D=D)


def jeffcott(m: float = 1.0, k: float = 1.0, c: float = 0.0) -> Rotor:
    """The paper's Jeffcott rotor: x = (q1, q2, p1, p2), A = [[0,0,1/m,0],[0,0,0,1/m],
    [-k,0,-c/m,0],[0,-k,0,-c/m]] (c = 0 in the paper)."""
    m = check_positive("m", m)
    k = check_positive("k", k)
    c = check_nonnegative("c", c)
    eye = np.eye(2)
    return rotor(m * eye, k * eye, c * eye)


# The paper's Table data (Modin, Table 1).
PAPER = {"m": 1.0, "k": 1.0, "c": 0.0, "Omega": 1.02, "epsilon": 0.1}


def sp_defect(A: np.ndarray) -> float:
    """|A^T J + J A| (max norm): zero iff A lies in sp(2n) (Hamiltonian matrix)."""
    J = symplectic_J(A.shape[0] // 2)
    return float(np.abs(A.T @ J + J @ A).max())


def in_sp(A: np.ndarray, tol: float = 1e-12) -> bool:
    """Whether A lies in sp(2n), relative to the size of A."""
    return sp_defect(A) <= tol * max(1.0, float(np.abs(A).max()))
