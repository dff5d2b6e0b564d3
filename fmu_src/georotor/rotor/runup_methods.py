"""Higher-order run-up methods: the commutator-free Magnus method of order 4 with the diagonal
Pade (2,2) approximant of each exponential (issue 22), as data and one engine.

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
systems", Appl. Numer. Math. 56, 1519-1537, eq. (43)): with the Gauss points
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
(|R(z)| < 1 for Re z < 0: damped modes stay damped, however stiff), |R(iy)| = 1, R(-z) R(z)
= 1, local error O(z^5).

The solve in second-order form, and the pencil
-----------------------------------------------
Block back substitution: s, then u: (I - tau W_eff J) y_u = u (2 x 2), then with
K' = K(W_eff) + a Ksdt, g = F_u y_u + F_ext s, y_q = q + tau y_v, y_p = M y_v:

    S_tau(W_eff) y_v = p - tau K' q + tau g,
    S_tau(W) = M + tau (C(W) + W G) + tau^2 (K(W) + a Ksdt),

runup.py's S(W) with hs/2 replaced by the complex tau. On grid interval j it is
S0 + W B, S0 = M + tau Cb_j + tau^2 (Kb_j + a Ksdt), B = tau (G + Cs_j) + tau^2 Ks_j: one
complex eigen-decomposition S0^-1 B = T Lambda T^-1 (:func:`make_complex_pencil`) per
(substep, a, interval, factor), built once and cached, gives S_tau(W)^-1 = T (I + W
Lambda)^-1 T^-1 S0^-1 for every W. A factor whose two Gauss speeds lie on different grid
intervals (a substep across a grid speed: the integrand has a kink there, and the order is
lost on that substep) is solved by a dense complex LU of its S, with K and C the same weighted
combinations of K(W_1), K(W_2) and C(W_1), C(W_2) (:meth:`HighOrderRunup._factor_dense`).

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..core.cache import LRU, memory_budget
from ..errors import GeorotorError, NonFiniteError
from .model import CACHE_SIZE, STEP_MAP_SHARE
from .runup import HOLD, PENCIL_COND_MAX, RunupModel, SpeedPieces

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

    def solve(self, W: float, b: np.ndarray) -> np.ndarray:
        return self.T @ ((self.Y @ b) / (1.0 + W * self.lam))


def make_complex_pencil(S0: np.ndarray, B: np.ndarray) -> ComplexPencil | None:
    """The decomposition of S0^-1 B (complex), or None when it cannot be used (defective or ill
    conditioned: cond(T) > PENCIL_COND_MAX, runup.py's limit). B's null space (eigenvalue 0,
    a multiple one: G and the speed slopes act on few dofs) is taken as an orthonormal basis
    from B's SVD, as runup.make_pencil does (eig's vectors of a multiple eigenvalue may be
    nearly dependent)."""
    n = S0.shape[0]
    lu = sla.lu_factor(S0)
    A = sla.lu_solve(lu, B)
    _, s, Vh = np.linalg.svd(B)
    smax = float(s.max()) if s.size else 0.0
    null = Vh[s <= n * np.finfo(float).eps * smax].conj().T if smax > 0 else np.eye(n)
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
    """One factor's solve on interval j for (substep, a): tau, the pencil (or None: dense),
    and the folded operators of the fast path (module doc, 'The solve'): with
    e = [q, p, g, F] (g the unbalance coupling, complex), z = (Yx0 + W Yx1) e / (1 + W lam),
    (q, p) += 2 Re(Tx z) with Tx = rho [tau T; M T]."""

    def __init__(self, tau: complex, rho: complex, pencil: ComplexPencil | None,
                 M: np.ndarray, Kb: np.ndarray, Ks: np.ndarray | None, Bq: np.ndarray) -> None:
        self.tau, self.rho, self.pencil = tau, rho, pencil
        if pencil is None:
            return
        Y, T = pencil.Y, pencil.T
        self.Yx0 = np.hstack([-tau * (Y @ Kb), Y, tau * (Y @ Bq)])
        self.Yx1 = None if Ks is None else np.hstack([-tau * (Y @ Ks),
                                                      np.zeros((Y.shape[0], Y.shape[1]
                                                                + Bq.shape[1]))])
        self.Tx = rho * np.vstack([tau * T, M @ T])
        self.lam = pencil.lam
        self.nbytes = self.Yx0.nbytes + self.Tx.nbytes + (0 if Ks is None else self.Yx1.nbytes)


class HighOrderRunup(RunupModel):
    """The run-up equation stepped by a :data:`RUNUP_METHODS` row with an approximant
    (runup-4): RunupModel's interface, state, checks and limits; only the substep differs.
    ``method``: the row's name. A readable reference implementation (dense n x n operators:
    for models up to runup.choose_solver's pencil size)."""

    def __init__(self, system, pieces: SpeedPieces, Ksdt: np.ndarray | None, h: float,
                 unbalance: tuple[int, int], force: tuple[int, ...], me: float = 0.0,
                 phase: float = 0.0, outside_grid: str = HOLD, W0: float = 0.0,
                 grid_text: str = "", method: str = "runup-4") -> None:
        m = get_runup_method(method)
        if m.approximant is None:
            raise GeorotorError("method", f"{method!r} is RunupModel's own scheme; "
                                "HighOrderRunup steps the rows with an approximant")
        super().__init__(system, pieces, Ksdt, h, unbalance, force, me, phase, outside_grid,
                         W0, grid_text)
        self.runup_method = m
        self._unb, self._force_dofs = tuple(unbalance), tuple(force)
        n = self.system.ndof
        self._Ksdt = np.zeros((n, n)) if self.Ksdt is None else np.asarray(self.Ksdt, float)
        nu = 2 + self._nforce
        self._Bq = np.zeros((n, nu))
        self._Bq[self._unb[0], 0] = self._Bq[self._unb[1], 1] = 1.0
        for j, dof in enumerate(self._force_dofs):
            self._Bq[dof, 2 + j] = 1.0
        self._factors: LRU = LRU(4 * CACHE_SIZE, STEP_MAP_SHARE * memory_budget())
        self._fcond = 1.0

    def factor(self, hs: float, a: float, j: int, k: int) -> _Factor:
        """Factor k's solve on interval j for substep hs at acceleration a (cached)."""
        key = (hs, a, j, k)
        f = self._factors.get(key)
        if f is None:
            ap = self.runup_method.approximant
            hf = hs * sum(self.runup_method.factors[k])  # the factor's length: h/2 for CF4
            tau = hf / ap.poles[0]
            Kb, Ks, Cb, Cs = self.pieces.piece(j)
            sys = self.system
            Kb = Kb + a * self._Ksdt
            S0 = sys.M + tau * Cb + tau * tau * Kb
            B = tau * (sys.G + Cs) + tau * tau * Ks
            pencil = make_complex_pencil(S0, B)
            f = _Factor(tau, ap.residues[0], pencil, sys.M, Kb, Ks if np.any(Ks) else None,
                        self._Bq)
            if pencil is not None:
                self._fcond = max(self._fcond, pencil.cond)
            f = self._factors.put(key, f)
        return f

    def _factor_dense(self, x: np.ndarray, u: np.ndarray, F: np.ndarray, hf: float,
                      wts: tuple[float, ...], Ws: list[float], a: float) -> tuple[np.ndarray,
                                                                                 np.ndarray]:
        """One factor R(hf Aext_eff) by a dense complex solve (the reference form; used when
        the Gauss speeds lie on different grid intervals or T is ill conditioned), with
        Aext_eff = sum_i (w_i / sum w) Aext(t_i)."""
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
        out_x, out_u = np.full(2 * n, ap.r0) * x, ap.r0 * u
        for rho, pole in zip(ap.residues, ap.poles):
            tau = hf / pole
            yu = np.linalg.solve(np.eye(2) - tau * Weff * np.array([[0.0, -1.0], [1.0, 0.0]]),
                                 u.astype(complex))
            g = self._coupling(yu, W2eff, a, F)
            S = sys.M + tau * (C + Weff * sys.G) + tau * tau * K
            yv = np.linalg.solve(S, p - tau * (K @ q) + tau * g)
            y = np.concatenate([q + tau * yv, sys.M @ yv])
            out_x = out_x + 2 * (rho * y).real
            out_u = out_u + 2 * (rho * yu).real
        return out_x, out_u

    def _coupling(self, yu: np.ndarray, W2: float, a: float, F: np.ndarray) -> np.ndarray:
        """g = F_u(W2, a) y_u + F_ext: the unbalance me (W^2 u1 + a u2, W^2 u2 - a u1) at the
        unbalance dofs and the held forces (complex y_u)."""
        me = self.me
        e = np.concatenate([[me * (W2 * yu[0] + a * yu[1]), me * (W2 * yu[1] - a * yu[0])], F])
        return self._Bq @ e

    def substep(self, x: np.ndarray, u: np.ndarray, F: np.ndarray, t0: float, hs: float,
                W0: float, a: float) -> tuple[np.ndarray, np.ndarray]:
        """One substep of the method from local time t0 (speed W0 + a t), hs may be negative
        (the symmetry test steps back). Returns (x, u)."""
        m = self.runup_method
        Ws = [W0 + a * (t0 + ci * hs) for ci in m.nodes]
        js = {self.pieces.locate(W) for W in Ws}
        j = js.pop() if len(js) == 1 else None  # None: the Gauss speeds straddle a grid speed
        r0 = m.approximant.r0
        n = self.system.ndof
        for k, wts in enumerate(m.factors):
            wsum = sum(wts)
            Weff = sum(w * W for w, W in zip(wts, Ws)) / wsum
            W2eff = sum(w * W * W for w, W in zip(wts, Ws)) / wsum
            f = None if j is None else self.factor(hs, a, j, k)
            if f is None or f.pencil is None:
                x, u = self._factor_dense(x, u, F, hs * wsum, wts, Ws, a)
                continue
            # the 2 x 2 rotation part: (I - tau W J) y_u = u, J = [[0, -1], [1, 0]]
            tw = f.tau * Weff
            d = 1.0 + tw * tw
            yu = np.array([(u[0] - tw * u[1]) / d, (u[1] + tw * u[0]) / d])
            me = self.me
            e = np.concatenate([x, [me * (W2eff * yu[0] + a * yu[1]),
                                    me * (W2eff * yu[1] - a * yu[0])], F])
            ze = f.Yx0 @ e
            if f.Yx1 is not None:
                ze += Weff * (f.Yx1 @ e)
            ze /= 1.0 + Weff * f.lam
            x = r0 * x + 2 * (f.Tx @ ze).real
            if f.rho.real:  # (y_q = q + tau y_v: rho's real part takes q itself)
                x[:n] += 2 * f.rho.real * e[:n]
            u = r0 * u + 2 * (f.rho * yu).real
        return x, u

    def advance_valid(self, H: float, F: list[float], phi: float = 0.0, phi_dot: float = 0.0,
                      phi_ddot: float = 0.0) -> np.ndarray:
        """One communication step H (RunupModel's contract: drive inputs at its start, atomic)."""
        a = phi_ddot
        if a != 0.0 and self.Ksdt is None:
            raise GeorotorError("phi_ddot", f"phi_ddot = {a:g} rad/s2: a run-up needs the "
                                "model's Ksdt (the stiffness multiplying the angular "
                                "acceleration, key 'Ksdt' of the .npz), which this model does "
                                "not have")
        W1 = phi_dot + a * H
        self._check_speeds(phi_dot, W1)
        N, hs = self.substep_count(H)
        Wmax = max(abs(phi_dot), abs(W1))
        self.check_work(N, hs, Wmax, self.rate(Wmax, a), self._fcond)
        ang = phi + self.phase
        u = np.array([math.cos(ang), math.sin(ang)])
        Fv = np.asarray(F, float)
        x = self.x
        for k in range(N):
            x, u = self.substep(x, u, Fv, k * hs, hs, phi_dot, a)
        norm = math.sqrt(float(x.dot(x)))
        bounded = norm <= self._x_cert
        if not bounded and not np.all(np.isfinite(x)):
            raise NonFiniteError("state", "q, p would not be finite after this step")
        self._undo = (self.x, self._xl, self.t, self._F_prev, self._t_prev, self.bounded,
                      self.norm, self.W)
        self.x, self._xl, self.bounded, self.norm = x, None, bounded, norm
        self._F_prev, self._t_prev = F, self.t
        self.t += H
        self.W = W1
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
