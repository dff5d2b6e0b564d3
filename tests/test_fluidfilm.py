"""FluidFilmBearing.fmu and its core (georotor.components.fluidfilm): the short-bearing
(Ocvirk) journal bearing with pi-film cavitation and squeeze.

References, none from the code under test: the static short bearing's closed forms (force
components and magnitude, attitude angle, the Sommerfeld number of the equilibrium
eccentricity; Childs, Turbomachinery Rotordynamics, 1993, ch. 3; Friswell et al.,
Dynamics of Rotating Machines, 2010, ch. 5; written out below); the dynamic force
and its Jacobians against direct quadrature of the pressure p(alpha, z) over the film with
p < 0 -> 0 (models/FluidFilmBearing/make_ref.py); the Jacobians against central differences
of the force; bad parameters, NaN inputs and contact (eccentricity >= 1) refused by name,
in-process and through the built FMU; the cross-check reference."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_csv
from fmuhelp import InProcess, component_reference_run, in_process_session, unzip_session
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from georotor.components.fluidfilm import (
    FLUID_FILM,
    FluidFilmBearingModel,
    film_integrals,
    sommerfeld_number,
)
from georotor.errors import GeorotorError

ROOT = Path(__file__).resolve().parent.parent
REF_DIR = ROOT / "models" / "FluidFilmBearing"
INPUTS = ("x", "y", "vx", "vy", "phi_dot")
FORCES = ("Fx", "Fy")
JACOBIANS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")
P = {"R": 0.025, "L": 0.02, "c": 5e-5, "mu": 0.02}  # the FMU's start values
CLOSED = 1e-10  # the bound against the closed forms and the quadrature
FD = 1e-6  # the bound for the Jacobians against central differences


def _make_ref():
    spec = importlib.util.spec_from_file_location("make_ref_FluidFilmBearing",
                                                  REF_DIR / "make_ref.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


REF = _make_ref()


@pytest.fixture(scope="module")
def bearing():
    yield from in_process_session("FluidFilmBearing")


# --- closed forms of the static short bearing (zero journal velocity, spin omega) --------
# Childs 1993, ch. 3 (Friswell et al. 2010, ch. 5, in other letters), with
# eps = e / c, the radial force along the line of centres (outwards) and the tangential one
# 90 degrees ahead in the direction of rotation:
#   F_r = -mu omega R L^3 eps^2 / (c^2 (1 - eps^2)^2)
#   F_t = pi mu omega R L^3 eps / (4 c^2 (1 - eps^2)^(3/2))
#   |F| = mu omega R L^3 eps sqrt(pi^2 (1 - eps^2) + 16 eps^2) / (4 c^2 (1 - eps^2)^2)
#   attitude angle (load line to line of centres): tan(phi) = pi sqrt(1 - eps^2) / (4 eps)
#   Sommerfeld number S = (mu N L D / W) (R / c)^2, N = omega / (2 pi) rev/s, D = 2 R, of
#   the equilibrium under the load W: S (L / D)^2 = (1 - eps^2)^2 / (pi eps sqrt(pi^2 (1 -
#   eps^2) + 16 eps^2))   (Childs 1993, ch. 3; Hamrock, Fundamentals of Fluid Film
#   Lubrication, 1994)
def closed_radial(eps: float, omega: float, p: dict = P) -> float:
    return -p["mu"] * omega * p["R"] * p["L"] ** 3 * eps ** 2 / (p["c"] ** 2 * (1 - eps ** 2)
                                                                  ** 2)


def closed_tangential(eps: float, omega: float, p: dict = P) -> float:
    return math.pi * p["mu"] * omega * p["R"] * p["L"] ** 3 * eps / (
        4 * p["c"] ** 2 * (1 - eps ** 2) ** 1.5)


def closed_magnitude(eps: float, omega: float, p: dict = P) -> float:
    return (p["mu"] * omega * p["R"] * p["L"] ** 3 * eps
            * math.sqrt(math.pi ** 2 * (1 - eps ** 2) + 16 * eps ** 2)
            / (4 * p["c"] ** 2 * (1 - eps ** 2) ** 2))


def closed_attitude(eps: float) -> float:
    return math.atan(math.pi * math.sqrt(1 - eps ** 2) / (4 * eps))


def closed_sommerfeld(eps: float, p: dict = P) -> float:
    D = 2 * p["R"]
    return (D / p["L"]) ** 2 * (1 - eps ** 2) ** 2 / (
        math.pi * eps * math.sqrt(math.pi ** 2 * (1 - eps ** 2) + 16 * eps ** 2))


def quad13(f, a: float, b: float, points: list[float] | None = None) -> float:
    """int_a^b f by scipy's quad to 1e-13 relative, or 1e-13 of int |f| where the integral
    cancels to near 0 (a cross term)."""
    from scipy.integrate import quad

    size = quad(lambda t: abs(f(t)), a, b, epsrel=1e-6, limit=200, points=points)[0]
    return quad(f, a, b, epsabs=1e-13 * size, epsrel=1e-13, limit=200, points=points)[0]


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / np.abs(b).max())


EPS = st.floats(0.01, 0.95)
ANGLE = st.floats(-math.pi, math.pi)
SPIN = st.floats(10.0, 2000.0)


# --- the core: static closed forms --------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(EPS, ANGLE, SPIN)
def test_static_force_is_the_closed_form(eps: float, psi: float, omega: float) -> None:
    """Zero velocity, the journal at eps along psi: the radial and tangential components, the
    magnitude and the angle between the force and the line of centres, to 1e-10."""
    m = FluidFilmBearingModel(**P)
    e = eps * P["c"]
    Fx, Fy = m.force(e * math.cos(psi), e * math.sin(psi), 0.0, 0.0, omega)
    Fr = Fx * math.cos(psi) + Fy * math.sin(psi)
    Ft = -Fx * math.sin(psi) + Fy * math.cos(psi)
    assert abs(Fr / closed_radial(eps, omega) - 1) <= CLOSED
    assert abs(Ft / closed_tangential(eps, omega) - 1) <= CLOSED
    assert abs(math.hypot(Fx, Fy) / closed_magnitude(eps, omega) - 1) <= CLOSED
    # the load W = -F: from the load line to the line of centres, the attitude angle
    assert abs(math.atan2(Ft, -Fr) - closed_attitude(eps)) <= CLOSED * closed_attitude(eps)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.03, 30.0), ANGLE, SPIN)
def test_static_equilibrium_against_the_sommerfeld_number(S: float, load_angle: float,
                                                          omega: float) -> None:
    """A load W (any direction) of Sommerfeld number S: the equilibrium's eccentricity ratio
    has the closed form's S (relative 1e-10), and its line of centres is the attitude angle
    behind the load line, in the direction of rotation."""
    m = FluidFilmBearingModel(**P)
    # S = (mu N L D / W) (R / c)^2: the load of this S
    W = P["mu"] * omega / (2 * math.pi) * P["L"] * 2 * P["R"] / S * (P["R"] / P["c"]) ** 2
    assert abs(sommerfeld_number(P["mu"], omega, P["R"], P["L"], P["c"], W) / S - 1) <= 1e-15
    Wv = (W * math.cos(load_angle), W * math.sin(load_angle))
    x, y = m.static_equilibrium(Wv, omega)
    eps = math.hypot(x, y) / P["c"]
    assert abs(closed_sommerfeld(eps) / S - 1) <= CLOSED
    turn = math.remainder(math.atan2(y, x) - load_angle, 2 * math.pi)
    assert abs(turn - closed_attitude(eps)) <= CLOSED * closed_attitude(eps)
    F = m.force(x, y, 0.0, 0.0, omega)
    assert math.hypot(F[0] + Wv[0], F[1] + Wv[1]) <= 1e-12 * W


def test_a_reversed_spin_mirrors_the_attitude() -> None:
    """Spin clockwise (phi_dot < 0): the equilibrium lies the attitude angle the other way."""
    m = FluidFilmBearingModel(**P)
    x, y = m.static_equilibrium((0.0, -100.0), -300.0)
    xp, yp = m.static_equilibrium((0.0, -100.0), 300.0)
    assert abs(x + xp) <= 1e-15 * P["c"] and abs(y - yp) <= 1e-15 * P["c"]


# --- the core: the dynamic force and the Jacobians ----------------------------------------
VEL = st.floats(-0.02, 0.02)


def _inputs(eps: float, psi: float, vx: float, vy: float, omega: float) -> tuple:
    """The inputs, away from g = 0 (the journal at rest relative to the film, where F has no
    derivative: its own test below): |g| > 1e-3 of its scale |omega| c / 2 + |v|."""
    e = eps * P["c"]
    x, y = e * math.cos(psi), e * math.sin(psi)
    g = math.hypot(-omega * y / 2 - vx, omega * x / 2 - vy)
    scale = abs(omega) * P["c"] / 2 + math.hypot(vx, vy)
    assume(scale >= 1e-6 and g > 1e-3 * scale)  # (1e-6 m/s: no subnormal forces)
    return (x, y, vx, vy, omega)


@settings(max_examples=40, deadline=None)
@given(EPS, ANGLE, VEL, VEL, st.floats(-2000.0, 2000.0))
def test_dynamic_force_and_jacobians_are_the_quadrature(eps, psi, vx, vy, omega) -> None:
    """With squeeze and whirl velocities of either sign (the film's positive half turned by
    them) and either spin: F, K and C of the closed-form integrals against direct quadrature
    of the pressure over the film with p < 0 -> 0, relative 1e-10 (of the largest entry)."""
    u = _inputs(eps, psi, vx, vy, omega)
    F, K, C = FluidFilmBearingModel(**P).evaluate(*u)
    Fq, Kq, Cq = REF.quadrature(*u, **P)
    assert rel(F, Fq) <= CLOSED
    assert rel(K, Kq) <= CLOSED
    assert rel(C, Cq) <= CLOSED


@pytest.mark.parametrize("eps, t1, t2", [(0.0, -1.0, 2.0), (0.5, 0.3, 0.3 + math.pi),
                                          (0.9, 2.5, 7.0), (0.99, -4.0, -0.5)])
def test_film_integrals_are_their_quadrature(eps: float, t1: float, t2: float) -> None:
    """The substitution's tensors over arcs that cross theta = 0 and pi and go past 2 pi."""
    M, T = film_integrals(eps, t1, t2)
    points = [p for p in (0.0, math.pi, 2 * math.pi) if t1 < p < t2]

    def moment(*axes: int, k: int) -> float:
        def f(t: float) -> float:
            u = (math.cos(t), math.sin(t))
            return math.prod(u[a] for a in axes) / (1 - eps * math.cos(t)) ** k
        return quad13(f, t1, t2, points)

    assert rel(M, [[moment(i, j, k=3) for j in (0, 1)] for i in (0, 1)]) <= CLOSED
    assert rel(T, [[[moment(i, j, n, k=4) for n in (0, 1)] for j in (0, 1)]
                   for i in (0, 1)]) <= CLOSED


@settings(max_examples=40, deadline=None)
@given(st.floats(0.02, 0.9), ANGLE, VEL, VEL, st.floats(-2000.0, 2000.0))
def test_jacobians_are_central_differences(eps, psi, vx, vy, omega) -> None:
    """K = -dF/d[x, y] and C = -dF/d[vx, vy] against central differences of the force, steps
    1e-6 of the clearance and of the velocity scale (truncation O(d^2), rounding O(eps / d)),
    relative 1e-6 of the largest entry of K (C)."""
    m = FluidFilmBearingModel(**P)
    u = np.array(_inputs(eps, psi, vx, vy, omega))
    _, K, C = m.evaluate(*u)
    v_scale = max(abs(omega) * P["c"], abs(vx), abs(vy), 1e-3)
    cols = []
    for j, d in enumerate((1e-6 * P["c"],) * 2 + (1e-6 * v_scale,) * 2):
        du = np.zeros(5)
        du[j] = d
        cols.append(-(np.array(m.force(*(u + du))) - np.array(m.force(*(u - du)))) / (2 * d))
    assert rel(np.column_stack(cols[:2]), K) <= FD
    assert rel(np.column_stack(cols[2:]), C) <= FD


@pytest.mark.parametrize("x, y", [(0.0, 0.0), (2e-5, -1e-5)])
def test_at_rest_relative_to_the_film(x: float, y: float) -> None:
    """g = 0 (centred, no velocity; and off centre with vx = -omega y / 2, vy = omega x / 2,
    the journal whirling at half its spin): no force, and the Jacobians are the mean over the
    directions of g: half the full-film integrals (K's second term vanishes with g)."""
    m = FluidFilmBearingModel(**P)
    s3 = P["mu"] * P["R"] * P["L"] ** 3 / P["c"] ** 3
    omega = 400.0
    F, K, C = m.evaluate(x, y, -omega * y / 2, omega * x / 2, omega)
    assert F == (0.0, 0.0)

    def entry(i: int, j: int) -> float:
        n = (math.cos, math.sin)
        return quad13(lambda a: n[i](a) * n[j](a) / (
            1 - (x * math.cos(a) + y * math.sin(a)) / P["c"]) ** 3, 0, 2 * math.pi)

    full = np.array([[entry(i, j) for j in (0, 1)] for i in (0, 1)])
    assert rel(C, s3 * full / 2) <= CLOSED
    assert rel(K, -(omega / 2) * s3 * full / 2 @ np.array([[0.0, -1.0], [1.0, 0.0]])) <= CLOSED


# --- the core: bad input -------------------------------------------------------------------
@pytest.mark.parametrize("name", ["R", "L", "c", "mu"])
@pytest.mark.parametrize("value", [0.0, -1e-3, math.nan, math.inf])
def test_bad_parameters_are_named(name: str, value: float) -> None:
    with pytest.raises(GeorotorError, match=name) as info:
        FluidFilmBearingModel(**{**P, name: value})
    assert ("> 0" in str(info.value)) or ("finite" in str(info.value))
    assert FLUID_FILM[name].text() == "> 0"


@pytest.mark.parametrize("name, value", [("L", 1e160), ("L", 1e110), ("c", 1e-160),
                                         ("mu", 1e308), ("R", 1e300)])
def test_parameters_whose_factors_leave_the_double_range_are_named(name: str,
                                                                   value: float) -> None:
    """(Found by the hypothesis test over every FMU's variables: L = 1e160 raised
    OverflowError, an internal error.) Each parameter alone may be any positive double, but the
    film's factors mu R (L/c)^3 and 3 mu R L^3/c^4 must be finite: refused naming the
    parameter farthest from 1."""
    with pytest.raises(GeorotorError, match=f"^{name}: the film's factors") as info:
        FluidFilmBearingModel(**{**P, name: value})
    assert "must be positive and finite" in str(info.value)


def test_contact_is_refused_by_the_eccentricity() -> None:
    m = FluidFilmBearingModel(**P)
    for x, y in ((P["c"], 0.0), (3e-5, -4e-5), (0.0, -1.0)):
        with pytest.raises(GeorotorError, match="eccentricity.*must be < 1.*no contact law"):
            m.force(x, y, 0.0, 0.0, 100.0)
    m.force(0.0, -np.nextafter(P["c"], 0.0) * 0.999999, 0.0, 0.0, 100.0)  # just inside


# --- the FMU --------------------------------------------------------------------------------
def test_model_description(bearing: InProcess) -> None:
    """Every output depends on all five inputs (nonlinearly); parameters > 0."""
    md = bearing.md
    deps = {o.variable.name: ([v.name for v in o.dependencies], o.dependenciesKind)
            for o in md.outputs}
    assert set(deps) == set(FORCES + JACOBIANS)
    for name in FORCES + JACOBIANS:
        assert deps[name] == (list(INPUTS), ["dependent"] * 5)
    units = {v.name: v.unit for v in md.modelVariables}
    assert [units[n] for n in JACOBIANS] == ["N/m"] * 4 + ["N.s/m"] * 4
    assert [units[n] for n in ("R", "L", "c", "mu")] == ["m", "m", "m", "Pa.s"]
    for name in ("R", "L", "c", "mu"):
        assert float(bearing.vars[name].min) == math.nextafter(0.0, 1.0)
        assert float(bearing.vars[name].start) == P[name]


def test_fmu_outputs_follow_inputs_at_once(bearing: InProcess) -> None:
    """Direct feedthrough: the outputs are the core's at the inputs just set, in
    initialization mode and between steps, unchanged by a step; inputs are FMU state."""
    core = FluidFilmBearingModel(**P)
    u1 = {"x": 1e-5, "y": -2e-5, "vx": 1e-3, "vy": -2e-3, "phi_dot": 300.0}
    u2 = {"x": -3e-5, "y": 1e-5, "vx": 0.0, "vy": 4e-3, "phi_dot": -150.0}

    def want(u: dict) -> list[float]:
        F, K, C = core.evaluate(*(u[n] for n in INPUTS))
        return [*F, *np.ravel(K), *np.ravel(C)]

    with bearing.instance() as b:
        b.slave.setupExperiment(startTime=0.0)
        b.slave.enterInitializationMode()
        b.set(**u1)
        assert b.get(*FORCES, *JACOBIANS) == want(u1)
        b.slave.exitInitializationMode()
        b.slave.doStep(0.0, 0.01)
        assert b.get(*FORCES, *JACOBIANS) == want(u1)
        state = b.slave.getFMUstate()
        b.set(**u2)
        assert b.get(*JACOBIANS, *FORCES) == want(u2)[2:] + want(u2)[:2]
        b.slave.setFMUstate(state)
        assert b.get(*FORCES, *JACOBIANS) == want(u1)
        b.slave.freeFMUstate(state)


@pytest.mark.parametrize("name, value", [("R", 0.0), ("L", -0.1), ("c", math.nan),
                                         ("mu", math.inf)])
def test_fmu_bad_parameters_are_refused_by_name(bearing: InProcess, name: str,
                                                value: float) -> None:
    with bearing.instance() as b:
        b.refused(lambda: b.set(**{name: value}), match=(name,))


@pytest.mark.parametrize("name", INPUTS)
def test_fmu_nan_inputs_are_refused_by_name(bearing: InProcess, name: str) -> None:
    with bearing.instance() as b:
        b.init(x=1e-5, phi_dot=100.0)
        before = b.get(*FORCES, *JACOBIANS)
        b.refused(lambda: b.set(**{name: math.nan}), match=(name, "finite"))
        assert b.get(*FORCES, *JACOBIANS) == before


def test_fmu_contact_is_refused(bearing: InProcess) -> None:
    """An input that puts the journal on the bearing: fmi2Error naming the eccentricity; the
    instance keeps its inputs and outputs, and steps on."""
    with bearing.instance() as b:
        b.init(x=1e-5, phi_dot=100.0)
        before = b.get(*FORCES, *JACOBIANS)
        vr = [bearing.vars["x"].valueReference, bearing.vars["y"].valueReference]
        b.refused(lambda: b.slave.setReal(vr, [4e-5, 3e-5]),
                  match=("eccentricity", "e/c", "must be < 1", "no contact law"))
        assert b.get(*FORCES, *JACOBIANS) == before
        b.slave.doStep(0.0, 0.01)
        assert b.get(*FORCES, *JACOBIANS) == before


def test_through_the_built_fmu(fmu_dir: Path) -> None:
    """Once through the C layer and fmpy: the outputs, a bad parameter, a NaN input and
    contact refused by name."""
    core = FluidFilmBearingModel(**{**P, "mu": 0.03})
    u = {"x": 2e-5, "y": -3e-5, "vx": 2e-3, "vy": 1e-3, "phi_dot": 500.0}
    F, K, C = core.evaluate(*(u[n] for n in INPUTS))
    for fmu in unzip_session(fmu_dir, "FluidFilmBearing"):
        with fmu.instance() as b:
            b.init(mu=0.03, **u)
            assert b.get(*FORCES, *JACOBIANS) == [*F, *np.ravel(K), *np.ravel(C)]
            b.slave.doStep(0.0, 0.01)
            b.refused(lambda: b.set(vy=math.nan), match=("vy", "finite"))
            b.refused(lambda: b.set(y=-5e-5), match=("eccentricity", "must be < 1"))
            assert b.get(*FORCES) == list(F)
        with fmu.instance() as b:
            b.refused(lambda: b.set(c=-1.0), match=("c", "> 0"))


# --- cross-check reference results --------------------------------------------------------
def test_reference_results(fmu_dir: Path, bearing: InProcess) -> None:
    """FluidFilmBearing_in.csv -> FluidFilmBearing_ref.csv (quadrature): the stored files are
    what make_ref.py computes, the built FMU carries them, and the FMU, given the interpolated
    inputs at every point, gives every output to 1e-10 of its column's largest value."""
    with bearing.instance() as b:
        got, _, _ = component_reference_run(b, REF_DIR, FORCES + JACOBIANS,
                                            fmu_dir / "FluidFilmBearing.fmu")
    ref = read_csv(REF_DIR / "FluidFilmBearing_ref.csv")
    for j, name in enumerate(FORCES + JACOBIANS):
        assert rel(got[:, j], ref[name]) <= CLOSED, name
