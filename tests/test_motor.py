"""DCMotor.fmu and its core (georotor.components.motor): the step against an independent closed
form (models/DCMotor/make_ref.py), scipy's solve_ivp and many-digit arithmetic (mpmath), held
and extrapolated inputs, any step size, R H / L over the whole double range and inputs up to
the largest double; the energy balance; state, undo and bad input; the FMU in-process and
through fmpy against models/DCMotor/, in the layout of the FMI cross-check."""

from __future__ import annotations

import importlib.util
import math
import sys
import zipfile
from pathlib import Path

import mpmath
import numpy as np
import pytest
from fmpy import read_csv, simulate_fmu
from fmpy.util import read_ref_opt_file, validate_result
from fmuhelp import InProcess, in_process_session
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from georotor.components.motor import MotorModel
from georotor.errors import GeorotorError, NonFiniteError
from georotor.host import crosscheck

ROOT = Path(__file__).resolve().parent.parent
HERE = ROOT / "models" / "DCMotor"
EPS = sys.float_info.epsilon
TINY = 2.0 ** -1072  # a few of the smallest subnormal 2^-1074: the absolute floor of a result
BIG = sys.float_info.max


def _make_ref():
    spec = importlib.util.spec_from_file_location("make_ref_DCMotor", HERE / "make_ref.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


REF = _make_ref()
P = REF.PARAMS  # the FMU's start values


@pytest.fixture(scope="module")
def motor():
    yield from in_process_session("DCMotor")


# --- what the motor sees of its inputs over each step ---------------------------------------
def sampled(ts: np.ndarray, V: np.ndarray, W: np.ndarray, k: float, mode: str
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(starts, u at the starts, slopes) of the winding voltage u = V - k W as the steps
    [ts_k, ts_k+1] take it from the samples V(ts_k), W(ts_k): held, or each input extrapolated
    from the last two points (slope 0 over the first step). (The slopes from the differences
    of V and of W, as the motor takes them: after a short step, a difference of u, rounded,
    would be amplified by H / dt.)"""
    slopes = np.zeros(len(ts) - 1)
    if mode == "extrapolate":
        dt = np.diff(ts[:-1])
        slopes[1:] = np.diff(V[:-1]) / dt - k * (np.diff(W[:-1]) / dt)
    return ts[:-1], (V - k * W)[:-1], slopes


def ivp_current(starts: np.ndarray, u0: np.ndarray, slopes: np.ndarray, end: float,
                i0: float, R: float, L: float) -> np.ndarray:
    """scipy's Radau (rtol 1e-12) segment by segment (the last ends at ``end``): the current
    at each segment's end."""
    edges = np.append(starts[1:], end)
    y, out = [i0], []
    for a, b, u, s in zip(starts, edges, u0, slopes):
        sol = solve_ivp(lambda t, y, a=a, u=u, s=s: [(u + s * (t - a) - R * y[0]) / L],
                        (a, b), y, method="Radau", rtol=1e-12, atol=1e-12 * (abs(y[0]) + 1))
        y = [sol.y[0, -1]]
        out.append(y[0])
    return np.array(out)


def run_core(core: MotorModel, ts: np.ndarray, V: np.ndarray, W: np.ndarray) -> np.ndarray:
    return np.array([core.advance(b - a, v, w) for a, b, v, w in zip(ts[:-1], ts[1:], V, W)])


def inputs(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A voltage and a shaft speed that change slope at every sample (smooth, not linear)."""
    return 100.0 * np.sin(3.0 * t) + 20.0 * t, 50.0 * t**2 - 30.0 * np.cos(t)


# Steps of very different size in one run: 1 us .. 1 s, i.e. R H / L from 5e-4 to 500 for the
# default winding (L / R = 2 ms) and 4e-6 to 4 for the slow one (L / R = 0.25 s).
STEPS = np.array([1e-3, 3.7e-4, 5e-3, 2e-2, 1e-6, 0.1, 1.0, 2e-3, 1e-3, 0.5])
WINDINGS = {"default": (0.5, 1e-3, 0.4), "slow": (2.0, 0.5, 1.1)}


@pytest.mark.parametrize("mode", ["hold", "extrapolate"])
@pytest.mark.parametrize("winding", sorted(WINDINGS))
def test_the_step_is_exact_for_any_step_size(mode: str, winding: str) -> None:
    """Against the closed form (make_ref.current, written apart from the core) to 1e-13 of
    the largest current and against solve_ivp (Radau, rtol 1e-12) to 1e-9 (its tolerance,
    with room for the global error of its hundreds of steps)."""
    R, L, k = WINDINGS[winding]
    ts = np.concatenate([[0.25], 0.25 + np.cumsum(STEPS)])
    V, W = inputs(ts)
    core = MotorModel(R, L, k, 0.0, 3.0, mode, t0=ts[0])
    got = run_core(core, ts, V, W)
    segments = sampled(ts, V, W, k, mode)
    closed = REF.current(ts[1:], *segments, i0=3.0, R=R, L=L)
    scale = np.abs(closed).max()
    assert np.abs(got - closed).max() <= 1e-13 * scale
    ivp = ivp_current(*segments, ts[-1], 3.0, R, L)
    assert np.abs(got - ivp).max() <= 1e-9 * scale
    assert core.t == ts[-1] and core.torque == k * got[-1]


def test_the_reference_is_the_solution_of_the_ode() -> None:
    """models/DCMotor/make_ref.py's closed form for the piecewise-linear inputs of
    DCMotor_in.csv equals solve_ivp (Radau, rtol 1e-12) on the reference's grid."""
    starts, u0, slopes = REF.winding_voltage()
    t = REF.grid()
    ref = REF.current(t, starts, u0, slopes)
    # solve_ivp from each grid point to the next: the kinks are grid points
    assert np.abs(t[np.searchsorted(t, starts - 1e-9)] - starts).max() <= 1e-9
    seg = np.clip(np.searchsorted(starts, t[:-1] + 1e-9, side="right") - 1, 0,
                  len(starts) - 1)
    ivp = ivp_current(t[:-1], u0[seg] + slopes[seg] * (t[:-1] - starts[seg]), slopes[seg],
                      t[-1], P["i0"], P["R"], P["L"])
    assert np.abs(ivp - ref[1:]).max() <= 1e-9 * np.abs(ref).max()


def test_the_energy_balance_holds_step_by_step() -> None:
    """d/dt (L i^2 / 2) = V i - R i^2 - k_t W i: the magnetic energy of the core's current at
    every point equals the electrical input minus the copper loss minus the mechanical work,
    integrated by solve_ivp (Radau, rtol 1e-12) along the same inputs, held and extrapolated."""
    R, L, k = WINDINGS["default"]
    ts = np.concatenate([[0.0], np.cumsum(STEPS[:8])])
    V, W = inputs(ts)
    for mode in ("hold", "extrapolate"):
        core = MotorModel(R, L, k, 0.0, 5.0, mode)
        got = run_core(core, ts, V, W)
        _, v0, sv = sampled(ts, V, 0 * W, 0.0, mode)  # V alone, then W alone
        _, w0, sw = sampled(ts, W, 0 * V, 0.0, mode)
        y = np.array([5.0, 0.0, 0.0, 0.0])  # i, int V i, int R i^2, int k W i
        for j, (a, b) in enumerate(zip(ts[:-1], ts[1:])):
            def rhs(t, y, a=a, v=(v0[j], sv[j]), w=(w0[j], sw[j])):
                Vt, Wt, i = v[0] + v[1] * (t - a), w[0] + w[1] * (t - a), y[0]
                return [(Vt - R * i - k * Wt) / L, Vt * i, R * i * i, k * Wt * i]
            y = solve_ivp(rhs, (a, b), y, method="Radau", rtol=1e-12,
                          atol=1e-12 * (np.abs(y) + 1)).y[:, -1]
            magnetic = 0.5 * L * (got[j] ** 2 - 5.0**2)
            assert magnetic == pytest.approx(y[1] - y[2] - y[3], abs=1e-9 * (abs(y[1]) + y[2]
                                                                              + abs(y[3])))


def test_the_defaults_start_a_rotor_to_250_rad_s_within_a_second() -> None:
    """The slave's defaults (R 0.5, L 1e-3, k_t 0.4) on a shaft of 0.05 kg.m2 at 100 V: the
    exact coupled solution (expm of [[-R/L, -k/L], [k/J, 0]] with the voltage as a constant
    input) is within 1 % of the no-load speed 250 rad/s at 1 s; the core coupled to that
    inertia step by step (torque held over 1 ms, the inertia integrated exactly) stays within
    1 % of it (a stable coupling)."""
    R, L, k, J = P["R"], P["L"], P["k_t"], 0.05
    A = np.zeros((3, 3))
    A[:2, :2] = [[-R / L, -k / L], [k / J, 0.0]]
    A[0, 2] = 100.0 / L
    W1 = (expm(A) @ [0.0, 0.0, 1.0])[1]
    assert 0.99 * 250.0 <= W1 <= 250.0
    core, W, H = MotorModel(R, L, k, P["J_m"], 0.0), 0.0, 1e-3
    for _ in range(1000):
        torque = core.torque
        core.advance(H, 100.0, W)
        W += H * torque / J
    assert abs(W - W1) <= 0.01 * W1


# --- the bounds of double precision: against many-digit arithmetic -------------------------
def exact_step(R: float, L: float, k: float, H: float, i0: float, V: float, W: float,
               prev: tuple[float, float, float] | None):
    """The exact new current for double inputs (mpmath): its plain formula, e^-x i0 +
    (1 - e^-x) u / R + (1 - (1 - e^-x) / x) s H / R, x = R H / L, at 200 bits more than the
    cancellation of 1 - (1 - e^-x) / x = x / 2 - ... costs (log2(1 / x) bits, up to 3172 for
    x = 2^-1074 2^-1074 / 2^1024). Returns (i, the sum of the terms' magnitudes, |e^-x i0|,
    x, every term within the double range)."""
    mpf = mpmath.mpf
    with mpmath.workprec(200):
        x = mpf(R) * mpf(H) / mpf(L)
        bits = 200 + max(0, int(-mpmath.log(x, 2)))
    with mpmath.workprec(bits):
        R_, L_, k_, H_ = mpf(R), mpf(L), mpf(k), mpf(H)
        x = R_ * H_ / L_
        decay = mpmath.exp(-x) * i0
        gain = -mpmath.expm1(-x) / R_
        terms = [decay, gain * (mpf(V) - k_ * W)]
        mags = [abs(decay), gain * (abs(mpf(V)) + abs(k_ * W))]
        if prev is not None:
            Vp, Wp, dt = prev
            dV, dW = (mpf(V) - Vp) * H_ / dt, (mpf(W) - Wp) * H_ / dt
            ramp_gain = (1 + mpmath.expm1(-x) / x) / R_
            terms.append(ramp_gain * (dV - k_ * dW))
            mags.append(ramp_gain * (abs(dV) + abs(k_ * dW)))
        i = mpmath.fsum(terms)
        fits = all(abs(t) < BIG * (1 - 16 * EPS) for t in terms)  # (a rounding from BIG)
        return i, mpmath.fsum(mags), abs(decay), x, fits


def check_step(R, L, k, H, i0, V, W, prev=None) -> float | None:
    """The core's step against :func:`exact_step`: within a few ulps of the terms'
    magnitudes (plus the condition number x of e^-x on the decayed current, and the
    subnormal floor), or refused with NonFiniteError, allowed only where a term or the result
    is beyond the double range; a refused step changes nothing."""
    mode = "hold" if prev is None else "extrapolate"
    core = MotorModel(R, L, k, 0.0, i0, mode)
    if prev is not None:  # the previous communication point dt before t = dt
        core.set_state({"t": prev[2], "i": i0, "t_prev": 0.0, "inputs_prev": list(prev[:2])})
    before = core.get_state()
    exact, mag, decay, x, fits = exact_step(R, L, k, H, i0, V, W, prev)
    try:
        got = core.advance(H, V, W)
    except NonFiniteError:
        assert not fits or abs(exact) >= BIG * (1 - 8 * EPS), (float(exact), fits)
        assert core.get_state() == before
        return None
    bound = 8 * EPS * mag + 2 * EPS * min(x, 1500) * decay + TINY
    assert math.isfinite(got) and abs(got - exact) <= bound, (got, float(exact), float(bound))
    return got


EXTREME_CASES = {  # R, L, k_t, H, i0, V, W, prev (V, W, dt) or None
    "R H / L = 1e-300": (1e-150, 1.0, 0.4, 1e-150, 0.0, 1e10, 2.0, None),
    "R H / L = 1e-300, extrapolated": (1e-150, 1.0, 0.4, 1e-150, 0.0, 1e10, 2.0,
                                       (3.0, -1.0, 1e-150)),
    "R H / L = 1e300": (1e150, 1e-150, 0.4, 1.0, 7.0, 3e155, -1e150, None),
    "R H / L = 1e300, extrapolated": (1e150, 1e-150, 0.4, 1.0, 7.0, 3e155, -1e150,
                                      (1e155, 2e150, 0.5)),
    "x = 1000 (e^-x subnormal)": (1000.0, 1.0, 0.4, 1.0, 1e300, 0.0, 0.0, None),
    "x = 1450 (e^-x i0 subnormal)": (1450.0, 1.0, 0.4, 1.0, 1.7e308, 0.0, 0.0, None),
    "x = 2000 (e^-x i0 rounds to 0)": (2000.0, 1.0, 0.4, 1.0, 1.7e308, 1.0, 0.0, None),
    "x = 1": (1.0, 1.0, 0.4, 1.0, 2.0, 3.0, 1.0, (2.0, 0.5, 1.0)),
    "x just above 1": (1.0, 1.0, 0.4, 1.0 + 2 * EPS, 2.0, 3.0, 1.0, (2.0, 0.5, 1.0)),
    "x = 0.5": (0.5, 1e-3, 0.4, 1e-3, 190.0, 100.0, 10.0, (99.0, 9.5, 1e-3)),
    "L = 5e-324": (1.0, 5e-324, 0.4, 1e-3, 1.0, 100.0, 10.0, (90.0, 0.0, 1e-3)),
    "L = 1e308, H = 1e-300": (1.0, 1e308, 0.4, 1e-300, 0.0, 1e300, 0.0, None),
    "L = 1.7e308, H = 1.7e308": (0.5, 1.7e308, 0.4, 1.7e308, 1.0, 100.0, 0.0, None),
    "R = 5e-324": (5e-324, 1.0, 0.4, 1.0, 1.0, 1e300, 0.0, None),
    "R = 1.7e308": (1.7e308, 1.0, 0.4, 1.0, 1.0, 1e308, 0.0, None),
    "V = 1.7e308, huge R": (1e10, 1e-3, 1e-10, 1.0, 0.0, 1.7e308, -1e300, None),
    "back-EMF cancels V": (0.5, 1e-3, 1.0, 1e-3, 4.0, 1e300, 1e300, None),
    "dt = 1e-300, H = 1": (0.5, 1e-3, 0.4, 1.0, 0.0, 1e-290, 0.0, (0.0, 0.0, 1e-300)),
    "V - V_prev overflows": (1e10, 1e-3, 0.4, 1e-10, 0.0, 1.5e308, 0.0, (-1.5e308, 0.0, 1.0)),
    "H / dt overflows": (1.0, 1.0, 0.4, 1e10, 0.0, 1.0, 0.0, (0.0, 0.0, 1e-300)),
    "current beyond the double range": (0.5, 1e-300, 0.4, 1e-3, 0.0, 1e308, 0.0, None),
    "the decayed current": (0.5, 1e-3, 0.4, 1e-9, 1.7e308, 1e308, -1e308, None),
}
# the cases whose exact current is beyond the double range: refused
REFUSED = {"current beyond the double range", "H / dt overflows"}


@pytest.mark.parametrize("case", sorted(EXTREME_CASES))
def test_the_bounds_of_double_precision(case: str) -> None:
    got = check_step(*EXTREME_CASES[case])
    assert (got is None) == (case in REFUSED)


FLOATS = st.one_of(st.sampled_from([5e-324, 1e-300, 1e-160, 1e-9, 1e-3, 0.5, 1.0, 1e3, 1e9,
                                    1e160, 1e300, 1.7e308]),
                   st.floats(min_value=5e-324, max_value=BIG))
SIGNED = st.one_of(st.just(0.0), FLOATS, FLOATS.map(lambda v: -v))


@settings(max_examples=300, deadline=None)
@given(R=FLOATS, L=FLOATS, k=FLOATS, H=FLOATS, i0=SIGNED, V=SIGNED, W=SIGNED,
       prev=st.one_of(st.none(), st.tuples(SIGNED, SIGNED, FLOATS)))
def test_any_doubles_give_the_exact_current_or_a_refusal(R, L, k, H, i0, V, W, prev) -> None:
    """Every parameter, input and step anywhere in the double range: the exact current within
    the bound of check_step, or NonFiniteError where it is not representable; never NaN."""
    check_step(R, L, k, H, i0, V, W, prev)


# --- state, undo, bad input ---------------------------------------------------------------
def test_state_is_plain_data_and_continues_bit_identically() -> None:
    core = MotorModel(0.5, 1e-3, 0.4, 2e-3, 1.0, "extrapolate", t0=2.0)
    for k in range(5):
        core.advance(1e-3, 10.0 * k, 3.0 * k)
    state = core.get_state()
    assert state == {"t": core.t, "i": core.i, "t_prev": state["t_prev"],
                     "inputs_prev": [40.0, 12.0]}
    assert all(isinstance(v, (float, list)) for v in state.values())
    after = [core.advance(2e-3, 60.0, 20.0), core.advance(1e-3, 65.0, 21.0)]
    other = MotorModel(0.5, 1e-3, 0.4, 2e-3, 0.0, "extrapolate")
    other.set_state(state)
    assert [other.advance(2e-3, 60.0, 20.0), other.advance(1e-3, 65.0, 21.0)] == after
    # undo: the last step back, once
    i, t = core.i, core.t
    core.advance(1e-3, 70.0, 22.0)
    core.undo()
    assert (core.i, core.t) == (i, t)
    core.undo()
    assert (core.i, core.t) == (i, t)
    assert core.advance(1e-3, 70.0, 22.0) == other.advance(1e-3, 70.0, 22.0)


@pytest.mark.parametrize("change, match", [
    (lambda s: s.pop("i"), "malformed"), (lambda s: s.update(i=math.nan), "finite"),
    (lambda s: s.update(t_prev=1e9), "t_prev"), (lambda s: s.update(inputs_prev=[1.0]), "two"),
    (lambda s: s.update(inputs_prev=[1.0, math.inf]), "two finite"),
    (lambda s: s.update(t="x"), "malformed"),
])
def test_bad_states_are_refused_without_effect(change, match: str) -> None:
    core = MotorModel(0.5, 1e-3, 0.4, 0.0, 1.0, "extrapolate")
    core.advance(1e-3, 5.0, 1.0)
    before = core.get_state()
    state = dict(before)
    change(state)
    with pytest.raises(GeorotorError, match=match) as e:
        core.set_state(state)
    assert e.value.variable == "state" and core.get_state() == before


@pytest.mark.parametrize("kw, match", [
    ({"R": 0.0}, "R: must be > 0"), ({"R": -1.0}, "R: must be > 0"),
    ({"R": math.inf}, "R: must be a finite number"), ({"L": 0.0}, "L: must be > 0"),
    ({"L": math.nan}, "L: must be a finite number"), ({"k_t": 0.0}, "k_t: must be > 0"),
    ({"J_m": -1e-3}, "J_m: must be >= 0"), ({"i0": math.nan}, "i0: must be a finite number"),
    ({"input_mode": "linear"}, "input_mode: must be 'hold' or 'extrapolate'"),
])
def test_bad_parameters_are_refused_naming_them(kw: dict, match: str) -> None:
    args = {"R": 0.5, "L": 1e-3, "k_t": 0.4, "J_m": 0.0, "i0": 0.0, **kw}
    with pytest.raises(GeorotorError, match=match):
        MotorModel(**args)


@pytest.mark.parametrize("args, match", [
    ((0.0, 1.0, 1.0), "H: the step must be finite and > 0"),
    ((math.nan, 1.0, 1.0), "H: "), ((math.inf, 1.0, 1.0), "H: "), ((-1e-3, 1.0, 1.0), "H: "),
    ((1e-3, math.nan, 1.0), "V: must be a finite number"),
    ((1e-3, 1.0, math.inf), "shaft_speed: must be a finite number"),
])
def test_bad_steps_and_inputs_are_refused_without_effect(args: tuple, match: str) -> None:
    core = MotorModel(0.5, 1e-3, 0.4, 0.0, 2.0)
    before = core.get_state()
    with pytest.raises(GeorotorError, match=match):
        core.advance(*args)
    assert core.get_state() == before


# --- the FMU in-process ---------------------------------------------------------------------
OUT = ("torque", "current", "inertia", "back_emf", "power")


def test_fmu_outputs_at_start_and_after_steps(motor: InProcess) -> None:
    """Outputs at the start time, after steps of any size (the closed form, in-process), and
    back_emf, power following their inputs at once (direct feedthrough, declared)."""
    R, L, k = 2.0, 0.5, 1.1
    with motor.instance() as f:
        f.set(R=R, L=L, k_t=k, J_m=0.01, i0=3.0)
        f.slave.setupExperiment(startTime=1.5)
        f.slave.enterInitializationMode()
        f.set(V=12.0, shaft_speed=4.0)
        assert f.get(*OUT) == [k * 3.0, 3.0, 0.01, k * 4.0, 12.0 * 3.0]
        f.slave.exitInitializationMode()
        t, i = 1.5, 3.0
        for H in (0.1, 1e-4, 2.0, 0.37):
            f.slave.doStep(t, H)
            t += H
            i = float(REF.current(np.array([H]), [0.0], [12.0 - k * 4.0], [0.0], i, R, L)[0])
            assert f.get(*OUT) == pytest.approx([k * i, i, 0.01, k * 4.0, 12.0 * i],
                                                rel=1e-14, abs=1e-14)
        f.set(V=-5.0, shaft_speed=10.0)  # feedthrough: at once, before the next step
        assert f.get("back_emf", "power") == [k * 10.0, -5.0 * f.real("current")]
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in motor.md.outputs}
    assert deps == {"torque": [], "current": [], "inertia": [], "back_emf": ["shaft_speed"],
                    "power": ["V"]}


def test_fmu_refuses_bad_values_naming_them(motor: InProcess) -> None:
    with motor.instance() as f:
        f.refused(lambda: f.set(R=0.0), match=("R", "> 0"))
        f.refused(lambda: f.set(L=-1.0), match=("L", "> 0"))
        f.refused(lambda: f.set(k_t=0.0), match=("k_t", "> 0"))
        f.refused(lambda: f.set(J_m=-1.0), match=("J_m", ">= 0"))
        f.refused(lambda: f.set(input_mode="ramp"), match=("input_mode", "'extrapolate'"))
        f.refused(lambda: f.set(V=math.inf), match=("V", "finite"))
        f.init()
        f.refused(lambda: f.set(shaft_speed=math.nan), match=("shaft_speed", "finite"))
        f.refused(f.slave.doStep, 0.0, 0.0, match="communicationStepSize")
    with motor.instance() as f:  # a current beyond the double range: refused, no effect
        f.init(L=1e-300)
        f.set(V=1e308)
        f.refused(f.slave.doStep, 0.0, 1e-3, match=("current", "double range", "L = 1e-300"))
        assert f.get(*OUT) == [0.0, 0.0, 2e-3, 0.0, 0.0] and f.slave.getRealStatus(2) == 0.0


def test_fmu_state_continues_bit_identically_in_a_fresh_instance(motor: InProcess) -> None:
    with motor.instance() as a, motor.instance() as b:
        a.init(input_mode="extrapolate")
        for k in range(5):
            a.set(V=20.0 * k, shaft_speed=5.0 * k)
            a.slave.doStep(k * 1e-3, 1e-3)
        blob = a.slave.serializeFMUstate(a.slave.getFMUstate())
        b.slave.setFMUstate(b.slave.deSerializeFMUstate(blob))
        rows = []
        for inst in (a, b):
            out = []
            for k in range(5, 10):
                inst.set(V=20.0 * k, shaft_speed=5.0 * k)
                inst.slave.doStep(k * 1e-3, 1e-3)
                out.append(inst.get(*OUT))
            rows.append(out)
        assert rows[0] == rows[1]


# --- the FMU through fmpy: the cross-check reference ------------------------------------------
def _rows(data: np.ndarray, names) -> np.ndarray:
    return np.column_stack([data[n] for n in names])


@pytest.mark.parametrize("mode", ["hold", "extrapolate"])
def test_reference_results(fmu_dir: Path, mode: str) -> None:
    """models/DCMotor/ is up to date and inside the FMU under extra/. fmpy's simulate_fmu with
    DCMotor_in.csv sets the inputs at each communication point t_k, then steps, then samples:

    * the current and torque equal the closed form for the inputs as the step takes them
      (held, or extrapolated from t_k-1 and t_k) to 1e-12 of the largest value; back_emf and
      power are those of the inputs at t_k-1 (sampled before the next input is set);
    * against the reference (the inputs linear between the rows), within what the sampling
      changes: held, the winding voltage is off by at most |s| H (s the slope of u), and the
      response to an error du is at most max |du| / R (the kernel e^(-R t / L) / L is
      positive with integral 1 / R); extrapolated, u is off only in the step after a kink
      (and the first), by delta_s tau, whose response is largest at that step's end,
      |delta_s| H (H / L) phi2(R H / L) (the step's own ramp coefficient), then decays;
    * with the FMU's defaults (hold), fmpy's validate_result finds no point outside its band.
    """
    assert crosscheck.differing(REF.files(), HERE, **REF.OPTIONS) == []
    with zipfile.ZipFile(fmu_dir / "DCMotor.fmu") as z:
        for name in REF.files():
            assert z.read(f"extra/{name}") == (HERE / name).read_bytes()
    inp = read_csv(HERE / "DCMotor_in.csv")
    ref = read_csv(HERE / "DCMotor_ref.csv")
    opt = read_ref_opt_file(HERE / "DCMotor_ref.opt")
    res = simulate_fmu(str(fmu_dir / "DCMotor.fmu"), start_time=opt["StartTime"],
                       stop_time=opt["StopTime"], output_interval=opt["StepSize"], input=inp,
                       output=list(OUT), start_values={"input_mode": mode})
    if mode == "hold":
        assert validate_result(res, ref) == 0
    t = res["time"]
    u = REF.inputs_at(t)
    k, R, H = P["k_t"], P["R"], opt["StepSize"]
    # the closed form for the sampled inputs
    i = np.concatenate([[P["i0"]], REF.current(t[1:], *sampled(t, u["V"], u["shaft_speed"], k,
                                                                 mode))])
    scale = np.abs(i).max()
    assert np.abs(res["current"] - i).max() <= 1e-12 * scale
    assert np.abs(res["torque"] - k * i).max() <= 1e-12 * k * scale
    assert np.all(res["inertia"] == P["J_m"])
    late = REF.inputs_at(np.concatenate([[t[0]], t[:-1]]))
    assert np.abs(res["back_emf"] - k * late["shaft_speed"]).max() <= 1e-12 * k * 200.0
    assert np.abs(res["power"] - late["V"] * i).max() <= 1e-12 * 100.0 * scale
    # against the reference, on its grid (a subset of the run's)
    idx = np.searchsorted(t, ref["time"] - 1e-9)
    assert np.allclose(t[idx], ref["time"], rtol=0, atol=1e-9)
    slopes = REF.winding_voltage()[2]
    if mode == "hold":
        bound = np.abs(slopes).max() * H / R
    else:  # the response to an error delta_s tau over one step, at its end, then decaying
        x = R * H / P["L"]
        kinks = np.abs(np.diff(np.concatenate([[0.0], slopes])))  # (slope 0 at the start)
        bound = kinks.max() * H * H / P["L"] * (x + math.expm1(-x)) / x**2
    err = np.abs(res["current"][idx] - ref["current"]).max()
    assert err <= bound + 1e-12 * scale
