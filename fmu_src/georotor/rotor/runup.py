"""Run-ups and coast-downs of finite-element rotors: the speed-dependent equation, stepped by a
structure-preserving scheme that is cheap for every speed.

The equation (ROSS 2.3.0's run-up equation, ``Rotor.integrate_system`` with a speed array)
------------------------------------------------------------------------------------------
    M q'' + (C(W) + W G) q' + (K(W) + W' Ksdt) q = F(t),     W = phi',  W' = phi''

with the unbalance me (W^2 cos(phi + ph) + W' sin(phi + ph), W^2 sin(phi + ph) - W' cos(phi + ph))
at one node (ROSS's ``unbalance_force_over_time``) and an external force at another. K(W) and
C(W) are the model's (:meth:`georotor.rotor.fedata.FEModel.matrices_at`): constant, or every
bearing's and seal's coefficients interpolated linearly between the speeds of its grid and held
at the end values outside it. So on each grid interval j, K(W) = Kb_j + W Ks_j and
C(W) = Cb_j + W Cs_j exactly (:class:`SpeedPieces`). State x = (q, p), p = M q' (the core's
convention, :mod:`georotor.core.systems`).

The drive over a communication step [t_k, t_k + H]
---------------------------------------------------
The inputs phi, phi_dot, phi_ddot at t_k are used as W(tau) = phi_dot + phi_ddot tau,
phi(tau) = phi + phi_dot tau + phi_ddot tau^2 / 2, W' = phi_ddot: consistent (phi' = W,
W'' = 0), exact for piecewise-constant acceleration (linear speed ramps, SpeedProfile.fmu's
tables, UnbalanceForcing.fmu's constant acceleration), second order in H otherwise. A
negative W (reverse rotation) is allowed: the gyroscopic term and the unbalance follow its
sign, and K(W), C(W) are looked up at W itself.

The scheme: one substep h from t_n (t_m = t_n + h/2, W_m = W(t_m), a = W')
----------------------------------------------------------------------------
    Phi_h = Kick_{h/2} o Mid_h(t_m) o Kick_{h/2}
    Kick_s:  p <- p - s a Ksdt q            (the exact flow of p' = -a Ksdt q for a time s)
    Mid_h:   the implicit midpoint rule of M q'' + (C(W_m) + W_m G) q' + K(W_m) q = F(t_m):
             S(W_m) v_m = p - h/2 K(W_m) q + h/2 F(t_m),  S(W) = M + h/2 (C(W) + W G) + h^2/4 K(W),
             q1 = q + h v_m,   p1 = 2 M v_m - p           (v_m the midpoint velocity)

Mid_h is the midpoint rule of the paper's extended phase space (x, t)' = (A(t) x + f(t), 1)
with A(t) = A(W(t)) (t_m is the midpoint of t). The W' Ksdt term is split off because it is the
only part with a second speed parameter; what remains is the one-parameter pencil
S(W) = S0 + W B, which is what makes a step cheap. The composition is symmetric, so second
order; it is unconditionally stable in the stiff part (the midpoint rule is A-stable: the
overdamped modes of rotor_example_with_damping, real eigenvalues to -7.3e6 1/s, are damped)
and the kicks are a bounded perturbation (h |a| |M^-1 Ksdt| << 1 for any real run-up).

The solve, exact for every speed: S(W) = S0 + W B
------------------------------------------------
On interval j, S0 = M + h/2 Cb_j + h^2/4 Kb_j and B = h/2 (G + Cs_j) + h^2/4 Ks_j. One
eigen-decomposition S0^-1 B = T Lambda T^-1 (:func:`make_pencil`) gives, for EVERY W,

    S(W)^-1 = T (I + W Lambda)^-1 T^-1 S0^-1

exactly (in exact arithmetic: no interpolation, no truncation). A substep is then two dense
n x n products, a diagonal (complex pairs) scaling and two sparse products: O(n^2) instead of
an O(n b^2) banded factorization per substep with a larger constant (:func:`choose_solver`
picks by operation count; large models use the banded LU of S(W_m), LAPACK dgbsv, the same
map). The decomposition is refused (and the banded LU used) when T is ill conditioned: a solve
through T loses log10 cond(T) digits (PENCIL_COND_MAX), and the rounding work of a step counts
cond(T) (:meth:`RunupModel.check_work`).

What it keeps (in exact arithmetic; to rounding in floating point)
-----------------------------------------------------------------
1. The discrete energy balance, every substep, term by term. With
   E(x; W) = p^T M^-1 p / 2 + q^T Ksym(W) q / 2 (Ksym: the symmetric part),

       E(x_n+1; W_n+1) - E(x_n; W_n) =  h v_m^T F(t_m)                  work of the forces
                                       - h v_m^T Csym(W_m) v_m           dissipated
                                       - h v_m^T Kskew(W_m) q_m          circulatory (kxy != kyx)
                                       + dp_1^T M^-1 pbar_1 + dp_2^T M^-1 pbar_2   the W' Ksdt kicks
                                       + q_n^T (Ksym(W_m) - Ksym(W_n)) q_n / 2
                                       + q_n+1^T (Ksym(W_n+1) - Ksym(W_m)) q_n+1 / 2   (dK/dW)

   (v_m = (q_n+1 - q_n) / h, q_m = (q_n + q_n+1) / 2, dp_i and pbar_i the change and the mean
   of p over kick i), the discrete counterpart of
   dE/dt = v^T F - v^T Csym v - v^T Kskew q - W' v^T Ksdt q + (W'/2) q^T (dKsym/dW) q.
   The gyroscopic term contributes h W_m v_m^T G v_m = 0 identically: it does no work, in the
   step as in the flow. "The change of energy is the work of the unbalance and external forces
   minus the dissipated energy" holds exactly only when the last three terms vanish (K
   symmetric and speed-independent, W' = 0 or Ksdt = 0); during a run-up with ROSS's matrices
   the W' Ksdt term is never zero, so the identity above is the statement that is kept
   (tests/test_runup.py checks it from the states alone).
2. Symplecticity: none is claimed during a run-up. At constant speed (W' = 0) the step is the
   midpoint rule of today's method, which keeps the two-form of M q'' + W G q' + K q = F for
   C = 0 and symmetric K. During a run-up the exact flow carries the form of speed W(t_n) to
   that of W(t_n+1) only if Ksdt - Ksdt^T = G (a prescribed spin in a Lagrangian), and then so
   does this step (its half kicks by the skew part are the shears between the two forms);
   ROSS's Ksdt does not satisfy that condition (for disks it is the transpose of the
   consistent matrix), so with it neither the flow nor any step keeps a two-form.
3. At constant speed (a = 0) the kicks vanish and W_m = W: the step is today's implicit
   midpoint (:class:`georotor.rotor.sparse.MidpointModel`), the same map up to rounding.

What is approximated: the time discretization (second order; the midpoint rule's phase error
(omega h)^2 / 12, the size of ROSS's Newmark (trapezoidal) rule's), the drive between
communication points (exact for piecewise-constant acceleration), K(W) and C(W) between the
grid speeds (the model: piecewise linear).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
from scipy.linalg import lapack

# csr_matvec (y += A x on CSR arrays) is what scipy.sparse's own products call; called directly
# it saves their Python-level checks, several microseconds a product (a run-up step has two)
from scipy.sparse import _sparsetools

from ..core.cache import LRU, memory_budget
from ..core.simulate import substeps
from ..errors import GeorotorError, NonFiniteError
from .fedata import FEModel
from .model import CACHE_SIZE, DERIVED_MAX, ROUNDING_WORK_MAX, STEP_MAP_SHARE, RotorModel
from .sparse import DENSE_MAX_STATES

# What to do when the speed leaves the model's coefficient grid: hold the end values (and warn
# once), or refuse the step.
HOLD, ERROR = "hold", "error"
OUTSIDE_GRID = (HOLD, ERROR)
# A solve through the pencil's eigenvectors T has a relative error of about cond(T) eps (the
# backward error of the two products, amplified by T's condition); 1e6 keeps it below 2.2e-10,
# far below the scheme's own error at any step a run-up takes. Beyond it the banded LU (a
# backward-stable solve) is used.
PENCIL_COND_MAX = 1e6
# Interpreter cost of one banded substep (the LAPACK dgbsv call through scipy's wrapper and the
# band update), in multiply-add equivalents of a dense product: measured here (2 cores,
# OpenBLAS 1 thread) 9 us for the call alone against 0.1 ns a multiply-add of a dense
# matrix-vector product (sparse.SUBSTEP_OVERHEAD's measurement): 9e4. benchmarks/fe_runup.py
# prints both paths' cost per step against model size.
BANDED_OVERHEAD = 9.0e4


def check_outside_grid(mode: str) -> str:
    if mode not in OUTSIDE_GRID:
        raise GeorotorError("outside_grid", f"must be {HOLD!r} (hold the end values of the "
                            f"coefficient grid, warn once) or {ERROR!r} (refuse the step), got "
                            f"{mode!r}")
    return mode


# --- K(W), C(W): affine on each interval of the speed grid -----------------------------------
class SpeedPieces:
    """K(W) = Kb_j + W Ks_j, C(W) = Cb_j + W Cs_j on interval j of the model's speed grid.

    Intervals (:meth:`locate`): 0 below the grid, j in 1..ng-1 for [g_j-1, g_j), ng at and
    above g_-1 (held: slope 0); a model without a grid has the one interval 0 (constant).
    The same values as :meth:`FEModel.matrices_at` (linear between the grid speeds, held
    outside), up to rounding. The grid's matrices are made when asked (2 n^2 doubles each:
    a model's grid is not kept dense)."""

    def __init__(self, fe: FEModel) -> None:
        self.fe = fe
        self.grid = np.array(fe.speed_grid, dtype=float)
        self.count = 1 if self.grid.size == 0 else self.grid.size + 1
        self.size = max(self.grid.size, 1)  # grid matrices

    def node(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(K, C) at grid speed i (the model's K, C without a grid)."""
        return self.fe.grid_matrix(i)

    def nodes(self):
        """(K, C) at each grid speed, one after the other."""
        return (self.node(i) for i in range(self.size))

    def locate(self, W: float) -> int:
        if self.count == 1:
            return 0
        return int(self.grid.searchsorted(W, side="right"))

    def piece(self, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Kb, Ks, Cb, Cs) of interval j (dense)."""
        g = self.grid
        if self.count == 1 or j == 0 or j == self.count - 1:
            K, C = self.node(0 if j == 0 else self.size - 1)
            z = np.zeros_like(K)
            return K, z, C, z
        (K0, C0), (K1, C1) = self.node(j - 1), self.node(j)
        dg = g[j] - g[j - 1]
        Ks, Cs = (K1 - K0) / dg, (C1 - C0) / dg
        return K0 - g[j - 1] * Ks, Ks, C0 - g[j - 1] * Cs, Cs

    def K(self, W: float) -> np.ndarray:
        Kb, Ks, _, _ = self.piece(self.locate(W))
        return Kb + W * Ks

    def C(self, W: float) -> np.ndarray:
        _, _, Cb, Cs = self.piece(self.locate(W))
        return Cb + W * Cs


# --- the pencil S(W) = S0 + W B, inverted for every W from one decomposition -----------------
class Pencil:
    """S(W)^-1 = T (I + W Lambda)^-1 T^-1 S0^-1 from S0^-1 B = T Lambda T^-1, in real form:
    coordinates z = T^-1 S0^-1 b hold the nc complex pairs first (z[2k] + i z[2k+1] is scaled
    by 1/(1 + W lam_c[k])), then the real eigenvalues (the zero ones, B's null space, last of
    all and not scaled). For the fast path 1/lambda is folded into the rows of Y:
    y = (Lambda^-1 T^-1 S0^-1) b, then y / (1/lambda + W)."""

    def __init__(self, T: np.ndarray, Y: np.ndarray, lam_c: np.ndarray, lam_r: np.ndarray,
                 cond: float, hs: float = 1.0) -> None:
        """``hs``: the substep; the solve's last product is with hs T (w = hs v_m)."""
        self.n = T.shape[0]
        self.hT, self.hs, self.cond = np.ascontiguousarray(hs * T), hs, cond
        nc, nr = len(lam_c), len(lam_r)
        self.nc, self.nr = nc, nr
        Y = Y.copy()
        rows = Y[: 2 * nc]
        re, im = rows[0::2].copy(), rows[1::2].copy()
        inv = 1.0 / lam_c
        rows[0::2] = re * inv.real[:, None] - im * inv.imag[:, None]
        rows[1::2] = re * inv.imag[:, None] + im * inv.real[:, None]
        self.inv_r = 1.0 / lam_r
        Y[2 * nc: 2 * nc + nr] *= self.inv_r[:, None]
        self.Y = np.ascontiguousarray(Y)
        self.inv_c = inv
        # the stepper's buffers and views of them (made once: a view costs as much as a
        # small product)
        self.y = np.zeros(self.n)
        self.yc = self.y[: 2 * nc].view(complex)
        self.yr = self.y[2 * nc: 2 * nc + nr]
        self.tc, self.tr = np.zeros(nc, complex), np.zeros(nr)
        self.kernel = (self.Y.dot, self.hT.dot, self.inv_c, self.inv_r, self.y, self.yc,
                       self.yr, self.tc, self.tr, nr)

    @property
    def nbytes(self) -> int:
        return self.hT.nbytes + self.Y.nbytes

    def solve(self, W: float, b: np.ndarray) -> np.ndarray:
        """S(W)^-1 b (the reference form of what the stepper does in place)."""
        y = self.Y @ b
        nc, nr = self.nc, self.nr
        yc = y[: 2 * nc].view(complex)
        yc /= self.inv_c + W
        y[2 * nc: 2 * nc + nr] /= self.inv_r + W
        return (self.hT @ y) / self.hs


def make_pencil(S0: np.ndarray, B: np.ndarray, hs: float = 1.0) -> Pencil | None:
    """The decomposition of S0^-1 B, or None when it cannot be used (defective or ill
    conditioned: cond(T) > PENCIL_COND_MAX)."""
    n = S0.shape[0]
    lu = sla.lu_factor(S0)
    A = sla.lu_solve(lu, B)
    # B's null space (eigenvalue 0 of S0^-1 B, S0 regular) as a real orthonormal basis from the
    # SVD: eig's vectors of a multiple eigenvalue may be nearly dependent. A singular value
    # below n eps of the largest is zero to working precision.
    _, s, Vt = np.linalg.svd(B)
    smax = float(s.max()) if s.size else 0.0
    null = Vt[s <= n * np.finfo(float).eps * smax].T if smax > 0 else np.eye(n)
    n0 = null.shape[1]
    lam, V = np.linalg.eig(A)
    order = np.argsort(np.abs(lam), kind="stable")
    keep = np.sort(order[n0:])
    cols_c, lam_c, cols_r, lam_r = [], [], [], []
    for k in keep:
        if lam[k].imag > 0:  # LAPACK returns a real matrix's complex eigenvalues in pairs
            cols_c += [V[:, k].real, -V[:, k].imag]
            lam_c.append(lam[k])
        elif lam[k].imag == 0:
            cols_r.append(V[:, k].real)
            lam_r.append(lam[k].real)
    if 2 * len(lam_c) + len(lam_r) + n0 != n:
        return None  # a conjugate pair split by the null space's cut: not this path
    T = np.column_stack(cols_c + cols_r + [null[:, i] for i in range(n0)])
    cond = float(np.linalg.cond(T))
    if not cond <= PENCIL_COND_MAX:
        return None
    Y = np.linalg.solve(T, sla.lu_solve(lu, np.eye(n)))
    return Pencil(T, Y, np.array(lam_c, complex), np.array(lam_r, float), cond, hs)


def bandwidth(A: np.ndarray) -> int:
    """The largest |i - j| of a nonzero A[i, j]."""
    i, j = np.nonzero(A)
    return int(np.abs(i - j).max()) if i.size else 0


def to_band(A: np.ndarray, kl: int) -> np.ndarray:
    """LAPACK gbsv storage (3 kl + 1, n) of A with kl sub- and superdiagonals: A[i, j] at row
    2 kl + i - j (the top kl rows are gbsv's workspace)."""
    n = A.shape[0]
    ab = np.zeros((3 * kl + 1, n))
    for off in range(-kl, kl + 1):
        d = np.diagonal(A, off)  # A[i, i + off]
        j = np.arange(max(0, off), max(0, off) + len(d))
        ab[2 * kl - off, j] = d
    return ab


class Banded:
    """The same solve as :class:`Pencil` by a banded LU of S(W) every substep."""

    cond = 1.0  # a backward-stable solve: no extra rounding work
    kernel = None  # (the pencil's fast path)

    def __init__(self, S0: np.ndarray, B: np.ndarray, kl: int) -> None:
        self.kl = kl
        self.ab0, self.ab1 = to_band(S0, kl), to_band(B, kl)
        self.ab = np.empty_like(self.ab0)

    @property
    def nbytes(self) -> int:
        return 3 * self.ab0.nbytes

    def solve(self, W: float, b: np.ndarray) -> np.ndarray:
        np.multiply(self.ab1, W, out=self.ab)
        self.ab += self.ab0
        _, _, x, info = lapack.dgbsv(self.kl, self.kl, self.ab, b.copy(), overwrite_ab=1,
                                     overwrite_b=1)
        if info:
            raise NonFiniteError("phi_dot", f"the midpoint matrix S(W) is singular at W = {W:g} "
                                 "rad/s (LAPACK dgbsv info {info})")
        return x


def choose_solver(n: int, kl: int) -> str:
    """"pencil" or "banded" for a model of n dofs whose S(W) has kl sub- and superdiagonals:
    by the multiply-adds of a substep (the pencil's two dense products, 2 n^2; the banded LU
    and its solve, n (kl + 1)(2 kl + 1) + n (3 kl + 1), plus its call overhead). The pencil's
    eigen-decomposition is O(n^3) and its matrices 2 n^2 doubles: never beyond the largest
    dense map of the core (sparse.DENSE_MAX_STATES)."""
    if 2 * n > DENSE_MAX_STATES:
        return "banded"
    banded = n * (kl + 1) * (2 * kl + 1) + n * (3 * kl + 1) + BANDED_OVERHEAD
    return "pencil" if 2.0 * n * n <= banded else "banded"


# --- the stepper -------------------------------------------------------------------------
class _Pattern:
    """One CSR sparsity pattern (the union of several matrices'), so that a combination with
    per-step coefficients is one numpy call on the data arrays."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self._mask = np.zeros(shape, bool)

    def add(self, A: np.ndarray, col: int = 0) -> None:
        """A's nonzeros (A placed from column ``col``) into the pattern."""
        self._mask[:, col:col + A.shape[1]] |= A != 0

    def freeze(self) -> None:
        pat = sps.csr_matrix(self._mask.astype(float))
        pat.sort_indices()
        self.indptr, self.indices = pat.indptr, pat.indices
        self.rows = np.repeat(np.arange(pat.shape[0]), np.diff(pat.indptr))
        del self._mask

    def data(self, A: np.ndarray, col: int = 0) -> np.ndarray:
        """A's entries (A placed from column ``col``) on the pattern."""
        c = self.indices - col
        ok = (c >= 0) & (c < A.shape[1])
        out = np.zeros(len(c))
        out[ok] = A[self.rows[ok], c[ok]]
        return out


class _Intervals(dict):
    """Per interval j, made when first asked (a speed profile whose acceleration changes every
    step must not rebuild every interval's): (Kd_j, -hs/2 Ks_j or None) with Kd_j =
    -(hs/2 Kb_j + sigma Ksdt) + [0 | Bin] on the pattern's data."""

    def __init__(self, K: list, Bin: np.ndarray, Ks: np.ndarray, half: float,
                 sig: float) -> None:
        super().__init__()
        self._K, self._Bin, self._Ks, self._half, self._sig = K, Bin, Ks, half, sig

    def __missing__(self, j: int) -> tuple[np.ndarray, np.ndarray | None]:
        Kb, Ksl = self._K[j]
        v = (self._Bin - self._half * Kb - self._sig * self._Ks,
             None if Ksl is None else -self._half * Ksl)
        self[j] = v
        return v


class RunupModel(RotorModel):
    """The run-up equation of an FE model, stepped by Kick o Midpoint o Kick (module doc).

    ``system``: the core's Rotor at the speed of the start (K, C there: the start's energy and
    a release); ``pieces``: K(W), C(W); ``Ksdt``: the W' stiffness (None: the model has none,
    and a step with phi_ddot != 0 is refused); ``unbalance``: the dofs (x, y) of the
    unbalance node; ``force``: the dof of each force input (x, y of the force node, then those
    of any port); ``me``, ``phase``: the unbalance; ``outside_grid``:
    HOLD or ERROR; ``W0``: the speed at the start; ``solver``: "pencil", "banded" or None
    (:func:`choose_solver`). ``advance(H, F, phi, phi_dot, phi_ddot)`` as RotorModel's, with
    the drive of the module doc."""

    def __init__(self, system, pieces: SpeedPieces, Ksdt: np.ndarray | None, h: float,
                 unbalance: tuple[int, int], force: tuple[int, ...], me: float = 0.0,
                 phase: float = 0.0, outside_grid: str = HOLD, W0: float = 0.0,
                 grid_text: str = "", solver: str | None = None) -> None:
        n = system.ndof
        nu = 2 + len(force)  # the inputs: the unbalance's two, then the forces
        Bq = np.zeros((n, nu))
        Bq[unbalance[0], 0] = Bq[unbalance[1], 1] = 1.0
        for j, dof in enumerate(force):
            Bq[dof, 2 + j] = 1.0
        B = np.zeros((2 * n, nu))
        B[n:] = Bq
        self.W = float(W0)  # the speed at self.t (the energy's K(W)); kept by undo and state
        super().__init__(system, "midpoint", h, epsilon=0.0, Omega=0.0, drive=True,
                         force_B=B[:, 2:], unbalance_B=B[:, :2])
        self.pieces, self.me, self.phase = pieces, float(me), float(phase)
        self.outside_grid = check_outside_grid(outside_grid)
        self.grid_text = grid_text
        self.Ksdt = Ksdt
        self.notes: list[str] = []  # warnings for the host (outside the grid: once)
        self._warned = False
        self._rates, self._x_cert = self._bounds(system, pieces, Ksdt)
        self.bounded = self._certify(self.x)
        self._undo = self._snapshot()
        total = np.abs(system.M) + np.abs(system.G)
        for K, C in pieces.nodes():
            total += np.abs(K) + np.abs(C)
        kl = bandwidth(total)
        del total
        self.kl = kl
        self.solver = choose_solver(n, kl) if solver is None else solver
        if self.solver not in ("pencil", "banded"):
            raise ValueError(f"solver must be 'pencil' or 'banded', got {solver!r}")
        # the sparse products act on [q, u] (u: the nu inputs, times hs/2) and [w, 0]
        Ks = np.zeros((n, n)) if Ksdt is None else Ksdt
        pat = _Pattern((n, n + nu))
        pat.add(system.M)
        pat.add(Ks)
        pat.add(Bq, n)
        for K, _ in pieces.nodes():
            pat.add(K)
        pat.freeze()
        self._ip, self._ix, self._ncol = pat.indptr, pat.indices, n + nu
        self._M0 = pat.data(system.M)
        self._Ks = pat.data(Ks)
        self._Bin = pat.data(Bq, n)
        self._K = []  # (Kb, Ks or None) data per interval
        for j in range(pieces.count):
            Kb, Ksl, _, _ = pieces.piece(j)
            self._K.append((pat.data(Kb), pat.data(Ksl) if np.any(Ksl) else None))
        self._plans: LRU = LRU(CACHE_SIZE, STEP_MAP_SHARE * memory_budget())
        self._setup_key: tuple = (math.nan, math.nan)
        self._qf = np.zeros(n + nu)
        self._wf = np.zeros(n + nu)
        self._nforce = len(force)
        self._b, self._y = np.zeros(n), np.zeros(n)
        nnz = len(self._ix)
        self._Kd, self._Md, self._nMd = np.zeros(nnz), np.zeros(nnz), np.zeros(nnz)
        self._held = np.zeros(n)
        self._steps: dict[float, tuple[int, float]] = {}
        self._last: tuple = (math.nan,) * 7  # _prepare's, for the next step
        self._synced: np.ndarray | None = None  # the state the step buffers hold
        self._sign = True
        # what a step uses, in one tuple (a step reads it with one attribute access)
        self._ctx = (n, self._qf, self._wf, self._b, self._wf[:n], self._qf[:n], self._held,
                     self._Kd, _sparsetools.csr_matvec, self._ip, self._ix, self._ncol,
                     self._Md, self._nMd, np.copyto, np.negative, np.add, np.divide, math.cos,
                     math.sin)
        self._cond_max = 1.0

    # --- bounds: the rounding-work rate and the certificate, for every speed ---------------
    @staticmethod
    def _bounds(system, pieces: SpeedPieces, Ksdt) -> tuple[tuple[float, float, float], float]:
        """(r0, rW, ra): the eigenvalues of A(W, a) = [[0, M^-1], [-(K(W) + a Ksdt),
        -(C(W) + W G) M^-1]] are bounded by r0 + |W| rW + |a| ra (row sums of the balanced
        |A|: K(W) and C(W) are convex combinations of their grid values, so elementwise
        below their largest; any norm of a similar matrix bounds the spectral radius); and
        |x|_2 below which the energy E(x; W) is certainly finite for every W (RotorModel's
        _state_bound with the largest |Ksym(W)|_F)."""
        from scipy.linalg import matrix_balance

        n = system.ndof
        Kmax, Cmax = np.zeros((n, n)), np.zeros((n, n))
        ks = 0.0
        for K, C in pieces.nodes():
            np.maximum(Kmax, np.abs(K), out=Kmax)
            np.maximum(Cmax, np.abs(C), out=Cmax)
            ks = max(ks, float(np.linalg.norm(0.5 * (K + K.T))))
        Mi = np.abs(system.Minv)
        Z = np.zeros((n, n))
        A0 = np.block([[Z, Mi], [Kmax, Cmax @ Mi]])
        if not np.all(np.isfinite(A0)):
            raise GeorotorError("A", "the run-up system's matrices have entries beyond the "
                                "double range: check M, K, C")
        _, (scale, _) = matrix_balance(A0, permute=False, separate=True)
        d = scale.astype(float)

        def rate(A: np.ndarray) -> float:
            return float(np.abs(A * d[None, :] / d[:, None]).sum(axis=1).max())

        rW = rate(np.block([[Z, Z], [Z, np.abs(system.G) @ Mi]]))
        ra = 0.0 if Ksdt is None else rate(np.block([[Z, Z], [np.abs(Ksdt), Z]]))
        mi = float(np.linalg.norm(system.Minv))
        quad = 0.5 * (mi + ks)
        cert = min(math.sqrt(DERIVED_MAX / quad) if quad > 0 else math.inf,
                   DERIVED_MAX / mi if mi > 0 else math.inf)
        return (rate(A0), rW, ra), cert

    def rate(self, W: float, a: float) -> float:
        """A bound on the eigenvalues of the run-up system at speed W, acceleration a [1/s]."""
        r0, rW, ra = self._rates
        return r0 + abs(W) * rW + abs(a) * ra

    # --- state ----------------------------------------------------------------------------
    def _snapshot(self) -> tuple:
        return super()._snapshot() + (self.W,)

    def undo(self) -> None:
        (self.x, self._xl, self.t, self._F_prev, self._t_prev, self.bounded, self.norm,
         self.W) = self._undo

    def get_state(self) -> dict:
        s = super().get_state()
        s["W"] = self.W
        return s

    def set_state(self, state: dict) -> None:
        try:
            W = float(state["W"])
        except (KeyError, TypeError, ValueError) as e:
            raise GeorotorError("state", f"malformed state: {e}") from None
        if not math.isfinite(W):
            raise GeorotorError("state", "W must be a finite speed")
        before = self.W
        self.W = W
        try:
            super().set_state(state)
        except GeorotorError:
            self.W = before
            raise

    def stiffness_product(self, q: np.ndarray, W: float) -> np.ndarray:
        """K(W) q from the sparse data."""
        n, ncol = q.size, self._ncol
        qf = np.zeros(ncol)
        qf[:n] = q
        out = np.zeros(n)
        Kb, Ksl = self._K[self.pieces.locate(W)]
        _sparsetools.csr_matvec(n, ncol, self._ip, self._ix, Kb, qf, out)
        if Ksl is not None:
            s = np.zeros(n)
            _sparsetools.csr_matvec(n, ncol, self._ip, self._ix, Ksl, qf, s)
            out += W * s
        return out

    def energy(self) -> float:
        """E(x; W) = p^T M^-1 p / 2 + q^T Ksym(W) q / 2 at the speed of the state's time."""
        n = self._n // 2
        q, p = self.x[:n], self.x[n:]
        Kq = self.stiffness_product(q, self.W)
        return float(0.5 * (p @ (self.system.Minv @ p)) + 0.5 * (q @ Kq))

    # --- plans: what depends only on (substep, interval) --------------------------------------
    def plan(self, hs: float, j: int) -> Pencil | Banded:
        """The solver of S(W) = S0 + W B on interval j for substep hs (cached, bounded)."""
        key = (hs, j)
        pl = self._plans.get(key)
        if pl is None:
            Kb, Ks, Cb, Cs = self.pieces.piece(j)
            sys = self.system
            S0 = sys.M + 0.5 * hs * Cb + 0.25 * hs * hs * Kb
            B = 0.5 * hs * (sys.G + Cs) + 0.25 * hs * hs * Ks
            pl = make_pencil(S0, B, hs) if self.solver == "pencil" else None
            if pl is None:
                pl = Banded(S0, B, self.kl)
            pl = self._plans.put(key, pl)
        return pl

    def substep_count(self, H: float) -> tuple[int, float]:
        """(N, hs) of a communication step H (cached per H)."""
        got = self._steps.get(H)
        if got is None:
            self.check_work(H / self.h, self.h, 0.0)  # before ceil: H / h may be inf
            N = substeps(H, self.h)
            hs = H / N
            # a master's clock gives steps that differ from N h in the last bits (fmpy's
            # simulate_fmu: t_k+1 - t_k); one substep for them all (within 64 ulps of h),
            # else each would make its own pencil (an O(n^3) set-up)
            if abs(hs - self.h) <= 64 * np.finfo(float).eps * self.h:
                hs = self.h
            got = (N, hs)
            if len(self._steps) >= CACHE_SIZE:
                self._steps.clear()
            self._steps[H] = got
        return got

    def check_work(self, N: float, hs: float, omega: float, rate: float | None = None,
                   cond: float = 1.0) -> None:
        """RotorModel's limit on the rounding work N max(1, theta) (theta = hs max(rate,
        |omega|)), with the rate of the run-up system at its speed and acceleration, and
        cond(T) of the pencil: a substep through T rounds up to cond(T) times more. A step
        within the limit at rest but not at its speed and acceleration names those."""
        r0 = self._rates[0] if hasattr(self, "_rates") else self._rate  # (in RotorModel's init)
        if rate is not None and rate > r0:
            at_rest = N * cond * max(1.0, hs * r0)
            if at_rest <= ROUNDING_WORK_MAX < N * cond * max(1.0, hs * max(rate, abs(omega))):
                raise GeorotorError("phi_dot", f"the shaft speed {omega:.6g} rad/s with the "
                                    f"acceleration of this step makes its rate bound {rate:.3g} "
                                    f"1/s; a step of {N:g} substeps of {hs:g} s keeps its "
                                    f"rounding work within {ROUNDING_WORK_MAX:g} only below "
                                    f"{ROUNDING_WORK_MAX / (N * cond * hs):.3g} 1/s: take smaller "
                                    "steps or smaller |phi_dot| and |phi_ddot|")
        super().check_work(N * cond, hs, omega, rate)

    # --- one communication step -------------------------------------------------------------
    def _prepare(self, H: float, a: float, j: int) -> tuple[int, float, Pencil | Banded, float]:
        """(N, hs, the plan of interval j, W_ok) of a step H at acceleration a (kept as the
        last step's): W_ok is the largest |W| for which the step's rounding work stays
        within the limit (check_work with the largest cond(T) of the plans made)."""
        N, hs = self.substep_count(H)
        if hs != self._setup_key[0] or a != self._setup_key[1]:
            self._setup(hs, a)
        pl = self.plan(hs, j)
        self._cond_max = max(self._cond_max, pl.cond)
        W_ok = self.speed_limit(N, hs, a, self._cond_max)
        self._last = (H, a, j, N, hs, pl, W_ok)
        return N, hs, pl, W_ok

    def speed_limit(self, N: int, hs: float, a: float, cond: float) -> float:
        """The largest |W| at which N substeps of hs at acceleration a through plans of
        cond(T) up to ``cond`` pass :meth:`check_work` (-1: at no speed; check_work says why):
        a step with |W| within it needs no check."""
        r0, rW, ra = self._rates
        # N max(1, hs max(r0 + |W| rW + |a| ra, |W|)) cond <= limit for |W| <= W_ok
        budget = ROUNDING_WORK_MAX / (N * cond)
        if budget < 1.0:
            return -1.0
        theta = budget / hs  # the allowed rate
        return min((theta - r0 - abs(a) * ra) / rW if rW > 0 else math.inf, theta)

    def _setup(self, hs: float, a: float) -> None:
        """The sparse data that depend on (hs, a): Md = 2 M / hs - sigma Ksdt (p1 = Md w - p)
        and, per interval, Kd = -(hs/2 Kb + sigma Ksdt) + [0 | Bin] and -hs/2 Ks."""
        sig = 0.5 * hs * a
        half = 0.5 * hs
        np.multiply(self._Ks, -sig, out=self._Md)
        self._Md += (2.0 / hs) * self._M0
        np.negative(self._Md, out=self._nMd)
        self._Kdj = _Intervals(self._K, self._Bin, self._Ks, half, sig)
        self._setup_key = (hs, a)

    def _check_speeds(self, W0: float, W1: float) -> tuple[int, int]:
        """The intervals of the step's first and last speed; outside the grid: a note once
        (hold) or GeorotorError (error), before anything changes."""
        pc = self.pieces
        if pc.count == 1:
            return 0, 0
        lo, hi = (W0, W1) if W0 <= W1 else (W1, W0)
        if not (pc.grid[0] <= lo and hi <= pc.grid[-1]):
            what = (f"the shaft speed {lo:.6g}..{hi:.6g} rad/s over this step" if lo != hi else
                    f"the shaft speed {lo:.6g} rad/s")
            if self.outside_grid == ERROR:
                raise GeorotorError("phi_dot", f"{what} is outside the model's bearing "
                                    f"coefficient grid {self.grid_text} (outside_grid = "
                                    f"'error'; 'hold' holds the end values)")
            if not self._warned:
                self._warned = True
                self.notes.append(f"{what} at t = {self.t:.6g} s is outside the model's "
                                  f"bearing coefficient grid {self.grid_text}: K(W) and C(W) "
                                  "are held at the end values there (warned once; "
                                  "outside_grid = 'error' refuses such a step)")
        return pc.locate(W0), pc.locate(W1)

    def advance_valid(self, H: float, F: list[float], phi: float = 0.0, phi_dot: float = 0.0,
                      phi_ddot: float = 0.0) -> np.ndarray:
        """One communication step H, drive inputs at its start (module doc); inputs known to
        be finite (RotorModel.advance checks them). Atomic: nothing changes on an error."""
        a = phi_ddot
        if a != 0.0 and self.Ksdt is None:
            raise self.no_ksdt(a)
        W1 = phi_dot + a * H
        ja, jb = self._check_speeds(phi_dot, W1)
        last = self._last
        if H == last[0] and a == last[1] and ja == last[2]:  # a ramp: the same as before
            _, _, _, N, hs, pl, W_ok = last
        else:
            N, hs, pl, W_ok = self._prepare(H, a, ja)
        Wmax = abs(phi_dot) if abs(phi_dot) >= abs(W1) else abs(W1)
        if Wmax > W_ok:
            self.check_work(N, hs, Wmax, self.rate(Wmax, a), self._cond_max)
        (n, qf, wf, b, w, q, held, Kd, csr, ip, ix, ncol, Md, nMd, copyto, negative, add,
         divide, cos, sin) = self._ctx
        x0 = self.x
        if x0 is self._synced:  # q and held (+-p) are still this step's start
            sign = self._sign
        else:
            q[:] = x0[:n]
            held[:] = x0[n:]  # +-p: the sign flips every substep (p1 = Md w - p, no negation)
            sign = True
        self._synced = None  # the buffers change now (an error below leaves them stale)
        half = 0.5 * hs
        for j in range(self._nforce):
            qf[n + 2 + j] = half * F[j]
        hme = half * self.me
        ph0 = phi + self.phase
        j = ja
        Kb, Ksl = self._Kdj[j]
        pencil = pl.kernel
        if pencil is not None:
            Ydot, hTdot, inv_c, inv_r, y, yc, yr, tc, tr, nr = pencil
        for k in range(N):
            tm = (k + 0.5) * hs
            W = phi_dot + a * tm
            ang = ph0 + phi_dot * tm + 0.5 * a * tm * tm
            cs, sn = cos(ang), sin(ang)
            W2 = W * W
            qf[n] = hme * (W2 * cs + a * sn)
            qf[n + 1] = hme * (W2 * sn - a * cs)
            if ja != jb:  # the step crosses grid speeds: the interval of each substep
                jk = self.pieces.locate(W)
                if jk != j:
                    j = jk
                    Kb, Ksl = self._Kdj[j]
                    pl = self.plan(hs, j)
                    pencil = pl.kernel
                    if pencil is not None:
                        Ydot, hTdot, inv_c, inv_r, y, yc, yr, tc, tr, nr = pencil
            if Ksl is None:
                Kdj = Kb
            else:
                np.multiply(Ksl, W, out=Kd)
                Kd += Kb
                Kdj = Kd
            if sign:
                copyto(b, held)
            else:
                negative(held, out=b)
            csr(n, ncol, ip, ix, Kdj, qf, b)  # b = p - (hs/2 K(W) + sigma Ksdt) q + hs/2 u
            if pencil is not None:  # w = hs v_m = hs T (I + W Lambda)^-1 T^-1 S0^-1 b
                Ydot(b, out=y)
                divide(yc, add(inv_c, W, out=tc), out=yc)
                if nr:
                    divide(yr, add(inv_r, W, out=tr), out=yr)
                hTdot(y, out=w)
            else:
                np.multiply(pl.solve(W, b), hs, out=w)
            q += w
            # p1 = Md w - p, Md = 2 M / hs - sigma Ksdt: held (= +-p) takes -+Md w
            csr(n, ncol, ip, ix, nMd if sign else Md, wf, held)
            sign = not sign
        x = np.empty(2 * n)
        if sign:
            x[n:] = held
        else:
            negative(held, out=x[n:])
        x[:n] = q
        self.commit(x, F, H, W1)
        self._synced, self._sign = x, sign
        return x

    def no_ksdt(self, a: float) -> GeorotorError:
        """The error of a step with phi_ddot = a != 0 on a model without Ksdt."""
        return GeorotorError("phi_ddot", f"phi_ddot = {a:g} rad/s2: a run-up needs the "
                             "model's Ksdt (the stiffness multiplying the angular "
                             "acceleration, key 'Ksdt' of the .npz), which this model does "
                             "not have")

    def commit(self, x: np.ndarray, F: list[float], H: float, W1: float) -> None:
        """Make x the state at t + H (speed W1), the step before it kept for undo; refused
        (nothing changes) when x is not finite."""
        norm = math.sqrt(float(x.dot(x)))  # (inf on overflow: not bounded)
        bounded = norm <= self._x_cert
        if not bounded and not np.all(np.isfinite(x)):
            raise NonFiniteError("state", "q, p would not be finite after this step")
        self._undo = (self.x, self._xl, self.t, self._F_prev, self._t_prev, self.bounded,
                      self.norm, self.W)
        self.x, self._xl, self.bounded, self.norm = x, None, bounded, norm
        self._F_prev, self._t_prev = F, self.t
        self.t += H
        self.W = W1
