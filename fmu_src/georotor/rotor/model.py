"""The stepping object behind every rotor FMU (and usable in-process the same way).

A :class:`RotorModel` holds a rotor, a method and its largest internal step h, the state
x = (q, p) and time t. :meth:`RotorModel.advance` takes one communication step H with the
inputs seen at its start, divided into ceil(H / h) equal substeps. Over one communication step
every forcing is an exosystem (:mod:`georotor.core.forcing`):

* external forces: held (constant) or linearly extrapolated from the last two communication
  points (a ramp);
* the internal unbalance epsilon Omega^2 (-cos(Omega t), sin(Omega t)): harmonic at Omega;
* a driven shaft (``drive``): phi extrapolated as phi + phi_dot (t - t_k), so the unbalance is
  harmonic at phi_dot over the step, in the paper's finite sub-algebra.

So the whole communication step is one matrix, the N-th power of the method's extended
one-step matrix, cached per (substep, N, forcing frequencies): a step costs one small matrix
product whatever N is, and is the same map as N looped substeps up to rounding.

Bounds (see ROUNDING_WORK_MAX): a step of more rounding work than a composed power can carry
accurately is refused, naming the limit; after every step ``bounded`` says whether every
quantity derived from the state (energy, velocities) is certainly finite (the FMI layer
checks the outputs with it), and ``undo()`` takes the last step back.
"""

from __future__ import annotations

import math
import struct
import sys

import numpy as np

from ..core import bea
from ..core.cache import LRU, memory_budget
from ..core.forcing import Block, ExoForcing, drive_state, unbalance_force
from ..core.methods import Stepper, check_stable, get_method
from ..core.simulate import substeps
from ..core.systems import Rotor, jeffcott
from ..errors import (
    FINITE,
    NONNEGATIVE,
    POSITIVE,
    GeorotorError,
    NonFiniteError,
    check_finite,
    check_positive,
    checked,
)

HOLD, EXTRAPOLATE = "hold", "extrapolate"


def check_input_mode(mode: str) -> str:
    """How force inputs are taken over a communication step: held or extrapolated."""
    if mode not in (HOLD, EXTRAPOLATE):
        raise GeorotorError("input_mode", f"must be {HOLD!r} or {EXTRAPOLATE!r}, got {mode!r}")
    return mode

# Up to this state size the hot path works on Python floats (struct.pack_into, tolist: the
# 4-state Jeffcott rotor); above it on arrays (list conversions of n floats cost more than
# array copies there: benchmarks/fe_vs_ross.py's FE step).
_LIST_PATH_MAX = 32
_dot = np.ndarray.dot  # for small arrays the least call overhead (np.dot, @ cost more)
_hypot = math.hypot
# distinct (H, frequency) step maps kept. A run-up changes phi_dot every step (a miss each
# time); fmpy's simulate_fmu passes H = t_{k+1} - t_k, which takes 15-19 values differing in
# the last bits over a run: 64 keeps those all.
CACHE_SIZE = 64
# ... and at most this share of the memory budget (georotor.core.cache.memory_budget) in step
# maps (at least one is kept): a dense FE map is n_s (n_s + m) doubles, 72 MB at 1500 dofs,
# so 64 of them would take 4.6 GB. The model's own estimate (georotor.rotor.fedata) covers
# one map; the rest of the budget the cache.
STEP_MAP_SHARE = 0.25
# Steppers (the method's sub-flows prepared for a substep) kept: few substep sizes occur in a
# run, and an FE rotor's stepper holds several n x n matrices.
STEPPERS = 4

# The accuracy of a communication step of N substeps, and its limit.
#
# The composed map is S^N by binary powering (numpy's matrix_power: floor(log2 N) squarings
# and as many products at most). The method's one-step matrix S is itself computed with a
# relative error of about max(1, theta) eps, theta = h_s rho: the substep times a bound rho on
# the rates of the system and its forcing (an exponential of norm theta is a power of about
# theta unit steps, a solve with I - h_s A / 2 has condition about theta). For a power-bounded
# S (geometric methods: eigenvalues on the unit circle; damped or stable ones: inside) a
# squaring doubles the relative error of its factor and adds eps: after the squarings that
# make S^N the error is about N max(1, theta) eps, the "rounding work" W = N max(1, theta)
# times eps. N looped substeps accumulate the same (each rounds once), so composing never
# loses more than looping; but past W eps ~ 1 the result is noise (an eigenvalue of modulus
# 1 + eps, raised to N = 1e17, grows by e^11).
# The exact flow (method "exact") takes no substeps: a step of H is one exponential exp(H L).
# Its scaling and squaring (scipy.linalg.expm, Al-Mohy-Higham 2009: a Pade approximant of
# exp(2^-s H L), |2^-s H L|_1 <= theta_13 = 5.37, squared s times) is the same power argument
# with 2^s < 2 |H L|_1 / theta_13 unit steps, each squaring rounding like a product of n + m
# terms, so its rounding work is W = EXACT_WORK max(1, H rho), rho = max(rate, |omega|).
# The accuracy promised: a relative error (largest entry) of at most 2 W eps, checked against
# the closed forms up to N = 1e12 (tests/test_long_steps.py; docs/reliability.md). A step with
# W > 1e12 is refused: its relative error could exceed 2e12 eps = 4.4e-4.
ROUNDING_WORK_MAX = 1e12
# The exact step's rounding work per unit of H rho: the product rounding and 2 |L|_1 / theta_13
# above, taken from the largest error of exp(H L) against its 50-digit value over step lengths
# 1e-2 .. 1e11 s (benchmarks/long_steps.py prints it, tests/test_long_steps.py checks 2 W eps).
EXACT_WORK = 8.0
# Bound of every quantity derived from the state that bounded certifies: a quarter of the
# largest double, so that rounding (a factor 1 + n eps < 2 for any n here) and the sums of
# the bounds below cannot overflow.
DERIVED_MAX = sys.float_info.max / 4


class RotorModel:
    """A rotor with a fixed-step method, advanced one communication step at a time."""

    def __init__(
        self,
        system: Rotor,
        method: str = "exp-strang",
        h: float = 0.01,
        epsilon: float = 0.0,
        Omega: float = 0.0,
        drive: bool = False,
        input_mode: str = HOLD,
        force_dofs: tuple[int, ...] = (0, 1),
        unbalance_dofs: tuple[int, int] = (0, 1),
        force_B: np.ndarray | None = None,
        unbalance_B: np.ndarray | None = None,
    ) -> None:
        """``force_dofs``/``unbalance_dofs``: rotor coordinates (q indices) the external forces
        and the unbalance act on; or, overriding them, input matrices ``force_B`` (n x nf) and
        ``unbalance_B`` (n x 2) into the state (e.g. a node force in modal coordinates)."""
        self.system = system
        self.method = get_method(method).name
        self.h = check_positive("h", h)
        self.epsilon = check_finite("epsilon", epsilon)
        self.Omega = check_finite("Omega", Omega)
        self.drive = bool(drive)
        self.input_mode = check_input_mode(input_mode)
        check_stable(self.method, system, self.h)
        self._rate = fastest_rate(system)
        self._x_cert = _state_bound(system)
        self.check_work(1, self.h, 0.0 if self.drive or self.epsilon == 0.0 else self.Omega)
        self.force_B = _input_matrix(system, force_dofs, force_B, "force_B")
        self.unbalance_B = _input_matrix(system, unbalance_dofs, unbalance_B, "unbalance_B")
        if self.unbalance_B.shape[1] != 2:
            raise GeorotorError("unbalance_B", "the unbalance acts in two directions: n x 2")
        # (H, omega) -> step map
        self.cache: LRU[np.ndarray] = LRU(CACHE_SIZE, STEP_MAP_SHARE * memory_budget())
        self._steppers: LRU[Stepper] = LRU(STEPPERS)
        self._nf = self.force_B.shape[1]
        nu = self._nf * (2 if input_mode == EXTRAPOLATE else 1)
        self._z = np.empty(system.n + nu + (4 if self.epsilon != 0.0 else 0))
        # Z = (x, u) is written into self._z in one call: struct.pack_into of Python floats is
        # several times cheaper than a numpy slice assignment from a list (the hot path); for
        # finite-element sizes u alone (x is copied as an array). (No further instance
        # attribute here: beyond 30, CPython's shared-key instance dicts, and with them the
        # fast attribute access of the hot path, are lost.)
        small = system.n <= _LIST_PATH_MAX
        self._pack = struct.Struct(f"{self._z.size - (0 if small else system.n)}d").pack_into
        # how a cached step map acts on Z: a matrix product here; a subclass may cache other
        # maps (georotor.rotor.sparse: a looped sparse substep plan) and set its own _apply
        self._apply = _dot
        self._n = system.n
        self._small = small  # the hot path on Python floats
        # (H, omega, step map) of the last step (nan: none yet; never equal to anything)
        self._last_map: tuple = (math.nan, math.nan, None)
        # exo_state for this configuration, chosen once (the hot path branches no more)
        self._exo = self.exo_state
        if self.input_mode == HOLD:
            self._exo = (self._exo_held if self.epsilon == 0.0 else
                         self._exo_held_drive if self.drive else self._exo_held_internal)
        self.reset()

    # --- state ------------------------------------------------------------------------
    def reset(self, t0: float = 0.0, x0: np.ndarray | None = None) -> None:
        self.t = float(t0)
        x = np.zeros(self.system.n) if x0 is None else np.asarray(x0, float).copy()
        if x.shape != (self.system.n,) or not np.all(np.isfinite(x)):
            raise GeorotorError("x0", f"must be {self.system.n} finite numbers")
        self.x = x
        self._xl: list[float] | None = self.x.tolist()
        self._F_prev: list[float] | None = None
        self._t_prev = self.t
        self.bounded = self._certify(x)
        self._undo = self._snapshot()

    def _certify(self, x: np.ndarray) -> bool:
        """Set ``norm`` (|x|_2, inf if it overflows) and return whether every derived quantity
        (energy, velocities) is certainly finite at x."""
        with np.errstate(over="ignore"):
            self.norm = math.sqrt(float(_dot(x, x)))
        return self.norm <= self._x_cert

    def _snapshot(self) -> tuple:
        return (self.x, self._xl, self.t, self._F_prev, self._t_prev, self.bounded, self.norm)

    def undo(self) -> None:
        """Take back the last step (one step is kept; a second undo does nothing more)."""
        (self.x, self._xl, self.t, self._F_prev, self._t_prev, self.bounded,
         self.norm) = self._undo

    def get_state(self) -> dict:
        """Plain data (floats and lists), enough to continue bit-identically."""
        return {
            "t": self.t, "x": self.x.tolist(), "t_prev": self._t_prev,
            "F_prev": None if self._F_prev is None else list(self._F_prev),
        }

    def set_state(self, state: dict) -> None:
        n = self.system.n
        try:
            t = float(state["t"])
            x = np.array(state["x"], dtype=float)
            t_prev = float(state["t_prev"])
            F_prev = state["F_prev"]
            F_prev = None if F_prev is None else [float(f) for f in F_prev]
        except (KeyError, TypeError, ValueError) as e:
            raise GeorotorError("state", f"malformed state: {e}") from None
        if x.shape != (n,) or not np.all(np.isfinite(x)) or not math.isfinite(t):
            raise GeorotorError("state", f"x must be {n} finite numbers and t finite")
        if F_prev is not None and (len(F_prev) != self._nf
                                   or not all(map(math.isfinite, F_prev))):
            raise GeorotorError("state", f"F_prev must be None or {self._nf} finite numbers")
        if not (math.isfinite(t_prev) and t_prev <= t):
            raise GeorotorError("state", "t_prev must be a finite time not after t")
        self.t, self.x, self._t_prev, self._F_prev = t, x, t_prev, F_prev
        self._xl = x.tolist()
        self.bounded = self._certify(x)
        self._undo = self._snapshot()

    # --- outputs ----------------------------------------------------------------------
    @property
    def xl(self) -> list[float]:
        """The state as Python floats (kept from the step for small models, else made here)."""
        if self._xl is None:
            self._xl = self.x.tolist()
        return self._xl

    def energy(self) -> float:
        return float(self.system.energy(self.x))

    def velocities(self) -> np.ndarray:
        nd = self.system.ndof
        return self.system.Minv @ self.x[nd:]

    def omega_h(self) -> float:
        """The method's modified natural frequency of the lowest mode at step h."""
        return bea.omega_h(self.system, self.method, self.h)

    # --- stepping -----------------------------------------------------------------------
    # The exosystem layout is fixed per model, so that one communication step is one cached
    # matrix: u = [F (nf), slope (nf) if extrapolating] + [y (2), z (2) of the unbalance].
    def exo_state(self, F: list[float], phi: float, phi_dot: float, phi_ddot: float
                  ) -> tuple[list[float], float]:
        """(u0, omega): the exosystem state over the next step, referenced at self.t (tau = 0
        there), and the unbalance frequency (0 without unbalance). Held forces, or forces
        extrapolated from the last two communication points (slope 0 at the first); the
        unbalance at phi + phi_dot tau (drive) or at Omega (t + tau)."""
        u = list(F)
        if self.input_mode == EXTRAPOLATE:
            prev = self._F_prev
            if prev is None or not self.t > self._t_prev:
                u += [0.0] * self._nf
            else:
                dt = self.t - self._t_prev
                u += [(a - b) / dt for a, b in zip(F, prev)]
        eps = self.epsilon
        if eps == 0.0:
            return u, 0.0
        if self.drive:
            u += drive_state(*unbalance_force(eps, phi, phi_dot, phi_ddot))
            return u, phi_dot
        Om = self.Omega  # (the hot path of a rotor alone: no tuple of angle, speed, acceleration)
        u += drive_state(*unbalance_force(eps, Om * self.t, Om, 0.0))
        return u, Om

    # exo_state's cases with held forces (what most co-simulations run), written out
    def _exo_held(self, F: list[float], phi: float, phi_dot: float, phi_ddot: float
                  ) -> tuple[list[float], float]:
        return F, 0.0

    def _exo_held_drive(self, F: list[float], phi: float, phi_dot: float, phi_ddot: float
                        ) -> tuple[list[float], float]:
        return F + drive_state(*unbalance_force(self.epsilon, phi, phi_dot, phi_ddot)), phi_dot

    def _exo_held_internal(self, F: list[float], phi: float, phi_dot: float, phi_ddot: float
                           ) -> tuple[list[float], float]:
        Om = self.Omega
        return F + drive_state(*unbalance_force(self.epsilon, Om * self.t, Om)), Om

    def forcing(self, F: tuple[float, ...] | np.ndarray | None = None, phi: float = 0.0,
                phi_dot: float = 0.0, phi_ddot: float = 0.0) -> ExoForcing:
        """The exosystem forcing over the next step for these inputs (referenced at self.t)."""
        F = [0.0] * self._nf if F is None else [float(f) for f in F]
        return self.exo_forcing(*self.exo_state(F, phi, phi_dot, phi_ddot))

    def exo_forcing(self, u: list[float], omega: float) -> ExoForcing:
        """The exosystem of the layout above with state u (as exo_state gives it)."""
        nf, a = self._nf, np.asarray(u, dtype=float)
        if self.input_mode == EXTRAPOLATE:
            blocks = [Block("ramp", a[:2 * nf].reshape(2, nf), B=self.force_B)]
            rest = a[2 * nf:]
        else:
            blocks = [Block("constant", a[:nf].reshape(1, nf), B=self.force_B)]
            rest = a[nf:]
        if rest.size:
            blocks.append(Block("harmonic", rest.reshape(2, 2), float(omega), self.unbalance_B))
        return ExoForcing(self.system.n, (), tuple(blocks), 0.0)

    def stepper(self, h: float) -> Stepper:
        """The method's Stepper for substep h, kept: its set-up (matrix exponentials) does not
        depend on the forcing, so a run-up (new phi_dot every step) only redoes the probe."""
        st = self._steppers.get(h)
        if st is None:
            st = self._steppers.put(h, Stepper(self.system, self.method, h))
        return st

    def check_work(self, N: float, hs: float, omega: float, rate: float | None = None) -> None:
        """Refuse N substeps of hs at forcing frequency omega when their rounding work
        N max(1, theta), theta = hs max(rate, |omega|), exceeds ROUNDING_WORK_MAX (rate: a
        bound on the system's eigenvalues, default the model's own, fastest_rate)."""
        rate = self._rate if rate is None else rate
        theta = hs * max(rate, abs(omega))
        work = N * max(1.0, theta)
        if work <= ROUNDING_WORK_MAX:
            return
        if theta > ROUNDING_WORK_MAX and hs * rate <= ROUNDING_WORK_MAX:  # the forcing
            name = "phi_dot" if self.drive else "Omega"
            raise GeorotorError(name, f"the unbalance speed {omega:.6g} rad/s times the substep "
                                f"{hs:g} s is {theta:.3g} rad; at most {ROUNDING_WORK_MAX:g} "
                                f"keeps a step accurate: |{name}| must be below "
                                f"{ROUNDING_WORK_MAX / hs:.3g} rad/s at this h")
        if theta > ROUNDING_WORK_MAX:
            raise GeorotorError("h", f"h = {hs:g} s times the fastest rate of the system, "
                                f"{rate:.3g} 1/s (a bound on its eigenvalues), is "
                                f"{theta:.3g}; at most {ROUNDING_WORK_MAX:g} keeps a step "
                                f"accurate: h must be below {ROUNDING_WORK_MAX / rate:.3g}"
                                " s (or check m, k, c: M, K, C)")
        raise GeorotorError("communicationStepSize", f"a step of {N:.4g} substeps (of "
                            f"{hs:g} s) has rounding work N max(1, h rate) = {work:.3g}; at "
                            f"most {ROUNDING_WORK_MAX:g} keeps its relative error below "
                            f"{ROUNDING_WORK_MAX * 2.2e-16:.1g}: take shorter communication "
                            "steps (or a larger h)")

    def substeps(self, H: float, omega: float) -> int:
        """ceil(H / h) substeps for a step H at forcing frequency omega, within the limit (the
        exact flow: 1, one exponential over H, of rounding work EXACT_WORK max(1, H rho))."""
        if get_method(self.method).exact is not None:  # (a cache miss: not the hot path)
            self._check_exact_work(H, omega)
            return 1
        self.check_work(H / self.h, self.h, omega)  # before ceil: H / h may be inf
        N = substeps(H, self.h)
        self.check_work(N, H / N, omega)
        return N

    def _check_exact_work(self, H: float, omega: float) -> None:
        """Refuse an exact step of H at forcing frequency omega when its rounding work
        EXACT_WORK max(1, H max(rate, |omega|)) exceeds ROUNDING_WORK_MAX."""
        work = EXACT_WORK * max(1.0, H * max(self._rate, abs(omega)))
        if work <= ROUNDING_WORK_MAX:
            return
        if EXACT_WORK * H * self._rate <= ROUNDING_WORK_MAX:  # the forcing
            name = "phi_dot" if self.drive else "Omega"
            raise GeorotorError(name, f"an exact step of {H:g} s at the unbalance speed "
                                f"{omega:.6g} rad/s has rounding work {work:.3g}; at most "
                                f"{ROUNDING_WORK_MAX:g} keeps it accurate: |{name}| must be "
                                f"below {ROUNDING_WORK_MAX / (EXACT_WORK * H):.3g} rad/s at "
                                "this communication step")
        raise GeorotorError("communicationStepSize", f"an exact step of {H:g} s (the fastest "
                            f"rate of the system {self._rate:.3g} 1/s, a bound on its "
                            f"eigenvalues) has rounding work {work:.3g}; at most "
                            f"{ROUNDING_WORK_MAX:g} keeps its relative error below "
                            f"{ROUNDING_WORK_MAX * 2.2e-16:.1g}: take shorter communication "
                            "steps")

    def step_map(self, H: float, omega: float, forcing: ExoForcing) -> np.ndarray:
        """Rows of x in the matrix of one communication step on Z = (x, u) (cached per H and
        unbalance frequency; ``forcing`` only supplies the layout on a cache miss)."""
        key = (H, omega)
        Phi = self.cache.get(key)
        if Phi is None:
            N = self.substeps(H, omega)
            Phi = self.cache.put(key, self.stepper(H / N).extended_power(forcing, N)
                                 [: self.system.n])
        return Phi

    def advance(
        self,
        H: float,
        F: tuple[float, ...] | np.ndarray | None = None,
        phi: float = 0.0,
        phi_dot: float = 0.0,
        phi_ddot: float = 0.0,
    ) -> np.ndarray:
        """One communication step of length H from self.t with the inputs at its start
        (drive: shaft angle, speed and acceleration, the last two held over the step).

        Atomic: on bad input (GeorotorError) nothing changes.
        """
        if not (H > 0.0 and math.isfinite(H)):
            raise GeorotorError("communicationStepSize", f"must be finite and > 0, got {H}")
        Fl = [0.0] * self._nf if F is None else list(map(float, F))
        if len(Fl) != self._nf or not math.isfinite(sum(Fl)):
            raise GeorotorError("F", f"need {self._nf} finite force inputs, got {Fl}")
        if self.drive and not math.isfinite(phi + phi_dot + phi_ddot):
            raise GeorotorError("phi", "phi, phi_dot and phi_ddot must be finite, got "
                                f"{phi}, {phi_dot}, {phi_ddot}")
        return self.advance_valid(H, Fl, phi, phi_dot, phi_ddot)

    def advance_valid(self, H: float, F: list[float], phi: float = 0.0, phi_dot: float = 0.0,
                      phi_ddot: float = 0.0) -> np.ndarray:
        """:meth:`advance` for inputs known to be valid: H finite and > 0, F a list of the nf
        force inputs and phi, phi_dot, phi_ddot, all finite floats (what the FMI layer passes:
        it accepts no other values). The hot path of a co-simulation."""
        u, omega = self._exo(F, phi, phi_dot, phi_ddot)
        # the hot path of a co-simulation: the same step map as the last step (a fixed H at
        # a fixed speed), kept in front of the LRU cache
        last = self._last_map
        if H == last[0] and omega == last[1]:
            Phi = last[2]
        else:
            Phi = self.cache.get((H, omega))
            if Phi is None:
                Phi = self.step_map(H, omega, self.exo_forcing(u, omega))
            self._last_map = (H, omega, Phi)
        z = self._z
        if self._small:
            xl = self._xl
            self._pack(z, 0, *(self.xl if xl is None else xl), *u)
            x = self._apply(Phi, z)
            xl = x.tolist()
            # |x| within the bound of _state_bound: energy and velocities are finite; hypot is
            # nan or inf for a non-finite entry, never a spurious overflow
            norm = _hypot(*xl)
            bounded = norm <= self._x_cert
            if not bounded and not all(map(math.isfinite, xl)):
                raise NonFiniteError("state", "q, p would not be finite after this step")
        else:  # finite-element sizes: array copies beat list conversions of n floats
            n = self._n
            z[:n] = self.x
            self._pack(z, 8 * n, *u)
            x = self._apply(Phi, z)
            norm = math.sqrt(_dot(x, x))  # (x.x may overflow: then inf, not bounded)
            bounded = norm <= self._x_cert
            if not bounded and not np.all(np.isfinite(x)):
                raise NonFiniteError("state", "q, p would not be finite after this step")
            xl = None
        self._undo = (self.x, self._xl, self.t, self._F_prev, self._t_prev, self.bounded,
                      self.norm)
        self.x, self._xl, self.bounded, self.norm = x, xl, bounded, norm
        self._F_prev, self._t_prev = F, self.t
        self.t += H
        return x


def fastest_rate(system: Rotor) -> float:
    """A bound on the eigenvalues of A (natural frequencies, damping rates) [1/s]: the row-sum
    norm of A balanced (scipy's matrix_balance: a diagonal similarity of powers of 2, so the
    q and p units do not inflate it; any norm of a similar matrix bounds the spectral
    radius). O(n^2)."""
    from scipy.linalg import matrix_balance

    rate = math.inf
    if np.all(np.isfinite(system.A)):
        B = matrix_balance(system.A, permute=False)[0]
        rate = float(np.abs(B).sum(axis=1).max())
    if not math.isfinite(rate):
        raise GeorotorError("A", "the system matrix [[0, M^-1], [-K, -(C + Omega G) M^-1]] "
                            "has entries beyond the double range: check M (or m), K (k), C (c)"
                            " and Omega")
    return rate


def _state_bound(system: Rotor) -> float:
    """|x|_2 below which the energy and the velocities are certainly finite.

    Energy p^T M^-1 p / 2 + q^T K_s q / 2 and velocities v = M^-1 p, evaluated in floating
    point: every partial sum is at most |p|^T |M^-1| |p| <= |M^-1|_F |p|^2 (and alike for K_s,
    and |M^-1|_F |p| for v; |A| is elementwise, Cauchy-Schwarz), so all stay below
    DERIVED_MAX if (|M^-1|_F + |K_s|_F) |x|^2 / 2 and |M^-1|_F |x| do."""
    mi = float(np.linalg.norm(system.Minv))
    ks = float(np.linalg.norm(0.5 * (system.K + system.K.T)))
    quad = 0.5 * (mi + ks)
    bounds = [math.sqrt(DERIVED_MAX / quad) if quad > 0 else math.inf,
              DERIVED_MAX / mi if mi > 0 else math.inf]
    return min(bounds)


def _input_matrix(
    system: Rotor, dofs: tuple[int, ...], B: np.ndarray | None, name: str
) -> np.ndarray:
    """n x nf matrix putting force channel j on the momentum equation of q[dofs[j]]."""
    n, nd = system.n, system.ndof
    if B is not None:
        B = np.asarray(B, dtype=float)
        if B.ndim != 2 or B.shape[0] != n or not np.all(np.isfinite(B)):
            raise GeorotorError(name, f"must be a finite {n} x nf matrix, got shape {B.shape}")
        return B
    if any(not 0 <= i < nd for i in dofs):
        raise GeorotorError(name, f"dofs {dofs} out of range 0..{nd - 1}")
    out = np.zeros((n, len(dofs)))
    for j, i in enumerate(dofs):
        out[nd + i, j] = 1.0
    return out


# The Jeffcott model's parameters and their ranges (JeffcottRotor.fmu declares these).
JEFFCOTT = {"m": POSITIVE, "k": POSITIVE, "c": NONNEGATIVE, "Omega": FINITE,
            "epsilon": NONNEGATIVE, "h": POSITIVE}


def jeffcott_model(
    m: float = 1.0,
    k: float = 1.0,
    c: float = 0.0,
    Omega: float = 1.02,
    epsilon: float = 0.1,
    method: str = "exp-strang",
    h: float = 0.01,
    drive: bool = False,
    input_mode: str = HOLD,
) -> RotorModel:
    """The Jeffcott rotor of the paper as a :class:`RotorModel` (forces on both directions)."""
    p = checked(JEFFCOTT, m=m, k=k, c=c, Omega=Omega, epsilon=epsilon, h=h)
    return RotorModel(jeffcott(p["m"], p["k"], p["c"]), method, p["h"], p["epsilon"],
                      p["Omega"], drive, input_mode)
