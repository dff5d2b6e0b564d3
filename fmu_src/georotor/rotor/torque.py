"""A torque-driven shaft: the rotation of an FE rotor as a state, coupled to its lateral motion,
stepped by a midpoint scheme that keeps the discrete energy balance exactly.

The model (a Lagrangian, so that energy is defined and balanced)
----------------------------------------------------------------
Generalized coordinates: the lateral dofs q (the FE model's, x = (q, p), p = M q') and the
shaft angle phi, W = phi'. The kinetic energy of the spinning assembly is

    T_kin = 1/2 q'^T M q' + 1/2 J W^2 + W q^T N q' + me W U(th)^T q'

* J: the polar moment of the rotating assembly (parameter J, default the model file's Ip),
  plus ``torque_inertia``, the inertia of a drive turning with the shaft (a motor's rotor:
  the torque's Jacobian -dT/dW', which the drive cannot apply itself without the shaft's
  acceleration);
* W q^T N q': the spin coupling of the disks and shaft elements, with N^T - N = G (the
  gyroscopic matrix: its Euler-Lagrange terms are W G q'). G fixes only N's skew part; N is
  taken skew, N = -G/2 (the symmetric gauge): the model files' Ksdt (ROSS's) is not consistent
  with their G (G != Ksdt - Ksdt^T, georotor.rotor.runup), so it cannot enter a Lagrangian
  with that G; this N gives the W' stiffness N^T = G/2 instead;
* me W U(th)^T q': the unbalance, a point mass m at radius e at th = phi + phase (me = m e):
  its velocity is that of the node plus e W U(th), U(th) = (-sin th, cos th) on the node's
  (x, y) (its own terms in m e^2 and m |q'|^2 are left out, as ROSS and the prescribed-speed
  equation leave them out).

Potential 1/2 q^T K q; generalized forces: F (external and port forces) on q, the drive
torque T on phi, damping -C q'. The Euler-Lagrange equations are

    M q'' + (C + W G) q' + (K + W' G/2) q = F - me (W' U(th) + W^2 U'(th))
    J W' = T - d/dt(q^T N q') - me U(th)^T q''_u  =  T + 1/2 q^T G q'' - me U(th)^T q''_u

(U' = dU/dth = (-cos th, -sin th); q''_u the unbalance node's x, y accelerations). The lateral
one is the prescribed-speed run-up equation (georotor.rotor.runup: ROSS's unbalance force
me (W^2 cos th + W' sin th, W^2 sin th - W' cos th)) with G/2 for Ksdt; the speed one says the
shaft is accelerated by the drive and decelerated by the reaction of the unbalance (the force
that accelerates the unbalance mass, acting at radius e) and of the gyroscopic coupling.
K(W), C(W) are the model's speed-dependent coefficients (not from the Lagrangian: bearings).
With the energy

    E = 1/2 v^T M v + 1/2 q^T Ksym(W) q + 1/2 J W^2 + W X,   X = q^T N v + me U(th)^T v

(v = q'; the last term is the kinetic energy the spin coupling and the unbalance share with
the lateral motion) the flow has dE/dt = W T + v^T F - v^T Csym v - v^T Kskew q + (W'/2)
q^T (dKsym/dW) q: the work of the torque and of the forces, minus the dissipated and the
circulatory, plus the speed dependence of the bearings.

The scheme: one substep h, midpoint in time
--------------------------------------------
Unknowns q1, v1, W1 (v = M^-1 p); Wm = (W0 + W1)/2, dW = W1 - W0, th1 = th0 + h Wm (the
midpoint rule of th' = W), vm = (v0 + v1)/2, qm = (q0 + q1)/2, Ut = (U(th0) + U(th1))/2,
dU = U(th1) - U(th0) = h Wm dUdth with dUdth the divided difference (sinc(h Wm / 2) U'(the
mean angle): smooth at Wm = 0):

    q1 - q0 = h vm
    M (v1 - v0) = h [F - C(Wm) vm - Wm G vm - K(Wm) qm]
                  - dW (N^T qm + h/4 N (v1 - v0) + me Ut) - Wm me dU
    J dW = h T + Q,   Q = -qm^T N (v1 - v0) - me Ut^T (v1 - v0) - (h dW / 4) me dUdth^T (v1 - v0)

Multiplying the first by vm^T and the second by Wm, every coupling term pairs with one of
the discrete product rule d(W X) = dW mean(X) + Wm dX (exact for the bilinear and trilinear
terms of X; the h/4 terms are what makes mean(X), of the end states, differ from X of the
means), so that, exactly in exact arithmetic,

    E1 - E0 = h Wm T + h vm^T F - h vm^T Csym(Wm) vm - h vm^T Kskew(Wm) qm
              + 1/2 q0^T (Ksym(Wm) - Ksym(W0)) q0 + 1/2 q1^T (Ksym(W1) - Ksym(Wm)) q1

term by term the discrete counterpart of the flow's balance (tests/test_torque.py checks it
from the states alone). With N skew, N + N^T = 0, so in the unknown vm the lateral equation
is S(Wm) vm = b with S(W) = M + h/2 (C(W) + W G) + h^2/4 K(W): the run-up's pencil, inverted
for every W from one decomposition (georotor.rotor.runup.Pencil). The speed equation is solved
by fixed-point iteration on W1 (each iterate one pencil solve): its contraction factor is the
coupling's inertia over J (me^2 / (J m_node), |G| |q|^2 / J: far below 1 for any real rotor),
and the iteration stops when W1 repeats to TORQUE_ULPS ulps.

What it keeps: the energy balance above every substep (to round-off); symmetry (the scheme is
the midpoint rule of the whole coupled system up to the h/4 terms, which are symmetric under
(0 <-> 1, h -> -h)): second order (tests/test_torque.py measures it against DOP853); at
W' = 0 (J infinite) the midpoint rule at the constant speed, with the unbalance's impulse over
the substep in place of its midpoint value (a factor sinc(h W / 2), a second-order difference
from the run-up scheme's step); a balanced rotor at rest (me = 0, q = 0) stays at rest and its
speed is W0 + T t / J exactly (the iteration's first iterate).

Higher order: the substep composed (:data:`TORQUE_METHODS`, a row each)
-----------------------------------------------------------------------
``midpoint`` is the scheme above, one stage a substep. ``torque-4`` composes it as Suzuki's
five substeps g h, g h, (1 - 4 g) h, g h, g h, g = 1/(4 - 4^(1/3)) = 0.4145, 1 - 4 g = -0.6580
(:func:`georotor.core.tableaus.suzuki`; Hairer, Lubich & Wanner, Geometric Numerical
Integration, II.4): a symmetric
method of order 2 composed so that its odd third-order error cancels, order 4. ``torque-6``
composes torque-4 the same way, g = 1/(4 - 4^(1/5)) = 0.3731: 25 stages, order 6. Each stage
is the midpoint substep above at its own length (its torque and forces at the stage's
midpoint, each from where the last ended), so its own pencil S(W) (torque-4: lengths g h and
(1 - 4 g) h; torque-6: four lengths; built once per grid interval and cached). The speed runs
back within a substep (the negative stage) but the stages stay inside it (torque-4: at 0,
0.41, 0.83, 0.17, 0.59, 1 of it). What they keep (in exact arithmetic; tests/
test_torque_high.py checks each from the states):

1. the discrete energy balance above, exactly, for every stage, so over the substep E1 - E0
   is the sum of the stages' terms (the balance telescopes), to round-off;
2. symmetry: a palindrome of symmetric stages, so the substep by h followed by the substep by
   -h from where it ended is the identity;
3. order 4 (6) against DOP853 on the monolithic equations. Across a grid speed of K(W), C(W)
   (a kink; the speed is not known ahead, so no stage is cut there, unlike runup-4's cuts)
   the substep errs at second order, so a run across grid speeds has a second-order part
   from its crossings (not measured);
4. a balanced rotor at rest stays at rest and ramps as W0 + T t / J (every stage's first
   iterate is exact).

Not kept: A-stability. The midpoint's R(z) = (1 + z/2)/(1 - z/2) has its pole at z = 2; on
the negative stage, z = (1 - 4 g) h lambda, so a real eigenvalue lambda < 0 meets it at h
lambda = 2/(1 - 4 g) = -3.0397, and torque-4's map of a mode, R4(z) = R(g z)^4 R((1 - 4 g) z),
exceeds 1 in modulus exactly on the sliver h lambda in (-3.0552, -3.0228) of the negative real
axis (the roots of |R4| = 1 beside the pole; |R4| = 1.71 at -3.03, unbounded at the pole). Off
it |R4| <= 1 on the whole negative real axis (the four positive stages' damping outweighs the
negative one's growth: for h lambda -> -inf, log |R4| ~ (4/|h lambda|)(1/|1 - 4 g| - 4/g) <
0), and |R4(iy)| = 1 (every stage keeps the quadratic invariants). torque-6 has two slivers,
around its negative stages' poles: h lambda in (-9.8503, -9.7429) and (-8.4210, -7.8429).
A complex eigenvalue is in danger only near the pole (the region |R| > 1 is a small disc
around it, about 0.5 % of it in radius for torque-4); the check below covers it too.

Which stored models' modes can meet a sliver: rotor_example_with_damping has 148 real
overdamped eigenvalues at rest, -1.0e5 to -7.3e6 1/s (fewer as the speed rises: 34 at 100
rad/s, 18 at 300, the gyroscopic coupling pairing them into complex ones), so h between 4.1e-7
and 3.0e-5 s can put one in torque-4's sliver: at MotorStart's h = 1.25e-5 s the mode at
-2.44e5 1/s has h lambda = -3.052 at rest, |R4| = 1.26 a substep (the speed iteration then
fails within the first step of a start). rotor_example has no real eigenvalue at 0, 100 or
300 rad/s; compressor_example has eight at its lowest grid speed 419 rad/s (-860 to -5000 1/s:
h between 6.0e-4 and 3.6e-3 s) and none at 785 or 1152 rad/s. What the method does: a composed
method refuses (GeorotorError naming h and method) a substep length that puts h lambda of a
mode of the lateral system at the start speed where |R| > 1 + SLIVER_TOL (the eigenvalues of
the state matrix, once per core, on models up to SLIVER_CHECK_MAX_STATES states; each new
substep length checked once). A real mode that moves into a sliver as the speed changes is not
caught: the speed iteration's failure then says it may be the sliver, or the mode grows while
it is there. Take midpoint, which is A-stable, where that can happen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

# csr_matvec (y += A x on CSR arrays), what scipy.sparse's products call, without their
# Python-level checks (georotor.rotor.runup does the same)
from scipy.sparse import _sparsetools

from ..core.tableaus import stage_offsets, suzuki
from ..errors import POSITIVE, GeorotorError, NonFiniteError
from .model import CACHE_SIZE
from .runup import HOLD, RunupModel, SpeedPieces

# The speed iteration stops when W1 changes by at most this many ulps of max(|W1|, 1): a
# contraction of factor c < 1e-3 (module doc) reaches it in a few iterates; 4 ulps leave room
# for the rounding of the iterate itself (the pencil solve, the sums of Q).
TORQUE_ULPS = 4.0
# ... and gives up after this many iterates (a factor c reaching 0.1 would need 16 for
# round-off: beyond it the step is refused, naming J).
TORQUE_ITERATIONS = 30
TORQUE = {"J": POSITIVE}
# A composed method's map |R(h lambda)| of a mode above 1 + this is growth (the sliver, module
# doc), refused: the dense eigenvalues carry a relative error of order n eps times their
# condition, which moves |R| by far less than this except within 1e-8 of the sliver's ends,
# where the growth is below 1e-8 a substep anyway.
SLIVER_TOL = 1e-8
# ... and checked on models up to this many states: one dense eigenvalue problem of the state
# matrix at the start, O(n^3) like the pencils of the first step
SLIVER_CHECK_MAX_STATES = 1000


@dataclass(frozen=True)
class TorqueMethod:
    """A torque-shaft method: the midpoint substep of the module doc composed with itself at
    the fractions ``composition`` of the substep (in the order they act), its ``order`` and
    what it keeps (module doc)."""

    name: str
    order: int
    composition: tuple[float, ...]
    keeps: str

    @property
    def stages(self) -> tuple[tuple[float, float], ...]:
        """(offset, fraction) of each stage within the substep, in order."""
        return stage_offsets(self.composition)

    def stability(self, z: complex) -> complex:
        """The substep's map on a mode y' = lambda y, z = h lambda: the product of the
        midpoint's R(g z) = (1 + g z/2) / (1 - g z/2) over the stages."""
        out = 1.0 + 0j
        for g in self.composition:
            out *= (1 + 0.5 * g * z) / (1 - 0.5 * g * z)
        return out



TORQUE_4 = suzuki((1.0,), 2)  # g = 1/(4 - 4^(1/3)) = 0.4145, 1 - 4 g = -0.6580
TORQUE_METHODS: dict[str, TorqueMethod] = {m.name: m for m in (
    TorqueMethod("midpoint", 2, (1.0,),
                 "the discrete energy balance term by term every substep (exactly); "
                 "symmetric; A-stable"),
    TorqueMethod("torque-4", 4, TORQUE_4,
                 "the discrete energy balance of every stage (exactly), so over the substep "
                 "as their sum; symmetric; |R| <= 1 on the real axis but in a sliver around "
                 "h lambda = 2/(1 - 4 g) = -3.04, |R(iy)| = 1 (not A-stable)"),
    TorqueMethod("torque-6", 6, suzuki(TORQUE_4, 4),
                 "the discrete energy balance of every stage (exactly); symmetric; |R| <= 1 "
                 "on the real axis but in two slivers around h lambda = -8.15 and -9.80, "
                 "|R(iy)| = 1 (not A-stable)"),
)}


def get_torque_method(name: str) -> TorqueMethod:
    try:
        return TORQUE_METHODS[name]
    except KeyError:
        raise GeorotorError("method", f"unknown torque-shaft method {name!r}; known: "
                            f"{', '.join(TORQUE_METHODS)}") from None


class _Sparse:
    """y = A x for a fixed sparse A, one C call (no scipy.sparse Python layer)."""

    def __init__(self, A: np.ndarray) -> None:
        a = sps.csr_matrix(A)
        a.sort_indices()
        self.n, self.m = a.shape
        self.args = (a.indptr, a.indices, a.data)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = np.zeros(self.n)
        _sparsetools.csr_matvec(self.n, self.m, *self.args, x, y)
        return y


class TorqueModel(RunupModel):
    """An FE rotor whose speed W and angle phi are states, driven by a torque (module doc).

    ``system``, ``pieces``, ``unbalance``, ``force``, ``me``, ``phase``, ``outside_grid``,
    ``grid_text`` as RunupModel's; ``J``: the polar moment; ``W0``, ``phi0``: the speed and
    angle at the start. ``advance_torque(H, F, T, JT)``: one communication step with the force
    inputs F and the torque T held, JT the drive's inertia."""

    def __init__(self, system, pieces: SpeedPieces, h: float, unbalance: tuple[int, int],
                 force: tuple[int, ...], me: float, phase: float, J: float,
                 outside_grid: str = HOLD, W0: float = 0.0, grid_text: str = "",
                 phi0: float = 0.0, extrapolate: bool = False,
                 method: str = "midpoint") -> None:
        self.torque_method = get_torque_method(method)
        self.J = TORQUE["J"].check("J", J)
        self.phi = float(phi0)  # (before the base's init: its snapshots carry it)
        # extrapolate: the torque and forces linear over a step from the last two
        # communication points (as the core's input_mode), the torque of the last one kept
        self.extrapolate = bool(extrapolate)
        self._T_prev: float | None = None
        N_T = 0.5 * system.G  # N^T, the W' stiffness of this equation: in the rate bounds too
        super().__init__(system, pieces, N_T, h, unbalance, force, me, phase, outside_grid, W0,
                         grid_text)
        self._Gs, self._Ms = _Sparse(system.G), _Sparse(system.M)
        self._ud = unbalance
        self._w = np.empty(system.ndof)  # hs vm, what the pencil's fast path writes (_stage)
        self._Bf = self.force_B[system.ndof:]  # the force inputs on p
        # the lateral system's eigenvalues at the start speed, for the sliver check of a
        # composed method (each new substep length checked once: _check_sliver)
        self._lam = None
        self._checked: set[float] = set()
        if len(self.torque_method.composition) > 1 and system.n <= SLIVER_CHECK_MAX_STATES:
            self._lam = np.linalg.eigvals(system.A)
            self._check_sliver(self.h)
        self._undo = self._snapshot()

    # --- state ----------------------------------------------------------------------------
    def _snapshot(self) -> tuple:
        return super()._snapshot() + (self.phi, self._T_prev)

    def undo(self) -> None:
        (self.x, self._xl, self.t, self._F_prev, self._t_prev, self.bounded, self.norm,
         self.W, self.phi, self._T_prev) = self._undo

    def get_state(self) -> dict:
        s = super().get_state()
        s["phi"], s["T_prev"] = self.phi, self._T_prev
        return s

    def set_state(self, state: dict) -> None:
        try:
            phi = float(state["phi"])
            Tp = state["T_prev"]
            Tp = None if Tp is None else float(Tp)
        except (KeyError, TypeError, ValueError) as e:
            raise GeorotorError("state", f"malformed state: {e}") from None
        if not (math.isfinite(phi) and (Tp is None or math.isfinite(Tp))):
            raise GeorotorError("state", "phi must be a finite angle, T_prev None or finite")
        before = self.phi, self._T_prev
        self.phi, self._T_prev = phi, Tp
        try:
            super().set_state(state)
        except GeorotorError:
            self.phi, self._T_prev = before
            raise

    def energy_terms(self, x: np.ndarray | None = None, W: float | None = None,
                     phi: float | None = None, JT: float = 0.0) -> dict[str, float]:
        """The energy of the module doc at a state (default the current one): lateral (kinetic
        plus potential at K(W)), rotational 1/2 (J + JT) W^2 and the coupling W X."""
        x = self.x if x is None else x
        W = self.W if W is None else W
        phi = self.phi if phi is None else phi
        n = self.system.ndof
        q, p = x[:n], x[n:]
        v = self.system.Minv @ p
        lateral = 0.5 * float(p @ v) + 0.5 * float(q @ self.stiffness_product(q, W))
        th = phi + self.phase
        ix, iy = self._ud
        X = -0.5 * float(q @ self._Gs(v)) + self.me * (-math.sin(th) * v[ix]
                                                          + math.cos(th) * v[iy])
        return {"lateral": lateral, "rotation": 0.5 * (self.J + JT) * W * W, "coupling": W * X}

    # --- one communication step -----------------------------------------------------------
    def advance_torque(self, H: float, F: list[float], T: float, JT: float = 0.0
                       ) -> np.ndarray:
        """One communication step H with the force inputs F and the torque T (held, or
        extrapolated from the last communication point); JT: the inertia of the drive turning
        with the shaft (added to J). Inputs known to be finite; atomic: nothing changes on an
        error."""
        Jt = self.J + JT
        if not Jt > 0.0:
            raise GeorotorError("torque_inertia", f"J + torque_inertia must be > 0 (the "
                                f"rotating inertia), got {self.J:g} + {JT:g}")
        N, hs = self.substep_count(H)
        j = self.pieces.locate(self.W)
        method = self.torque_method
        if method.composition == (1.0,):
            W_ok = self._prepare(H, 0.0, j)[3]
            if abs(self.W) > W_ok:
                self.check_work(N, hs, abs(self.W), self.rate(self.W, 0.0), self._cond_max)
        else:  # the stages' pencils (not the substep's own: no stage has its length)
            if hs not in self._checked:
                self._check_sliver(hs)
            for g in set(method.composition):
                self._cond_max = max(self._cond_max, self.plan(g * hs, j).cond)
            self.check_work(N, hs, abs(self.W), self.rate(self.W, 0.0), self._cond_max)
        sysm, n, Bf = self.system, self.system.ndof, self._Bf
        Fa = np.asarray(F, float)
        f = Bf @ Fa  # the forces on p at the step's start
        sT, sf = 0.0, None  # the slopes of the torque and the forces (extrapolate)
        dt = self.t - self._t_prev
        if self.extrapolate and self._T_prev is not None and dt > 0.0:
            sT = (T - self._T_prev) / dt
            sf = Bf @ ((Fa - np.asarray(self._F_prev, float)) / dt)
        q = self.x[:n].copy()
        p = self.x[n:].copy()
        v0 = sysm.Minv @ p  # then v1 = 2 vm - v0 each stage (M v1 = p1 in exact arithmetic)
        W, phi = self.W, self.phi
        stages = method.stages
        stage = self._stage
        for k in range(N):
            for off, g in stages:
                # the stage's midpoint, from the step's start ((k + 0.5) hs for midpoint)
                tm = (k + off + 0.5 * g) * hs
                fm = f if sf is None else f + tm * sf
                q, p, v0, W, phi = stage(q, p, v0, W, phi, g * hs, T + sT * tm, fm, Jt)
        x = np.concatenate([q, p])
        norm = math.sqrt(float(x.dot(x)))
        bounded = norm <= self._x_cert
        if not (bounded or np.all(np.isfinite(x))) or not math.isfinite(W + phi):
            raise NonFiniteError("torque", "the state (q, p, the shaft speed and angle) would "
                                 "not be finite after this step")
        self._check_speeds(self.W, W)
        self._undo = self._snapshot()
        self.x, self._xl, self.bounded, self.norm = x, None, bounded, norm
        self._F_prev, self._t_prev, self._T_prev = F, self.t, T
        self.t += H
        self.W, self.phi = W, phi
        self._synced = None
        return x

    def substep(self, x: np.ndarray, W: float, phi: float, hs: float, T: float,
                F: list[float], JT: float = 0.0) -> list[tuple[np.ndarray, float, float]]:
        """One substep hs of the method from the state (x, W, phi) with the torque T and the
        force inputs F held (hs may be negative: the symmetry test steps back): the states
        (x, W, phi) after each stage, in order (the last one the substep's end), by the
        stepper's own stages. The model's state is unchanged."""
        n = self.system.ndof
        q, p = np.array(x[:n], float), np.array(x[n:], float)
        v0 = self.system.Minv @ p
        f = self._Bf @ np.asarray(F, float)
        out = []
        for _, g in self.torque_method.stages:
            q, p, v0, W, phi = self._stage(q, p, v0, W, phi, g * hs, T, f, self.J + JT)
            out.append((np.concatenate([q, p]), W, phi))
        return out

    def _stage(self, q: np.ndarray, p: np.ndarray, v0: np.ndarray, W: float, phi: float,
               hs: float, Tm: float, fm: np.ndarray, Jt: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
        """One midpoint substep hs (the module doc's scheme; hs may be negative: a composed
        method's middle stage, the symmetry test) from (q, p, v0 = M^-1 p, W, phi) with the
        torque Tm and the forces on p fm at its midpoint, J + JT = Jt: the new (q, p, v0, W,
        phi). The model's state is unchanged (the pencil of hs is made and cached)."""
        G, Mp, pieces = self._Gs, self._Ms, self.pieces
        me, ix, iy = self.me, self._ud[0], self._ud[1]
        cos, sin = math.cos, math.sin
        ulps = TORQUE_ULPS
        w = self._w  # hs vm, what the pencil's fast path writes
        divide, add = np.divide, np.add
        half = 0.5 * hs
        c0 = p + half * fm
        Gq0, Gv0 = G(q), G(v0)
        Kq = {}  # K(W) q = Kb_j q + W Ks_j q on interval j
        th0 = phi + self.phase
        U0x, U0y = -sin(th0), cos(th0)
        # the first iterate: without the coupling (Q = 0: the exact answer of a balanced
        # rotor at rest; a predictor from the last substeps' Q saves little, Q carries the
        # fast modes)
        W1 = W + hs * Tm / Jt
        for _ in range(TORQUE_ITERATIONS):
            Wm, dW = 0.5 * (W + W1), W1 - W
            j = pieces.locate(Wm)
            got = Kq.get(j)
            if got is None:
                got = Kq[j] = self._stiffness_parts(q, j)
            pl = self.plan(hs, j)
            d = hs * Wm  # th1 - th0
            th1, thm = th0 + d, th0 + 0.5 * d
            s = 1.0 if d == 0.0 else sin(0.5 * d) / (0.5 * d)  # sinc(d / 2)
            dux, duy = -s * cos(thm), -s * sin(thm)  # dU/dth, divided difference
            Utx, Uty = 0.5 * (U0x - sin(th1)), 0.5 * (U0y + cos(th1))
            Kqm = got[0] if got[1] is None else got[0] + Wm * got[1]
            b = c0 - half * Kqm - (0.25 * dW) * Gq0 - (0.125 * hs * dW) * Gv0
            b[ix] -= 0.5 * me * (dW * Utx + Wm * d * dux)
            b[iy] -= 0.5 * me * (dW * Uty + Wm * d * duy)
            kernel = pl.kernel
            if kernel is not None:  # S(Wm)^-1 b in place (georotor.rotor.runup.Pencil)
                Ydot, hTdot, inv_c, inv_r, y, yc, yr, tc, tr, nr = kernel
                Ydot(b, out=y)
                divide(yc, add(inv_c, Wm, out=tc), out=yc)
                if nr:
                    divide(yr, add(inv_r, Wm, out=tr), out=yr)
                hTdot(y, out=w)
                vm = w / hs
            else:
                vm = pl.solve(Wm, b)
            dv = 2.0 * (vm - v0)
            # Q = -qm^T N dv - me Ut^T dv - (h dW / 4) me dUdth^T dv, N = -G/2, qm = q +
            # h/2 vm
            Q = (-0.5 * float((Gq0 + half * G(vm)) @ dv)
                 - me * (Utx * dv[ix] + Uty * dv[iy])
                 - 0.25 * hs * dW * me * (dux * dv[ix] + duy * dv[iy]))
            W_next = W + (hs * Tm + Q) / Jt
            done = abs(W_next - W1) <= ulps * math.ulp(max(abs(W1), 1.0))
            W1 = W_next
            if done:
                break
        else:
            raise GeorotorError("J", f"the speed iteration did not settle in "
                                f"{TORQUE_ITERATIONS} iterates: the coupling's inertia "
                                f"is not small against J = {Jt:g} kg.m2 (check J, "
                                "torque_inertia and unbalance_me" + (
                                    "; or, with a composed method, a mode in its sliver of "
                                    "growth: take method = 'midpoint' or another h"
                                    if len(self.torque_method.composition) > 1 else "") + ")")
        self._cond_max = max(self._cond_max, pl.cond)
        return (q + hs * vm, 2.0 * Mp(vm) - p, 2.0 * vm - v0, W1,
                phi + hs * 0.5 * (W + W1))

    def _check_sliver(self, hs: float) -> None:
        """Refuse the substep hs of a composed method when it puts h lambda of a mode of the
        lateral system at the start speed where the method's map grows (|R| > 1 +
        SLIVER_TOL: the sliver around a negative stage's pole, module doc). Models above
        SLIVER_CHECK_MAX_STATES states are not checked."""
        if self._lam is not None:
            m = self.torque_method
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                r = np.abs(m.stability(hs * self._lam))
            bad = ~(r <= 1.0 + SLIVER_TOL)
            if bad.any():
                k = int(np.flatnonzero(bad)[np.argmax(np.where(np.isfinite(r[bad]), r[bad],
                                                               np.inf))])
                lam = self._lam[k]
                raise GeorotorError("h", f"method = {m.name!r}, h = {hs:g} s: the mode of "
                                    f"the lateral system at the start speed {self.W:g} rad/s "
                                    f"with lambda = {lam.real:.6g}{lam.imag:+.3g}i 1/s has h "
                                    f"lambda = {hs * lam.real:.5g} in the method's sliver of "
                                    f"growth (|R| = {r[k]:.4g} > 1 a substep; around its "
                                    "negative stage's pole, georotor.rotor.torque): take "
                                    "another h, or method = 'midpoint' (A-stable)")
        if len(self._checked) >= CACHE_SIZE:  # (bounded as substep_count's cache)
            self._checked.clear()
        self._checked.add(hs)

    def _stiffness_parts(self, q: np.ndarray, j: int) -> tuple[np.ndarray, np.ndarray | None]:
        """(Kb_j q, Ks_j q or None) on interval j: K(W) q = Kb_j q + W Ks_j q."""
        n, ncol = q.size, self._ncol
        qf = np.zeros(ncol)
        qf[:n] = q
        Kb, Ksl = self._K[j]
        out = np.zeros(n)
        _sparsetools.csr_matvec(n, ncol, self._ip, self._ix, Kb, qf, out)
        if Ksl is None:
            return out, None
        s = np.zeros(n)
        _sparsetools.csr_matvec(n, ncol, self._ip, self._ix, Ksl, qf, s)
        return out, s
