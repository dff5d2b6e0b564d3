"""Methods as data: every integrator of georotor is one row of a table here.

Four kinds of rows, each run by one generic engine in :mod:`georotor.core.methods`:

* ``Composition``: palindromic weights g of a symmetric second-order base method,
  Phi_h = Phi_{g_s h} o ... o Phi_{g_1 h}.
* ``Splitting``: coefficients of alternating exact sub-flows ``B_{b1 h} A_{a1 h} B_{b2 h} ...``
  (B the kick-type flow, applied first where ``first == "B"``).
* ``Butcher``: a Runge-Kutta tableau (a, b, c), applied to x' = A x + f(t) with the
  stage forcing evaluated at t + c_i h (the extended phase space (x, t) with t' = 1).
* ``ExactFlow``: no coefficients: the exact flow of the linear system with its forcing as a
  linear exosystem, exp(h [[A, E], [0, S]]) on the extended space (x, u).

Sources: ``../shared/reference/splitting-coefficients.md`` (primary references given per
row); each set's order is checked numerically in ``tests/test_methods.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Composition:
    """Palindromic composition of a symmetric 2nd-order base method."""

    gammas: tuple[float, ...]
    order: int
    source: str
    # the bases it is offered over: "" = verlet, "exp-" = exp-strang (see methods.BASES)
    bases: tuple[str, ...] = ("", "exp-")


@dataclass(frozen=True)
class Splitting:
    """Symmetric splitting in two exact sub-flows A (drift type) and B (kick type).

    ``b`` and ``a`` are the full (already mirrored) coefficient sequences; with
    ``first == "B"`` the map is B_{b1} A_{a1} B_{b2} ... A_{a_m} B_{b_{m+1}}.
    """

    a: tuple[float, ...]
    b: tuple[float, ...]
    first: str
    order: int
    source: str


@dataclass(frozen=True)
class Butcher:
    """Runge-Kutta tableau; ``geometric`` is True for symplectic (Gauss) methods."""

    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    c: tuple[float, ...]
    order: int
    geometric: bool
    source: str

    @property
    def explicit(self) -> bool:
        a = np.asarray(self.a)
        return bool(np.all(np.triu(a) == 0.0))


@dataclass(frozen=True)
class ExactFlow:
    """The exact flow of x' = A x + E u, u' = S u: Z = (x, u) -> exp(h [[A, E], [0, S]]) Z."""

    source: str
    order: float = math.inf  # no truncation error: exact up to rounding, for every h


def _mirror(half: tuple[float, ...], middle: float | None = None) -> tuple[float, ...]:
    """(w1..wk) -> (w1..wk, middle, wk..w1) or (w1..wk, wk..w1) if middle is None."""
    tail = tuple(reversed(half))
    return half + ((middle,) if middle is not None else ()) + tail


def _with_middle(half: tuple[float, ...]) -> tuple[float, ...]:
    """Palindrome whose middle weight makes the weights sum to 1 (consistency)."""
    return _mirror(half, 1.0 - 2.0 * sum(half))


def suzuki(base: tuple[float, ...], order: int) -> tuple[float, ...]:
    """Suzuki's fractal composition (Suzuki, Phys. Lett. A 146 (1990) 319; Hairer, Lubich &
    Wanner, Geometric Numerical Integration, Section II.4) of a symmetric method of even
    ``order`` p, given as its stages ``base`` (fractions of its substep): five substeps g, g,
    1 - 4 g, g, g of it, with 4 g + (1 - 4 g) = 1 (consistency) and 4 g^(p+1) + (1 - 4 g)^(p+1)
    = 0 (the leading error term of a symmetric method is odd, of degree p + 1: the five cancel
    it), so g = 1/(4 - 4^(1/(p+1))); the result is symmetric, of order p + 2."""
    g = 1.0 / (4.0 - 4.0 ** (1.0 / (order + 1)))
    return tuple(a * b for a in (g, g, 1.0 - 4.0 * g, g, g) for b in base)


def stage_offsets(fractions: tuple[float, ...]) -> tuple[tuple[float, float], ...]:
    """(offset, fraction) of each substep of a composition within the step, in order: each
    starts where the last ended."""
    out, off = [], 0.0
    for g in fractions:
        out.append((off, g))
        off += g
    return tuple(out)


# --- compositions of a symmetric second-order method -----------------------------------
_TJ = 1.0 / (2.0 - 2.0 ** (1.0 / 3.0))  # 1.3512071919596578 (triple jump)

COMPOSITIONS: dict[str, Composition] = {
    "yoshida4": Composition(
        _with_middle((_TJ,)), 4,
        "triple jump: Creutz-Gocksch 1989; Forest-Ruth 1990; Yoshida, Phys. Lett. A 150 (1990) 262",
    ),
    "suzuki4": Composition(
        suzuki((1.0,), 2), 4, "Suzuki fractal, Phys. Lett. A 146 (1990) 319"
    ),
    "yoshida6": Composition(
        _with_middle((0.784513610477560, 0.235573213359357, -1.17767998417887)), 6,
        "Yoshida 1990, solution A (w3, w2, w1, w0, w1, w2, w3)",
    ),
    "kahan-li6": Composition(
        _mirror(
            (0.39216144400731413928, 0.33259913678935943860, -0.70624617255763935981,
             0.08221359629355080023),
            0.79854399093482996340,
        ), 6, "Kahan-Li, Math. Comp. 66 (1997) 1089 (s9odr6a)",
    ),
    "kahan-li8": Composition(
        _mirror(
            (0.13020248308889008088, 0.56116298177510838456, -0.38947496264484728641,
             0.15884190655515560090, -0.39590389413323757734, 0.18453964097831570709,
             0.25837438768632204729, 0.29501172360931029887),
            -0.60550853383003451170,
        ), 8, "Kahan-Li, Math. Comp. 66 (1997) 1089 (s17odr8a)",
    ),
    # 35 stages: w0 (the middle) and w1..w17 mirrored around it, as tabulated by its authors
    # and in OrdinaryDiffEq.jl's symplectic tableaus (SofSpa10). Over verlet only: over
    # exp-strang its error is the forcing quadrature's alone, whose order-10 regime lies
    # below double-precision round-off on any test problem we tried, so it cannot be checked.
    "sofspa10": Composition(
        _mirror(tuple(reversed((
            0.04967437063972987905456880, 0.05066509075992449633587434,
            0.05194250296244964703718290, -0.39203335370863990644808194,
            -0.00486636058313526176219566, 0.41143087395589023782070412,
            0.10308739852747107731580277, -0.39910563013603589787862981,
            0.36613344954622675119314812, 0.11199342399981020488957508,
            0.07497334315589143566613711, -0.26973340565451071434460973,
            0.13096206107716486317465686, -0.22959284159390709415121340,
            0.02791838323507806610952027, 0.31309610341510852776481247,
            0.07879572252168641926390768))),
            0.04931773575959453791768001,
        ), 10, "Sofroniou-Spaletta, Optim. Methods Softw. 20 (2005) 597 (35 stages)", ("",),
    ),
    "mclachlan8": Composition(
        _mirror(
            (0.74167036435061295345, -0.40910082580003159400, 0.19075471029623837995,
             -0.57386247111608226666, 0.29906418130365592384, 0.33462491824529818378,
             0.31529309239676659663),
            -0.79688793935291635402,
        ), 8, "McLachlan, SIAM J. Sci. Comput. 16 (1995) 151",
    ),
}


# --- splittings in the two sub-flows directly ------------------------------------------
# SRKN6b: 7 kicks, 6 drifts; the listed a's are the first half, the middle drift makes
# the drifts sum to 1; the b's with the middle kick sum to 1.
_BM4_B = (0.0829844064174052, 0.396309801498368, -0.0390563049223486)
_BM4_A = (0.245298957184271, 0.604872665711080)
_BM4_a = _mirror(_BM4_A + (0.5 - sum(_BM4_A),))
_BM4_b = _with_middle(_BM4_B)
# SRKN11b: 12 kicks, 11 drifts.
_BM6_B = (0.0414649985182624, 0.198128671918067, -0.0400061921041533, 0.0752539843015807,
          -0.0115113874206879)
_BM6_A = (0.123229775946271, 0.290553797799558, -0.127049212625417, -0.246331761062075,
          0.357208872795928)
_BM6_b = _mirror(_BM6_B + (0.5 - sum(_BM6_B),))
_BM6_a = _with_middle(_BM6_A)

_S19 = math.sqrt(19.0)
_ML4 = ((146 + 5 * _S19) / 540, (-2 + 10 * _S19) / 135, 1 / 5, (-23 - 20 * _S19) / 270,
        (14 - _S19) / 108)


def _lie_trotter_pair(alpha: tuple[float, ...], beta: tuple[float, ...]) -> tuple[tuple, tuple]:
    """Flatten phi_{a_s} o phi*_{b_s} o ... o phi_{a_1} o phi*_{b_1} (phi*_{b1} applied first).

    With phi_s = A_s o B_s (B, then A) and its adjoint phi*_s = B_s o A_s (A, then B),
    the applied sequence is A_{b1} B_{b1+a1} A_{a1+b2} ... B_{b_s+a_s} A_{a_s}.
    """
    a_seq = [beta[0]]
    b_seq = []
    for i in range(len(alpha)):
        b_seq.append(beta[i] + alpha[i])
        nxt = beta[i + 1] if i + 1 < len(alpha) else 0.0
        a_seq.append(alpha[i] + nxt)
    return tuple(a_seq), tuple(b_seq)


_ML4_a, _ML4_b = _lie_trotter_pair(_ML4, tuple(reversed(_ML4)))

_PF_XI, _PF_LAM, _PF_CHI = 0.1786178958448091, -0.2123418310626054, -0.06626458266981849

SPLITTINGS: dict[str, Splitting] = {
    "blanes-moan4": Splitting(
        _BM4_a, _BM4_b, "B", 4, "Blanes-Moan SRKN6b, J. Comput. Appl. Math. 142 (2002) 313"
    ),
    "blanes-moan6": Splitting(
        _BM6_a, _BM6_b, "B", 6, "Blanes-Moan SRKN11b, J. Comput. Appl. Math. 142 (2002) 313"
    ),
    "mclachlan4": Splitting(
        _ML4_a, _ML4_b, "A", 4,
        "McLachlan 1995 (5 stages, alpha = ((146+5 sqrt19)/540, ...), beta = alpha reversed)",
    ),
    "pefrl4": Splitting(
        (_PF_XI, _PF_CHI, 1.0 - 2.0 * (_PF_CHI + _PF_XI), _PF_CHI, _PF_XI),
        ((1.0 - 2.0 * _PF_LAM) / 2.0, _PF_LAM, _PF_LAM, (1.0 - 2.0 * _PF_LAM) / 2.0),
        "A", 4, "Omelyan-Mryglod-Folk PEFRL, Comput. Phys. Commun. 146 (2002) 188",
    ),
}


# --- Runge-Kutta tableaux (implicit ones are factorized once per h) --------------------
_G4 = math.sqrt(3.0) / 6.0
_GAMMA = 1.0 - math.sqrt(2.0) / 2.0  # L-stable SDIRK2 (Alexander 1977): gamma = 1 - sqrt(2)/2

BUTCHERS: dict[str, Butcher] = {
    "midpoint": Butcher(((0.5,),), (1.0,), (0.5,), 2, True, "implicit midpoint (1-stage Gauss)"),
    "gauss4": Butcher(
        ((0.25, 0.25 - _G4), (0.25 + _G4, 0.25)), (0.5, 0.5), (0.5 - _G4, 0.5 + _G4), 4, True,
        "2-stage Gauss collocation, Hairer-Lubich-Wanner GNI II.1.3",
    ),
    "heun": Butcher(((0.0, 0.0), (1.0, 0.0)), (0.5, 0.5), (0.0, 1.0), 2, False,
                    "Heun's method (explicit trapezoid)"),
    "rk4": Butcher(
        ((0, 0, 0, 0), (0.5, 0, 0, 0), (0, 0.5, 0, 0), (0, 0, 1.0, 0)),
        (1 / 6, 1 / 3, 1 / 3, 1 / 6), (0.0, 0.5, 0.5, 1.0), 4, False, "classical Runge-Kutta",
    ),
    # Implicit Euler T11 (step h) and T21 (two steps h/2), T22 = 2 T21 - T11, written as one
    # 3-stage tableau: stage 1 is T11's, stages 2-3 are T21's; b = 2 (1/2, 1/2) - (1).
    "extrapolation": Butcher(
        ((1.0, 0.0, 0.0), (0.0, 0.5, 0.0), (0.0, 0.5, 0.5)), (-1.0, 1.0, 1.0), (1.0, 0.5, 1.0),
        2, False, "implicit Euler + one Richardson step T22 = 2 T21 - T11 (the paper's method)",
    ),
    "sdirk2": Butcher(
        ((_GAMMA, 0.0), (1.0 - _GAMMA, _GAMMA)), (1.0 - _GAMMA, _GAMMA), (_GAMMA, 1.0), 2, False,
        "L-stable SDIRK, gamma = 1 - sqrt(2)/2 (Alexander, SIAM J. Numer. Anal. 14 (1977) 1006)",
    ),
}


# --- the exact flow ------------------------------------------------------------------------
EXACT_FLOWS: dict[str, ExactFlow] = {
    "exact": ExactFlow(
        "exact flow of the linear system with the forcing as exosystem: the augmented "
        "exponential exp(h [[A, E], [0, S]]) (Van Loan, IEEE Trans. Autom. Control 23 (1978) "
        "395), balanced, by scaling and squaring (Al-Mohy-Higham, SIAM J. Matrix Anal. Appl. "
        "31 (2009) 970: scipy.linalg.expm); a step of any length is one exponential"
    ),
}
