"""Campbell diagrams of finite-element rotors, with an integrator's own frequencies.

At each shaft speed W the damped modes of

    M q'' + (C(W) + W G) q' + K(W) q = 0

are the eigenpairs (lambda, x) of the state matrix A(W) (:meth:`FEModel.rotor`, x = (q, p));
K(W), C(W) are the model's bearing and seal coefficients at W (:func:`.speed.model_at`). A
mode's *exact* frequency is the damped natural frequency Im(lambda) [rad/s] and its
logarithmic decrement is ROSS's, 2 pi zeta / sqrt(1 - zeta^2) with zeta = -Re(lambda)/|lambda|,
i.e. -2 pi Re(lambda) / Im(lambda): the log of the ratio of successive peaks of the free
oscillation.

A method's *numerical* frequency of the mode is read off the discrete map: one step of the
method at step h is x_{n+1} = R x_n (:func:`georotor.core.bea.one_step_matrix`), and the mode
appears in R as an eigenpair (mu, u) with u close to x; mu = exp((-d + i w_h) h) gives
w_h = |arg mu| / h, the frequency at which the numerical solution oscillates (the paper's
omega_h, mode by mode). A map cannot show a frequency above pi/h (the step's Nyquist
frequency): |arg mu| lies in [0, pi], a mode above pi/h appears at its alias.

Which modes: at every speed the ``modes`` of smallest |lambda| among the oscillating ones:
Im(lambda) > 0 (a real eigenvalue, an overdamped motion, has no frequency), |lambda| > 0.1
rad/s (ROSS's filter of rigid-body modes) and damping ratio zeta < 1/sqrt(2) (log dec < 2 pi):
a more damped mode has no resonance peak (the magnification of a mode under a force or an
unbalance, |1 - r^2 + 2 i zeta r|^-1 times 1 or r^2, has a maximum at some r > 0 only for
zeta < 1/sqrt(2)), so it has no critical speed; a pair of real eigenvalues that merges into a
complex one starts there at zeta = 1 (compressor_example has such pairs; ROSS shows them).
A mode keeps its number from speed to speed while its shape does: the modal assurance
criterion (MAC) with the shape it had where it was last shown, a one-to-one assignment, at
least MAC_MIN (ROSS's threshold in run_campbell); a mode not recognised gets the next free
number. At the first speed the modes are numbered 1, 2, ... by Im(lambda).

Whirl: at a node with complex amplitudes (a, b) of (x, y), the orbit is a forward circle of
radius f = |a + i b| / 2 plus a backward one of radius b = |a - i b| / 2 (forward: the
shaft's sense of rotation, from x to y). A mode whirls forward (backward) when every node
that moves whirls forward (backward), and is mixed otherwise (ROSS's rule; nodes at rounding
level do not vote, see STILL). It is planar when every moving node's orbit is a straight line
(f = b: a rotor at rest whose x and y stiffnesses differ), where ROSS's label is rounding. A
repeated eigenvalue (an isotropic rotor at rest) has no unique mode shapes: its eigenspace is
split into the most forward and the most backward shape, the limits of the modes as the
speed grows from 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

from ..core import bea
from ..core.methods import check_stable, get_method
from ..errors import GeorotorError, check_positive
from ..host.table import Table
from ..rotor.fedata import FEModel
from ..rotor.model import ROUNDING_WORK_MAX
from .speed import check_speeds, fe_model, grid_note

COLUMNS = ("speed_rad_s", "mode", "whirl", "exact_rad_s", "log_dec", "numerical_rad_s")
# ROSS 2.3.0's run_modal drops |lambda| <= 0.1 (rigid-body modes); so do we.
RIGID = 0.1
# Eigenvalues closer than this (relative) are one repeated eigenvalue: rounding splits a
# repeated pair by about eps |A| / |lambda| (1e-13 relative on the bundled models), and an
# eigenvector computed across a gap g is accurate to about eps / g, still 1e-8 at g = 1e-8.
CLUSTER = 1e-8
# Nodes whose orbit is below this fraction of the mode's largest do not vote on the whirl:
# their orbits are at the level of the eigenvector's rounding (1e-14 of the largest at
# rotor_example's mid-span node, a nodal point of its 3rd to 6th modes), not motion anyone
# could see; ROSS lets them vote and calls such modes mixed. Nodes whose orbit is a straight
# line to this relative ellipticity (|f - b| / (f + b)) do not vote either: their sense is
# rounding too.
STILL = 1e-6
# Modes damped beyond this ratio have no resonance peak (module doc): not shown.
ZETA_MAX = 1.0 / math.sqrt(2.0)
# A shape with at least this MAC to a mode's last shape is that mode (ROSS 2.3.0's
# run_campbell uses 0.9 to recognise a mode from speed to speed).
MAC_MIN = 0.9
WHIRLS = ("forward", "backward", "mixed", "planar")
_EPS = float(np.finfo(float).eps)
# The map's eigenvalues mu are computed to about eps (|mu| <= 1 on a stable map), so a
# frequency |arg mu| / h is good to about eps / h rad/s: 3 digits (1e-3 relative, as
# unbalance.SINGULAR) of the slowest mode shown (RIGID) need h >= eps / (1e-3 RIGID).
H_MIN = _EPS / (1e-3 * RIGID)


class CampbellTable(Table):
    """Rows ``speed_rad_s, mode, whirl, exact_rad_s, log_dec, numerical_rad_s`` (the last NaN
    without a method; whirl one of WHIRLS); ``meta``: model, ndof, modes, method, h,
    warnings (speeds outside the coefficient grid, an unstable map)."""

    def critical_speeds(self, column: str = "exact_rad_s") -> list[dict]:
        """Where a mode's frequency curve crosses the 1x line (frequency = speed), linear
        between neighbouring speeds: [{mode, whirl, speed_rad_s}], in speed order."""
        out = []
        for mode in sorted({r["mode"] for r in self.rows}):
            rows = [r for r in self.rows if r["mode"] == mode]
            for a, b in zip(rows, rows[1:]):
                fa = a[column] - a["speed_rad_s"]
                fb = b[column] - b["speed_rad_s"]
                if not (math.isfinite(fa) and math.isfinite(fb)) or fa * fb > 0 or fa == fb:
                    continue
                if fa == 0 and out and out[-1]["mode"] == mode \
                        and out[-1]["speed_rad_s"] == a["speed_rad_s"]:
                    continue
                w = a["speed_rad_s"] + fa * (b["speed_rad_s"] - a["speed_rad_s"]) / (fa - fb)
                out.append({"mode": mode, "whirl": a["whirl"] if abs(fa) <= abs(fb)
                            else b["whirl"], "speed_rad_s": float(w)})
        return sorted(out, key=lambda c: c["speed_rad_s"])


# --- modes at one speed --------------------------------------------------------------------
def circular_parts(fe: FEModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(forward, backward) orbit radii at every node of the complex shape q (ndof,) or
    (ndof, m): |a + i b| / 2 and |a - i b| / 2 for the x, y amplitudes (a, b)."""
    a = q[fe.dof(0, 0)::fe.dofs_per_node]
    b = q[fe.dof(0, 1)::fe.dofs_per_node]
    return np.abs(a + 1j * b) / 2, np.abs(a - 1j * b) / 2


def whirl(fe: FEModel, q: np.ndarray) -> str:
    """forward, backward, mixed or planar: the sense of every node's orbit (module doc)."""
    f, b = circular_parts(fe, q)
    size = f + b
    voting = (size > STILL * size.max()) & (np.abs(f - b) > STILL * size)
    if not voting.any():
        return "planar"
    fwd = f[voting] > b[voting]
    if fwd.all():
        return "forward"
    if not fwd.any():
        return "backward"
    return "mixed"


def _split_repeated(fe: FEModel, V: np.ndarray) -> np.ndarray:
    """A basis of the eigenspace V (ndof, d) of a repeated eigenvalue ordered from the most
    forward to the most backward shape: the generalized eigenvectors of the forward part of
    the orbits against the whole (both Hermitian in the combination coefficients)."""
    n = fe.dofs_per_node
    X, Y = V[fe.dof(0, 0)::n], V[fe.dof(0, 1)::n]
    Pf, Pb = X + 1j * Y, X - 1j * Y
    Af, Ab = Pf.conj().T @ Pf, Pb.conj().T @ Pb
    try:
        _, c = sla.eigh(Af, Af + Ab)
    except np.linalg.LinAlgError:  # no x, y motion in some combination (pure tilting): no
        return V  # whirl to split by
    return V @ c[:, ::-1]


def oscillating_modes(fe: FEModel, W: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lambda, X, A) at speed W for the model as given (K and C as they are): the oscillating
    eigenvalues (Im > 0, |lambda| > RIGID, zeta < ZETA_MAX), ascending in |lambda|, their
    state eigenvectors X (2 ndof, m; q part of unit length), repeated eigenvalues split by
    whirl (module doc), and the state matrix A."""
    A = fe.rotor(W).A
    lam, V = np.linalg.eig(A)
    keep = (lam.imag > 0) & (np.abs(lam) > RIGID) & (-lam.real < ZETA_MAX * np.abs(lam))
    lam, V = lam[keep], V[:, keep]
    order = np.argsort(np.abs(lam), kind="stable")
    lam, V = lam[order], V[:, order]
    n = fe.ndof
    i = 0
    while i < len(lam):
        j = i + 1
        while j < len(lam) and abs(lam[j] - lam[i]) <= CLUSTER * abs(lam[i]):
            j += 1
        if j - i > 1:  # a repeated eigenvalue: split its space by whirl (q part decides)
            q = V[:n, i:j]
            c = np.linalg.lstsq(q, _split_repeated(fe, q), rcond=None)[0]
            V[:, i:j] = V[:, i:j] @ c
        i = j
    V = V / np.linalg.norm(V[:n], axis=0)
    return lam, V, A


def mac(U: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Modal assurance criterion |u^H v|^2 / (|u|^2 |v|^2) of every column pair."""
    num = np.abs(U.conj().T @ V) ** 2
    return num / np.outer(np.sum(np.abs(U) ** 2, 0), np.sum(np.abs(V) ** 2, 0))


def _assign(score: np.ndarray) -> np.ndarray:
    """For each row the column of a one-to-one assignment maximizing the total score (-1:
    none left)."""
    rows, cols = linear_sum_assignment(-score)
    out = np.full(score.shape[0], -1)
    out[rows] = cols
    return out


def numerical_frequencies(fe: FEModel, W: float, method: str, h: float,
                          Q: np.ndarray) -> tuple[np.ndarray, float]:
    """(|arg mu| / h for each mode shape, the map's spectral radius): the one-step map of the
    method at speed W, and for each column of Q (the q part of a continuous eigenvector with
    Im lambda > 0) the map's eigenpair whose shape matches (MAC, one-to-one). The conjugate
    of a forward circular shape is the backward one, so among equal matches the eigenvalue
    with Im mu >= 0 wins (the frequency's sign); a mode above pi/h matches only a lower-half
    eigenvalue: |arg mu| is its alias."""
    R = bea.one_step_matrix(fe.rotor(W), method, h)
    mu, U = np.linalg.eig(R)
    radius = float(np.abs(mu).max())
    # the tie-break is far below the MAC of different shapes (0 for forward against backward)
    j = _assign(mac(Q, U[: fe.ndof]) + 1e-3 * (mu.imag >= 0)[None, :])
    out = np.full(Q.shape[1], math.nan)
    out[j >= 0] = np.abs(np.angle(mu[j[j >= 0]])) / h
    return out, radius


def rate_bound(fe: FEModel, speeds: np.ndarray) -> float:
    """A bound [1/s] on the eigenvalues of the state matrix A(W) at every speed from
    min(speeds) to max(speeds): the row-sum norm of D^-1 A(W) D, one diagonal scaling D
    (scipy's matrix_balance at the fastest speed) for all, at the ends of the range and the
    coefficient grid's speeds inside it. Between those A(W) is affine in W (K(W), C(W) linear,
    W G), so the norm, convex in W, is largest at one of them."""
    from scipy.linalg import matrix_balance

    lo, hi = float(np.min(speeds)), float(np.max(speeds))
    where = {lo, hi} | {float(g) for g in fe.speed_grid if lo < g < hi}
    top = hi if abs(hi) >= abs(lo) else lo
    A = fe.at(top)[0].rotor(top).A
    d = matrix_balance(A, permute=False, separate=True)[1][0]
    rate = 0.0
    for W in where:
        A = fe.at(W)[0].rotor(W).A
        rate = max(rate, float((np.abs(A) * (d[None, :] / d[:, None])).sum(axis=1).max()))
    return rate


def check_h(fe: FEModel, speeds: np.ndarray, h: float, name: str = "h") -> float:
    """``h`` if a method's map at step h shows the model's frequencies at these speeds: from
    H_MIN (3 digits of the slowest mode shown) to the step at which h times the fastest rate
    (:func:`rate_bound`) reaches ROUNDING_WORK_MAX (beyond, the map is rounding noise: the
    core refuses such substeps too); else GeorotorError naming ``name`` and the range."""
    h = check_positive(name, h)
    rate = rate_bound(fe, speeds)
    top = ROUNDING_WORK_MAX / rate
    why = (f"(below, the map's frequencies keep fewer than 3 digits; above, h times the "
           f"fastest rate of {fe.name!r} at these speeds, {rate:.3g} 1/s, exceeds "
           f"{ROUNDING_WORK_MAX:g} and the map is rounding noise)")
    if top < H_MIN:
        raise GeorotorError(name, f"no step works here: h must be at least {H_MIN:.3g} s and "
                            f"at most {top:.3g} s {why}")
    if not H_MIN <= h <= top:
        raise GeorotorError(name, f"must be in [{H_MIN:.3g}, {top:.3g}] s {why}, got {h:g}")
    return h


# --- the diagram ---------------------------------------------------------------------------
def _numbers(last: dict[int, np.ndarray], lam: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Mode numbers of the shapes Q (columns): a known mode's where the MAC with its last
    shape is >= MAC_MIN (one-to-one, best total), new numbers (in Im(lambda) order) else."""
    ids = np.zeros(len(lam), dtype=int)
    known = list(last)
    if known:
        score = mac(np.column_stack([last[i] for i in known]), Q).T  # shapes x known modes
        j = _assign(score)
        for k in range(len(lam)):
            if j[k] >= 0 and score[k, j[k]] >= MAC_MIN:
                ids[k] = known[j[k]]
    nxt = max(known, default=0) + 1
    for k in sorted(np.flatnonzero(ids == 0), key=lambda k: lam[k].imag):
        ids[k], nxt = nxt, nxt + 1
    return ids


def campbell(model: str | Path | FEModel, speeds: Sequence[float] | np.ndarray,
             modes: int = 6, method: str | None = None, h: float | None = None,
             on_rows: Callable[[list[dict]], None] | None = None) -> CampbellTable:
    """The Campbell diagram of ``model`` (a bundled name, an .npz path or an FEModel) at
    ``speeds`` [rad/s]: the ``modes`` lowest modes at each speed, numbered as followed from
    speed to speed (module doc), and with ``method`` and ``h``
    the method's frequency of each mode at step h. Rows in speed order, then mode order;
    ``on_rows`` sees each speed's rows as soon as they exist."""
    fe = fe_model(model)
    speeds = check_speeds(speeds, fe=fe)
    if isinstance(modes, bool) or not isinstance(modes, (int, np.integer)) or modes < 1:
        raise GeorotorError("modes", f"must be a whole number >= 1, got {modes!r}")
    if (method is None) != (h is None):
        raise GeorotorError("method" if method is None else "h",
                            "give both a method and its step h, or neither")
    warnings = [w for w in (grid_note(fe, speeds),) if w]
    if method is not None:
        method = get_method(method).name
        h = check_h(fe, speeds, h)
    rows: list[dict] = []
    last: dict[int, np.ndarray] = {}  # mode number -> its shape (q part) where last shown
    unstable = ""
    for W in speeds:
        fe_W, _ = fe.at(float(W))
        lam, X, _ = oscillating_modes(fe_W, float(W))
        if len(lam) == 0:
            raise GeorotorError("model", f"{fe.name!r} has no oscillating mode at "
                                f"{W:g} rad/s")
        lam, Q = lam[:modes], X[: fe.ndof, :modes]
        ids = _numbers(last, lam, Q)
        for k, i in enumerate(ids):
            last[i] = Q[:, k]
        num = np.full(len(lam), math.nan)
        if method is not None:
            num, radius = numerical_frequencies(fe_W, float(W), method, h, Q)
            if not unstable:  # K(W) moves the limit: checked until it is passed once
                try:
                    check_stable(method, fe_W.rotor(float(W)), h)
                except GeorotorError as e:
                    # eig's eigenvalues are exact for a matrix within eps |R| of R, so on a
                    # map growing by rho per step a mode's mu is only good to ~ eps rho
                    unstable = (f"at {W:g} rad/s {e}; the map is unstable there (it grows by "
                                f"up to {radius:.3g} per step): its frequencies are shown, "
                                f"accurate only to about {_EPS * radius:.0e} relative")
                    warnings.append(unstable)
        new = [{"speed_rad_s": float(W), "mode": int(ids[k]), "whirl": whirl(fe, Q[:, k]),
                "exact_rad_s": float(lam[k].imag),
                "log_dec": float(-2 * math.pi * lam[k].real / lam[k].imag),
                "numerical_rad_s": float(num[k])} for k in np.argsort(ids)]
        rows += new
        if on_rows is not None:
            on_rows(new)
    meta = {"model": fe.name, "ndof": fe.ndof, "modes": int(modes), "method": method, "h": h,
            "warnings": warnings}
    return CampbellTable(COLUMNS, rows, meta)
