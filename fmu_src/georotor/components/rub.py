"""A rub: a stator ring with a radial clearance around a rotor's node, the numerics behind
Rub.fmu.

The contact law is ROSS 2.3.0's (ross/faults/rubbing.py, Rubbing.compute_rubbing_force, the
model of Rotor.run_rubbing), parameters ``distance`` (the clearance delta), ``contact_stiffness``
k, ``contact_damping`` c, ``friction_coeff`` f, and the shaft's radius r at the node (ROSS: the
outer radius odl / 2 of the shaft element there). With q = (x, y), v = (vx, vy), rho = |q|:

    out of contact (rho < delta):  F = 0;
    in contact (rho >= delta):
        F_k = -k (rho - delta) q / rho                        (radial penetration spring)
        F_c = -c v                                            (ROSS: -c v |v| / |v|)
        phi = atan2(y, x),   v_c = vx cos phi - vy sin phi + Omega r
        F_f = f (-|S_x|, +|S_y|) if v_c > 0,  f (+|S_x|, -|S_y|) if v_c < 0,  0 if v_c = 0,
              S = F_k + F_c
        F = F_k + F_c + F_f                                   (the force on the shaft)

Taken as ROSS writes it, so that a rig with this element is ROSS's model: the damping acts on
the whole velocity as soon as the shaft touches, and the friction is f times the normal and
damping force component by component with fixed signs, not a Coulomb force along the
tangent (ROSS's v_c is not the surface's tangential slip either). One departure: at v = 0
ROSS's damping term is 0/0 (NaN); here it is its limit, 0.

Jacobians (the port convention, K = -dF/d[x, y], C = -dF/d[vx, vy]), in contact:

    dF_k/dq = -k [ (1 - delta / rho) I + (delta / rho^3) q q^T ],    dF_c/dv = -c I,
    dF_f/d. = f diag(s_x sgn S_x, s_y sgn S_y) dS/d.,   (s_x, s_y) the signs above,

out of contact 0. They switch with the contact: at rho = delta the stiffness jumps from 0 to
k n n^T (n = q / rho, the radial spring's), the damping from 0 to c I (plus the friction's
share), and the force itself jumps by F_c + F_f there (ROSS's damping and friction need no
penetration), while F_k is continuous. A rotor port linearizes at the step's start: a contact
that begins inside a communication step enters at the next communication point (the step was
linearized out of contact: an O(H) delay of the onset), and one that ends inside a step keeps
the spring's linearization to the step's end (the linearized force F_k - K (q - q_k) then
pulls the shaft over a part of a step). Both are errors of the switching instant, of order H
in time; a co-simulation through rubs needs an H well below the contact's duration.
"""

from __future__ import annotations

import math

from ..errors import NONNEGATIVE, POSITIVE, checked
from .stateless import Stateless

# The rub's parameters and their ranges (Rub.fmu declares these): a clearance and a radius
# > 0; the contact's stiffness, damping and friction >= 0 (0 switches that part off).
RUB = {"distance": POSITIVE, "contact_stiffness": NONNEGATIVE,
       "contact_damping": NONNEGATIVE, "friction_coeff": NONNEGATIVE, "radius": POSITIVE}

Matrix2 = tuple[tuple[float, float], tuple[float, float]]
ZERO: Matrix2 = ((0.0, 0.0), (0.0, 0.0))


def _sgn(a: float) -> float:
    return float(a > 0.0) - float(a < 0.0)


class RubModel(Stateless):
    """ROSS's rub against a stator ring (module docstring). An algebraic element (no
    state); the shaft speed Omega enters the friction's direction only."""

    def __init__(self, distance: float, contact_stiffness: float, contact_damping: float,
                 friction_coeff: float, radius: float) -> None:
        p = checked(RUB, distance=distance, contact_stiffness=contact_stiffness,
                    contact_damping=contact_damping, friction_coeff=friction_coeff,
                    radius=radius)
        self.delta, self.k, self.c = p["distance"], p["contact_stiffness"], p["contact_damping"]
        self.f, self.r = p["friction_coeff"], p["radius"]

    def in_contact(self, x: float, y: float) -> bool:
        return math.hypot(x, y) >= self.delta

    def _parts(self, x: float, y: float, vx: float, vy: float, Omega: float
               ) -> tuple[float, float, float, float, float]:
        """(rho, S_x, S_y, s_x, s_y): the radius, the spring and damping force and the
        friction's signs, in contact."""
        rho = math.hypot(x, y)
        pen = self.k * (rho - self.delta) / rho
        Sx, Sy = -pen * x - self.c * vx, -pen * y - self.c * vy
        phi = math.atan2(y, x)
        vc = vx * math.cos(phi) - vy * math.sin(phi) + Omega * self.r
        sx, sy = (-1.0, 1.0) if vc > 0.0 else (1.0, -1.0) if vc < 0.0 else (0.0, 0.0)
        return rho, Sx, Sy, sx, sy

    def force(self, x: float, y: float, vx: float, vy: float, Omega: float
              ) -> tuple[float, float]:
        """(Fx, Fy) on the shaft."""
        if not self.in_contact(x, y):
            return 0.0, 0.0
        _, Sx, Sy, sx, sy = self._parts(x, y, vx, vy, Omega)
        return Sx + self.f * sx * abs(Sx), Sy + self.f * sy * abs(Sy)

    def jacobians(self, x: float, y: float, vx: float, vy: float, Omega: float
                  ) -> tuple[Matrix2, Matrix2]:
        """(K, C) = (-dF/d[x, y], -dF/d[vx, vy]) at these inputs (module docstring)."""
        if not self.in_contact(x, y):
            return ZERO, ZERO
        rho, Sx, Sy, sx, sy = self._parts(x, y, vx, vy, Omega)
        a = self.k * (1.0 - self.delta / rho)
        # one quotient at a time, never rho ** 3 (a float power raises OverflowError at rho =
        # 1e200 and underflows to 0 at rho = 5e-324): rho >= delta > 0, so inf at worst, which
        # the FMU refuses naming the outputs
        b = self.k * (self.delta / rho) / rho / rho
        # -dS/dq = a I + b q q^T (symmetric), -dS/dv = c I
        Kxx, Kxy, Kyy = a + b * x * x, b * x * y, a + b * y * y
        gx, gy = 1.0 + self.f * sx * _sgn(Sx), 1.0 + self.f * sy * _sgn(Sy)
        # F_i = S_i (1 + f s_i sgn S_i) piecewise: each row of -dS scaled by g_i
        return ((gx * Kxx, gx * Kxy), (gy * Kxy, gy * Kyy)), ((gx * self.c, 0.0),
                                                                  (0.0, gy * self.c))
