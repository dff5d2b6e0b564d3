"""An active magnetic bearing (AMB): the actuator's force law and its digital controller, the
numerics behind MagneticBearing.fmu and AMBController.fmu.

The actuator (:class:`MagneticActuatorModel`)
----------------------------------------------
Two pairs of opposed electromagnets, one pair on each of the bearing's axes v and w: the
rotor's x and y turned by ``sensors_axis_rotation`` (theta), as ROSS 2.3.0's
MagneticBearingElement and its time response (rotor_assembly.py: v, w from x, y, the force
back by (Fx, Fy) = (Fv cos theta - Fw sin theta, Fv sin theta + Fw cos theta)):

    (v, w) = R (x, y),   R = [[cos theta, sin theta], [-sin theta, cos theta]],
    (Fx, Fy) = R^T (Fv, Fw).

On an axis, with s the displacement along it and i the control current of its pair, the
magnet on the + side carries i0 + i across the gap g0 - s and pulls the shaft towards +, the
one on the - side carries i0 - i across g0 + s (differential driving mode, Schweitzer and
Maslen, *Magnetic Bearings*, Springer 2009, sec. 4.3, eq. 4.20 with the pole angle alpha;
the reluctance of the iron neglected):

    F(s, i) = k_m [ (i0 + i)^2 / (g0 - s)^2 - (i0 - i)^2 / (g0 + s)^2 ],
    k_m = mu0 nw^2 ag cos(alpha) / 4,

nw turns per coil, ag the pole area, alpha the angle of a pole to its axis. Linearized at the
centre (s = i = 0): F = ki i - ks s with

    ki = dF/di = 4 k_m i0 / g0^2,       ks = -dF/ds = -4 k_m i0^2 / g0^3,

ROSS's ki and ks to the letter (bearing_seal_element.py, MagneticBearingElement.__init__,
"From Schweitzer and Maslen, page 343": ks = -4 i0^2 cos(alpha) mu0 nw^2 ag / (4 g0^3),
ki = 4 i0 cos(alpha) mu0 nw^2 ag / (4 g0^2)). ks is in the bearing-coefficient convention
(force on the shaft -ks s): negative, the magnet's destabilizing stiffness. ROSS's
frequency-domain element is this linearization with the controller's response; its
coefficients are k_eq = ks + ki k_amp k_sense Re C(j w) and c_eq = ki k_amp k_sense
Im C(j w) / w, isotropic, so its axis rotation changes nothing there. Here the force is the
nonlinear law, in gap and in current, so the axes matter once the orbit is large.

Jacobians (the port convention, K = -dF/d[x, y], C = -dF/d[vx, vy]):

    dF/ds = 2 k_m [ (i0 + i)^2 / (g0 - s)^3 + (i0 - i)^2 / (g0 + s)^3 ],
    K = -R^T diag(dFv/dv, dFw/dw) R,     C = 0

(no velocity dependence: eddy currents and the coils' inductance are left out). At the centre
K = ks I. The force is defined for |s| < g0 on both axes (the shaft touching a pole is
outside the model): a displacement at or beyond the gap is refused naming x, y.

The controller (:class:`AMBControllerModel`)
--------------------------------------------
ROSS's PID with a filtered derivative on each axis (MagneticBearingElement.
get_analog_controller):

    C(s) = kp + ki_pid / s + kd s / (1 + s / n_f),

the sensed displacement k_sense s in, the control current out through the amplifier gain
k_amp: i = k_amp C(s) (0 - k_sense s) (set point 0), so that the bearing's linearization is
ROSS's k_eq, c_eq above. A digital controller sampled at the communication points t_k (the
sampling period T = t_k - t_(k-1), the communication step; a variable step gives the
recurrence of that step's T), discretized by Tustin's rule s -> (2 / T) (z - 1) / (z + 1), as
ROSS's build_controller does (control.sample_system(C, dt, method="tustin")). Term by term,
with the error e_k = -k_sense s(t_k):

    P_k = kp e_k,
    I_k = I_(k-1) + ki_pid (T / 2) (e_k + e_(k-1)),                 (trapezoidal integral)
    D_k = a D_(k-1) + b (e_k - e_(k-1)),   a = (2 - n_f T) / (2 + n_f T),
                                           b = 2 kd n_f / (2 + n_f T),
    i_k = clip(k_amp (P_k + I_k + D_k), -i_max, i_max).

(D: kd n_f s / (s + n_f) with s -> (2/T)(z - 1)/(z + 1) gives
D (2 (z - 1) + n_f T (z + 1)) = 2 kd n_f (z - 1) e, that recurrence.) The current i_k is held
over [t_k, t_(k+1)) (zero-order hold) and follows the sample at t_k at once: the output depends
directly on the inputs x, y at t_k (direct feedthrough; a master that steps the rotor first
gives the controller the rotor's displacement at t_k and the current reaches the actuator at
the same point). After a step and until new inputs are set the output is the committed
sample's (the converter's hold): a Jacobi master, which reads every output before it sets
the inputs, gets at t_k the sample of the rotor's displacement at t_(k-1). Before the first
sample the controller is at rest at the first error (e_(-1) = e_0, I = D = 0: no derivative
kick at the start).

The current limit i_max: the amplifier saturates; while the output is clipped and the
integral's increment would drive it further into the limit, the integral keeps its value
(conditional integration, the clamping anti-windup), so it does not wind up.
"""

from __future__ import annotations

import math

from ..errors import FINITE, POSITIVE, GeorotorError, NonFiniteError, Range, checked
from .stateless import Stateless

# The vacuum permeability [H/m], 4 pi 1e-7 as ROSS writes it (MagneticBearingElement: the
# "4.0 * np.pi * 1e-7" factor; CODATA 2018's mu0 differs from it by 5.5e-10 relative).
MU0 = 4.0e-7 * math.pi

# The actuator's parameters and their ranges (MagneticBearing.fmu declares these). nw >= 1:
# a coil has at least one turn; alpha in (-pi/2, pi/2): a pole's force along its axis is
# cos(alpha) of its pull, zero or reversed at and beyond a right angle.
ACTUATOR = {
    "g0": POSITIVE, "i0": Range(0.0), "ag": POSITIVE, "nw": Range(1.0),
    "alpha": Range(-math.pi / 2, math.pi / 2, low_open=True, high_open=True),
    "sensors_axis_rotation": FINITE,
}
# The controller's parameters (AMBController.fmu declares these): the PID's gains any finite
# value (a gain of either sign is a controller; whether the loop is stable is the system's
# property), the gains of the sensor and the amplifier and the derivative filter's corner
# positive, the current limit positive.
CONTROLLER = {
    "kp_pid": FINITE, "ki_pid": FINITE, "kd_pid": FINITE, "k_amp": POSITIVE,
    "k_sense": POSITIVE, "n_f": POSITIVE, "sensors_axis_rotation": FINITE, "i_max": POSITIVE,
}

Matrix2 = tuple[tuple[float, float], tuple[float, float]]

# Which linearization the actuator gives a rotor's port (its Jacobian outputs): "local",
# -dF/dx at the inputs (the coupling's error second order in a step's change of the state, but
# new every step: a rotor rebuilds its step map for every new Kp, which for the 212-dof AMB
# rotor's exact step is an expm a step); "centre", ROSS's ks I at every input (constant: the
# rotor's step map is built once; the coupling stays consistent, its error first order in
# the difference K_local - ks I, which is 3 (s / g0)^2 + (i / i0)^2 of ks for small s and i
# (the Taylor expansion of dF/ds), so negligible on small orbits).
LOCAL, CENTRE = "local", "centre"


def check_linearization(mode: str) -> str:
    if mode not in (LOCAL, CENTRE):
        raise GeorotorError("linearization", f"must be {LOCAL!r} or {CENTRE!r}, got {mode!r}")
    return mode


def axes(theta: float, x: float, y: float) -> tuple[float, float]:
    """(v, w) = R(theta) (x, y): the bearing's axes from the rotor's."""
    c, s = math.cos(theta), math.sin(theta)
    return c * x + s * y, -s * x + c * y


def from_axes(theta: float, fv: float, fw: float) -> tuple[float, float]:
    """(Fx, Fy) = R(theta)^T (Fv, Fw): a vector on the bearing's axes in the rotor's."""
    c, s = math.cos(theta), math.sin(theta)
    return c * fv - s * fw, s * fv + c * fw


def pair_force(k_m: float, g0: float, i0: float, s: float, i: float) -> float:
    """F(s, i) = k_m ((i0 + i)^2 / (g0 - s)^2 - (i0 - i)^2 / (g0 + s)^2): the pull of an
    opposed pair of magnets on the shaft, towards +, along their axis."""
    # as quotients squared, never x ** 2 (a float power raises OverflowError beyond the
    # double range; a product gives inf, which the FMU refuses naming the outputs)
    a, b = (i0 + i) / (g0 - s), (i0 - i) / (g0 + s)
    return k_m * (a * a - b * b)


def pair_stiffness(k_m: float, g0: float, i0: float, s: float, i: float) -> float:
    """dF/ds = 2 k_m ((i0 + i)^2 / (g0 - s)^3 + (i0 - i)^2 / (g0 + s)^3) (> 0: the pair pulls
    the shaft further the nearer it is)."""
    a, b = (i0 + i) / (g0 - s), (i0 - i) / (g0 + s)
    return 2.0 * k_m * (a * a / (g0 - s) + b * b / (g0 + s))


def pair_current_gain(k_m: float, g0: float, i0: float, s: float, i: float) -> float:
    """dF/di = 2 k_m ((i0 + i) / (g0 - s)^2 + (i0 - i) / (g0 + s)^2)."""
    return 2.0 * k_m * ((i0 + i) / (g0 - s) / (g0 - s) + (i0 - i) / (g0 + s) / (g0 + s))


class MagneticActuatorModel(Stateless):
    """The actuator of an active magnetic bearing: two opposed pairs of electromagnets on the
    axes v, w (``sensors_axis_rotation`` from x, y), the nonlinear force on the shaft and its
    Jacobians. An algebraic element (no state)."""

    def __init__(self, g0: float, i0: float, ag: float, nw: float, alpha: float,
                 sensors_axis_rotation: float, linearization: str = LOCAL) -> None:
        self.linearization = check_linearization(linearization)
        p = checked(ACTUATOR, g0=g0, i0=i0, ag=ag, nw=nw, alpha=alpha,
                    sensors_axis_rotation=sensors_axis_rotation)
        self.g0, self.i0, self.ag, self.nw = p["g0"], p["i0"], p["ag"], p["nw"]
        self.alpha, self.theta = p["alpha"], p["sensors_axis_rotation"]
        # products and quotients, never x ** n: a float power raises OverflowError (nw = 1e200)
        # and g0 ** 3 underflows to 0 (g0 = 5e-324: a division by zero); one quotient at a
        # time by g0 > 0 gives inf instead, refused below by name
        self.k_m = MU0 * self.nw * self.nw * self.ag * math.cos(self.alpha) / 4.0
        # ROSS's linearization at the centre (module docstring)
        self.ki = 4.0 * self.k_m * self.i0 / self.g0 / self.g0
        self.ks = -4.0 * self.k_m * self.i0 * self.i0 / self.g0 / self.g0 / self.g0
        for name in ("k_m", "ki", "ks"):
            if not math.isfinite(getattr(self, name)):
                raise GeorotorError("g0, i0, ag, nw", f"the actuator's {name} = "
                                    f"{getattr(self, name)!r} is not a finite number (k_m = "
                                    f"mu0 nw^2 ag cos(alpha) / 4, ki = 4 k_m i0 / g0^2, ks = "
                                    f"-4 k_m i0^2 / g0^3 at g0 = {self.g0!r}, i0 = "
                                    f"{self.i0!r}, ag = {self.ag!r}, nw = {self.nw!r}): g0 "
                                    f"too small or i0, ag, nw too large")

    def _on_axes(self, x: float, y: float) -> tuple[float, float]:
        v, w = axes(self.theta, x, y)
        if not (abs(v) < self.g0 and abs(w) < self.g0):
            raise GeorotorError("x, y", f"the displacement ({x!r}, {y!r}) is ({v!r}, {w!r}) "
                                f"on the bearing's axes: must be within the air gap, |v|, |w| "
                                f"< g0 = {self.g0!r}")
        return v, w

    def force(self, x: float, y: float, ix: float, iy: float) -> tuple[float, float]:
        """(Fx, Fy) on the shaft at displacement (x, y) with the control currents ix, iy of the
        pairs on the axes v, w."""
        v, w = self._on_axes(x, y)
        args = self.k_m, self.g0, self.i0
        return from_axes(self.theta, pair_force(*args, v, ix), pair_force(*args, w, iy))

    def jacobians(self, x: float, y: float, ix: float, iy: float) -> tuple[Matrix2, Matrix2]:
        """(K, C) = (-dF/d[x, y], -dF/d[vx, vy]) at these inputs: K = -R^T diag(dFv/dv,
        dFw/dw) R, C = 0 (``linearization = "centre"``: K = ks I, ROSS's, at every input)."""
        v, w = self._on_axes(x, y)
        if self.linearization == CENTRE:
            return ((self.ks, 0.0), (0.0, self.ks)), ((0.0, 0.0), (0.0, 0.0))
        args = self.k_m, self.g0, self.i0
        dv, dw = pair_stiffness(*args, v, ix), pair_stiffness(*args, w, iy)
        c, s = math.cos(self.theta), math.sin(self.theta)
        # R^T diag(dv, dw) R, R = [[c, s], [-s, c]]
        kxx = -(c * c * dv + s * s * dw)
        kxy = -(c * s * (dv - dw))
        kyy = -(s * s * dv + c * c * dw)
        return ((kxx, kxy), (kxy, kyy)), ((0.0, 0.0), (0.0, 0.0))

    def current_gains(self, x: float, y: float, ix: float, iy: float) -> tuple[float, float]:
        """(dFv/dix, dFw/diy) at these inputs: the local current gains (ki at the centre)."""
        v, w = self._on_axes(x, y)
        args = self.k_m, self.g0, self.i0
        return pair_current_gain(*args, v, ix), pair_current_gain(*args, w, iy)


def tustin_pid(kp: float, ki: float, kd: float, n_f: float, T: float
               ) -> tuple[float, float, float, float]:
    """The Tustin recurrence's coefficients at sampling period T: (kp, ki T / 2, a, b) with
    a = (2 - n_f T) / (2 + n_f T), b = 2 kd n_f / (2 + n_f T) (module docstring)."""
    den = 2.0 + n_f * T
    return kp, ki * T / 2.0, (2.0 - n_f * T) / den, 2.0 * kd * n_f / den


class AMBControllerModel:
    """The digital PID controller of an active magnetic bearing, one per axis v, w: the
    Tustin recurrence sampled at the communication points (module docstring). State: the
    integral and derivative terms of each axis, the last sample's errors and the period since
    it (None before the first sample)."""

    def __init__(self, kp_pid: float, ki_pid: float, kd_pid: float, k_amp: float,
                 k_sense: float, n_f: float, sensors_axis_rotation: float,
                 i_max: float) -> None:
        p = checked(CONTROLLER, kp_pid=kp_pid, ki_pid=ki_pid, kd_pid=kd_pid, k_amp=k_amp,
                    k_sense=k_sense, n_f=n_f, sensors_axis_rotation=sensors_axis_rotation,
                    i_max=i_max)
        self.kp, self.ki, self.kd = p["kp_pid"], p["ki_pid"], p["kd_pid"]
        self.k_amp, self.k_sense, self.n_f = p["k_amp"], p["k_sense"], p["n_f"]
        self.theta, self.i_max = p["sensors_axis_rotation"], p["i_max"]
        # per axis: integral, derivative, last error; the period since the last sample
        self.I = [0.0, 0.0]
        self.D = [0.0, 0.0]
        self.e = [0.0, 0.0]
        self.T: float | None = None
        # the last committed sample: ((x, y), (ix, iy)), None before the first
        self.held: tuple[tuple[float, float], tuple[float, float]] | None = None
        # whether the inputs were given since the last step (set by the FMU at every set of
        # an input, by a direct caller with :meth:`sample`)
        self.fresh = True
        self._undo: tuple | None = None

    def errors(self, x: float, y: float) -> tuple[float, float]:
        """e = 0 - k_sense (v, w): the sensed errors on the bearing's axes."""
        v, w = axes(self.theta, x, y)
        return -self.k_sense * v, -self.k_sense * w

    def _sample(self, x: float, y: float) -> tuple[list[float], list[float], list[float],
                                                   tuple[float, float]]:
        """The sample at the current point: (I_k, D_k, e_k, (i_v, i_w)), not committed."""
        e = self.errors(x, y)
        if self.T is None:  # the first sample: at rest at the first error
            I, D = [0.0, 0.0], [0.0, 0.0]
            kp = self.kp
        else:
            kp, hi, a, b = tustin_pid(self.kp, self.ki, self.kd, self.n_f, self.T)
            prev = self.e
            I = [self.I[j] + hi * (e[j] + prev[j]) for j in range(2)]
            D = [a * self.D[j] + b * (e[j] - prev[j]) for j in range(2)]
        out = []
        for j in range(2):
            raw = self.k_amp * (kp * e[j] + I[j] + D[j])
            if not all(map(math.isfinite, (e[j], I[j], D[j], raw))):
                # an overflow (k_sense x beyond the double range, or a recurrence that grew
                # without bound): refused, never clipped to the limit nor committed
                raise NonFiniteError("x, y", f"the controller's sample at x = {x!r}, y = {y!r} "
                                     f"(error {e[j]!r}, integral {I[j]!r}, derivative "
                                     f"{D[j]!r} on axis {'vw'[j]}) is not a finite number")
            i = min(max(raw, -self.i_max), self.i_max)
            if i != raw and (I[j] - self.I[j]) * raw > 0.0:
                # clamping anti-windup: the integral held while it drives into the limit
                I[j] = self.I[j]
            out.append(i)
        return I, D, list(e), (out[0], out[1])

    def currents(self, x: float, y: float) -> tuple[float, float]:
        """(ix, iy): the control currents of the pairs on the axes v, w. With ``fresh`` (the
        inputs were given since the last step: this point's) a new sample; otherwise the last
        committed sample's currents, which the converter holds (a master that reads the
        outputs after a step and before it sets the new inputs, a Jacobi master, gets the held
        sample, not a sample of stale inputs)."""
        if not self.fresh and self.held is not None:
            return self.held[1]
        return self._sample(x, y)[3]

    def sample(self) -> None:
        """New inputs at this point: the outputs are their sample (not the held one)."""
        self.fresh = True

    def advance(self, H: float, x: float, y: float) -> None:
        """Commit the sample at the step's start (inputs x, y) and take H as the period to the
        next one."""
        I, D, e, u = self._sample(x, y)
        self._undo = (self.I, self.D, self.e, self.T, self.held, self.fresh)
        self.I, self.D, self.e, self.T = I, D, e, float(H)
        self.held, self.fresh = ((x, y), u), False

    def undo(self) -> None:
        if self._undo is not None:
            self.I, self.D, self.e, self.T, self.held, self.fresh = self._undo
            self._undo = None

    def get_state(self) -> dict:
        # plain numbers and flat lists (georotor.fmi.state): held as [x, y, ix, iy]
        held = None if self.held is None else [*self.held[0], *self.held[1]]
        return {"I": list(self.I), "D": list(self.D), "e": list(self.e), "T": self.T,
                "held": held, "fresh": float(self.fresh)}

    def set_state(self, state: dict) -> None:
        try:
            I, D, e = ([float(v) for v in state[k]] for k in ("I", "D", "e"))
            T = state["T"]
        except (KeyError, TypeError, ValueError):
            raise GeorotorError("FMUstate", "the controller's state must hold I, D, e (two "
                                "numbers each) and T") from None
        if not all(len(z) == 2 and all(math.isfinite(v) for v in z) for z in (I, D, e)) or (
                T is not None and not (isinstance(T, float | int) and T > 0
                                       and math.isfinite(T))):
            raise GeorotorError("FMUstate", "the controller's state must hold finite I, D, e "
                                "(two each) and a period T > 0 or None")
        held = state.get("held")
        try:
            held = None if held is None else [float(v) for v in held]
        except (TypeError, ValueError):
            held = []
        if held is not None and (len(held) != 4 or not all(map(math.isfinite, held))):
            raise GeorotorError("FMUstate", "the controller's held sample must be [x, y, ix, "
                                "iy] (finite) or None")
        self.I, self.D, self.e = I, D, e
        self.T = None if T is None else float(T)
        self.held = None if held is None else ((held[0], held[1]), (held[2], held[3]))
        self.fresh = bool(state.get("fresh", 1.0))
        self._undo = None
