"""Rub.fmu and its core (georotor.components.rub): ROSS 2.3.0's rub law (against ROSS's own
Rubbing.compute_rubbing_force, skipped without ROSS, and against the law written out here),
the force and the Jacobians at the contact switch, the Jacobians against central differences
away from it, bad input and extreme values refused by name, in-process and through the built
FMU; the cross-check reference of models/Rub/ (the FMU read at every point, and fmpy's run one
step late)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmuhelp import InProcess, component_reference_run, in_process_session, unzip_session
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from georotor.components.rub import RubModel
from georotor.errors import GeorotorError

JACOBIANS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")
# ROSS's Rubbing example (faults/rubbing.py): rotor_example_with_damping, shaft element 12
# (od 0.019 m)
RUB = {"distance": 7.95e-5, "contact_stiffness": 1.1e6, "contact_damping": 40.0,
       "friction_coeff": 0.3, "radius": 0.0095}


@pytest.fixture(scope="module")
def rub() -> InProcess:
    yield from in_process_session("Rub")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> Path:
    from georotor.build.fmu import build

    out = tmp_path_factory.mktemp("rub_fmus")
    build(out, ["Rub"])
    return out


def _law(p: dict, x: float, y: float, vx: float, vy: float, W: float) -> tuple[float, float]:
    """ROSS's compute_rubbing_force transcribed (numpy, its own operations and order)."""
    q, v = np.array([x, y]), np.array([vx, vy])
    r = np.hypot(x, y)
    if r < p["distance"]:
        return 0.0, 0.0
    Fk = -p["contact_stiffness"] * q * (r - p["distance"]) / abs(r)
    Fc = -p["contact_damping"] * v
    phi = np.arctan2(y, x)
    velc = vx * np.cos(phi) - vy * np.sin(phi) + W * p["radius"]
    Ff = p["friction_coeff"] * np.abs(Fk + Fc)
    if velc > 0:
        Ff = Ff * np.array([-1.0, 1.0])
    elif velc < 0:
        Ff = Ff * np.array([1.0, -1.0])
    else:
        Ff = 0.0 * Ff
    F = Fk + Fc + Ff
    return float(F[0]), float(F[1])


POS = st.floats(-3e-4, 3e-4)
VEL = st.floats(-0.5, 0.5)
SPEED = st.floats(-1000.0, 1000.0)


@settings(max_examples=100)
@given(POS, POS, VEL, VEL, SPEED)
def test_force_is_rosss_law(x: float, y: float, vx: float, vy: float, W: float) -> None:
    m = RubModel(**RUB)
    got, want = m.force(x, y, vx, vy, W), _law(RUB, x, y, vx, vy, W)
    assert np.abs(np.subtract(got, want)).max() <= 1e-13 * (1.0 + np.abs(want).max())


def test_force_is_rosss_own() -> None:
    """Against ROSS 2.3.0's Rubbing.compute_rubbing_force on its example (the rotor's dofs of
    the element: x, y, then four more ROSS leaves untouched here)."""
    rs = pytest.importorskip("ross")
    from ross.faults.rubbing import Rubbing

    fault = Rubbing(rs.rotor_example_with_damping(), n=12, distance=RUB["distance"],
                    contact_stiffness=RUB["contact_stiffness"],
                    contact_damping=RUB["contact_damping"],
                    friction_coeff=RUB["friction_coeff"])
    assert fault.shaft_elem.odl / 2 == RUB["radius"]
    m = RubModel(**RUB)
    rng = np.random.default_rng(20)
    for _ in range(200):
        x, y = rng.uniform(-2e-4, 2e-4, 2)
        vx, vy = rng.uniform(-0.3, 0.3, 2)
        W = rng.uniform(-500.0, 500.0)
        yv = np.zeros(12)
        yv[:2] = x, y
        vv = np.zeros(12)
        vv[:2] = vx, vy
        F = fault.compute_rubbing_force(yv, vv, W)
        assert m.force(x, y, vx, vy, W) == pytest.approx((F[0], F[1]), rel=1e-13, abs=1e-18)


def test_the_switch() -> None:
    """Just outside the clearance: no force, no Jacobians. On it: the spring's force 0 but
    its radial stiffness k n n^T (times the friction's factor), the damping's c I, and a force
    that jumps by -c v plus friction (ROSS's damping and friction need no penetration)."""
    p, d = RUB, RUB["distance"]
    m = RubModel(**p)
    n = np.array([math.cos(0.7), math.sin(0.7)])
    v, W = (0.02, -0.01), 300.0
    below = math.nextafter(d, 0.0) * n
    assert m.force(*below, *v, W) == (0.0, 0.0)
    K, C = m.jacobians(*below, *v, W)
    assert K == ((0.0, 0.0), (0.0, 0.0)) and C == ((0.0, 0.0), (0.0, 0.0))
    # on the clearance (rho = d to rounding): F_k ~ 0, S = -c v
    on = d * n
    assert m.in_contact(*on)
    F = np.array(m.force(*on, *v, W))
    S = -p["contact_damping"] * np.array(v) - p["contact_stiffness"] * (
        math.hypot(*on) - d) * on / math.hypot(*on)
    # slip v_c = vx cos phi - vy sin phi + W r > 0 here: friction (-f|Sx|, +f|Sy|)
    assert v[0] * n[0] - v[1] * n[1] + W * p["radius"] > 0
    f = p["friction_coeff"]
    assert F == pytest.approx(S + f * np.array([-abs(S[0]), abs(S[1])]), rel=1e-12)
    K, C = np.array(m.jacobians(*on, *v, W)[0]), np.array(m.jacobians(*on, *v, W)[1])
    g = np.array([1 - f * np.sign(S[0]), 1 + f * np.sign(S[1])])
    radial = p["contact_stiffness"] * np.outer(n, n)
    assert np.allclose(K, g[:, None] * radial, rtol=1e-9, atol=1e-6)
    assert np.allclose(C, np.diag(g * p["contact_damping"]), rtol=1e-12)


PEN = st.floats(1.05, 3.0)  # rho / delta, in contact away from the switch
ANGLE = st.floats(-math.pi, math.pi)


@settings(max_examples=100)
@given(PEN, ANGLE, VEL, VEL, SPEED)
def test_jacobians_are_central_differences(pen: float, ang: float, vx: float, vy: float,
                                           W: float) -> None:
    m = RubModel(**RUB)
    rho = pen * RUB["distance"]
    x, y = rho * math.cos(ang), rho * math.sin(ang)
    # away from the kinks: the friction's |S_i| and the slip's sign
    rho_, Sx, Sy, _, _ = m._parts(x, y, vx, vy, W)
    scale = RUB["contact_stiffness"] * rho + RUB["contact_damping"] * 0.5
    assume(min(abs(Sx), abs(Sy)) > 1e-3 * scale)
    assume(abs(vx * math.cos(math.atan2(y, x)) - vy * math.sin(math.atan2(y, x))
               + W * RUB["radius"]) > 1e-3)
    K, C = (np.array(a) for a in m.jacobians(x, y, vx, vy, W))
    h, hv = 1e-7 * RUB["distance"], 1e-7
    num_K, num_C = np.zeros((2, 2)), np.zeros((2, 2))
    for j in range(2):
        e = np.eye(2)[j]
        num_K[:, j] = -np.subtract(m.force(x + h * e[0], y + h * e[1], vx, vy, W),
                                   m.force(x - h * e[0], y - h * e[1], vx, vy, W)) / (2 * h)
        num_C[:, j] = -np.subtract(m.force(x, y, vx + hv * e[0], vy + hv * e[1], W),
                                   m.force(x, y, vx - hv * e[0], vy - hv * e[1], W)) / (2 * hv)
    assert np.abs(K - num_K).max() <= 1e-6 * np.abs(num_K).max()
    assert np.abs(C - num_C).max() <= 1e-6 * np.abs(num_C).max()


def test_zero_velocity_is_the_limit() -> None:
    """ROSS's damping term is 0/0 at v = 0; here its limit, -c 0 = 0: only the spring and
    friction act."""
    m = RubModel(**RUB)
    x = 1.5 * RUB["distance"]
    Fk = -RUB["contact_stiffness"] * 0.5 * RUB["distance"]
    assert m.force(x, 0.0, 0.0, 0.0, 100.0) == pytest.approx(
        (Fk * (1 + RUB["friction_coeff"]), 0.0), rel=1e-14)


def test_bad_input(rub: InProcess) -> None:
    for bad, match in (({"distance": 0.0}, ("distance", "> 0")),
                       ({"distance": -1e-4}, ("distance", "> 0")),
                       ({"contact_stiffness": -1.0}, ("contact_stiffness", ">= 0")),
                       ({"contact_damping": -1.0}, ("contact_damping", ">= 0")),
                       ({"friction_coeff": -0.1}, ("friction_coeff", ">= 0")),
                       ({"radius": 0.0}, ("radius", "> 0"))):
        with pytest.raises(GeorotorError, match=match[0]):
            RubModel(**dict(RUB, **bad))
        with rub.instance() as b:
            b.slave.setupExperiment(startTime=0.0)
            b.slave.enterInitializationMode()
            b.refused(lambda bad=bad: b.set(**bad), match=match)
    with rub.instance() as b:
        b.init()
        b.refused(lambda: b.set(shaft_speed=math.inf), match=("shaft_speed", "finite"))


def test_through_the_built_fmu(fmus: Path) -> None:
    m = RubModel(**RUB)
    u = (1.2e-4, -5e-5, 0.03, 0.02, 250.0)
    for fmu in unzip_session(fmus, "Rub"):
        with fmu.instance() as b:
            b.init(**RUB)
            assert b.get("Fx", "Fy", *JACOBIANS) == [0.0] * 10
            b.set(**dict(zip(("x", "y", "vx", "vy", "shaft_speed"), u)))
            K, C = m.jacobians(*u)
            assert b.get("Fx", "Fy") == list(m.force(*u))
            assert b.get(*JACOBIANS) == [*K[0], *K[1], *C[0], *C[1]]
            b.slave.doStep(0.0, 1e-4)
            assert b.get("Fx", "Fy") == list(m.force(*u))
        with fmu.instance() as b:
            b.slave.setupExperiment(startTime=0.0)
            b.slave.enterInitializationMode()
            b.refused(lambda: b.set(distance=-1.0), match=("distance", "> 0"))


# --- extreme values: refused by name, never an internal error -------------------------------
def test_extreme_displacements_are_not_internal_errors(rub: InProcess) -> None:
    """(rho ** 3 raised OverflowError at rho = 1e200 and underflowed to 0, a division by
    zero, at rho = 5e-324.) Far out of the double range the Jacobians are inf or finite, and
    the FMU refuses a non-finite output naming it, never an internal error."""
    m = RubModel(**RUB)
    K, _ = m.jacobians(1e200, 0.0, 0.0, 0.0, 0.0)
    assert K[0][0] == pytest.approx(RUB["contact_stiffness"], rel=1e-12)  # the radial k
    tiny = RubModel(**dict(RUB, distance=5e-324))
    K, _ = tiny.jacobians(5e-324, 0.0, 0.0, 0.0, 0.0)
    assert not math.isfinite(K[0][0]) or K[0][0] >= 0.0  # inf, not an exception
    with rub.instance() as b:
        b.init(distance=5e-324)
        b.set(vx=0.1)
        before = b.get("Fx", "Fy", *JACOBIANS)
        text = b.refused(lambda: b.set(x=5e-324), match=("kxx = inf", "not a finite number",
                                                        "distance = 4.94066e-324"))
        assert "internal error" not in text
        assert b.get("Fx", "Fy", *JACOBIANS) == before


# --- the cross-check reference (models/Rub/) -------------------------------------------------
ROOT = Path(__file__).resolve().parent.parent
REF_DIR = ROOT / "models" / "Rub"


def test_reference_results(rub: InProcess, fmus: Path) -> None:
    """Rub_in.csv -> Rub_ref.csv (ROSS's compute_rubbing_force transcribed in make_ref.py, the
    contact entered and left three times, the friction both ways): the FMU, its inputs set at
    every point, to 1e-14 of each column's largest value (some 50 u: the same law in another
    order); fmpy's own run one step late (it reads the outputs before it applies the next
    input)."""
    from fmpy import read_csv, simulate_fmu

    outputs = ("Fx", "Fy", *JACOBIANS)
    with rub.instance() as b:
        got, want, inp = component_reference_run(b, REF_DIR, outputs, fmus / "Rub.fmu")
    ref = read_csv(str(REF_DIR / "Rub_ref.csv"))
    assert (np.abs(got - want) <= 1e-14 * np.abs(want).max(axis=0)).all()
    assert (want[:, 0] == 0.0).any() and (want[:, 0] != 0.0).any()  # out of and in contact
    res = simulate_fmu(str(fmus / "Rub.fmu"), stop_time=1.0, output_interval=2e-3, input=inp,
                       output=list(outputs))
    assert len(res) == len(ref)
    for name in outputs:
        scale = max(1.0, np.abs(ref[name]).max())
        assert np.abs(res[name][1:] - ref[name][:-1]).max() <= 1e-13 * scale, name
