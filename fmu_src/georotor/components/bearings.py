"""Bearings between a rotor's journal (the node of one of its ports) and ground.

A linear bearing (:class:`LinearBearingModel`) has a stiffness matrix K and a damping matrix
C, anisotropic and cross-coupled:

    K = [[Kxx, Kxy], [Kyx, Kyy]] [N/m],   C = [[Cxx, Cxy], [Cyx, Cyy]] [N.s/m],
    F = -(K [x, y] + C [vx, vy])   (the force of the bearing on the shaft).

This is the convention of ROSS's BearingElement (coefficients kxx, kxy, kyx, kyy, cxx, cxy,
cyx, cyy; the element adds K and C to the rotor's matrices, so its force on the shaft is
-(K q + C q')). georotor.rotor.fedata's ``bearing_K``, ``bearing_C`` hold those coefficients
in the same layout, and an FE rotor's own bearing reactions are the same formula
(georotor.rotor.fe). A rotor with this element at a port therefore sees the same bearing as
one with a BearingElement of these coefficients at that node.

Any finite coefficient is accepted. Fluid-film bearings and seals have cross-coupled
coefficients with Kxy != Kyx (the skew-symmetric part is the tangential force that drives oil
whirl), and some of their coefficients are negative (a seal's direct stiffness, cross-coupled
damping). Whether the coupled system is stable is a property of the rotor and the bearing
together, not of the element.

The Jacobians every component at a rotor's port gives (the port convention; a master wires
them to the port's linearization inputs) are K = -dF/d[x, y] and C = -dF/d[vx, vy]. For a
linear element they are the coefficient matrices themselves, at every input: F(x + d) - F(x)
= -K d exactly in real arithmetic.

An algebraic element: no state, the force a function of the inputs at the same instant.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..errors import FINITE, GeorotorError, checked, shown
from .stateless import Stateless

# The bearing's parameters (its FMU declares these): the entries of K and of C, any finite
# value (see the module docstring), in ROSS's and georotor.rotor.fedata's layout.
STIFFNESS = ("Kxx", "Kxy", "Kyx", "Kyy")
DAMPING = ("Cxx", "Cxy", "Cyx", "Cyy")
BEARING = dict.fromkeys(STIFFNESS + DAMPING, FINITE)

Matrix2 = tuple[tuple[float, float], tuple[float, float]]


def _matrix(letter: str, M: Sequence[Sequence[float]]) -> Matrix2:
    """M as a 2 x 2 tuple of floats, each entry checked against BEARING by its name
    (``Kxy`` is M[0][1], the x force per unit y displacement)."""
    try:
        (xx, xy), (yx, yy) = M
    except (TypeError, ValueError):
        raise GeorotorError(letter, f"must be a 2 x 2 matrix [[{letter}xx, {letter}xy], "
                            f"[{letter}yx, {letter}yy]], got {shown(M)}") from None
    p = checked(BEARING, **{f"{letter}xx": xx, f"{letter}xy": xy, f"{letter}yx": yx,
                            f"{letter}yy": yy})
    return ((p[f"{letter}xx"], p[f"{letter}xy"]), (p[f"{letter}yx"], p[f"{letter}yy"]))


def bearing_force(K: Matrix2, C: Matrix2, x: float, y: float, vx: float,
                  vy: float) -> tuple[float, float]:
    """(Fx, Fy) = -(K [x, y] + C [vx, vy]): the force of a linear bearing on the shaft.

    Summed stiffness first, then damping, left to right: with the cross terms 0 this is
    -(k x + c v) to the last bit, up to the sign of a zero (adding a product 0 * y = +-0
    changes no nonzero sum), so an isotropic bearing gives what F = -kb x - cb v gave."""
    (kxx, kxy), (kyx, kyy) = K
    (cxx, cxy), (cyx, cyy) = C
    return (-(kxx * x + kxy * y + cxx * vx + cxy * vy),
            -(kyx * x + kyy * y + cyx * vx + cyy * vy))


class LinearBearingModel(Stateless):
    """Stiffness K and damping C, 2 x 2 each: an algebraic element (no state, output =
    f(inputs)).

    ``K``, ``C``: [[xx, xy], [yx, yy]], any finite entries (GeorotorError naming the entry,
    e.g. ``Kyx``, otherwise)."""

    def __init__(self, K: Sequence[Sequence[float]], C: Sequence[Sequence[float]]) -> None:
        self.K, self.C = _matrix("K", K), _matrix("C", C)

    def force(self, x: float, y: float, vx: float, vy: float) -> tuple[float, float]:
        """(Fx, Fy) on the shaft at displacement (x, y) and velocity (vx, vy)."""
        return bearing_force(self.K, self.C, x, y, vx, vy)

    def jacobians(self) -> tuple[Matrix2, Matrix2]:
        """(-dF/d[x, y], -dF/d[vx, vy]) = (K, C): the port convention's linearization, the
        same at every input (a linear element)."""
        return self.K, self.C
