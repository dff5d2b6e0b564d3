"""Higher-order run-up methods: the commutator-free Magnus method of order 4 with the diagonal
Pade (2,2) approximant of each exponential, and its sixth-order composition (issue 22), as
data and one engine.

The run-up equation is :mod:`georotor.rotor.runup`'s (read its module doc first):

    M q'' + (C(W) + W G) q' + (K(W) + W' Ksdt) q = F(t),   x = (q, p), p = M q'

a non-autonomous linear system x' = A(t) x + f(t), A(t) = A(W(t), W'(t)), the seed paper's
setting. Within a communication step the drive is W(t) = phi_dot + a t, a = phi_ddot constant.

The extended phase space (the forcing as states)
------------------------------------------------
The unbalance me (W^2 cos(phi + ph) + a sin(phi + ph), W^2 sin(phi + ph) - a cos(phi + ph)) is
not a polynomial in t; with u = (cos(phi + ph), sin(phi + ph)), u' = W J u (J the rotation
generator [[0, -1], [1, 0]]) it is F_u(W, a) u, a coupling linear in u. The held force inputs
are a constant column times a state s = 1. The extended matrix

    Aext(t) = [[A(W, a), F_u(W, a), F_ext], [0, W J, 0], [0, 0, 0]]

is block upper triangular, and the run-up is the homogeneous linear system y' = Aext(t) y,
y = (q, p, u, s). u is reset from the drive inputs (phi) at every communication point (the
master's angle; within the step it is carried as a state).

The methods (:data:`RUNUP_METHODS`: a row each)
-----------------------------------------------
``runup-midpoint`` (order 2): :class:`georotor.rotor.runup.RunupModel`'s kick o midpoint o
kick, unchanged (the default).

``runup-4`` (order 4): the commutator-free Magnus method CF4 of Blanes & Moan 2006 ("Fourth-
and sixth-order commutator-free Magnus integrators for linear and non-linear dynamical
systems", Appl. Numer. Math. 56 (2006), their fourth-order method of two exponentials):
with the Gauss points
t_1,2 = t_n + (1/2 -+ sqrt(3)/6) h and A_i = Aext(t_i),

    Psi_h = exp(h (a1 A_1 + a2 A_2)) exp(h (a2 A_1 + a1 A_2)),  a1,2 = 1/4 -+ sqrt(3)/6,

the right factor acting first (the order test, tests/test_runup_high.py, confirms 4 for this
ordering). Within a substep A is affine in W and W affine in t, so each factor is
exp((h/2) Aext) at an effective speed W_eff = 2 (w1 W_1 + w2 W_2) (w the factor's weights)
with the W' Ksdt term inside A (a constant a: no kick, which limits runup-midpoint to order
2) and the unbalance coupling's W^2 replaced by 2 (w1 W_1^2 + w2 W_2^2) (a matrix
combination: it needs no pencil). Both factors have the positive length h/2 (a1 + a2 = 1/2):
no step backwards in time, unlike compositions with negative substeps (triple jump, Suzuki)
or Richardson extrapolation, whose implicit sub-steps have poles on the stiff overdamped modes
(real eigenvalues to -7.3e6 1/s on rotor_example_with_damping).

Each exponential is replaced by the diagonal Pade (2,2) approximant (:data:`PADE22`)

    R(z) = (1 + z/2 + z^2/12) / (1 - z/2 + z^2/12) = 1 + 2 Re[rho (1 - z/c)^-1],
    c = 3 + i sqrt(3), rho = 2 sqrt(3) i

(the denominator's roots are 3 +- i sqrt(3); partial fractions give the residue), so a factor
costs ONE complex solve (I - tau Aext) y = x with tau = (h/2)/c; R(z) x = x + 2 Re(rho y)
for real x. R is the stability function of the 2-stage Gauss-Legendre method: A-stable
(|R(z)| < 1 for Re z < 0: damped modes never grow, however stiff), |R(iy)| = 1, R(-z) R(z)
= 1, local error O(z^5). Not L-stable: R(z) -> 1 as z -> -inf, so a mode far stiffer than
1/h decays slowly per step (the midpoint's R -> -1 likewise; neither damps it as the flow
does); its share of a run-up's response is the quasi-static one, which both follow.

The solve in second-order form, and the pencil
-----------------------------------------------
Block back substitution: s, then u: (I - tau W_eff J) y_u = u (2 x 2), then with
K' = K(W_eff) + a Ksdt, g = F_u y_u + F_ext s, y_q = q + tau y_v, y_p = M y_v:

    S_tau(W_eff) y_v = p - tau K' q + tau g,
    S_tau(W) = M + tau (C(W) + W G) + tau^2 (K(W) + a Ksdt),

runup.py's S(W) with hs/2 replaced by the complex tau. On grid interval j it is
S0 + W B, S0 = M + tau Cb_j + tau^2 (Kb_j + a Ksdt), B = tau (G + Cs_j) + tau^2 Ks_j: one
complex eigen-decomposition S0^-1 B = T Lambda T^-1 (:func:`make_complex_pencil`) per
(substep, a, interval, factor length), built once and cached, gives S_tau(W)^-1 = T (I + W
Lambda)^-1 T^-1 S0^-1 for every W. S0 and B depend on the factor's length (tau), not on its
node weights: CF4's two factors have the same length h/2, so they share one pencil and its
operators (only W_eff and the W^2 weights differ). The pencil depends on a (the W' Ksdt term
is inside the solve; runup-midpoint's kicks keep it out). A step whose acceleration has held
for PENCIL_AFTER steps in a row (a ramp, a segment of SpeedProfile's table) takes the pencils
at its own a, built once. A step whose acceleration is new (a drive from a master's model
changes it at every step) keeps the pencils it has, at a_pencil, and completes each solve by a
fixed-point iteration on da = a - a_pencil (:meth:`HighOrderRunup._correct`: w = v0 + c tau d
(P w), P = Y Ksdt T, one complex n x n product an iterate, P made once per pencil). The correction
is of order |tau^2 da| ||S^-1 Ksdt|| against the solution, so a few iterates settle it to
rounding; one that does not settle in ITER_MAX takes the pencils at a. Both are the method's
map to rounding, and such a profile makes no eigen-decomposition a step. Which path a step
takes depends on the state (a_pencil, the last step's a and for how many steps it held: in
get_state) and its inputs only: a state continues bit-identically in a fresh instance.

Grid speeds: K(W), C(W) have a kink at each grid speed, and a substep across one would lose
the order (the quadrature of a kinked integrand). A substep that W crosses a grid speed in
(exactly known for constant a: t = (g - W0)/a) is cut there (:meth:`HighOrderRunup.
crossings`); each piece lies within one interval and is stepped by the reference form
:meth:`HighOrderRunup._factor_dense` (dense complex solves: the pieces' odd lengths would each
need pencils of their own, for a few substeps of a run).

What runup-4 keeps (in exact arithmetic; tests/test_runup_high.py checks each from the states)
---------------------------------------------------------------------------------------------
1. The discrete energy balance to the method's order: E(x_n+1; W_n+1) - E(x_n; W_n) equals
   the integral of dE/dt = v^T F - v^T Csym v - v^T Kskew q - a v^T Ksdt q
   + (a/2) q^T (dKsym/dW) q along the step up to O(h^5) a step, O(h^4) over a run (not
   term by term, as runup-midpoint keeps it).
2. Symmetry: Psi_-h(t_n+1) Psi_h(t_n) = I on the extended state (the Gauss points swap under
   h -> -h and R(-Z) R(Z) = I for each factor).
3. At constant speed (a = 0) both factors are R(h/2 Aext(W)): Psi_h = R(h/2 A)^2, the
   2-stage Gauss-Legendre method applied twice at h/2. It keeps every quadratic invariant of
   the flow, so the energy of the undamped, symmetric-K gyroscopic rotor (the gyroscopic
   term does no work) to rounding, and it is symplectic there.
4. A-stability in every factor: the overdamped stiff modes decay at any h.
Not kept: runup-midpoint's term-by-term energy identity (runup-4's balance has an O(h^5)
defect a step), and no two-form during a run-up (runup.py: neither does the flow with ROSS's
Ksdt).

runup-6 (order 6): runup-4 composed, Suzuki's five substeps
------------------------------------------------------------
``runup-6`` is runup-4's substep Psi at the stages g h, g h, (1 - 4 g) h, g h, g h (from t_n
on, each from where the last ended), g = 1/(4 - 4^(1/5)) = 0.3731, 1 - 4 g = -0.4923
(:data:`SUZUKI6`: Suzuki 1990's fractal step for a symmetric method of order 4). The two
routes to order 6 the issue names, and why this one:

* Blanes & Moan 2006's sixth-order commutator-free method (their six exponentials at the
  three Gauss points; the row sums of its coefficients, checked in the public tables that
  copy it, are 0.16, -0.2274, 0.5674, 0.5674, -0.2274, 0.16) has two factors of NEGATIVE
  length -0.2274 h too, as do the other known sixth-order commutator-free methods (Alvermann
  & Fehske 2011's CF6:5 has -0.095 h); each factor then needs an order-6 approximant of
  exp, the Pade (3,3) R33(z) = P(z)/P(-z), P(z) = 1 + z/2 + z^2/10 + z^3/120, whose
  denominator has the real root z = 4.6444 (and 3.6778 +- 3.5088 i). On a factor of length
  -0.2274 h, R33(-0.2274 h lambda) has its pole at h lambda = -4.6444 / 0.2274 = -20.4: on the
  negative real axis, so on rotor_example_with_damping's overdamped modes (real eigenvalues
  from -7.3e6 1/s up) the solve is singular at some h (h = 2.8e-6 s for the stiffest), and
  near it the step amplifies without bound.
* The composition of runup-4 (this row): Pade (2,2)'s poles are complex (3 +- i sqrt(3)), so
  the negative stage is never singular on a real eigenvalue; the map at constant speed,
  R6(z) = prod_stages R22(g z / 2)^2, has |R6(x)| <= 1 on the whole negative real axis (the
  positive stages' damping outweighs the negative stage's growth, at most R22(sqrt(12)) =
  13.9 per factor), so overdamped modes never grow. Its poles z = 2 c / (1 - 4 g) = -12.19 +-
  7.04 i lie on the rays of damping ratio sqrt(3)/2 = 0.86603: |R6| > 1 only in a sliver
  around them, about 1e-4 wide in damping ratio and 0.1 % in |h lambda| about 14.07 (none
  on the rays of damping ratio 0.8659 and 0.8662 nor on the real axis: tests/
  test_runup_six.py): NOT A-stable, and a mode in the sliver grows at that h. The stored
  models' modes are not there: rotor_example_with_damping's complex eigenvalues stay at
  least 0.06 in damping ratio away (25 speeds across its grid), compressor_example's come
  within 0.003 (30 times the sliver's width).
  Suzuki's stages stay inside the substep (0, 0.373, 0.746, 0.254, 0.627, 1 of it): the
  speed goes back within the step (from 0.746 to 0.254) but never leaves [W_n, W_n+1], so
  the grid-speed cuts carry over (a cut piece is composed as a whole, its stages inside it)
  and W stays in the range the step's inputs checked. Yoshida's triple jump (g = 1/(2 -
  2^(1/5)) = 1.175, -1.349) leaves the step (to 1.175 h and back to -0.175 h), through
  speeds below W_n (below zero at a start from rest), and its sliver of growth is 100 times
  wider (damping ratios 0.863 to 0.869).

Each stage length gets its own pencil (two lengths: g h and (1 - 4 g) h, its two factors
sharing it: two complex eigen-decompositions per (substep, a, interval), built once and
cached); a
substep costs five of runup-4's. What runup-6 keeps (in exact arithmetic; tests/
test_runup_six.py checks each from the states): symmetry (a palindrome of symmetric stages:
Psi_-h(t_n+1) Psi_h(t_n) = I); at constant speed a product of Gauss-Legendre steps, so the
undamped rotor's energy to rounding and symplecticity; |R6| <= 1 on the real axis (the stiff
overdamped modes decay at any h) and off the sliver above; order 6, also across grid speeds.
Not kept: A-stability (the sliver), algebraic stability (it needs positive weights: no
energy inequality a step with damping), and runup-4's energy balance to O(h^4) becomes one to O(h^6)
only as the states are accurate (no separate identity; a sixth-order quadrature of dE/dt
over the states errs as much as the method on the tested runs, so it is not tested apart).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..core.cache import LRU, memory_budget
from ..core.tableaus import stage_offsets, suzuki
from ..errors import GeorotorError
from .model import CACHE_SIZE, STEP_MAP_SHARE
from .runup import HOLD, PENCIL_COND_MAX, RunupModel, SpeedPieces
from .sparse import DENSE_MAX_STATES

SQRT3 = math.sqrt(3.0)


@dataclass(frozen=True)
class RationalApproximant:
    """R(z) = r0 + sum_k 2 Re[rho_k (1 - z/c_k)^-1] (a real rational function with complex
    conjugate pole pairs c_k, cbar_k, written by one pole of each pair)."""

    name: str
    r0: float
    poles: tuple[complex, ...]
    residues: tuple[complex, ...]

    def __call__(self, z: complex) -> complex:
        """R(z) from the partial fractions (complex z)."""
        return self.r0 + sum(r / (1 - z / c) + r.conjugate() / (1 - z / c.conjugate())
                             for r, c in zip(self.residues, self.poles))


# Pade (2,2): (1 + z/2 + z^2/12) / (1 - z/2 + z^2/12); denominator (1 - z/c)(1 - z/cbar),
# c = 3 + i sqrt(3) (c cbar = 12, 1/c + 1/cbar = 1/2); R(z) - 1 = z / ((1 - z/c)(1 - z/cbar))
# = rho/(1 - z/c) + rhobar/(1 - z/cbar) with rho = c cbar / (cbar - c) = 12 / (-2 sqrt(3) i)
# = 2 sqrt(3) i (rho + rhobar = 0 = R(0) - 1).
PADE22 = RationalApproximant("pade22", 1.0, (complex(3.0, SQRT3),), (complex(0.0, 2 * SQRT3),))


# The acceleration's iteration (HighOrderRunup._correct): an iterate that moves w by at most
# ITER_TOL of it has settled to rounding (its entries change in the last bits or not at all: the
# correction is |tau^2 da| ||S_p^-1 Ksdt|| of w, and w0 + it rounds to w0's last bits). Each
# iterate shrinks the move by that factor, so ITER_MAX iterates settle it from a move of w's
# size when the factor is below 1e-2 (1e-16 after 8); a slower one is a large change of
# acceleration, which takes pencils of its own at once (HighOrderRunup.advance_valid).
ITER_TOL = 4 * np.finfo(float).eps
ITER_MAX = 8
# An acceleration that holds for this many steps in a row gets pencils of its own (a ramp, a
# table's segment: many steps, over which the eigen-decomposition pays for the iterations it
# saves); two equal ones in a row occur in a sampled smooth profile (symmetric samples of a
# wobble) without a segment behind them.
PENCIL_AFTER = 3
_NO_ACCEL = (None, None, 0)  # (a_pencil, a_last, repeats) before any step


class _NoConvergence(Exception):
    """The acceleration's iteration did not settle (HighOrderRunup._correct)."""


@dataclass(frozen=True)
class RunupMethod:
    """A run-up method: ``nodes`` (fractions of the substep where A is sampled), ``factors``
    (the weights of each factor over the nodes, in the order they act; each factor is
    R(h * sum_i w_i A(t_i))), the approximant of exp, the claimed ``order`` and what the
    method keeps (module doc)."""

    name: str
    order: int
    nodes: tuple[float, ...]
    factors: tuple[tuple[float, ...], ...]
    approximant: RationalApproximant | None
    keeps: str
    composition: tuple[float, ...] = (1.0,)

    @property
    def stages(self) -> tuple[tuple[float, float], ...]:
        """(offset, fraction) of each composed substep within the substep, in order."""
        return stage_offsets(self.composition)


# Suzuki's fractal composition of the symmetric runup-4 (p = 4): order 6 (core.tableaus.suzuki)
SUZUKI6 = suzuki((1.0,), 4)

_A1, _A2 = 0.25 - SQRT3 / 6, 0.25 + SQRT3 / 6  # Blanes & Moan 2006, CF4
RUNUP_METHODS: dict[str, RunupMethod] = {m.name: m for m in (
    RunupMethod("runup-midpoint", 2, (0.5,), (), None,
                "the discrete energy balance term by term (exactly); symmetric; at constant "
                "speed the implicit midpoint (quadratic invariants, symplectic); A-stable"),
    RunupMethod("runup-4", 4, (0.5 - SQRT3 / 6, 0.5 + SQRT3 / 6), ((_A2, _A1), (_A1, _A2)),
                PADE22,
                "the discrete energy balance to O(h^4); symmetric; at constant speed "
                "2-stage Gauss-Legendre at h/2 twice (quadratic invariants, symplectic); "
                "A-stable"),
    RunupMethod("runup-6", 6, (0.5 - SQRT3 / 6, 0.5 + SQRT3 / 6), ((_A2, _A1), (_A1, _A2)),
                PADE22,
                "symmetric; at constant speed a composition of Gauss-Legendre steps "
                "(quadratic invariants, symplectic); |R| <= 1 on the real axis and off a "
                "sliver of the left half-plane (not A-stable); the energy balance only as "
                "accurate as the states (O(h^6))",
                SUZUKI6),
)}


def get_runup_method(name: str) -> RunupMethod:
    try:
        return RUNUP_METHODS[name]
    except KeyError:
        raise GeorotorError("method", f"unknown run-up method {name!r}; known: "
                            f"{', '.join(RUNUP_METHODS)}") from None


# --- the complex pencil ----------------------------------------------------------------------
class ComplexPencil:
    """S(W)^-1 = T (I + W Lambda)^-1 Y, Y = T^-1 S0^-1 (complex S0, B)."""

    def __init__(self, T: np.ndarray, Y: np.ndarray, lam: np.ndarray, cond: float) -> None:
        self.T, self.Y, self.lam, self.cond = T, Y, lam, cond
        self.P: np.ndarray | None = None  # Y Ksdt T (:meth:`coupling`)

    def coupling(self, Ksdt: np.ndarray) -> np.ndarray:
        """P = Y Ksdt T: the W' Ksdt term of the solve in the eigenbasis, made at its first use
        (an acceleration other than the pencil's: HighOrderRunup._correct) and kept."""
        if self.P is None:
            self.P = self.Y @ (Ksdt @ self.T)
        return self.P

    def solve(self, W: float, b: np.ndarray) -> np.ndarray:
        return self.T @ ((self.Y @ b) / (1.0 + W * self.lam))


def null_space(B: np.ndarray) -> np.ndarray:
    """An orthonormal basis of B's null space (columns) from its SVD: a singular value below
    n eps of the largest is zero to working precision (runup.make_pencil's rule)."""
    n = B.shape[0]
    _, s, Vh = np.linalg.svd(B)
    smax = float(s.max()) if s.size else 0.0
    return Vh[s <= n * np.finfo(float).eps * smax].conj().T if smax > 0 else np.eye(n)


def make_complex_pencil(S0: np.ndarray, B: np.ndarray, null: np.ndarray | None = None
                        ) -> ComplexPencil | None:
    """The decomposition of S0^-1 B (complex), or None when it cannot be used (defective or ill
    conditioned: cond(T) > PENCIL_COND_MAX, runup.py's limit). B's null space (eigenvalue 0,
    a multiple one: G and the speed slopes act on few dofs) is taken as an orthonormal basis
    (``null``, else :func:`null_space` of B), as runup.make_pencil does (eig's vectors of a
    multiple eigenvalue may be nearly dependent)."""
    n = S0.shape[0]
    lu = sla.lu_factor(S0)
    A = sla.lu_solve(lu, B)
    null = null_space(B) if null is None else null
    n0 = null.shape[1]
    lam, V = np.linalg.eig(A)
    keep = np.sort(np.argsort(np.abs(lam), kind="stable")[n0:])
    T = np.column_stack([V[:, keep], null]) if n0 else V
    lam = np.concatenate([lam[keep], np.zeros(n0)])
    cond = float(np.linalg.cond(T))
    if not cond <= PENCIL_COND_MAX:
        return None
    Y = np.linalg.solve(T, sla.lu_solve(lu, np.eye(n, dtype=complex)))
    return ComplexPencil(T, Y, lam, cond)


# --- the engine --------------------------------------------------------------------------------
class _Factor:
    """One factor R(hf Aext(W_eff)) on grid interval j for (substep, a), folded into real
    operators on the buffer e = [q, p, Re g_x, Im g_x, Re g_y, Im g_y, F, W q] (g the
    unbalance coupling F_u y_u, complex; W q used only when the interval has a slope Ks):

        z = Yr e (z complex, stored interleaved),  z[:nk] /= (1/lam + W),  (q, p) += Tr z

    Yr: the real form of Lambda^-1 Y [-tau K', I, tau b_x, i tau b_x, tau b_y, i tau b_y,
    tau B_F, -tau Ks] (rows of the nk nonzero eigenvalues scaled by 1/lam: the null space's
    rows are not divided), Tr: the real form of Re(2 rho [tau T; M T] .). ``ceff``: W_eff =
    W(t0 + ceff hs); ``wts``: the node weights of the W^2 combination (sum 1)."""

    def __init__(self, hf: float, ap: RationalApproximant, ceff: float, wts: tuple[float, ...],
                 pencil: ComplexPencil | None, M: np.ndarray, Kb: np.ndarray,
                 Ks: np.ndarray | None, Bq: np.ndarray) -> None:
        tau, rho = hf / ap.poles[0], ap.residues[0]
        self.tau, self.rho, self.r0, self.ceff, self.wts = tau, rho, ap.r0, ceff, wts
        self.pencil = pencil
        self.nbytes = 0
        if pencil is None:
            return
        n = M.shape[0]
        Y, T, lam = pencil.Y, pencil.T, pencil.lam
        nk = int(np.count_nonzero(lam))  # make_complex_pencil puts the null space last
        bx, by, BF = Bq[:, 0], Bq[:, 1], Bq[:, 2:]
        cols = [-tau * (Y @ Kb), Y, tau * (Y @ bx)[:, None], 1j * tau * (Y @ bx)[:, None],
                tau * (Y @ by)[:, None], 1j * tau * (Y @ by)[:, None], tau * (Y @ BF)]
        cols += [] if Ks is None else [-tau * (Y @ Ks)]
        Yc = np.hstack(cols)
        Yc[:nk] /= lam[:nk, None]
        self.Yr = np.empty((2 * n, Yc.shape[1]))
        self.Yr[0::2], self.Yr[1::2] = Yc.real, Yc.imag
        Tc = 2 * rho * np.vstack([tau * T, M @ T])
        self.Tr = np.empty((2 * n, 2 * n))
        self.Tr[:, 0::2], self.Tr[:, 1::2] = Tc.real, -Tc.imag
        self.ilam = 1.0 / lam[:nk]
        self.nk = nk
        self.slope = Ks is not None
        # what the cache holds for it: the operators, the pencil's T and Y, and its P once an
        # acceleration other than the pencil's needs it (ComplexPencil.coupling: T's size)
        self.nbytes = self.Yr.nbytes + self.Tr.nbytes + 2 * T.nbytes + Y.nbytes

    def reweighted(self, ceff: float, wts: tuple[float, ...]) -> _Factor:
        """This factor's operators (shared, not copied) with other node weights: a factor of
        the same length (the operators depend on the length alone)."""
        f = copy.copy(self)
        f.ceff, f.wts = ceff, wts
        return f

    def kernel(self, z: np.ndarray, tc: np.ndarray) -> tuple:
        """What the stepper's loop reads, with views of the model's buffers z and tc."""
        return (self.Yr, self.Tr, self.ilam, z[: self.nk], tc[: self.nk], self.tau,
                2 * self.rho, self.ceff, self.wts, self.slope, self.pencil)


def _factors_nbytes(factors: tuple[_Factor, ...]) -> int:
    """The memory a cached tuple of factors holds (shared operators counted once)."""
    return sum({id(f.Yr): f.nbytes for f in factors if f.nbytes}.values())


class HighOrderRunup(RunupModel):
    """The run-up equation stepped by a :data:`RUNUP_METHODS` row with an approximant
    (runup-4): RunupModel's interface, state, checks and limits; only the substep differs.
    ``method``: the row's name. Dense n x n operators (two real products a factor): for models
    up to runup.choose_solver's pencil size; :meth:`_factor_dense` is the reference form of a
    factor (a dense complex solve)."""

    def __init__(self, system, pieces: SpeedPieces, Ksdt: np.ndarray | None, h: float,
                 unbalance: tuple[int, int], force: tuple[int, ...], me: float = 0.0,
                 phase: float = 0.0, outside_grid: str = HOLD, W0: float = 0.0,
                 grid_text: str = "", method: str = "runup-4") -> None:
        m = get_runup_method(method)
        if m.approximant is None:
            raise GeorotorError("method", f"{method!r} is RunupModel's own scheme; "
                                "HighOrderRunup steps the rows with an approximant")
        if 2 * system.ndof > DENSE_MAX_STATES:
            raise GeorotorError("method", f"{method!r} keeps dense ndof x ndof operators, up "
                                f"to {DENSE_MAX_STATES // 2} dofs; this model has "
                                f"{system.ndof}: take 'midpoint' (runup-midpoint, banded)")
        # (a_pencil, a_last, repeats): the acceleration of the pencils the plan path steps
        # with, the last step's and for how many steps in a row it was (state: they choose the
        # path, :meth:`advance_valid`)
        self._accel: tuple = _NO_ACCEL
        super().__init__(system, pieces, Ksdt, h, unbalance, force, me, phase, outside_grid,
                         W0, grid_text)
        self.runup_method = m
        n = self.system.ndof
        self._Ksdt = np.zeros((n, n)) if self.Ksdt is None else np.asarray(self.Ksdt, float)
        nu = 2 + len(force)
        self._Bq = np.zeros((n, nu))
        self._Bq[unbalance[0], 0] = self._Bq[unbalance[1], 1] = 1.0
        for j, dof in enumerate(force):
            self._Bq[dof, 2 + j] = 1.0
        self._factors: LRU = LRU(CACHE_SIZE, STEP_MAP_SHARE * memory_budget(), _factors_nbytes)
        self._fcond = 1.0
        self._nulls: dict[int, np.ndarray] = {}  # per grid interval (:meth:`_null`)
        # the buffers of the fast path: e = [q, p, g (4), F, W q], z (complex, interleaved)
        self._e = np.zeros(3 * n + 4 + len(force))
        self._nf = len(force)
        self._zf = np.zeros(2 * n)
        self._z = self._zf.view(complex)
        self._dx = np.zeros(2 * n)
        self._tc = np.zeros(n, complex)
        self._ctx = None  # (RunupModel's fast-path buffers: not used here)
        ap = m.approximant
        # the loop below takes R(z) = 1 + 2 Re[rho (1 - z/c)^-1] with Re rho = 0 (Pade (2,2)):
        # other approximants take the reference form (_factor_dense)
        self._fast = ap.r0 == 1.0 and len(ap.poles) == 1 and ap.residues[0].real == 0.0
        e = self._e
        # views of e for the hot path: (q, p), g as two complex numbers, q, W q, e without W q
        self._views = (e[: 2 * n], e[2 * n: 2 * n + 4].view(complex), e[:n], e[e.size - n:],
                       e[: e.size - n])
        # the last step's (H, pencils' acceleration, interval, acceleration, N, hs, plan,
        # W_ok): a ramp's steps repeat it, as do a varying acceleration's (but for W_ok)
        self._hot: tuple = (math.nan,) * 8
        self._Wc = np.zeros((), complex)
        # the buffers of the acceleration's iteration (:meth:`_correct`): v0, c d, an iterate,
        # Ksdt q
        self._v0, self._cd = np.zeros(n, complex), np.zeros(n, complex)
        self._wk, self._kq = np.zeros(n, complex), np.zeros(n)

    def factors(self, hs: float, a: float, j: int) -> tuple[_Factor, ...]:
        """The factors of a substep hs at acceleration a on interval j (cached)."""
        key = (hs, a, j)
        got = self._factors.get(key)
        if got is None:
            m = self.runup_method
            Kb, Ks, Cb, Cs = self.pieces.piece(j)
            sys = self.system
            Kb = Kb + a * self._Ksdt
            slope = Ks if np.any(Ks) else None
            out = []
            # a factor's pencil and operators depend on its length alone, not on its node
            # weights: factors of equal length (CF4's two, a1 + a2 = 1/2 each) share them
            built: dict[float, _Factor] = {}
            for wts in m.factors:
                wsum = sum(wts)
                hf = hs * wsum
                c = tuple(w / wsum for w in wts)
                ceff = sum(ci * ti for ci, ti in zip(c, m.nodes))
                if hf in built:
                    out.append(built[hf].reweighted(ceff, c))
                    continue
                tau = hf / m.approximant.poles[0]
                S0 = sys.M + tau * Cb + tau * tau * Kb
                B = tau * (sys.G + Cs) + tau * tau * Ks
                pencil = make_complex_pencil(S0, B, None if slope is not None else
                                             self._null(j, sys.G + Cs))
                if pencil is not None:
                    self._fcond = max(self._fcond, pencil.cond)
                built[hf] = _Factor(hf, m.approximant, ceff, c, pencil, sys.M, Kb, slope,
                                    self._Bq)
                out.append(built[hf])
            got = self._factors.put(key, tuple(out))
        return got

    def _null(self, j: int, GC: np.ndarray) -> np.ndarray:
        """The null space of B = tau (G + Cs_j) on an interval without a stiffness slope: that
        of the real G + Cs_j whatever tau (so one real SVD per interval, for every substep
        length and acceleration)."""
        got = self._nulls.get(j)
        if got is None:
            got = self._nulls[j] = null_space(GC)
        return got

    def stage_factors(self, hs: float, a: float, j: int) -> list[tuple[_Factor, ...]]:
        """The factors of each stage of a substep hs (one stage but for a composed row; the
        stages of equal length share theirs: runup-6's five stages have two lengths, so two
        pencils per (substep, a, interval), each built once)."""
        return [self.factors(g * hs, a, j) for _, g in self.runup_method.stages]

    def _factor_dense(self, x: np.ndarray, u: np.ndarray, F: np.ndarray, hf: float,
                      wts: tuple[float, ...], Ws: list[float], a: float) -> tuple[np.ndarray,
                                                                                 np.ndarray]:
        """One factor R(hf Aext_eff) by dense complex solves (the reference form; used when
        the Gauss speeds lie on different grid intervals or T is ill conditioned), with
        Aext_eff = sum_i (w_i / sum w) Aext(t_i): K, C, W and W^2 so combined."""
        n = self.system.ndof
        sys = self.system
        ap = self.runup_method.approximant
        wsum = sum(wts)
        c = [w / wsum for w in wts]
        Weff = sum(ci * W for ci, W in zip(c, Ws))
        W2eff = sum(ci * W * W for ci, W in zip(c, Ws))
        K = sum(ci * self.pieces.K(W) for ci, W in zip(c, Ws)) + a * self._Ksdt
        C = sum(ci * self.pieces.C(W) for ci, W in zip(c, Ws))
        q, p = x[:n], x[n:]
        J = np.array([[0.0, -1.0], [1.0, 0.0]])
        out_x, out_u = ap.r0 * x, ap.r0 * u
        for rho, pole in zip(ap.residues, ap.poles):
            tau = hf / pole
            yu = np.linalg.solve(np.eye(2) - tau * Weff * J, u.astype(complex))
            me = self.me
            g = self._Bq @ np.concatenate([[me * (W2eff * yu[0] + a * yu[1]),
                                            me * (W2eff * yu[1] - a * yu[0])], F])
            S = sys.M + tau * (C + Weff * sys.G) + tau * tau * K
            yv = np.linalg.solve(S, p - tau * (K @ q) + tau * g)
            y = np.concatenate([q + tau * yv, sys.M @ yv])
            out_x = out_x + 2 * (rho * y).real
            out_u = out_u + 2 * (rho * yu).real
        return out_x, out_u

    def _substep(self, u0: float, u1: float, t0: float, hs: float, W0: float, a: float,
                 F: np.ndarray, dense: bool = False) -> tuple[float, float]:
        """One substep from local time t0 (speed W0 + a t) on the buffer e (q, p in e[:2n]
        before and after); returns u. hs may be negative (the symmetry test steps back).
        ``dense``: by the reference form (a piece of odd length, between grid crossings).
        A composed row (runup-6) is its base substep at each stage's offset and length."""
        for off, g in self.runup_method.stages:
            u0, u1 = self._base_substep(u0, u1, t0 + off * hs, g * hs, W0, a, F, dense)
        return u0, u1

    def _base_substep(self, u0: float, u1: float, t0: float, hs: float, W0: float, a: float,
                      F: np.ndarray, dense: bool = False) -> tuple[float, float]:
        """One substep of the row's factors (CF4) from t0 over hs (:meth:`_substep`'s)."""
        m = self.runup_method
        n = self.system.ndof
        e, zf, z, dx, tc = self._e, self._zf, self._z, self._dx, self._tc
        Ws = [W0 + a * (t0 + ci * hs) for ci in m.nodes]
        js = {self.pieces.locate(W) for W in Ws}
        fs = self.factors(hs, a, js.pop()) if len(js) == 1 and not dense else None
        me = self.me
        for k, wts in enumerate(m.factors):
            f = None if fs is None else fs[k]
            if f is None or f.pencil is None:  # the reference form
                x, u = self._factor_dense(e[: 2 * n].copy(), np.array([u0, u1]), F,
                                          hs * sum(wts), wts, Ws, a)
                e[: 2 * n] = x
                u0, u1 = float(u[0]), float(u[1])
                continue
            W = W0 + a * (t0 + f.ceff * hs)
            W2 = sum(c * Wi * Wi for c, Wi in zip(f.wts, Ws))
            # (I - tau W J) y_u = u, J = [[0, -1], [1, 0]]
            tw = f.tau * W
            d = 1.0 + tw * tw
            y0, y1 = (u0 - tw * u1) / d, (u1 + tw * u0) / d
            gx, gy = me * (W2 * y0 + a * y1), me * (W2 * y1 - a * y0)
            e[2 * n: 2 * n + 4] = (gx.real, gx.imag, gy.real, gy.imag)
            if f.slope:
                np.multiply(e[:n], W, out=e[e.size - n:])
                np.dot(f.Yr, e, out=zf)
            else:
                np.dot(f.Yr, e[: e.size - n], out=zf)
            zk = z[: f.nk]
            np.divide(zk, np.add(f.ilam, W, out=tc[: f.nk]), out=zk)
            np.dot(f.Tr, zf, out=dx)
            if f.r0 != 1.0:
                e[: 2 * n] *= f.r0
            e[: 2 * n] += dx
            if f.rho.real:  # (y_q = q + tau y_v: rho's real part takes q itself)
                raise GeorotorError("method", "approximants with a real residue part are "
                                    "stepped by the reference form only")
            r = 2 * f.rho
            u0, u1 = f.r0 * u0 + (r * y0).real, f.r0 * u1 + (r * y1).real
        return u0, u1

    def crossings(self, t0: float, hs: float, W0: float, a: float) -> list[float]:
        """The local times inside (t0, t0 + hs) where W = W0 + a t meets a grid speed (K(W),
        C(W) have a kink there: a substep across one would lose the order; the pieces
        between them are stepped apart, each within one interval, in order)."""
        g = self.pieces.grid
        if a == 0.0 or g.size == 0:
            return []
        Wa, Wb = W0 + a * t0, W0 + a * (t0 + hs)
        lo, hi = (Wa, Wb) if Wa <= Wb else (Wb, Wa)
        ts = sorted((float(gi) - W0) / a for gi in g[(g > lo) & (g < hi)])
        return [t for t in ts if t0 < t < t0 + hs]

    def _plan(self, fss: list[tuple[_Factor, ...]], hs: float) -> list[tuple]:
        """What :meth:`_run` reads for substeps hs whose stages have the factors ``fss``
        (:meth:`stage_factors`): (offset, length, the factors' kernels) of each stage."""
        return [(off * hs, g * hs, [f.kernel(self._z, self._tc) for f in fs])
                for (off, g), fs in zip(self.runup_method.stages, fss)]

    def _run(self, plan: list[tuple], N: int, hs: float, W0: float, a: float, u0: float,
             u1: float, da: float = 0.0) -> tuple[float, float]:
        """N substeps on one interval, every factor by its pencil (``plan``: :meth:`_plan`'s):
        :meth:`_substep`'s arithmetic in one loop (the hot path). ``da``: the step's
        acceleration less the pencils' (:meth:`_correct` then completes each solve)."""
        e, zf, dx = self._e, self._zf, self._dx
        ex, egc, eq, ew, eh = self._views
        nodes = self.runup_method.nodes
        me = self.me
        dot, divide, add, multiply = np.dot, np.divide, np.add, np.multiply
        Wc = self._Wc  # W as a complex 0-d array: adding it to ilam skips a scalar's conversion
        for k in range(N):
            for toff, hg, kernels in plan:
                t0 = k * hs + toff
                Ws = [W0 + a * (t0 + c * hg) for c in nodes]
                for Yr, Tr, ilam, zk, tck, tau, r2, ceff, wts, slope, pencil in kernels:
                    W = W0 + a * (t0 + ceff * hg)
                    W2 = 0.0
                    for c, Wi in zip(wts, Ws):
                        W2 += c * Wi * Wi
                    tw = tau * W
                    d = 1.0 + tw * tw
                    y0, y1 = (u0 - tw * u1) / d, (u1 + tw * u0) / d
                    egc[0] = me * (W2 * y0 + a * y1)
                    egc[1] = me * (W2 * y1 - a * y0)
                    if slope:
                        multiply(eq, W, out=ew)
                        dot(Yr, e, out=zf)
                    else:
                        dot(Yr, eh, out=zf)
                    Wc[()] = W
                    divide(zk, add(ilam, Wc, out=tck), out=zk)
                    if da:
                        self._correct(pencil, ilam, tck, tau, da)
                    dot(Tr, zf, out=dx)
                    add(ex, dx, out=ex)
                    u0, u1 = u0 + (r2 * y0).real, u1 + (r2 * y1).real
        return u0, u1

    def _correct(self, pencil: ComplexPencil, ilam: np.ndarray, tck: np.ndarray,
                 tau: complex, da: float) -> None:
        """A factor's solve at acceleration a_p + da from its pencil's at a_p (in place on z).
        The pencil solves S_p(W) y = b_p, S_p = S(W) - tau^2 da Ksdt (the W' Ksdt term at a_p),
        b_p = b + tau da Ksdt q: with w = T^-1 y, d = 1/(1 + W lam) (1 on the null space;
        ilam / tck) and w0 = z the pencil's solution, the step's solve is the fixed point

            w = v0 + c tau d (P w),  v0 = w0 + c d (Y Ksdt q),  c = -tau da,  P = Y Ksdt T,

        iterated from w0 until an iterate moves w by at most ITER_TOL of it. A contraction that
        is too slow for ITER_MAX iterates, or none, raises _NoConvergence (the step is then
        taken with pencils at its own acceleration)."""
        z, zr, v0, cd, s, kq = self._z, self._zf, self._v0, self._cd, self._wk, self._kq
        nk = ilam.size
        c = -tau * da
        np.divide(ilam, tck, out=cd[:nk])
        cd[:nk] *= c
        cd[nk:] = c
        np.dot(self._Ksdt, self._views[2], out=kq)
        np.dot(pencil.Y, kq, out=v0)
        v0 *= cd
        v0 += z
        cd *= tau
        P = pencil.coupling(self._Ksdt)
        tol = ITER_TOL * ITER_TOL * float(v0.view(float) @ v0.view(float))
        moved = math.inf
        for _ in range(ITER_MAX):
            np.dot(P, z, out=s)
            s *= cd
            s += v0
            np.subtract(z, s, out=z)  # z: the move of this iterate, then the iterate
            step = float(zr @ zr)
            z[:] = s
            if step <= tol:
                return
            if not step < moved:  # (NaN too)
                break
            # a linear iteration: the moves shrink by r = |move| / |last move|, so the rest of
            # the way to the fixed point is at most |move| r / (1 - r)
            r = math.sqrt(step / moved) if moved < math.inf else 1.0
            if r < 0.5 and step * (r / (1.0 - r)) ** 2 <= tol:
                return
            moved = step
        raise _NoConvergence

    def substep(self, x: np.ndarray, u: np.ndarray, F: np.ndarray, t0: float, hs: float,
                W0: float, a: float) -> tuple[np.ndarray, np.ndarray]:
        """One substep of the method from local time t0 (speed W0 + a t) from (x, u), the
        held forces F; hs may be negative. Returns (x, u) (the model's state is unchanged)."""
        n = self.system.ndof
        e = self._e
        saved = e.copy()
        e[: 2 * n] = x
        e[2 * n + 4: 2 * n + 4 + F.size] = F
        u0, u1 = self._substep(float(u[0]), float(u[1]), t0, hs, W0, a, np.asarray(F, float))
        out = e[: 2 * n].copy()
        e[:] = saved
        return out, np.array([u0, u1])

    # --- state: RunupModel's and the pencils' acceleration ----------------------------------
    def _snapshot(self) -> tuple:
        return super()._snapshot() + (self._accel,)

    def undo(self) -> None:
        (self.x, self._xl, self.t, self._F_prev, self._t_prev, self.bounded, self.norm,
         self.W, self._accel) = self._undo

    def commit(self, x: np.ndarray, F: list[float], H: float, W1: float) -> None:
        kept = self._accel
        super().commit(x, F, H, W1)
        self._undo += (kept,)

    def reset(self, t0: float = 0.0, x0: np.ndarray | None = None) -> None:
        self._accel = _NO_ACCEL
        super().reset(t0, x0)

    def get_state(self) -> dict:
        s = super().get_state()
        s["a_pencil"], s["a_last"], s["a_repeats"] = self._accel
        return s

    def set_state(self, state: dict) -> None:
        got = []
        for key in ("a_pencil", "a_last"):
            v = state.get(key)  # (absent in a state from before they were kept: none yet)
            try:
                v = None if v is None else float(v)
            except (TypeError, ValueError):
                raise GeorotorError("state", f"{key} must be None or a number") from None
            if v is not None and not math.isfinite(v):
                raise GeorotorError("state", f"{key} must be None or a finite acceleration")
            got.append(v)
        try:
            repeats = float(state.get("a_repeats", 0))
        except (TypeError, ValueError):
            raise GeorotorError("state", "a_repeats must be a whole number") from None
        if not (repeats == int(repeats) and 0 <= repeats <= PENCIL_AFTER):
            raise GeorotorError("state", f"a_repeats must be a whole number from 0 to "
                                f"{PENCIL_AFTER}")
        super().set_state(state)
        self._accel = (got[0], got[1], int(repeats))
        self._undo = self._snapshot()

    # --- one communication step -------------------------------------------------------------
    def advance_valid(self, H: float, F: list[float], phi: float = 0.0, phi_dot: float = 0.0,
                      phi_ddot: float = 0.0) -> np.ndarray:
        """One communication step H (RunupModel's contract: drive inputs at its start, atomic).

        The pencils the plan path steps with are those at the step's acceleration a when it has
        held for PENCIL_AFTER steps in a row, this one included (a ramp, a table's segment),
        or when none is kept yet, else those kept (at a_pencil): each solve is then completed
        by the iteration on a - a_pencil (:meth:`_correct`), so that an acceleration new at
        every step (a drive from a master's model) makes no eigen-decomposition a step. Both
        are the same method's map to rounding; which one a step takes depends on the state and
        the inputs only (a_pencil, a_last and a_repeats are in get_state)."""
        a = phi_ddot
        if a != 0.0 and self.Ksdt is None:
            raise self.no_ksdt(a)
        W1 = phi_dot + a * H
        ja, jb = self._check_speeds(phi_dot, W1)
        Wmax = abs(phi_dot) if abs(phi_dot) >= abs(W1) else abs(W1)
        ap, a_last, repeats = self._accel
        repeats = min(repeats + 1, PENCIL_AFTER) if a == a_last else 1
        if ap is None or repeats >= PENCIL_AFTER:
            ap = a
        n = self.system.ndof
        e = self._e
        while True:
            hot = self._hot
            if H == hot[0] and ap == hot[1] and ja == jb == hot[2]:  # the last step's plan
                _, _, _, a_ok, N, hs, plan, W_ok = hot
                if a != a_ok:  # (its speed limit depends on the acceleration)
                    W_ok = self.speed_limit(N, hs, a, self._fcond)
                    self._hot = (H, ap, ja, a, N, hs, plan, W_ok)
            else:
                N, hs = self.substep_count(H)
                # before any set-up; again below once this step's pencils count in cond
                self.check_work(N, hs, Wmax, self.rate(Wmax, a), self._fcond)
                fss = self.stage_factors(hs, ap, ja) if ja == jb and self._fast else None
                if fss is not None and all(f.pencil is not None for fs in fss for f in fs):
                    plan = self._plan(fss, hs)
                    W_ok = self.speed_limit(N, hs, a, self._fcond)
                    self._hot = (H, ap, ja, a, N, hs, plan, W_ok)
                else:
                    plan, W_ok = None, math.inf
            if Wmax > W_ok:
                self.check_work(N, hs, Wmax, self.rate(Wmax, a), self._fcond)
            ang = phi + self.phase
            u0, u1 = math.cos(ang), math.sin(ang)
            e[: 2 * n] = self.x
            e[2 * n + 4: 2 * n + 4 + self._nf] = F
            if plan is None:
                break
            try:
                self._run(plan, N, hs, phi_dot, a, u0, u1, a - ap)
                break
            except _NoConvergence:  # the step again from its start, at its own pencils
                ap = a
        if plan is None:
            Fv = np.asarray(F, float)
            if ja == jb:  # no usable pencil (ill conditioned T) or another approximant
                for k in range(N):
                    u0, u1 = self._substep(u0, u1, k * hs, hs, phi_dot, a, Fv, dense=True)
            else:  # across grid speeds: each substep on its interval, cut where W meets grid
                step = self._substep
                for k in range(N):
                    t0 = k * hs
                    cuts = self.crossings(t0, hs, phi_dot, a)
                    if not cuts:
                        u0, u1 = step(u0, u1, t0, hs, phi_dot, a, Fv)
                        continue
                    ends = [t0] + cuts + [t0 + hs]
                    for ta, tb in zip(ends, ends[1:]):
                        u0, u1 = step(u0, u1, ta, tb - ta, phi_dot, a, Fv, dense=True)
        x = e[: 2 * n].copy()
        self.commit(x, F, H, W1)
        self._accel = (ap if plan is not None else self._accel[0], a, repeats)
        return x


def make_runup(method: str, system, pieces: SpeedPieces, Ksdt: np.ndarray | None, h: float,
               unbalance: tuple[int, int], force: tuple[int, ...], me: float = 0.0,
               phase: float = 0.0, outside_grid: str = HOLD, W0: float = 0.0,
               grid_text: str = "") -> RunupModel:
    """The run-up core of ``method`` (a :data:`RUNUP_METHODS` name): RunupModel for
    runup-midpoint, HighOrderRunup for the rows with an approximant."""
    m = get_runup_method(method)
    args = (system, pieces, Ksdt, h, unbalance, force, me, phase, outside_grid, W0, grid_text)
    if m.approximant is None:
        return RunupModel(*args)
    return HighOrderRunup(*args, method=method)
