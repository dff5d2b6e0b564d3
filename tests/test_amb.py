"""The active magnetic bearing's components: MagneticBearing.fmu (the actuator) and
AMBController.fmu (its digital PID), and their cores (georotor.components.amb).

The actuator's force against the sum of its four magnets' pulls from the magnetic circuit
(each pull B^2 ag cos(alpha) / mu0 along its pole pair's direction, B from the coil's
ampere-turns across two gaps, composed here from unit vectors, not from the code's
rotation), its ki and ks against ROSS 2.3.0's MagneticBearingElement (skipped without ROSS),
its Jacobians against central differences; the controller against the closed-form step
response of the Tustin recurrence (solved by hand, below) and against python-control's own
Tustin discretization of ROSS's C(s) (ROSS's build_controller; skipped without it), its
current limit and anti-windup, its axes and FMU state; bad input and extreme values refused by
name, in-process and through the built FMUs; the cross-check references of models/
MagneticBearing/ and models/AMBController/ (each FMU read at every point, and fmpy's run one
step late)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_csv, simulate_fmu
from fmuhelp import InProcess, component_reference_run, in_process_session, unzip_session
from hypothesis import given, settings
from hypothesis import strategies as st

from georotor.components.amb import (
    MU0,
    AMBControllerModel,
    MagneticActuatorModel,
)
from georotor.errors import GeorotorError

ROOT = Path(__file__).resolve().parent.parent
JACOBIANS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")
# ROSS's rotor_amb_example (rotor_assembly.py): the actuator and its PID
AMB = {"g0": 1e-3, "i0": 1.0, "ag": 1e-4, "nw": 200.0, "alpha": 0.392,
       "sensors_axis_rotation": 0.78539816}
PID = {"kp_pid": 1000.0, "ki_pid": 0.0, "kd_pid": 5.0, "k_amp": 1.0, "k_sense": 1.0,
       "n_f": 10000.0, "sensors_axis_rotation": 0.78539816, "i_max": 1.0}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> Path:
    """The two FMUs alone, built as build_fmu.py builds every FMU."""
    from georotor.build.fmu import build

    out = tmp_path_factory.mktemp("amb_fmus")
    build(out, ["MagneticBearing", "AMBController"])
    return out


@pytest.fixture(scope="module")
def actuator() -> InProcess:
    yield from in_process_session("MagneticBearing")


@pytest.fixture(scope="module")
def controller() -> InProcess:
    yield from in_process_session("AMBController")


# --- the actuator ---------------------------------------------------------------------------
def _circuit_force(p: dict, x: float, y: float, iv: float, iw: float) -> tuple[float, float]:
    """The four magnets' pulls summed: magnet m sits on the direction u_m (angle theta + m pi/2
    from x), its coil carries i0 + i (on +v, +w) or i0 - i (on -v, -w), its gap is g0 less
    the displacement towards it; its flux crosses two gaps in series, B = mu0 nw I / (2 g),
    and each of its two poles pulls B^2 ag / (2 mu0) at alpha to u_m."""
    th, out = p["sensors_axis_rotation"], [0.0, 0.0]
    for m, current in enumerate((p["i0"] + iv, p["i0"] + iw, p["i0"] - iv, p["i0"] - iw)):
        u = (math.cos(th + m * math.pi / 2), math.sin(th + m * math.pi / 2))
        gap = p["g0"] - (x * u[0] + y * u[1])
        B = MU0 * p["nw"] * current / (2.0 * gap)
        pull = 2.0 * B**2 * p["ag"] / (2.0 * MU0) * math.cos(p["alpha"])
        out[0] += pull * u[0]
        out[1] += pull * u[1]
    return out[0], out[1]


PARAMS = st.fixed_dictionaries({
    "g0": st.floats(1e-4, 5e-3), "i0": st.floats(0.1, 10.0), "ag": st.floats(1e-5, 1e-3),
    "nw": st.floats(1.0, 1000.0), "alpha": st.floats(-1.2, 1.2),
    "sensors_axis_rotation": st.floats(-4.0, 4.0)})
# a point within 0.7 of the gap on both axes (|x|, |y| <= 0.49 g0) and currents up to the bias
FRACTION = st.floats(-0.49, 0.49)


@settings(max_examples=60)
@given(PARAMS, FRACTION, FRACTION, FRACTION, FRACTION)
def test_force_is_the_magnetic_circuits(p: dict, fx: float, fy: float, fi: float,
                                        fj: float) -> None:
    m = MagneticActuatorModel(**p)
    x, y, iv, iw = fx * p["g0"], fy * p["g0"], 2 * fi * p["i0"], 2 * fj * p["i0"]
    got, want = m.force(x, y, iv, iw), _circuit_force(p, x, y, iv, iw)
    scale = 4 * MU0 * p["nw"] ** 2 * p["ag"] * (3 * p["i0"]) ** 2 / p["g0"] ** 2
    assert np.abs(np.subtract(got, want)).max() <= 1e-13 * scale


@settings(max_examples=60)
@given(PARAMS, FRACTION, FRACTION, FRACTION, FRACTION)
def test_jacobians_are_central_differences(p: dict, fx: float, fy: float, fi: float,
                                           fj: float) -> None:
    m = MagneticActuatorModel(**p)
    x, y, iv, iw = fx * p["g0"], fy * p["g0"], 2 * fi * p["i0"], 2 * fj * p["i0"]
    K, C = m.jacobians(x, y, iv, iw)
    assert C == ((0.0, 0.0), (0.0, 0.0))
    h = 1e-5 * p["g0"]
    num = np.zeros((2, 2))
    for j, d in enumerate(((h, 0.0), (0.0, h))):
        plus = m.force(x + d[0], y + d[1], iv, iw)
        minus = m.force(x - d[0], y - d[1], iv, iw)
        num[:, j] = -(np.subtract(plus, minus)) / (2 * h)
    assert np.abs(np.array(K) - num).max() <= 1e-6 * np.abs(num).max()
    # the current gains the same way
    gains = m.current_gains(x, y, iv, iw)
    hi = 1e-5 * p["i0"]
    R = np.array([[math.cos(m.theta), math.sin(m.theta)], [-math.sin(m.theta),
                                                          math.cos(m.theta)]])
    dv = R @ np.subtract(m.force(x, y, iv + hi, iw), m.force(x, y, iv - hi, iw)) / (2 * hi)
    dw = R @ np.subtract(m.force(x, y, iv, iw + hi), m.force(x, y, iv, iw - hi)) / (2 * hi)
    assert abs(gains[0] - dv[0]) <= 1e-6 * abs(dv[0]) and abs(dv[1]) <= 1e-6 * abs(dv[0])
    assert abs(gains[1] - dw[1]) <= 1e-6 * abs(dw[1]) and abs(dw[0]) <= 1e-6 * abs(dw[1])


def test_centre_linearization_is_ki_ks() -> None:
    """At the centre K = ks I, dF/di = ki (Schweitzer and Maslen, p. 343: ROSS's formulas,
    written out here apart from the code)."""
    m = MagneticActuatorModel(**AMB)
    km = 4e-7 * math.pi * 200.0**2 * 1e-4 * math.cos(0.392) / 4
    ki, ks = 4 * km * 1.0 / 1e-3**2, -4 * km * 1.0 / 1e-3**3
    assert m.ki == pytest.approx(ki, rel=1e-15) and m.ks == pytest.approx(ks, rel=1e-15)
    K, _ = m.jacobians(0.0, 0.0, 0.0, 0.0)
    assert np.allclose(K, [[ks, 0.0], [0.0, ks]], rtol=1e-14, atol=1e-12 * abs(ks))
    assert m.current_gains(0.0, 0.0, 0.0, 0.0) == pytest.approx((ki, ki), rel=1e-14)
    assert m.force(0.0, 0.0, 0.0, 0.0) == (0.0, 0.0)


def test_ki_ks_are_ross(actuator: InProcess) -> None:
    """The calculated parameters ki, ks equal ROSS 2.3.0's MagneticBearingElement's."""
    rs = pytest.importorskip("ross")
    for p in (AMB, dict(AMB, g0=5e-4, i0=2.5, nw=120.0, alpha=0.1),
              dict(AMB, ag=3e-4, alpha=-0.7)):
        e = rs.MagneticBearingElement(n=0, g0=p["g0"], i0=p["i0"], ag=p["ag"], nw=p["nw"],
                                      alpha=p["alpha"], kp_pid=1.0, kd_pid=1.0)
        with actuator.instance() as b:
            b.init(**p)
            ki, ks = b.get("ki", "ks")
        assert ki == pytest.approx(float(e.ki), rel=1e-14)
        assert ks == pytest.approx(float(e.ks), rel=1e-14)


def test_ross_linear_bearing_is_the_actuators_with_its_pid() -> None:
    """ROSS's bearing coefficients k_eq(w), c_eq(w) are the actuator's centre linearization
    with the continuous PID: ks + ki k_amp k_sense Re C(jw), ki k_amp k_sense Im C(jw) / w
    (the same coefficients the comparison of the AMB rig with ROSS relies on)."""
    rs = pytest.importorskip("ross")
    w = np.array([10.0, 100.0, 664.0, 1000.0])
    e = rs.MagneticBearingElement(n=0, g0=1e-3, i0=1.0, ag=1e-4, nw=200, alpha=0.392,
                                  kp_pid=1000, kd_pid=5, ki_pid=0, frequency=list(w))
    m = MagneticActuatorModel(**AMB)
    C = 1000.0 + 5.0 * 1j * w / (1 + 1j * w / 1e4)
    assert np.allclose([e.kxx_interpolated(v) for v in w], m.ks + m.ki * C.real, rtol=1e-9,
                       atol=1e-9 * abs(m.ks))
    assert np.allclose([e.cxx_interpolated(v) for v in w], m.ki * C.imag / w, rtol=1e-9)


def test_centre_linearization_is_constant(actuator: InProcess) -> None:
    """linearization = "centre": the Jacobian outputs are ks I at every input, the force still
    the nonlinear law; a third value is refused by name."""
    loc, cen = MagneticActuatorModel(**AMB), MagneticActuatorModel(**AMB, linearization="centre")
    u = (3e-4, -1e-4, 0.2, -0.1)
    assert cen.force(*u) == loc.force(*u)
    assert cen.jacobians(*u)[0] == ((loc.ks, 0.0), (0.0, loc.ks)) != loc.jacobians(*u)[0]
    with actuator.instance() as b:
        b.init(linearization="centre")
        b.set(**dict(zip(("x", "y", "ix", "iy"), u)))
        assert b.get(*JACOBIANS) == [loc.ks, 0.0, 0.0, loc.ks, 0.0, 0.0, 0.0, 0.0]
    with actuator.instance() as b:
        b.slave.setupExperiment(startTime=0.0)
        b.slave.enterInitializationMode()
        b.refused(lambda: b.set(linearization="center"), match=("linearization", "'centre'"))


def test_actuator_bad_input(actuator: InProcess) -> None:
    for bad, match in (({"g0": 0.0}, ("g0", "> 0")), ({"g0": -1e-3}, ("g0", "> 0")),
                       ({"nw": 0.5}, ("nw", ">= 1")), ({"i0": -1.0}, ("i0", ">= 0")),
                       ({"ag": 0.0}, ("ag", "> 0")),
                       ({"alpha": math.pi / 2}, ("alpha", "(-1.5708, 1.5708)"))):
        with pytest.raises(GeorotorError, match=match[0]):
            MagneticActuatorModel(**dict(AMB, **bad))
        with actuator.instance() as b:
            b.slave.setupExperiment(startTime=0.0)
            b.slave.enterInitializationMode()
            b.refused(lambda bad=bad: b.set(**bad), match=match)
    m = MagneticActuatorModel(**AMB)
    # the axes at 45 degrees: (1.5e-3, 0) is 1.06e-3 on v and w, (0, -1.42e-3) 1.004e-3
    for x, y in ((1.5e-3, 0.0), (0.0, -1.42e-3), (7.1e-4, 7.1e-4)):
        with pytest.raises(GeorotorError, match="x, y.*air gap"):
            m.force(x, y, 0.0, 0.0)
    with actuator.instance() as b:
        b.init()
        b.set(x=1e-4)
        before = b.get("Fx", "Fy")
        b.refused(lambda: b.set(x=5e-3), match=("x, y", "air gap", "g0 = 0.001"))
        b.refused(lambda: b.set(ix=math.nan), match=("ix", "finite"))
        assert b.get("Fx", "Fy") == before


# --- the controller -------------------------------------------------------------------------
def _now(c: AMBControllerModel, x: float, y: float) -> tuple[float, float]:
    """The sample of new inputs (x, y) at this point (an FMU's set of the inputs)."""
    c.sample()
    return c.currents(x, y)


def _pid(**kw) -> AMBControllerModel:
    p = dict(PID, sensors_axis_rotation=0.0, i_max=1e9)
    p.update(kw)
    return AMBControllerModel(**p)


def test_step_response_is_the_recurrences_closed_form() -> None:
    """At rest at e = 0, then the sensed x = -E / k_sense from sample 1 on (e_k = E, k >= 1).
    The recurrence solved by hand: D_1 = b E, D_k = a D_(k-1) (e constant), so D_k = b E
    a^(k-1); I_k = ki T/2 (E + 0) + (k - 1) ki T E = ki T E (k - 1/2); u_k = kp E + I_k + D_k,
    with a = (2 - n_f T) / (2 + n_f T), b = 2 kd n_f / (2 + n_f T) written out here."""
    kp, ki, kd, nf, T, ks, ka, E = 800.0, 3000.0, 4.0, 7000.0, 1e-4, 2.0, 1.5, 1e-5
    c = _pid(kp_pid=kp, ki_pid=ki, kd_pid=kd, n_f=nf, k_sense=ks, k_amp=ka)
    a, b = (2 - nf * T) / (2 + nf * T), 2 * kd * nf / (2 + nf * T)
    assert _now(c, 0.0, 0.0) == (0.0, 0.0)
    c.advance(T, 0.0, 0.0)
    x = -E / ks
    for k in range(1, 40):
        u = ka * (kp * E + ki * T * E * (k - 0.5) + b * E * a ** (k - 1))
        got = _now(c, x, 0.0)
        assert got[0] == pytest.approx(u, rel=1e-12) and got[1] == 0.0
        c.advance(T, x, 0.0)


def test_controller_is_pythoncontrols_tustin() -> None:
    """ROSS's build_controller: control.sample_system(C(s), T, 'tustin') as a state space from
    zero state; the same input sequence (zero at the first sample, the controller's rest)
    gives the same currents."""
    ct = pytest.importorskip("control")
    kp, ki, kd, nf, T = 1000.0, 500.0, 5.0, 1e4, 1e-4
    s = ct.TransferFunction.s
    d = ct.ss(ct.sample_system(kp + ki / s + kd * s * (1 / (1 + (1 / nf) * s)), T, "tustin"))
    rng = np.random.default_rng(20)
    x = np.concatenate([[0.0], 1e-5 * rng.standard_normal(60)])
    c = _pid(kp_pid=kp, ki_pid=ki, kd_pid=kd, n_f=nf)
    got, want, state = [], [], np.zeros((d.A.shape[0], 1))
    for xk in x:
        got.append(_now(c, xk, 0.0)[0])
        c.advance(T, xk, 0.0)
        want.append((d.C @ state + d.D * -xk).item())
        state = d.A @ state + d.B * -xk
    assert np.allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_current_limit_and_anti_windup() -> None:
    """Integral only (kp = kd = 0): the current ramps by ki T E a sample (trapezoid), clips at
    i_max, and the integral stays where it was when clipping began; when the error goes to
    zero the current is that integral plus half a step's trapezoid, not a wound-up one."""
    ki, T, E, i_max = 1000.0, 1e-3, 1.0, 3.5
    c = _pid(kp_pid=0.0, kd_pid=0.0, ki_pid=ki, i_max=i_max)
    c.advance(T, -E, 0.0)  # first sample at e = E: at rest there (I = 0)
    out = []
    for _ in range(10):
        out.append(_now(c, -E, 0.0)[0])
        c.advance(T, -E, 0.0)
    # I_k = k ki T E = k (1, 2, 3 ...) until the limit
    assert out[:3] == pytest.approx([1.0, 2.0, 3.0], rel=1e-14)
    assert out[3:] == [i_max] * 7
    assert c.I[0] == pytest.approx(3.0, rel=1e-14)  # held at its last unclipped value
    # the error back to zero: I = 3 + ki T / 2 (0 + E) = 3.5
    assert _now(c, 0.0, 0.0)[0] == pytest.approx(3.5, rel=1e-14)
    neg = _pid(kp_pid=2e6, kd_pid=0.0, ki_pid=0.0, i_max=i_max)
    assert _now(neg, 1e-5, -1e-5) == (-i_max, i_max)


def test_controller_axes() -> None:
    """x, y turned by the axis rotation: a displacement along v gives a current on v only."""
    th, d = 0.3, 2e-6
    c = _pid(sensors_axis_rotation=th)
    iv, iw = _now(c, d * math.cos(th), d * math.sin(th))
    assert iv == pytest.approx(-1000.0 * d, rel=1e-14) and abs(iw) <= 1e-15
    iv, iw = _now(c, -d * math.sin(th), d * math.cos(th))
    assert iw == pytest.approx(-1000.0 * d, rel=1e-14) and abs(iv) <= 1e-15


def test_controller_fmu_state_and_feedthrough(controller: InProcess) -> None:
    """Direct feedthrough after a set; a state saved mid-run continues bit for bit."""
    rng = np.random.default_rng(3)
    xs = 1e-5 * rng.standard_normal((30, 2))
    with controller.instance() as c:
        c.init(ki_pid=200.0)
        rows, saved = [], None
        for k, (x, y) in enumerate(xs):
            c.set(x=float(x), y=float(y))
            rows.append(c.get("ix", "iy"))
            if k == 10:
                saved = c.slave.getFMUstate()
            c.slave.doStep(k * 1e-4, 1e-4)
        c.slave.setFMUstate(saved)
        again = []
        for k, (x, y) in enumerate(xs[10:], start=10):
            c.set(x=float(x), y=float(y))
            again.append(c.get("ix", "iy"))
            c.slave.doStep(k * 1e-4, 1e-4)
        assert again == rows[10:]


def test_controller_holds_its_sample_until_new_inputs(controller: InProcess) -> None:
    """After a step the outputs are the committed sample's (the converter's hold) until an
    input is set; a set, even of the same value, is the next sample (here the integral and
    the derivative's filter move on: a constant error is not a constant current)."""
    c = _pid(ki_pid=300.0, sensors_axis_rotation=PID["sensors_axis_rotation"], i_max=1.0)
    with controller.instance() as b:
        b.init(ki_pid=300.0)
        x = 2e-6
        for k in range(4):
            b.set(x=x, y=0.0)
            now = b.get("ix", "iy")
            assert now == list(_now(c, x, 0.0))
            b.slave.doStep(k * 1e-4, 1e-4)
            c.advance(1e-4, x, 0.0)
            assert b.get("ix", "iy") == now  # held
        b.set(x=x)
        assert b.get("ix", "iy") == list(_now(c, x, 0.0)) != now


def test_controller_bad_input(controller: InProcess) -> None:
    for bad, match in (({"i_max": -1.0}, ("i_max", "> 0")), ({"i_max": 0.0}, ("i_max", "> 0")),
                       ({"n_f": 0.0}, ("n_f", "> 0")), ({"k_sense": -1.0}, ("k_sense", "> 0")),
                       ({"k_amp": 0.0}, ("k_amp", "> 0")),
                       ({"kp_pid": math.inf}, ("kp_pid", "finite"))):
        with pytest.raises(GeorotorError, match=match[0]):
            AMBControllerModel(**dict(PID, **bad))
        with controller.instance() as c:
            c.slave.setupExperiment(startTime=0.0)
            c.slave.enterInitializationMode()
            c.refused(lambda bad=bad: c.set(**bad), match=match)
    with controller.instance() as c:
        c.init()
        c.refused(lambda: c.set(x=math.nan), match=("x", "finite"))


# --- through the built FMUs -------------------------------------------------------------------
def test_through_the_built_fmus(fmus: Path) -> None:
    """Once through the C layer and fmpy: the actuator's force and Jacobians at a point, the
    controller's first samples, a bad parameter of each refused by name."""
    m = MagneticActuatorModel(**AMB)
    for fmu in unzip_session(fmus, "MagneticBearing"):
        with fmu.instance() as b:
            b.init(**AMB)
            b.set(x=1e-4, y=-2e-4, ix=0.1, iy=-0.05)
            assert b.get("Fx", "Fy") == list(m.force(1e-4, -2e-4, 0.1, -0.05))
            K, _ = m.jacobians(1e-4, -2e-4, 0.1, -0.05)
            assert b.get(*JACOBIANS) == [*K[0], *K[1], 0.0, 0.0, 0.0, 0.0]
            assert b.get("ki", "ks") == [m.ki, m.ks]
            b.slave.doStep(0.0, 1e-4)
            assert b.get("Fx", "Fy") == list(m.force(1e-4, -2e-4, 0.1, -0.05))
            b.refused(lambda: b.set(y=-1.5e-3), match=("x, y", "air gap"))
        with fmu.instance() as b:
            b.slave.setupExperiment(startTime=0.0)
            b.slave.enterInitializationMode()
            b.refused(lambda: b.set(g0=0.0), match=("g0", "> 0"))
    c = _pid(sensors_axis_rotation=PID["sensors_axis_rotation"], i_max=1.0)
    for fmu in unzip_session(fmus, "AMBController"):
        with fmu.instance() as b:
            b.init(**PID)
            for k, x in enumerate((0.0, 1e-6, 3e-6, -2e-6)):
                b.set(x=x, y=0.5 * x)
                assert b.get("ix", "iy") == list(_now(c, x, 0.5 * x))
                b.slave.doStep(k * 1e-4, 1e-4)
                c.advance(1e-4, x, 0.5 * x)
        with fmu.instance() as b:
            b.slave.setupExperiment(startTime=0.0)
            b.slave.enterInitializationMode()
            b.refused(lambda: b.set(i_max=-1.0), match=("i_max", "> 0"))


# --- extreme values: refused by name, never an internal error -------------------------------
def test_extreme_parameters_are_refused_by_name(actuator: InProcess) -> None:
    """(The issue: g0 = 5e-324 made g0 ** 3 underflow to 0, "internal error ZeroDivisionError"
    at fmi2ExitInitializationMode; nw = 1e200 overflowed nw ** 2, an OverflowError.) A g0 too
    small or an nw too large for the double range: refused naming them."""
    for bad in ({"g0": 5e-324}, {"g0": 1e-110}, {"nw": 1e200}, {"i0": 1e300}):
        with pytest.raises(GeorotorError, match="g0, i0, ag, nw.*not a finite number"):
            MagneticActuatorModel(**dict(AMB, **bad))
        with actuator.instance() as b:
            b.slave.setupExperiment(startTime=0.0)
            b.slave.enterInitializationMode()
            b.set(**bad)
            text = b.refused(b.slave.exitInitializationMode,
                             match=("g0, i0, ag, nw", "not a finite number"))
            assert "internal error" not in text


def test_extreme_inputs_are_refused_by_name(actuator: InProcess, controller: InProcess
                                            ) -> None:
    """A current or a displacement whose force leaves the double range (ix = 1e200: (i0 + i)
    ** 2 raised OverflowError; x a hair inside the gap) and a sensed displacement whose error
    overflows (k_sense x = inf, which the limit clipped to i_max): refused naming the outputs
    or x, y, the instance unchanged."""
    m = MagneticActuatorModel(**AMB)
    assert not all(map(math.isfinite, m.force(0.0, 0.0, 1e200, 0.0)))  # inf, not an exception
    with actuator.instance() as b:
        b.init()
        b.set(x=1e-4)
        before = b.get("Fx", "Fy", "kxx")
        for bad in ({"ix": 1e200}, {"iy": -1e300}):
            text = b.refused(lambda bad=bad: (b.set(**bad), b.get("Fx", "Fy", "kxx")),
                             match=("not a finite number",))
            assert "internal error" not in text
            b.set(ix=0.0, iy=0.0)
            assert b.get("Fx", "Fy", "kxx") == before
    with pytest.raises(GeorotorError, match="x, y.*not a finite number"):
        _now(_pid(k_sense=1e300), 1e10, 0.0)
    with controller.instance() as c:
        c.init(k_sense=1e300)
        c.set(x=1e-6)
        before = c.get("ix", "iy")
        c.slave.doStep(0.0, 1e-4)
        held = c.get("ix", "iy")  # after the step: the committed sample
        text = c.refused(lambda: c.set(x=1e10), match=("x, y", "not a finite number"))
        assert "internal error" not in text
        assert c.get("ix", "iy") == held == before  # the held sample (at the limit), unchanged
        c.slave.doStep(1e-4, 1e-4)


# --- the cross-check references (models/MagneticBearing/, models/AMBController/) -----------
def _fmpy_is_one_step_late(fmu: Path, model: str, outputs: tuple[str, ...], rows: int) -> None:
    """The reference files inside the FMU; fmpy's simulate_fmu of the reference's experiment:
    row k (k >= 1) is the reference's row k - 1 (it reads the outputs after a step, before it
    applies the next input), to a few roundings."""
    here = ROOT / "models" / model
    ref = read_csv(str(here / f"{model}_ref.csv"))
    o = dict(line.split(",") for line in (here / f"{model}_ref.opt").read_text().splitlines())
    res = simulate_fmu(str(fmu), stop_time=float(o["StopTime"]),
                       output_interval=float(o["StepSize"]),
                       input=read_csv(str(here / f"{model}_in.csv")), output=list(outputs))
    assert len(res) == len(ref) == rows
    for name in outputs:
        scale = max(1.0, np.abs(ref[name]).max())
        assert np.abs(res[name][1:] - ref[name][:-1]).max() <= 1e-12 * scale, name


def test_actuator_reference_results(actuator: InProcess, fmus: Path) -> None:
    """MagneticBearing_in.csv -> MagneticBearing_ref.csv (the force law written out in
    make_ref.py): the FMU at every point to 1e-14 of each column's largest value (some 50 u:
    the same law evaluated in another order, a few roundings); fmpy's run one step late."""
    outputs = ("Fx", "Fy", *JACOBIANS)
    with actuator.instance() as b:
        got, want, _ = component_reference_run(b, ROOT / "models" / "MagneticBearing", outputs,
                                                fmus / "MagneticBearing.fmu")
    assert (np.abs(got - want) <= 1e-14 * np.abs(want).max(axis=0)).all()
    _fmpy_is_one_step_late(fmus / "MagneticBearing.fmu", "MagneticBearing", outputs, 101)


def test_controller_reference_results(controller: InProcess, fmus: Path) -> None:
    """AMBController_in.csv -> AMBController_ref.csv (scipy's bilinear discretization of ROSS's
    C(s) run as difference equations in make_ref.py, the current limit reached and left on
    both axes): the FMU, its inputs set at every point, to 1e-13 A (some 1000 u of the 1 A
    limit: roundings of two forms of the recurrence, which the derivative's pole 1/3 does not
    amplify); fmpy's run shows the held sample, one step late."""
    outputs = ("ix", "iy")
    with controller.instance() as c:
        got, want, _ = component_reference_run(c, ROOT / "models" / "AMBController", outputs,
                                                fmus / "AMBController.fmu")
    assert np.abs(got - want).max() <= 1e-13
    assert (np.abs(want) == PID["i_max"]).any() and (np.abs(want) < PID["i_max"]).any()
    _fmpy_is_one_step_late(fmus / "AMBController.fmu", "AMBController", outputs, 501)
