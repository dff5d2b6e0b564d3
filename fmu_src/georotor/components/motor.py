"""A permanent-magnet DC motor driving a shaft: the numerics behind DCMotor.fmu.

    L di/dt = V - R i - k_t W,    torque = k_t i   (the air-gap torque on the shaft)

W is the shaft speed, an input: in SI units the back-EMF constant [V.s/rad] equals the torque
constant k_t [N.m/A] (the power k_t i W leaving the winding is the power torque W reaching the
shaft), so one constant serves both.

Why the motor's own inertia is an output and not applied here: the motor's rotor (inertia
J_m) turns with the shaft, so the torque it passes on is k_t i - J_m W'. W' is the shaft's
acceleration, which only the rotor model knows (it is the rotor's state derivative). A motor
applying -J_m W' would need it as an input, known one communication step late: an inertia
split across a co-simulation coupling that way is unstable once J_m is comparable to the
rotor's own polar moment J. So the motor gives the air-gap torque and hands J_m over as the
output ``inertia`` (-d torque / d W'), which the rotor adds to J inside its own implicit step:
the shaft then obeys (J + J_m) W' = k_t i + ..., stable for any ratio J_m / J.

A communication step H from t_k is the exact solution of the linear ODE for the inputs over the
step, each held (``input_mode = "hold"``) or extrapolated linearly from the last two
communication points (``"extrapolate"``, as the rotors' force inputs; held over the first
step). With the winding voltage u = V - k_t W = u_k + s tau over the step (tau = t - t_k,
s = 0 when held) and x = R H / L, variation of constants gives

    i(t_k + H) = e^-x i_k + (H / L) (phi1(x) u_k + phi2(x) s H),
    phi1(x) = (1 - e^-x) / x,   phi2(x) = (x - 1 + e^-x) / x^2

(phi1 = int_0^1 e^(-x (1 - r)) dr and phi2 = int_0^1 e^(-x (1 - r)) r dr: the response to a
constant and to a unit ramp). There is no step-size error: any H gives the exact current, so
the step needs no substeps however stiff the winding (L / R far below H: i then settles to its
quasi-static value (u(t_k + H) - s L / R) / R within the step, the limit L -> 0 taken exactly;
L = 0 itself is not accepted, since the current would become an algebraic function of the
inputs, a direct feedthrough from shaft_speed to torque that the FMU's declared structure
does not have).

Energy: multiplying the ODE by i gives d/dt (L i^2 / 2) = V i - R i^2 - k_t W i, the electrical
input power V i = copper loss R i^2 + change of the magnetic energy L i^2 / 2 + mechanical power
torque W. The exact solution satisfies it exactly over every step (for the inputs as the step
takes them), so the motor neither creates nor loses energy numerically; in a co-simulation the
energy error is only that of the coupling (the shaft speed held or extrapolated over a step).

Floating point (x over the whole double range, inputs up to the largest double): every
quantity of the step is a mantissa with a separate binary exponent (math.frexp), so no
intermediate product, quotient or difference of R, L, H, k_t, the inputs and their changes
overflows or underflows: the coefficients e^-x, (H / L) phi1(x) = (1 - e^-x) / R and
(H / L) phi2(x), each within a few ulps (x within 2 roundings, phi1 from math.expm1, phi2 from
its Taylor series for x <= 1 where the closed form cancels, from 1 - phi1 where it does not),
the winding voltage V - k_t W and its extrapolated change (V - V_prev - k_t (W - W_prev))
H / dt, each within a few ulps of the magnitudes of its parts. Each of the three terms of the
new current (the decayed current, the response to the voltage, to its change) is then rounded
once to a double and math.fsum adds them exactly before the last rounding: the current is
within a few ulps of the terms' magnitudes, and e^-x carries the condition number x of the
exponential (a relative error x eps from the rounding of x itself). A term or a result beyond
the double range is refused (:class:`georotor.errors.NonFiniteError`) and the step has no
effect.
"""

from __future__ import annotations

import math

from ..errors import (
    FINITE,
    NONNEGATIVE,
    POSITIVE,
    GeorotorError,
    NonFiniteError,
    check_finite,
    checked,
)
from ..rotor.model import EXTRAPOLATE, HOLD, check_input_mode

# The motor's parameters and their ranges (DCMotor.fmu declares these).
MOTOR = {"R": POSITIVE, "L": POSITIVE, "k_t": POSITIVE, "J_m": NONNEGATIVE, "i0": FINITE}

# e^-x is a normal double for x <= 708 (e^-708 = 3.3e-308 > 2^-1022 = 2.2e-308, the smallest
# normal): math.exp directly, within 1 ulp.
EXP_NORMAL_MAX = 708.0
# Beyond it e^-x is (e^(-x/4))^4, x/4 exact (a power of 2) and e^(-x/4) normal up to x = 2832,
# squared twice as mantissa and exponent. Beyond DECAY_ZERO the decay term is 0 in double
# precision: |i| < 2^1024 and e^-1500 < 2^-2164, so |i| e^-x < 2^-1140, less than half the
# smallest subnormal 2^-1074: it rounds to 0.
DECAY_ZERO = 1500.0
# phi2(x) = sum_n (-x)^n / (n + 2)! for x <= 1 (there the closed form (x - 1 + e^-x) / x^2
# cancels: relative error ~ 2 eps / x). An alternating series of decreasing terms: the first
# term left out, x^17 / 19! <= 8.2e-18, is below 0.2 ulp of phi2(x) >= phi2(1) = 1/e = 0.37
# (ulp 5.6e-17 there).
SERIES_MAX = 1.0
_PHI2_TERMS = tuple(1.0 / math.factorial(n + 2) for n in range(17))

Pair = tuple[float, int]  # m 2^e, m in [0.5, 1) (or 0): a value with its exponent kept aside


def _ratio(a: float, b: float, c: float) -> Pair:
    """a b / c for finite a, b and c != 0: the plain expression's two roundings, with no
    overflow or underflow in between (the mantissas are in [0.5, 1))."""
    ma, ea = math.frexp(a)
    mb, eb = math.frexp(b)
    mc, ec = math.frexp(c)
    m, e = math.frexp(ma * mb / mc)
    return m, e + ea + eb - ec


def _mul(p: Pair, q: Pair) -> Pair:
    """p q, one rounding."""
    m, e = math.frexp(p[0] * q[0])
    return m, e + p[1] + q[1]


def _square(p: Pair) -> Pair:
    return _mul(p, p)


def _diff(p: Pair, q: Pair) -> Pair:
    """p - q, one rounding: both scaled to the larger exponent (mantissas of at most 1, so no
    overflow; one scaled so far down that it underflows is below 2^-1000 of the other, far
    below half its ulp: the difference rounds as the exact one does)."""
    if q[0] == 0.0:
        return p
    if p[0] == 0.0:
        return -q[0], q[1]
    e = max(p[1], q[1])
    m, d = math.frexp(math.ldexp(p[0], p[1] - e) - math.ldexp(q[0], q[1] - e))
    return m, d + e


def _float(p: Pair) -> float:
    """m 2^e as a double: +-inf beyond the double range (math.ldexp would raise), 0 or a
    subnormal below it (the only rounding, for a result that small)."""
    try:
        return math.ldexp(*p)
    except OverflowError:
        return math.copysign(math.inf, p[0])


def _phi2_series(x: float) -> float:
    p = 0.0
    for c in reversed(_PHI2_TERMS):  # Horner
        p = c - x * p
    return p


def _decay(x: float) -> Pair:
    """e^-x for x >= 0 (see EXP_NORMAL_MAX, DECAY_ZERO)."""
    if x <= EXP_NORMAL_MAX:
        return math.frexp(math.exp(-x))
    if x <= DECAY_ZERO:
        return _square(_square(math.frexp(math.exp(-0.25 * x))))
    return 0.0, 0


def _fsum(terms: list[float]) -> float:
    """The exact sum of finite terms, rounded once; inf only if the sum exceeds the double
    range (math.fsum raises on an intermediate overflow: then the terms are quartered, exactly
    but for subnormals, whose loss of at most 2^-1074 each is below the result's ulp)."""
    try:
        return math.fsum(terms)
    except OverflowError:
        return 4.0 * math.fsum([0.25 * t for t in terms])


def step_coefficients(R: float, L: float, H: float) -> tuple[Pair, Pair, Pair]:
    """(e^-x, (H / L) phi1(x), (H / L) phi2(x)) for x = R H / L, each as a mantissa and
    exponent: the step maps (i_k, u_k, s H) to e^-x i_k + (H/L) phi1 u_k + (H/L) phi2 s H.

    For x > SERIES_MAX, (H / L) phi1 = (1 - e^-x) / R and (H / L) phi2 = (1 - phi1) / R (no
    H / L that could overflow, no cancellation: 1 - phi1 >= 1 - phi1(1) = 1/e)."""
    x = _float(_ratio(R, H, L))  # inf if R H / L exceeds the double range: e^-x = 0 then
    if x <= SERIES_MAX:
        h_over_L = _ratio(H, 1.0, L)
        phi1 = -math.expm1(-x) / x if x > 0.0 else 1.0
        return (math.frexp(math.exp(-x)), _mul(h_over_L, math.frexp(phi1)),
                _mul(h_over_L, math.frexp(_phi2_series(x))))
    gain = -math.expm1(-x)  # 1 - e^-x, in [0.63, 1]
    phi1 = gain / x
    return _decay(x), _ratio(gain, 1.0, R), _ratio(1.0 - phi1, 1.0, R)


class MotorModel:
    """The motor's winding current i at time t, advanced one communication step at a time.

    Keeps the inputs of the last communication point (for ``input_mode = "extrapolate"``) and
    one step to undo."""

    def __init__(self, R: float, L: float, k_t: float, J_m: float = 0.0, i0: float = 0.0,
                 input_mode: str = HOLD, t0: float = 0.0) -> None:
        p = checked(MOTOR, R=R, L=L, k_t=k_t, J_m=J_m, i0=i0)
        self.R, self.L, self.k_t, self.J_m = p["R"], p["L"], p["k_t"], p["J_m"]
        self._k = math.frexp(self.k_t)
        self.input_mode = check_input_mode(input_mode)
        self.t = check_finite("time", t0)
        self.i = p["i0"]
        self._prev: tuple[float, float] | None = None  # (V, W) at t_prev
        self._t_prev = self.t
        self._H = math.nan  # the step of the cached coefficients (nan: none)
        self._coefficients: tuple[Pair, Pair, Pair] = ((0.0, 0), (0.0, 0), (0.0, 0))
        self._undo = self._snapshot()

    # --- outputs ----------------------------------------------------------------------
    @property
    def torque(self) -> float:
        """The air-gap torque k_t i on the shaft [N.m] (the motor's inertia not included)."""
        return self.k_t * self.i

    def back_emf(self, W: float) -> float:
        """k_t W [V] at shaft speed W."""
        return self.k_t * W

    def power(self, V: float) -> float:
        """The electrical input power V i [W] at terminal voltage V."""
        return V * self.i

    # --- state ------------------------------------------------------------------------
    def _snapshot(self) -> tuple:
        return self.i, self.t, self._prev, self._t_prev

    def undo(self) -> None:
        """Take back the last step (one step is kept; a second undo does nothing more)."""
        self.i, self.t, self._prev, self._t_prev = self._undo

    def get_state(self) -> dict:
        """Plain data, enough to continue bit-identically."""
        return {"t": self.t, "i": self.i, "t_prev": self._t_prev,
                "inputs_prev": None if self._prev is None else list(self._prev)}

    def set_state(self, state: dict) -> None:
        try:
            t, i, t_prev = float(state["t"]), float(state["i"]), float(state["t_prev"])
            prev = state["inputs_prev"]
            prev = None if prev is None else tuple(float(v) for v in prev)
        except (KeyError, TypeError, ValueError) as e:
            raise GeorotorError("state", f"malformed state: {e}") from None
        if not (math.isfinite(t) and math.isfinite(i)):
            raise GeorotorError("state", "t and i must be finite numbers")
        if prev is not None and (len(prev) != 2 or not all(map(math.isfinite, prev))):
            raise GeorotorError("state", "inputs_prev must be None or two finite numbers "
                                "(V, shaft_speed)")
        if not (math.isfinite(t_prev) and t_prev <= t):
            raise GeorotorError("state", "t_prev must be a finite time not after t")
        self.t, self.i, self._t_prev, self._prev = t, i, t_prev, prev
        self._undo = self._snapshot()

    # --- stepping ---------------------------------------------------------------------
    def coefficients(self, H: float) -> tuple[Pair, Pair, Pair]:
        """:func:`step_coefficients` for step H (those of the last H are kept: a master's steps are
        usually all equal)."""
        if H != self._H:
            self._coefficients = step_coefficients(self.R, self.L, H)
            self._H = H
        return self._coefficients

    def _ramp(self, H: float, V: float, W: float) -> Pair:
        """s H: the change of the winding voltage V - k_t W over the step, extrapolated from
        the last two communication points, (V - V_prev - k_t (W - W_prev)) H / dt."""
        Vp, Wp = self._prev
        r = _ratio(H, 1.0, self.t - self._t_prev)
        dV = _mul(r, _diff(math.frexp(V), math.frexp(Vp)))
        dW = _mul(r, _diff(math.frexp(W), math.frexp(Wp)))
        return _diff(dV, _mul(self._k, dW))

    def advance(self, H: float, V: float, W: float) -> float:
        """One communication step H from self.t with terminal voltage V and shaft speed W,
        the values at self.t (held, or extrapolated from the previous point's); the new
        current. Atomic: a refused step changes nothing."""
        if not (H > 0.0 and H < math.inf):
            raise GeorotorError("H", f"the step must be finite and > 0, got {H}")
        V, W = check_finite("V", V), check_finite("shaft_speed", W)
        decay, gain, ramp_gain = self.coefficients(H)
        u = _diff(math.frexp(V), _mul(self._k, math.frexp(W)))  # V - k_t W
        terms = [_float(_mul(decay, math.frexp(self.i))), _float(_mul(gain, u))]
        if self.input_mode == EXTRAPOLATE and self._prev is not None and self.t > self._t_prev:
            terms.append(_float(_mul(ramp_gain, self._ramp(H, V, W))))
        i = _fsum(terms) if all(map(math.isfinite, terms)) else math.inf
        if not math.isfinite(i):
            raise NonFiniteError("current", "the current after this step, or a part of it (the "
                                 "decayed current, the response to V - k_t shaft_speed or to "
                                 "its extrapolated change), would be beyond the double range")
        self._undo = self._snapshot()
        self.i, self._prev, self._t_prev = i, (V, W), self.t
        self.t += H
        return i

