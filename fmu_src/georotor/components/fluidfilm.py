"""A plain journal bearing: short-bearing (Ocvirk) theory with half-Sommerfeld (pi-film)
cavitation and the squeeze terms, its force on the journal and the force's exact Jacobians.

The film. The journal (radius R, centre at (x, y) from the bearing's centre, velocity
(vx, vy), spin omega = phi_dot about z, counter-clockwise from x to y) in a bearing of radial
clearance c and length L; the film thickness at the bearing angle alpha (from x towards y) is

    h(alpha) = c - x cos(alpha) - y sin(alpha).

Reynolds' equation without its circumferential flow term (the short-bearing approximation,
L << 2 R; Ocvirk 1952, NACA TN 2808; Childs, Turbomachinery Rotordynamics, 1993, ch. 3;
Friswell et al., Dynamics of Rotating Machines, 2010, ch. 5) is

    d/dz (h^3 dp/dz) = 6 mu omega dh/dalpha + 12 mu dh/dt = 12 mu G(alpha),
    G(alpha) = (omega / 2) dh/dalpha + dh/dt = a cos(alpha) + b sin(alpha),
    a = -(omega / 2) y - vx,   b = (omega / 2) x - vy,

(the journal's surface speed omega R drags the oil; dh/dt the squeeze), with p = 0 at the
ends z = +-L/2: p = 6 mu G (z^2 - L^2/4) / h^3, positive where G < 0. The half-Sommerfeld
condition keeps the positive part (the film ruptures where p would be below ambient): p = 0
where G > 0. G = g . n(alpha), g = (a, b), n = (cos, sin): the positive-pressure region is
the half of the circle facing -g, whatever the velocity. Integrated over z (the integral of
z^2 - L^2/4 is -L^3/6) and over the journal's surface (the pressure pushes on it along -n):

    F = mu R L^3 int_{G<0} G(alpha) n(alpha) / h^3 dalpha = (mu R L^3 / c^3) M g,
    M = int_{G<0} n n^T / D^3 dalpha,   D = h / c,

the force of the film ON THE SHAFT. In the frame of the line of centres (theta = alpha - psi,
psi the journal's angle), D = 1 - eps cos(theta), eps = e / c, and G = e (omega / 2 -
psi') sin(theta) - e' cos(theta): the effective rotation omega - 2 psi' and the squeeze e'.

Its Jacobians (K = -dF/d[x, y], C = -dF/d[vx, vy], the port convention). G vanishes on the
region's ends, so by Leibniz's rule differentiating the region's ends adds nothing and

    C = (mu R L^3 / c^3) M,
    K = -mu R L^3 [ (omega / 2) M E / c^3 + 3 (T . g) / c^4 ],   E = [[0, -1], [1, 0]],
    T = int_{G<0} n (x) n (x) n / D^4 dalpha   ((T . g)_ij = T_ijk g_k),

from dg/d[x, y] = (omega / 2) E, dg/dv = -I and d(h^-3)/dq_j = 3 n_j h^-4. M and T in
closed form: in the frame of the line of centres, Sommerfeld's substitution
cos(theta) = (cos(gam) + eps) / (1 + eps cos(gam)) (1 - eps cos(theta) = (1 - eps^2) /
(1 + eps cos(gam)), dtheta = sqrt(1 - eps^2) / (1 + eps cos(gam)) dgam; Childs ch. 3,
Hamrock, Fundamentals of Fluid Film Lubrication, 1994) turns every entry into a
trigonometric polynomial of degree <= 3 in gam (the entries of M have degree 2 over D^3, those
of T degree 3 over D^4), integrated exactly.

F is continuously differentiable wherever g != 0. At g = 0 (the journal at rest relative to
the film, omega x / 2 = vy and omega y / 2 = -vx: the force is 0, positively homogeneous in
g) it has no derivative; the Jacobians given there are their mean over all directions of g
(half of the full-film integrals M, T: every angle is in the region for half of the
directions), finite and symmetric.

Contact: eps >= 1 (the journal touches the bearing) is refused, a GeorotorError naming the
eccentricity; the model has no contact law. The forces grow as (1 - eps^2)^-2 towards it.

An algebraic element: no state, the force a function of the inputs at the same instant.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import FINITE, POSITIVE, GeorotorError, checked
from .stateless import Stateless

# The bearing's parameters (its FMU declares these): journal radius R, length L, radial
# clearance c, oil viscosity mu, each a positive finite number.
FLUID_FILM = {"R": POSITIVE, "L": POSITIVE, "c": POSITIVE, "mu": POSITIVE}
INPUT = dict.fromkeys(("x", "y", "vx", "vy", "phi_dot"), FINITE)

Matrix2 = tuple[tuple[float, float], tuple[float, float]]

# (omega / 2) E = dg/d[x, y]: a = -(omega / 2) y - vx, b = (omega / 2) x - vy
E = np.array([[0.0, -1.0], [1.0, 0.0]])


def sommerfeld_gamma(theta: float, eps: float) -> float:
    """Sommerfeld's variable gam(theta), cos(gam) = (cos(theta) - eps) / (1 - eps cos(theta)),
    so tan(gam / 2) = r tan(theta / 2), r = sqrt((1 + eps) / (1 - eps)), continued
    continuously over all theta (gam = theta at multiples of pi): gam = theta - 2 atan((1 - r)
    sin(theta) / ((1 + r) + (1 - r) cos(theta))) (the tangent of (theta - gam) / 2 by the
    difference formula; its denominator >= 2, so no branch)."""
    r = math.sqrt((1.0 + eps) / (1.0 - eps))
    return theta - 2.0 * math.atan((1.0 - r) * math.sin(theta)
                                   / ((1.0 + r) + (1.0 - r) * math.cos(theta)))


def _primitives(gam: float, eps: float) -> np.ndarray:
    """Antiderivatives in gam, at gam, of the 7 trigonometric polynomials that M's and T's
    entries become (C = cos(gam), S = sin(gam)):

    (C + eps)^2, (C + eps) S, S^2                       (M: cc, cs, ss)
    (C + eps)^3, (C + eps)^2 S, (C + eps) S^2, S^3      (T: ccc, ccs, css, sss)."""
    C, S = math.cos(gam), math.sin(gam)
    s2 = math.sin(2.0 * gam)
    cc = gam / 2.0 + s2 / 4.0  # int C^2
    ss = gam / 2.0 - s2 / 4.0  # int S^2
    return np.array([
        cc + 2.0 * eps * S + eps * eps * gam,
        -(C + eps) ** 2 / 2.0,
        ss,
        (S - S ** 3 / 3.0) + 3.0 * eps * cc + 3.0 * eps * eps * S + eps ** 3 * gam,
        -(C + eps) ** 3 / 3.0,
        S ** 3 / 3.0 + eps * ss,
        -C + C ** 3 / 3.0,
    ])


def film_integrals(eps: float, theta1: float, theta2: float) -> tuple[np.ndarray, np.ndarray]:
    """M = int u u^T / D^3 dtheta and T = int u (x) u (x) u / D^4 dtheta over [theta1,
    theta2], u = (cos, sin)(theta), D = 1 - eps cos(theta), 0 <= eps < 1, in the frame of the
    line of centres: Sommerfeld's substitution makes u_c = (C + eps) / (1 + eps C), u_s =
    sqrt(1 - eps^2) S / (1 + eps C), and an entry with n sines is (1 - eps^2)^(n/2 + 1/2 - k)
    times the polynomial of :func:`_primitives` (k = 3 for M, 4 for T)."""
    P = _primitives(sommerfeld_gamma(theta2, eps), eps) - _primitives(
        sommerfeld_gamma(theta1, eps), eps)
    w = 1.0 - eps * eps
    sw = math.sqrt(w)
    mcc, mcs, mss = P[0] / (w * w * sw), P[1] / (w * w), P[2] / (w * sw)
    tccc, tccs, tcss, tsss = P[3] / (w ** 3 * sw), P[4] / w ** 3, P[5] / (w * w * sw), P[6] / (
        w * w)
    M = np.array([[mcc, mcs], [mcs, mss]])
    T = np.array([[[tccc, tccs], [tccs, tcss]], [[tccs, tcss], [tcss, tsss]]])
    return M, T


def check_inputs(x: float, y: float, vx: float, vy: float, phi_dot: float) -> None:
    checked(INPUT, x=x, y=y, vx=vx, vy=vy, phi_dot=phi_dot)


class FluidFilmBearingModel(Stateless):
    """Short-bearing (Ocvirk) journal bearing with pi-film cavitation and squeeze (module
    docstring). ``R``, ``L``, ``c`` [m], ``mu`` [Pa.s]: positive and finite (GeorotorError
    naming the parameter otherwise)."""

    def __init__(self, R: float, L: float, c: float, mu: float) -> None:
        p = checked(FLUID_FILM, R=R, L=L, c=c, mu=mu)
        self.R, self.L, self.c, self.mu = p["R"], p["L"], p["c"], p["mu"]
        # mu R L^3 / c^3 and 3 mu R L^3 / c^4, the factors of F, C and K: within the double
        # range, or no output can be (each parameter alone may be any positive double)
        try:
            self._s3 = self.mu * self.R * (self.L / self.c) ** 3
            self._s4 = 3.0 * self._s3 / self.c
        except OverflowError:  # (float ** raises where * gives inf)
            self._s3 = self._s4 = math.inf
        if not (0.0 < self._s3 < math.inf and self._s4 < math.inf):
            name = max(("R", "L", "c", "mu"), key=lambda k: abs(math.log(p[k])))
            raise GeorotorError(name, f"the film's factors mu R (L/c)^3 = {self._s3:.3g} N.s/m "
                                f"and 3 mu R L^3/c^4 = {self._s4:.3g} N.s/m2 must be positive and "
                                f"finite (R = {R!r}, L = {L!r}, c = {c!r}, mu = {mu!r}): {name} "
                                "is the farthest from 1")
        self._last: tuple | None = None

    def eccentricity(self, x: float, y: float) -> float:
        """eps = sqrt(x^2 + y^2) / c, refused (GeorotorError naming the eccentricity) at >= 1."""
        eps = math.hypot(x, y) / self.c
        if not eps < 1.0:
            raise GeorotorError("eccentricity", f"e/c = hypot(x, y)/c = {eps:.17g} must be < 1 "
                                f"(x = {x!r}, y = {y!r}, c = {self.c!r}): the journal touches "
                                "the bearing; the model has no contact law")
        return eps

    def tensors(self, x: float, y: float, vx: float, vy: float, phi_dot: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(g, M, T) in the bearing's frame (module docstring), M and T over the film's
        positive-pressure half (their mean over the directions of g at g = 0)."""
        eps = self.eccentricity(x, y)
        w2 = 0.5 * phi_dot
        g = np.array([-w2 * y - vx, w2 * x - vy])
        psi = math.atan2(y, x)  # 0 at the centre: any frame will do there
        cp, sp = math.cos(psi), math.sin(psi)
        Rot = np.array([[cp, -sp], [sp, cp]])  # n(alpha) = Rot u(theta)
        gr = Rot.T @ g
        if gr[0] == 0.0 and gr[1] == 0.0:
            M, T = film_integrals(eps, 0.0, 2.0 * math.pi)
            M, T = M / 2.0, T / 2.0
        else:
            # G = gr . u(theta) = |gr| cos(theta - beta) < 0 on (beta + pi/2, beta + 3 pi/2)
            beta = math.atan2(gr[1], gr[0])
            M, T = film_integrals(eps, beta + 0.5 * math.pi, beta + 1.5 * math.pi)
        M = Rot @ M @ Rot.T
        T = np.einsum("ia,jb,kc,abc->ijk", Rot, Rot, Rot, T)
        return g, M, T

    def evaluate(self, x: float, y: float, vx: float, vy: float, phi_dot: float
                 ) -> tuple[tuple[float, float], Matrix2, Matrix2]:
        """((Fx, Fy), K, C): the force on the shaft and its Jacobians K = -dF/d[x, y], C =
        -dF/d[vx, vy] (module docstring); the last inputs' result is kept (a master reads the
        force and the eight Jacobians of one input)."""
        key = (x, y, vx, vy, phi_dot)
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        g, M, T = self.tensors(*key)
        s3 = self._s3
        F = s3 * (M @ g)
        C = s3 * M
        K = -(0.5 * phi_dot * s3) * (M @ E) - self._s4 * np.einsum("ijk,k->ij", T, g)
        out = ((float(F[0]), float(F[1])), _pair(K), _pair(C))
        self._last = (key, out)
        return out

    def force(self, x: float, y: float, vx: float, vy: float, phi_dot: float
              ) -> tuple[float, float]:
        """(Fx, Fy) on the shaft."""
        return self.evaluate(x, y, vx, vy, phi_dot)[0]

    def jacobians(self, x: float, y: float, vx: float, vy: float, phi_dot: float
                  ) -> tuple[Matrix2, Matrix2]:
        """(K, C) = (-dF/d[x, y], -dF/d[vx, vy]) at these inputs."""
        return self.evaluate(x, y, vx, vy, phi_dot)[1:]

    def static_equilibrium(self, W: tuple[float, float], phi_dot: float,
                           tol: float = 1e-14, max_iter: int = 100) -> tuple[float, float]:
        """The journal position (x, y) at rest where the film carries the static load W (a
        force on the journal, e.g. (0, -m g)): F(x, y, 0, 0, phi_dot) + W = 0, by Newton's
        method with the exact K (dF/dq = -K), from the journal at half the clearance along
        the load and each step kept inside the clearance (halved back to eps < 1). Converged
        when the step is below tol * c (GeorotorError if not after max_iter steps)."""
        Wv = np.array(W, dtype=float)
        if phi_dot == 0.0:
            raise GeorotorError("phi_dot", "a static equilibrium needs phi_dot != 0 (a film "
                                "that does not turn carries no static load)")
        if not np.any(Wv):
            raise GeorotorError("W", "a static equilibrium needs a load != 0 (without one "
                                "the journal is at the centre)")
        q = 0.5 * self.c * Wv / np.linalg.norm(Wv)
        for _ in range(max_iter):
            F, K, _C = self.evaluate(q[0], q[1], 0.0, 0.0, phi_dot)
            dq = np.linalg.solve(np.array(K), np.array(F) + Wv)  # K dq = F + W
            step = 1.0
            while np.hypot(*(q + step * dq)) >= self.c:
                step /= 2.0
            q = q + step * dq
            if np.hypot(*dq) * step <= tol * self.c:
                return float(q[0]), float(q[1])
        raise GeorotorError("static_equilibrium", f"Newton did not converge in {max_iter} "
                            "steps")


def _pair(A: np.ndarray) -> Matrix2:
    return ((float(A[0, 0]), float(A[0, 1])), (float(A[1, 0]), float(A[1, 1])))


def sommerfeld_number(mu: float, omega: float, R: float, L: float, c: float,
                      W: float) -> float:
    """The Sommerfeld number S = (mu N L D / W) (R / c)^2 of a bearing carrying the load W at
    the spin omega, with N = omega / (2 pi) in rev/s and D = 2 R (Hamrock, Fundamentals of
    Fluid Film Lubrication, 1994; Childs 1993, ch. 3). The other common
    definition takes the speed in rad/s, mu omega L D / W (R / c)^2 = 2 pi S; short-bearing
    tables also give S (L / D)^2."""
    return mu * omega / (2 * math.pi) * L * 2 * R / W * (R / c) ** 2
