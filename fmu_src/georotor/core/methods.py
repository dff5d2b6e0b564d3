"""The method registry and the one generic engine that runs every row of the tables.

A method is either a *sequence* of exact sub-flows with coefficients (Strang splittings,
compositions and splittings flattened from :mod:`georotor.core.tableaus`) or a Runge-Kutta
*tableau*. :class:`Stepper` builds either for a system and a step h:

* sequences: the sub-flows of :mod:`georotor.core.flows`, prepared once for their sub-steps;
* tableaux: for x' = A x + f(t) the stage equations are linear, so one step is exactly
  x_{n+1} = R x_n + sum_i W_i f(t_n + c_i h), with R and W_i computed once per h (the
  implicit methods are "factorized once per h": one dense solve at build time).

Because every step is affine in x and in the forcing values, a forcing given as a linear
exosystem (:class:`georotor.core.forcing.ExoForcing`) makes each step a matrix in the extended
space (x, u): :meth:`Stepper.extended_matrix` finds it by stepping unit vectors through the
same code. That matrix is the method as an element of the paper's finite-dimensional group.

The third kind, the *exact flow* (``exact``), is that group element itself: the step is
exp(h [[A, E], [0, S]]) on (x, u), so N steps are the exponential at N h
(:meth:`Stepper.extended_power`), exact up to rounding for every exosystem forcing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
from scipy.linalg import expm, matrix_balance

from ..errors import GeorotorError, check_positive
from . import flows as _flows
from .forcing import ExoForcing
from .systems import LinearSystem, Rotor, rotor
from .tableaus import BUTCHERS, COMPOSITIONS, EXACT_FLOWS, SPLITTINGS, Butcher, ExactFlow

Sequence = tuple[tuple[str, float], ...]


@dataclass(frozen=True)
class Method:
    name: str
    order: float  # an integer; inf for the exact flow
    geometric: bool
    explicit: bool
    description: str
    sequence: Sequence | None = None  # splitting/composition: (flow, coefficient of h)
    butcher: Butcher | None = None
    exact: ExactFlow | None = None

    @property
    def needs_rotor(self) -> bool:
        return self.sequence is not None and any(
            _flows.FLOWS[name][1] for name, _ in self.sequence
        )

    @property
    def kind(self) -> str:
        if self.exact is not None:
            return "exact"
        return "runge-kutta" if self.butcher is not None else "splitting"


# --- base methods (symmetric, second order) -------------------------------------------
# Stormer-Verlet kick-drift-kick, with the damping/gyroscopic momentum flow around it so the
# scheme stays symmetric (the "damp" flows vanish when C = 0 and G = 0).
VERLET: Sequence = (("damp", 0.5), ("kick", 0.5), ("drift", 1.0), ("kick", 0.5), ("damp", 0.5))
# kick / exact gyroscopic(+damping) drift / kick.
GYRO_STRANG: Sequence = (("kick", 0.5), ("gyro-drift", 1.0), ("kick", 0.5))
# exact linear flow over h/2, forcing kick over h, exact linear flow over h/2.
EXP_STRANG: Sequence = (("flow", 0.5), ("force", 1.0), ("flow", 0.5))

# The two splittings of the rotor vector field: (drift-type A, kick-type B).
PAIRS = {"": ("gyro-drift", "kick"), "exp-": ("flow", "force")}
BASES = {"": ("verlet", VERLET), "exp-": ("exp-strang", EXP_STRANG)}


def merge(seq: Sequence) -> Sequence:
    """Join neighbouring sub-flows of the same kind (each is a one-parameter group)."""
    out: list[list] = []
    for name, c in seq:
        if c == 0.0:
            continue
        if out and out[-1][0] == name:
            out[-1][1] += c
        else:
            out.append([name, c])
    return tuple((n, c) for n, c in out if c != 0.0)


def compose(base: Sequence, gammas: tuple[float, ...]) -> Sequence:
    """Phi_{g_s h} o ... o Phi_{g_1 h} of a base sequence, flattened."""
    return merge(tuple((n, g * c) for g in gammas for n, c in base))


def alternate(a: tuple[float, ...], b: tuple[float, ...], first: str, A: str, B: str) -> Sequence:
    """B_{b1} A_{a1} B_{b2} ... (first == "B") or A_{a1} B_{b1} A_{a2} ... (first == "A")."""
    x, y, nx, ny = (b, a, B, A) if first == "B" else (a, b, A, B)
    seq = []
    for i in range(max(len(x), len(y))):
        if i < len(x):
            seq.append((nx, x[i]))
        if i < len(y):
            seq.append((ny, y[i]))
    return merge(tuple(seq))


def _build_registry() -> dict[str, Method]:
    reg: dict[str, Method] = {
        "verlet": Method("verlet", 2, True, True,
                         "Stormer-Verlet kick-drift-kick; damping flow around it", VERLET),
        "gyro-strang": Method("gyro-strang", 2, True, True,
                              "kick / exact gyroscopic(+damping) drift / kick", GYRO_STRANG),
        "exp-strang": Method("exp-strang", 2, True, False,
                             "exact linear flow h/2, forcing kick h, exact linear flow h/2",
                             EXP_STRANG),
    }
    for prefix, (base_name, base) in BASES.items():
        explicit = prefix == ""
        for name, comp in COMPOSITIONS.items():
            if prefix not in comp.bases:
                continue
            reg[prefix + name] = Method(
                prefix + name, comp.order, True, explicit,
                f"{comp.source}; composition of {base_name}", compose(base, comp.gammas),
            )
        A, B = PAIRS[prefix]
        for name, sp in SPLITTINGS.items():
            reg[prefix + name] = Method(
                prefix + name, sp.order, True, explicit,
                f"{sp.source}; splitting in {A} (A) and {B} (B)",
                alternate(sp.a, sp.b, sp.first, A, B),
            )
    for name, tab in BUTCHERS.items():
        reg[name] = Method(name, tab.order, tab.geometric, tab.explicit, tab.source, butcher=tab)
    # the exact flow of a Hamiltonian system is symplectic: geometric; implicit in the sense
    # of the registry (no stability limit)
    for name, ex in EXACT_FLOWS.items():
        reg[name] = Method(name, ex.order, True, False, ex.source, exact=ex)
    return reg


METHODS: dict[str, Method] = _build_registry()
GEOMETRIC = tuple(n for n, m in METHODS.items() if m.geometric)
NON_GEOMETRIC = tuple(n for n, m in METHODS.items() if not m.geometric)


def get_method(name: str) -> Method:
    try:
        return METHODS[name]
    except KeyError:
        raise GeorotorError(
            "method", f"unknown method {name!r}; known methods: {', '.join(sorted(METHODS))}"
        ) from None


# --- the engine ---------------------------------------------------------------------


class Stepper:
    """One fixed step h of ``method`` for ``system``: ``step(x, t, f) -> x at t + h``."""

    def __init__(self, system: LinearSystem, method: str | Method, h: float) -> None:
        self.method = get_method(method) if isinstance(method, str) else method
        self.system = system
        self.h = check_positive("h", h)
        m = self.method
        if m.needs_rotor and not system.is_rotor:
            raise GeorotorError("method", f"{m.name!r} needs a rotor (M, K) structure; "
                                "use exp-strang or a Runge-Kutta method for a general A")
        self._exact = m.exact is not None
        if self._exact:
            # (key, forcing, extended matrix) of the last forcing layout: the forcing is kept
            # so that the ids in its key stay its own
            self._last: tuple = (None, None, None)
            self._R = None
            self._c = None
        elif m.sequence is not None:
            self._flows = self._prepare_sequence(m.sequence)
            self._c = None
        else:
            self._R, self._W, self._c = _rk_matrices(system.A, m.butcher, self.h)

    def _prepare_sequence(self, seq: Sequence) -> list:
        sys = self.system
        skip = isinstance(sys, Rotor) and not sys.has_momentum_flow
        seq = merge(tuple((n, c) for n, c in seq if not (skip and _flows.FLOWS[n][2])))
        cache: dict[tuple[str, float], _flows.Flow] = {}
        out = []
        for name, c in seq:
            key = (name, c)
            if key not in cache:
                cache[key] = _flows.FLOWS[name][0](sys, c * self.h)
            out.append(cache[key])
        return out

    def step(self, x: np.ndarray, t: float, f) -> np.ndarray:
        """Advance x (shape (n,) or (n, batch)) from t to t + h under forcing f(t) (for the
        exact flow f must be an ExoForcing: the flow of a general f(t) has no closed form)."""
        if self._exact:
            return self._exact_step(x, t, f)
        if self._c is None:
            for flow in self._flows:
                x, t = flow(x, t, f)
            return x
        y = self._R @ x
        for W, c in zip(self._W, self._c, strict=False):
            y = y + W @ f(t + c * self.h)
        return y

    def _exact_step(self, x: np.ndarray, t: float, f) -> np.ndarray:
        if not isinstance(f, ExoForcing):
            raise GeorotorError("method", "'exact' needs the forcing as a linear exosystem "
                                "(an ExoForcing): the exact flow of a general f(t) has no "
                                "closed form")
        n = self.system.n
        fz = f.at(t)
        P = self.extended_matrix(fz)[:n]
        Fu = P[:, n:] @ fz.u0()
        return P[:, :n] @ x + Fu.reshape(Fu.shape + (1,) * (np.ndim(x) - 1))

    def one_step_matrix(self) -> np.ndarray:
        """R: the step's action on x with no forcing (x_{n+1} = R x_n)."""
        n = self.system.n
        if self._exact:
            if self._R is None:
                self._R = expm_balanced(self.h * self.system.A)
            return self._R
        zero = np.zeros((n, n))
        return self.step(np.eye(n), 0.0, lambda t: zero)

    def extended_power(self, forcing: ExoForcing, N: int) -> np.ndarray:
        """N steps as one matrix on Z = (x, u): the N-th power of :meth:`extended_matrix`
        (binary powering); for the exact flow the exponential at N h itself (no power: the
        exponential's own scaling and squaring takes what it needs)."""
        if self._exact:
            return _exact_extended(self.system, forcing, N * self.h)
        return np.linalg.matrix_power(self.extended_matrix(forcing), N)

    def extended_matrix(self, forcing: ExoForcing) -> np.ndarray:
        """The step as a matrix on Z = (x, u) for an exosystem forcing (independent of t)."""
        if self._exact:
            key = forcing.shape_key()
            if self._last[0] != key:
                self._last = (key, forcing, _exact_extended(self.system, forcing, self.h))
            return self._last[2]
        n, m = self.system.n, forcing.m
        if m == 0:
            # no exosystem: the step is R alone (a blockless probe returns an unbatched
            # zero vector, which the rotor kick cannot broadcast against a batch)
            return self.one_step_matrix()
        probe = forcing.probe(offset=n)
        X = np.zeros((n, n + m))
        X[:, :n] = np.eye(n)
        top = self.step(X, 0.0, probe)
        out = np.zeros((n + m, n + m))
        out[:n] = top
        out[n:, n:] = forcing.u_propagator(self.h)
        return out


def _balance(A: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(A_b, d): A_b = D^-1 A D balanced (LAPACK gebal: D = diag(d), powers of 2, so exact),
    so that a matrix function f(A) = D f(A_b) D^-1 is f(A_b) d_i / d_j; d is None when A is
    balanced already (e.g. the Jeffcott rotor: nothing to undo)."""
    A, (d, _) = matrix_balance(A, permute=False, separate=True)
    return A, None if np.all(d == 1.0) else d


def expm_balanced(X: np.ndarray) -> np.ndarray:
    """exp(X) of the balanced X (:func:`_balance`): a state mixing units (FE rotors: q [m]
    next to p [kg m/s], K ~ 1e9 next to M ~ 1) has a norm far above its spectral radius, and
    the scaling and squaring takes log2 of the norm squarings; balanced, the norm is near the
    fastest rate (fewer squarings, each doubling the relative error of the last). The
    similarity is undone in place (no further matrix of the size of X)."""
    Xb, d = _balance(X)
    E = expm(Xb)
    if d is not None:
        E *= d[:, None]
        E /= d[None, :]
    return E


def _exact_extended(system: LinearSystem, forcing: ExoForcing, tau: float) -> np.ndarray:
    """exp(tau [[A, E], [0, S]]) on Z = (x, u); its u rows are the exosystem's own propagator
    exp(S tau) in closed form, as in every method's extended matrix."""
    n = system.n
    L = forcing.augmented(system.A)
    L *= tau
    out = expm_balanced(L)
    if forcing.m:
        out[n:, :n] = 0.0
        out[n:, n:] = forcing.u_propagator(tau)
    return out


def _rk_matrices(A: np.ndarray, tab: Butcher, h: float):
    """x_{n+1} = R x_n + sum_i W_i f(t_n + c_i h) for a linear RK step (exact algebra).

    Stages: K_i = A (x + h sum_j a_ij K_j) + f_i, i.e. (I - h a (x) A) K = (1 (x) A) x + f.
    Solved for the balanced A_b = T^-1 A T (:func:`_balance`), then R = T R_b T^-1,
    W_i = T W_b,i T^-1: a state mixing units (FE rotors: q [m] next to p [kg m/s], K ~ 1e9)
    otherwise makes the solve ill-conditioned (unbalanced, the composed midpoint map of the
    compressor model drifts in energy a hundred times more).
    """
    A, d = _balance(A)
    R, W, c = _rk_matrices_balanced(A, tab, h)
    if d is None:
        return R, W, c
    T = d[:, None] / d[None, :]
    return R * T, [Wi * T for Wi in W], c


def _rk_matrices_balanced(A: np.ndarray, tab: Butcher, h: float):
    n = A.shape[0]
    a = np.asarray(tab.a, float)
    b = np.asarray(tab.b, float)
    s = len(b)
    lhs = np.eye(s * n) - h * np.kron(a, A)
    rhs = np.hstack([np.kron(np.ones((s, 1)), A), np.eye(s * n)])
    sol = np.linalg.solve(lhs, rhs)  # K = sol[:, :n] x + sol[:, n:] f
    Bsum = h * np.kron(b[None, :], np.eye(n))
    R = np.eye(n) + Bsum @ sol[:, :n]
    Wall = Bsum @ sol[:, n:]
    W = [Wall[:, i * n:(i + 1) * n] for i in range(s)]
    return R, W, tuple(tab.c)


# --- stability limits of explicit methods ------------------------------------------
@cache
def _oscillator() -> Rotor:
    return rotor(np.eye(1), np.eye(1))


def _oscillator_radius(method: Method, theta: float) -> float:
    """Spectral radius of one step of the method on q'' = -q (omega = 1) at h = theta."""
    R = Stepper(_oscillator(), method, theta).one_step_matrix()
    return float(np.abs(np.linalg.eigvals(R)).max())


@cache
def stability_theta(name: str) -> float:
    """Largest theta = h omega for which the method is stable on the undamped oscillator.

    Found numerically from the method's own one-step matrix: the first theta on a scan
    (step 1e-3) where the spectral radius exceeds 1 + 1e-9, refined by bisection (for
    Stormer-Verlet this gives 2, for RK4 2 sqrt(2), as known). Heun has no such interval
    (radius sqrt(1 + theta^4/4) > 1 for every theta > 0); there the limit is where the
    amplitude would grow by more than a factor 2 per natural period 2 pi / omega.
    Implicit and exact-flow methods have none: inf.
    """
    m = get_method(name)
    if not m.explicit:
        return math.inf
    tol = 1e-9  # a stable symmetric map has radius 1 to rounding (1e-15); 1e-9 is growth
    if _oscillator_radius(m, 0.1) > 1 + tol:  # no stability interval (Heun)

        def bad(th: float) -> bool:
            return _oscillator_radius(m, th) ** (2 * math.pi / th) > 2.0
    else:

        def bad(th: float) -> bool:
            return _oscillator_radius(m, th) > 1 + tol

    # scan at 1e-3 (0.1 % above 1), then bisect. A coarser scan steps over narrow unstable
    # gaps (blanes-moan4 is unstable just above 3.1635, stable again before 5.03).
    lo, th = 0.0, 1e-3
    while th < 50.0 and not bad(th):
        lo, th = th, th + 1e-3 if th < 1 else th * 1.001
    hi = th
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if bad(mid) else (mid, hi)
    return lo


def stability_limit(name: str, system: Rotor) -> float:
    """Largest stable h for the system: theta_max / omega_max (inf if none)."""
    th = stability_theta(name)
    return th / system.omega_max if math.isfinite(th) else math.inf


def check_stable(name: str, system: LinearSystem, h: float) -> None:
    """Refuse an h at or beyond the explicit method's stability limit, naming the limit."""
    if not isinstance(system, Rotor):
        return
    limit = stability_limit(name, system)
    if h >= limit:
        raise GeorotorError(
            "h", f"h = {h:g} s is beyond the stability limit of {name!r} for this system "
            f"(h omega_max < {stability_theta(name):.6g}, omega_max = {system.omega_max:.6g} "
            f"rad/s): h must be below {limit:.6g} s"
        )
