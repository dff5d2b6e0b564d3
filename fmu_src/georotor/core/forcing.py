"""Forcing f(t) as a linear exosystem: the paper's finite sub-algebras made concrete.

Every forcing georotor steps with lies, over the span it is used on, in a finite-dimensional
space of functions closed under d/dt (the paper's C_{Omega,k}, plus polynomials of degree 1
for extrapolated inputs). Such a space is the solution space of a linear exosystem

    u' = S u,      F(t0 + tau) = E u(tau),

so the extended phase space (x, t) can be replaced by (x, u), where every method is a matrix
(:func:`georotor.core.methods.Stepper.extended_matrix`). A forcing is a sum of *blocks*:

* ``constant``: F = c (a held input; the k = 0 part of C_{Omega,k});
* ``ramp``:     F = c + r tau (a linearly extrapolated input); u = (c, r);
* ``harmonic`` at frequency w: F = y cos(w tau) + z sin(w tau); u = (y, z), y' = w z, z' = -w y.

Each block carries amplitudes of shape (d, nf) for nf force channels; they act on the state
through the forcing's ``dofs`` (indices into x) or, where the block has one, through its own
input matrix ``B`` (n x nf: e.g. a force at a finite-element node seen in modal coordinates).
An extra trailing batch axis on the amplitudes is allowed (used to probe methods).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import check_finite

_DIM = {"constant": 1, "ramp": 2, "harmonic": 2}


@dataclass(frozen=True, eq=False)
class Block:
    kind: str
    amplitudes: np.ndarray  # (d, nf) or (d, nf, batch): value coefficients at tau = 0
    omega: float = 0.0
    B: np.ndarray | None = None  # (n, nf) input matrix; None: the forcing's dofs

    def __post_init__(self) -> None:
        if self.kind not in _DIM:
            raise ValueError(f"block kind must be one of {sorted(_DIM)}, got {self.kind!r}")

    @property
    def dim(self) -> int:
        return _DIM[self.kind]

    @property
    def nf(self) -> int:
        return self.amplitudes.shape[1]

    def with_amplitudes(self, amplitudes: np.ndarray) -> Block:
        return Block(self.kind, amplitudes, self.omega, self.B)

    def generator(self) -> np.ndarray:
        """S_b (d x d) with u' = S_b u for one forced coordinate."""
        if self.kind == "constant":
            return np.zeros((1, 1))
        if self.kind == "ramp":
            return np.array([[0.0, 1.0], [0.0, 0.0]])
        w = self.omega
        return np.array([[0.0, w], [-w, 0.0]])

    def propagator(self, tau: float) -> np.ndarray:
        """exp(S_b tau) in closed form."""
        if self.kind == "constant":
            return np.ones((1, 1))
        if self.kind == "ramp":
            return np.array([[1.0, tau], [0.0, 1.0]])
        c, s = np.cos(self.omega * tau), np.sin(self.omega * tau)
        return np.array([[c, s], [-s, c]])

    def value(self, tau: float) -> np.ndarray:
        """F contribution at tau: first row of exp(S_b tau) u0, shape (nf[, batch]).

        Written out per kind (the first rows of :meth:`propagator`): this runs at every kick
        of a looped stepper, where building the matrix cost most of the step."""
        a = self.amplitudes
        if self.kind == "constant":
            return a[0]
        if self.kind == "ramp":
            return a[0] + tau * a[1]
        wt = self.omega * tau
        return math.cos(wt) * a[0] + math.sin(wt) * a[1]


@dataclass(frozen=True, eq=False)
class ExoForcing:
    """F(t) = sum of blocks, acting on state coordinates ``dofs`` of an n-dimensional x."""

    n: int
    dofs: tuple[int, ...]
    blocks: tuple[Block, ...]
    t0: float = 0.0
    _dofs: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_dofs", np.asarray(self.dofs, dtype=int))

    def __call__(self, t: float) -> np.ndarray:
        """Full-state forcing vector f(t), shape (n,) or (n, batch)."""
        tau = t - self.t0
        out = None
        for b in self.blocks:
            F = b.value(tau)
            if out is None:
                out = np.zeros((self.n,) + np.shape(F)[1:])
            if b.B is None:
                out[self._dofs] += F
            else:
                out += b.B @ F
        return np.zeros(self.n) if out is None else out

    # --- the exosystem view -----------------------------------------------------------
    @property
    def m(self) -> int:
        """Dimension of u."""
        return sum(b.dim * b.nf for b in self.blocks)

    def u0(self) -> np.ndarray:
        """Exosystem state at t0, flattened block by block, row-major over (d, nf)."""
        if not self.blocks:  # unforced: an empty exosystem (np.concatenate needs one array)
            return np.zeros(0)
        return np.concatenate([b.amplitudes.reshape(b.dim * b.nf) for b in self.blocks])

    def u_propagator(self, tau: float) -> np.ndarray:
        """exp(S tau) for the flattened u (block diagonal, kron with I_nf)."""
        return _block_diag([np.kron(b.propagator(tau), np.eye(b.nf)) for b in self.blocks])

    def generator(self) -> tuple[np.ndarray, np.ndarray]:
        """(S, E): u' = S u and f = E u (E maps u to the full state, shape (n, m))."""
        S = _block_diag([np.kron(b.generator(), np.eye(b.nf)) for b in self.blocks])
        E = np.zeros((self.n, self.m))
        col = 0
        for b in self.blocks:
            # the first row of a block is the value
            if b.B is None:
                E[self._dofs, col:col + b.nf] = np.eye(b.nf)
            else:
                E[:, col:col + b.nf] = b.B
            col += b.dim * b.nf
        return S, E

    def augmented(self, A: np.ndarray) -> np.ndarray:
        """[[A, E], [0, S]]: the generator of x' = A x + E u, u' = S u on Z = (x, u)."""
        S, E = self.generator()
        n, m = self.n, S.shape[0]
        big = np.zeros((n + m, n + m))
        big[:n, :n], big[:n, n:], big[n:, n:] = A, E, S
        return big

    def shape_key(self) -> tuple:
        """What the exosystem's generator depends on (not the amplitudes): a cache key."""
        return (self.n, self.dofs) + tuple(
            (b.kind, b.omega, b.nf, None if b.B is None else id(b.B)) for b in self.blocks
        )

    def probe(self, offset: int = 0) -> ExoForcing:
        """Same blocks with unit amplitudes: batch column offset + j is the j-th u coordinate
        (columns before ``offset`` see no forcing)."""
        blocks = []
        col = offset
        width = offset + self.m
        for b in self.blocks:
            d = b.dim * b.nf
            amp = np.zeros((d, width))
            amp[:, col:col + d] = np.eye(d)
            blocks.append(b.with_amplitudes(amp.reshape(b.dim, b.nf, width)))
            col += d
        return ExoForcing(self.n, self.dofs, tuple(blocks), 0.0)

    def at(self, t: float) -> ExoForcing:
        """The same forcing, re-referenced to t0 = t (amplitudes advanced exactly)."""
        tau = t - self.t0
        blocks = tuple(
            b.with_amplitudes(np.tensordot(b.propagator(tau), b.amplitudes, axes=(1, 0)))
            for b in self.blocks
        )
        return ExoForcing(self.n, self.dofs, blocks, float(t))

    def frequencies(self) -> tuple[float, ...]:
        return tuple(sorted({abs(b.omega) for b in self.blocks if b.kind == "harmonic"}))

    @property
    def periodic(self) -> bool:
        """False when a ramp with nonzero slope is present (polynomial, not in C_Omega)."""
        return not any(b.kind == "ramp" and np.any(b.amplitudes[1] != 0) for b in self.blocks)


def _block_diag(mats: list[np.ndarray]) -> np.ndarray:
    size = sum(m.shape[0] for m in mats)
    out = np.zeros((size, size))
    i = 0
    for m in mats:
        d = m.shape[0]
        out[i:i + d, i:i + d] = m
        i += d
    return out


def no_forcing(n: int) -> ExoForcing:
    return ExoForcing(n, (), (), 0.0)


def harmonic(omega: float, cos_amp, sin_amp, t0: float = 0.0) -> Block:
    """F = a cos(omega t) + b sin(omega t) as a harmonic block referenced at t0."""
    a, b = np.asarray(cos_amp, float), np.asarray(sin_amp, float)
    c, s = np.cos(omega * t0), np.sin(omega * t0)
    # value at t0 and derivative/omega at t0
    y = a * c + b * s
    z = -a * s + b * c
    return Block("harmonic", np.stack([y, z]), float(omega))


def unbalance(
    n: int, dofs: tuple[int, int], epsilon: float, Omega: float, phase: float = 0.0
) -> ExoForcing:
    """The paper's f(t) = epsilon Omega^2 (-cos(Omega t + phase), sin(Omega t + phase)) on dofs.

    (The drive form F1 = -eps (phi'^2 cos phi + phi'' sin phi), F2 = eps (phi'^2 sin phi -
    phi'' cos phi) with phi = Omega t + phase, phi'' = 0.)
    """
    epsilon = check_finite("epsilon", epsilon)
    Omega = check_finite("Omega", Omega)
    return ExoForcing(n, tuple(dofs), (drive_block(epsilon, phase, Omega),), 0.0)


def unbalance_force(
    epsilon: float, phi: float, phi_dot: float, phi_ddot: float = 0.0
) -> tuple[float, float]:
    """The force of an unbalance epsilon = m e on a shaft at angle phi: epsilon d^2/dt^2
    (cos phi, -sin phi) = (-eps (phi'^2 cos phi + phi'' sin phi), eps (phi'^2 sin phi -
    phi'' cos phi)). The one formula of georotor for it (scalar floats: it runs on the hot
    paths); its phi'' terms are the tangential part, unbalance_force(eps, phi, 0, phi'')."""
    c, s = math.cos(phi), math.sin(phi)
    w2 = phi_dot * phi_dot
    return (-epsilon * (w2 * c + phi_ddot * s), epsilon * (w2 * s - phi_ddot * c))


def drive_block(epsilon: float, phi: float, phi_dot: float, phi_ddot: float = 0.0) -> Block:
    """Unbalance of a shaft at angle phi(t0 + tau) = phi + phi_dot tau over the step, with the
    acceleration phi_ddot held: :func:`unbalance_force` at phi + phi_dot tau, harmonic at
    phi_dot.

    Its (y, z) is :func:`drive_state` of the force at tau = 0.
    """
    u = drive_state(*unbalance_force(epsilon, phi, phi_dot, phi_ddot))
    return Block("harmonic", np.array(u).reshape(2, 2), float(phi_dot))


def drive_state(f1: float, f2: float) -> list[float]:
    """The flattened (y, z) = (F(0), F'(0) / phi_dot) = ((f1, f2), (f2, -f1)) of a rotating
    force (f1, f2) at tau = 0: d/dtau turns it by phi_dot."""
    return [f1, f2, f2, -f1]


def held(F) -> Block:
    """An input held constant over the step."""
    return Block("constant", np.asarray(F, float).reshape(1, -1))


def ramp(F, slope) -> Block:
    """An input extrapolated linearly over the step: F + slope tau."""
    return Block("ramp", np.stack([np.asarray(F, float), np.asarray(slope, float)]))


def fourier(
    n: int, dofs: tuple[int, ...], Omega: float, a0=None, cos=(), sin=()
) -> ExoForcing:
    """f(t) = a0 + sum_k a_k cos(k Omega t) + b_k sin(k Omega t): an element of C_{Omega,k}."""
    nf = len(dofs)
    blocks = []
    if a0 is not None:
        blocks.append(held(np.broadcast_to(np.asarray(a0, float), (nf,))))
    for k, (a, b) in enumerate(zip(cos, sin, strict=False), start=1):
        blocks.append(harmonic(k * Omega, a, b))
    return ExoForcing(n, tuple(dofs), tuple(blocks), 0.0)


def sub_algebra(forcing: ExoForcing, A_in_sp: bool, n: int) -> dict:
    """Which finite sub-algebra L_{Omega,k,0}(R^n, g) of the paper the system belongs to.

    Frequencies must be integer multiples k Omega of a base frequency (the smallest one);
    returns the base Omega, k, the dimension dim g + (2k + 1) n + 1 (Proposition 2.2) and a
    readable name. A ramp (polynomial forcing) is reported as not periodic.
    """
    g = f"sp({n})" if A_in_sp else f"gl({n})"
    dim_g = n * (n + 1) // 2 if A_in_sp else n * n
    freqs = [w for w in forcing.frequencies() if w > 0]
    if not forcing.periodic:
        return {"periodic": False, "Omega": None, "k": None, "dimension": None,
                "name": f"polynomial forcing: not in L_Omega(R^{n}, {g})"}
    if not freqs:
        return {"periodic": True, "Omega": 0.0, "k": 0, "dimension": dim_g + n + 1,
                "name": f"L_(Omega,0,0)(R^{n}, {g})"}
    base = min(freqs)
    ks = [w / base for w in freqs]
    # integer multiples up to rounding of the user's frequencies (1e-9 relative: a
    # deliberately detuned second frequency differs by far more)
    if any(abs(k - round(k)) > 1e-9 * k for k in ks):
        return {"periodic": False, "Omega": base, "k": None, "dimension": None,
                "name": "incommensurate frequencies: quasi-periodic, no single L_Omega"}
    k = int(round(max(ks)))
    return {"periodic": True, "Omega": base, "k": k, "dimension": dim_g + (2 * k + 1) * n + 1,
            "name": f"L_(Omega,{k},0)(R^{n}, {g}), Omega = {base:g}"}
