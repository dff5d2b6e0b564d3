"""Implicit midpoint for finite-element rotors: dense composed map or sparse looped substeps.

The midpoint rule x1 = x0 + h (A (x0 + x1)/2 + f(t + h/2)) on M q'' + D q' + K q = F
(D = C + Omega G), written in the core's state (q, p = M v) with the midpoint velocity
v_m = (v0 + v1)/2, is

    (M + h/2 D + h^2/4 K) v_m = p0 - h/2 K q0 + h/2 F(t + h/2),
    q1 = q0 + h v_m,        p1 = 2 M v_m - p0,

one solve with S = M + h/2 D + h^2/4 K per substep. FE matrices are banded (bandwidth 7 for
4 dofs per node), so S has a sparse LU (``scipy.sparse.linalg.splu``, factorized once per
substep h and speed) while M^-1 and the dense one-step matrix are full. Two ways to take a
communication step of N substeps, both the same map up to rounding:

* dense: the core's composed map (the N-th power of the extended one-step matrix of the
  Butcher ``midpoint``, :class:`georotor.rotor.model.RotorModel`): one product with an
  n_s x (n_s + m) matrix (n_s = 2 ndof states, m exosystem inputs), whatever N is;
* sparse: N looped substeps as above: per substep the LU solve (2 nnz(LU) multiply-adds), the
  products K q and M v_m (nnz(K) + nnz(M)), the forcing E u (ndof m) and a fixed interpreter
  cost of the half-dozen numpy/SciPy calls.

:class:`MidpointModel` chooses per communication step size by these operation counts (the
choice is deterministic, so a restored FMU state continues bit-identically).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from ..core.cache import LRU, memory_budget
from ..core.forcing import ExoForcing
from ..core.systems import Rotor
from .model import CACHE_SIZE, HOLD, STEP_MAP_SHARE, RotorModel

# Interpreter cost of one sparse substep in dense multiply-add equivalents: measured here
# (2 cores, OpenBLAS 1 thread) a sparse substep of the 224-dof compressor takes 24 us of which
# ~20 us are call overheads, while a dense 448 x 454 matrix-vector product takes 20 us for
# 2.0e5 multiply-adds (0.1 ns each): ~20 us / 0.1 ns = 2e5.
SUBSTEP_OVERHEAD = 2.0e5
# Largest state dimension for which a dense composed map is ever built: its matrix has
# n_s (n_s + m) doubles (4000 states: 128 MB) and costs O(n_s^3) to build.
DENSE_MAX_STATES = 4000


def midpoint_matrix(system: Rotor, h: float) -> sps.csc_matrix:
    """S = M + h/2 (C + Omega G) + h^2/4 K, sparse."""
    S = system.M + 0.5 * h * (system.C + system.Omega * system.G) + 0.25 * h * h * system.K
    return sps.csc_matrix(S)


class SparsePlan:
    """N sparse midpoint substeps of hs on Z = (q, p, u): ``plan(z) -> (q, p)`` after N."""

    def __init__(self, system: Rotor, lu: spla.SuperLU, hs: float, N: int,
                 forcing: ExoForcing) -> None:
        self.nd = system.ndof
        self.hs, self.N, self.lu = hs, N, lu
        self.K = sps.csr_matrix(system.K)
        self.M = sps.csr_matrix(system.M)
        S, E = forcing.generator()
        self.m = S.shape[0]
        # F(tau) = E_p exp(S tau) u: the forcing at the substep midpoints tau_j = (j + 1/2) hs
        self.Eh = 0.5 * hs * E[self.nd:]  # h/2 E_p: the p-rows (the q-rows are 0 for a rotor)
        self.U_half = forcing.u_propagator(0.5 * hs) if self.m else np.zeros((0, 0))
        self.U = forcing.u_propagator(hs) if self.m else np.zeros((0, 0))

    @property
    def nbytes(self) -> int:
        """Memory of its own arrays (the LU is the factor cache's)."""
        return (self.K.data.nbytes + self.M.data.nbytes + self.Eh.nbytes + self.U.nbytes
                + self.U_half.nbytes)

    def __call__(self, z: np.ndarray) -> np.ndarray:
        nd, hs, h2 = self.nd, self.hs, 0.5 * self.hs
        q = z[:nd].copy()
        p = z[nd:2 * nd].copy()
        u = self.U_half @ z[2 * nd:]
        K, M, solve, Eh, U = self.K, self.M, self.lu.solve, self.Eh, self.U
        for _ in range(self.N):
            rhs = p - h2 * (K @ q)
            if self.m:
                rhs += Eh @ u
                u = U @ u
            vm = solve(rhs)
            q += hs * vm
            p = 2.0 * (M @ vm) - p
        return np.concatenate([q, p])


def _lu_bytes(lu: spla.SuperLU) -> int:
    """Memory of a sparse LU: a double and an index per stored entry of L and U."""
    return 12 * (lu.L.nnz + lu.U.nnz)


def sparse_cost(system: Rotor, nnz_lu: int, N: int, m: int) -> float:
    """Multiply-adds (plus call overhead) of N sparse substeps."""
    per = (SUBSTEP_OVERHEAD + 2 * nnz_lu + np.count_nonzero(system.K)
           + np.count_nonzero(system.M) + system.ndof * m)
    return float(N * per)


def dense_cost(system: Rotor, m: int) -> float:
    """Multiply-adds of one composed-map product: n_s x (n_s + m)."""
    return float(system.n * (system.n + m))


def _apply(P: np.ndarray | SparsePlan, z: np.ndarray) -> np.ndarray:
    return P.dot(z) if isinstance(P, np.ndarray) else P(z)


class MidpointModel(RotorModel):
    """:class:`RotorModel` with ``midpoint``, taking each communication step by the dense
    composed map or the sparse looped substeps, whichever costs fewer operations."""

    def __init__(self, system: Rotor, h: float = 1e-4, force: str | None = None,
                 input_mode: str = HOLD, **kw) -> None:
        """``force``: None (choose by operation count), "dense" or "sparse"."""
        if force not in (None, "dense", "sparse"):
            raise ValueError(f"force must be None, 'dense' or 'sparse', got {force!r}")
        self.force = force
        self._lus: LRU[spla.SuperLU] = LRU(CACHE_SIZE, STEP_MAP_SHARE * memory_budget(),
                                           _lu_bytes)
        self.paths: dict[float, str] = {}  # H -> "dense" / "sparse" (what was chosen)
        super().__init__(system, "midpoint", h, input_mode=input_mode, **kw)
        self._apply = _apply

    def factor(self, hs: float) -> spla.SuperLU:
        """splu of S(hs), once per substep and speed (the system's speed is fixed)."""
        lu = self._lus.get(hs)
        if lu is None:
            lu = self._lus.put(hs, spla.splu(midpoint_matrix(self.system, hs)))
        return lu

    def choose(self, H: float, m: int, N: int | None = None) -> str:
        """"dense" or "sparse" for a step H of N substeps (default ceil(H / h)) with m
        exosystem inputs."""
        if self.force is not None:
            return self.force
        if self.system.n > DENSE_MAX_STATES:
            return "sparse"
        N = self.substeps(H, 0.0) if N is None else N
        lu = self.factor(H / N)  # cheap (banded: milliseconds), needed for the count anyway
        nnz_lu = lu.L.nnz + lu.U.nnz
        sparse = sparse_cost(self.system, nnz_lu, N, m)
        return "dense" if dense_cost(self.system, m) <= sparse else "sparse"

    def step_map(self, H: float, omega: float, forcing: ExoForcing) -> np.ndarray | SparsePlan:
        N = self.substeps(H, omega)  # the limit on a step's rounding work, for both paths
        path = self.choose(H, forcing.m, N)
        self.paths[H] = path
        if path == "dense":
            return super().step_map(H, omega, forcing)
        return self.cache.put((H, omega), SparsePlan(self.system, self.factor(H / N), H / N, N,
                                                     forcing))
