"""The components at a rotor's ports: LinearBearing.fmu and its core
(georotor.components.bearings). The force F = -(K [x, y] + C [vx, vy]) of anisotropic,
cross-coupled coefficients against exact rational arithmetic, the port convention's Jacobian
outputs against the coefficients and the exact differences of F, direct feedthrough, FMU
state, bad input refused by name (in-process and through the built FMU), and the cross-check
reference results under models/LinearBearing/."""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_csv, simulate_fmu
from fmuhelp import InProcess, component_reference_run, in_process_session, unzip_session
from hypothesis import given, settings
from hypothesis import strategies as st

from georotor.components.bearings import BEARING, LinearBearingModel, bearing_force
from georotor.errors import GeorotorError

ROOT = Path(__file__).resolve().parent.parent
REF_DIR = ROOT / "models" / "LinearBearing"
INPUTS = ("x", "y", "vx", "vy")
FORCES = ("Fx", "Fy")
JACOBIANS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")
COEFFICIENTS = ("Kxx", "Kxy", "Kyx", "Kyy", "Cxx", "Cxy", "Cyx", "Cyy")  # the same order
# The rounding of one force component, a length-4 inner product evaluated left to right:
# |fl(a . b) - a . b| <= gamma_4 sum |a_i b_i|, gamma_n = n u / (1 - n u), u = 2^-53 (Higham,
# Accuracy and Stability of Numerical Algorithms, 2nd ed., eq. 3.5), plus 2^-1075 for each
# product that underflows (half the subnormal spacing; a sum of floats that underflows is
# exact). Kept as fractions: 2^-1075 is not a double.
GAMMA_4 = Fraction(4, 2**53 - 4)  # 4 u / (1 - 4 u), u = 2^-53
UNDERFLOW = 4 * Fraction(1, 2**1075)


@pytest.fixture(scope="module")
def bearing():
    yield from in_process_session("LinearBearing")


def _matrices(p: dict[str, float]) -> tuple[list[list[float]], list[list[float]]]:
    return ([[p["Kxx"], p["Kxy"]], [p["Kyx"], p["Kyy"]]],
            [[p["Cxx"], p["Cxy"]], [p["Cyx"], p["Cyy"]]])


def _exact(p: dict[str, float], u: dict[str, float]) -> tuple[list[Fraction], list[Fraction]]:
    """F = -(K q + C v) in exact rational arithmetic (independent of the code under test),
    and the rounding bound of each component."""
    F, bound = [], []
    for i in "xy":
        terms = [Fraction(p[f"K{i}x"]) * Fraction(u["x"]), Fraction(p[f"K{i}y"]) * Fraction(u["y"]),
                 Fraction(p[f"C{i}x"]) * Fraction(u["vx"]),
                 Fraction(p[f"C{i}y"]) * Fraction(u["vy"])]
        F.append(-sum(terms))
        bound.append(GAMMA_4 * sum(abs(t) for t in terms) + UNDERFLOW)
    return F, bound


def _q(u: dict[str, float]) -> list[float]:
    """x, y, vx, vy in the order of LinearBearingModel.force."""
    return [u[n] for n in INPUTS]


def _close(got: tuple[float, float] | list[float], p: dict, u: dict) -> bool:
    F, bound = _exact(p, u)
    return all(abs(Fraction(g) - f) <= b for g, f, b in zip(got, F, bound))


# anisotropic, cross-coupled coefficients of either sign (fluid films and seals), and inputs
COEF = st.floats(-1e9, 1e9, allow_nan=False)
INPUT = st.floats(-1e3, 1e3, allow_nan=False)
PARAMS = st.fixed_dictionaries({n: COEF for n in COEFFICIENTS})
STATE = st.fixed_dictionaries({n: INPUT for n in INPUTS})
# Dyadic values n / 16 with |n| <= 2^10 (an input plus a step: |n| <= 2^11): every product
# is m / 2^8 with |m| <= 2^21, a sum of four |m| <= 2^23 and a difference of two such sums
# |m| <= 2^24, all within double's 53 bits: F and its differences are exact, and
# F(q + d) - F(q) = -K d holds to the letter.
DYADIC = st.integers(-(2**10), 2**10).map(lambda n: n / 16)
DYADIC_PARAMS = st.fixed_dictionaries({n: DYADIC for n in COEFFICIENTS})
DYADIC_STATE = st.fixed_dictionaries({n: DYADIC for n in INPUTS})


# --- the core ---------------------------------------------------------------------------
@given(PARAMS, STATE)
def test_force_is_minus_K_q_minus_C_v(p: dict, u: dict) -> None:
    K, C = _matrices(p)
    model = LinearBearingModel(K, C)
    got = model.force(*_q(u))
    assert _close(got, p, u)
    assert bearing_force(model.K, model.C, *_q(u)) == got
    assert model.jacobians() == (tuple(map(tuple, K)), tuple(map(tuple, C)))


def test_an_isotropic_bearing_is_the_old_kb_cb_formula() -> None:
    """Kxx = Kyy = kb, Cxx = Cyy = cb, cross terms 0: F = -kb x - cb v to the last bit."""
    m = LinearBearingModel([[2.0, 0.0], [0.0, 2.0]], np.diag([0.5, 0.5]))
    assert m.force(1.0, -2.0, 3.0, 4.0) == (-3.5, 2.0)
    rng = np.random.default_rng(7)
    for kb, cb, x, y, vx, vy in (rng.normal(size=(200, 6)) * [1e3, 10, 1e-2, 1e-2, 1, 1]
                                 ).tolist():
        m = LinearBearingModel([[kb, 0.0], [0.0, kb]], [[cb, 0.0], [0.0, cb]])
        assert m.force(x, y, vx, vy) == (-kb * x - cb * vx, -kb * y - cb * vy)


@given(DYADIC_PARAMS, DYADIC_STATE, st.sampled_from(INPUTS), DYADIC.filter(bool))
def test_jacobians_are_the_exact_differences_of_F(p: dict, u: dict, j: str, d: float) -> None:
    """For a linear element F(q + d e_j) - F(q) = -K[:, j] d (and -C[:, j] d for a velocity),
    exactly: dyadic values keep all arithmetic exact. The Jacobians the core gives are those
    columns."""
    K, C = _matrices(p)
    model = LinearBearingModel(K, C)
    M, col = (K, "xy".index(j)) if j in "xy" else (C, "xy".index(j[1]))
    moved = {**u, j: u[j] + d}
    F0, F1 = model.force(*_q(u)), model.force(*_q(moved))
    assert (F1[0] - F0[0], F1[1] - F0[1]) == (-M[0][col] * d, -M[1][col] * d)
    Kj, Cj = model.jacobians()
    assert (Kj if M is K else Cj) == ((M[0][0], M[0][1]), (M[1][0], M[1][1]))


@pytest.mark.parametrize("K, C, match", [
    ([[1.0, 0.0], [math.nan, 1.0]], np.eye(2), ("Kyx", "finite")),
    (np.eye(2), [[0.1, math.inf], [0.0, 0.1]], ("Cxy", "finite")),
    (np.eye(2), [[0.1, 0.0], [0.0, -math.inf]], ("Cyy", "finite")),
    (np.eye(3), np.eye(2), ("K", "2 x 2")),
    ([1.0, 2.0, 3.0, 4.0], np.eye(2), ("K", "2 x 2")),
    (np.eye(2), 0.1, ("C", "2 x 2")),
])
def test_bad_coefficients_are_named(K, C, match: tuple[str, ...]) -> None:
    with pytest.raises(GeorotorError) as info:
        LinearBearingModel(K, C)
    assert all(m in str(info.value) for m in match), str(info.value)
    assert info.value.variable == match[0]


def test_any_finite_coefficient_is_accepted() -> None:
    """Negative and cross-coupled coefficients (fluid films, seals) are bearings too; the range
    table says so and the model description declares no min or max."""
    assert all(r.text() == "finite" for r in BEARING.values()) and set(BEARING) == set(
        COEFFICIENTS)
    m = LinearBearingModel([[-3.0, 5.0], [-5.0, 1e300]], [[-0.5, -2.0], [7.0, 0.0]])
    assert m.force(1.0, 0.0, 0.0, 0.0) == (3.0, 5.0)


# --- the FMU ----------------------------------------------------------------------------
def test_model_description(bearing: InProcess) -> None:
    """Fx, Fy depend on all four inputs, linearly with fixed factors (the cross terms); the
    Jacobians on none (constant after initialization); parameters without bounds."""
    md = bearing.md
    deps = {o.variable.name: ([v.name for v in o.dependencies], o.dependenciesKind)
            for o in md.outputs}
    assert set(deps) == set(FORCES + JACOBIANS)
    for name in FORCES:
        assert deps[name] == (list(INPUTS), ["fixed"] * 4)
    for name in JACOBIANS:
        assert deps[name][0] == []
    units = {v.name: v.unit for v in md.modelVariables}
    assert [units[n] for n in JACOBIANS] == ["N/m"] * 4 + ["N.s/m"] * 4
    assert [units[n] for n in COEFFICIENTS] == ["N/m"] * 4 + ["N.s/m"] * 4
    assert all(bearing.vars[n].min is None and bearing.vars[n].max is None
               for n in COEFFICIENTS)
    starts = {n: float(bearing.vars[n].start) for n in COEFFICIENTS}
    assert starts == {"Kxx": 1.0, "Kxy": 0.0, "Kyx": 0.0, "Kyy": 1.0, "Cxx": 0.1, "Cxy": 0.0,
                      "Cyx": 0.0, "Cyy": 0.1}


def test_bearing_outputs_follow_inputs_at_once(bearing: InProcess) -> None:
    """Direct feedthrough: after setting inputs the outputs are -kb x - cb v (an isotropic
    bearing Kxx = Kyy = kb = 2, Cxx = Cyy = cb = 0.5), in initialization mode, between steps,
    and unchanged by a step; inputs and Jacobians are part of the FMU state."""
    with bearing.instance() as b:
        b.set(Kxx=2.0, Kyy=2.0, Cxx=0.5, Cyy=0.5)
        b.slave.setupExperiment(startTime=0.0)
        b.slave.enterInitializationMode()
        assert b.get("Fx", "Fy") == [0.0, 0.0]
        b.set(x=1.0, vy=2.0)
        assert b.get("Fx", "Fy") == [-2.0, -1.0]
        b.slave.exitInitializationMode()
        b.set(y=3.0)
        assert b.get("Fx", "Fy") == [-2.0, -7.0]
        b.slave.doStep(0.0, 0.1)
        assert b.get("Fx", "Fy") == [-2.0, -7.0]
        state = b.slave.getFMUstate()
        b.set(x=0.0, y=0.0, vx=1.0, vy=0.0)
        assert b.get("Fx", "Fy") == [-0.5, 0.0]
        b.slave.setFMUstate(state)  # inputs are part of the state
        assert b.get("Fx", "Fy") == [-2.0, -7.0]
        assert b.get(*JACOBIANS) == [2.0, 0.0, 0.0, 2.0, 0.5, 0.0, 0.0, 0.5]
        b.slave.freeFMUstate(state)


@settings(max_examples=40, deadline=None)
@given(PARAMS, STATE)
def test_fmu_force_and_jacobians(bearing: InProcess, p: dict, u: dict) -> None:
    """Random anisotropic, cross-coupled coefficients and inputs: Fx, Fy = -(K q + C v) (exact
    rational arithmetic, within the rounding bound), the Jacobian outputs are the coefficients
    (bit for bit) in initialization mode and after steps."""
    with bearing.instance() as b:
        b.slave.setupExperiment(startTime=0.0)
        b.slave.enterInitializationMode()
        b.set(**p)
        b.set(**u)
        assert _close(b.get(*FORCES), p, u)
        assert b.get(*JACOBIANS) == [p[n] for n in COEFFICIENTS]
        b.slave.exitInitializationMode()
        forces = b.get(*FORCES)
        for k in range(3):
            b.slave.doStep(0.1 * k, 0.1)
            assert b.get(*JACOBIANS) == [p[n] for n in COEFFICIENTS]
            assert b.get(*FORCES) == forces


@settings(max_examples=40, deadline=None)
@given(DYADIC_PARAMS, DYADIC_STATE, DYADIC.filter(bool))
def test_fmu_jacobians_are_the_exact_differences_of_F(bearing: InProcess, p: dict, u: dict,
                                                      d: float) -> None:
    """Through the FMU, for each input in turn: F(q + d e_j) - F(q) = -(Jacobian column j) d,
    exactly (dyadic values), and that column is the coefficients'."""
    with bearing.instance() as b:
        b.init(**p)
        jac = dict(zip(JACOBIANS, b.get(*JACOBIANS)))
        for j in INPUTS:
            b.set(**u)
            F0 = b.get(*FORCES)
            b.set(**{j: u[j] + d})
            F1 = b.get(*FORCES)
            letter, axis = ("k", j) if j in "xy" else ("c", j[1])
            column = [jac[f"{letter}x{axis}"], jac[f"{letter}y{axis}"]]
            assert column == [p[f"{letter.upper()}x{axis}"], p[f"{letter.upper()}y{axis}"]]
            assert [F1[0] - F0[0], F1[1] - F0[1]] == [-column[0] * d, -column[1] * d]


@pytest.mark.parametrize("name, value", [("Kxx", math.nan), ("Kyx", math.inf),
                                         ("Cxy", -math.inf), ("Cyy", math.nan)])
def test_bad_parameters_are_refused_by_name(bearing: InProcess, name: str, value: float) -> None:
    with bearing.instance() as b:
        b.refused(lambda: b.set(**{name: value}), match=(name, "finite"))
        b.init(Kxx=-2.0, Cyx=-1e300)  # any finite value is a bearing
        assert b.get("kxx", "cyx") == [-2.0, -1e300]


# (parameters, the inputs set in one fmi2SetReal, what the refusal names: the output and the
# cause)
NON_FINITE = [
    ({"Kxx": 1e308}, {"x": 10.0}, ("Fx = -inf", "Kxx = 1e+308")),
    ({"Kxy": 1e308}, {"y": -10.0}, ("Fx = inf", "Kxy = 1e+308")),
    ({"Cyx": -1e308}, {"vx": 10.0}, ("Fy = inf", "Cyx = -1e+308")),
    # Kxx x = 1e309 and Kxy y = -1e309: inf - inf
    ({"Kxx": 1e308, "Kxy": -1e308}, {"x": 10.0, "y": 10.0}, ("Fx = nan", "Kxx = 1e+308")),
]


@pytest.mark.parametrize("params, inputs, match", NON_FINITE)
def test_non_finite_forces_are_refused(bearing: InProcess, params: dict, inputs: dict,
                                       match: tuple[str, ...]) -> None:
    """An input that makes a force overflow: fmi2Error naming the force and the parameter
    behind it; the instance keeps its inputs and outputs."""
    with bearing.instance() as b:
        b.init(**params)
        names = FORCES + JACOBIANS
        before = b.get(*names)
        vrs = [bearing.vars[n].valueReference for n in inputs]
        b.refused(lambda: b.slave.setReal(vrs, list(inputs.values())), match=match)
        assert b.get(*names) == before
        b.slave.doStep(0.0, 0.1)
        assert b.get(*names) == before


def test_through_the_built_fmu(fmu_dir: Path) -> None:
    """Once through the C layer and fmpy: forces and Jacobians of a cross-coupled bearing,
    feedthrough after a set, a bad parameter and an overflowing input refused by name."""
    p = {"Kxx": 3.0e6, "Kxy": -1.5e6, "Kyx": 2.5e6, "Kyy": 4.0e6, "Cxx": 250.0, "Cxy": -40.0,
         "Cyx": 35.0, "Cyy": 300.0}
    u = {"x": 1.0e-5, "y": -2.0e-5, "vx": 3.0e-3, "vy": 4.0e-3}
    for fmu in unzip_session(fmu_dir, "LinearBearing"):
        with fmu.instance() as b:
            b.init(**p)
            assert b.get(*JACOBIANS) == [p[n] for n in COEFFICIENTS]
            b.set(**u)
            assert _close(b.get(*FORCES), p, u)
            b.slave.doStep(0.0, 0.1)
            assert _close(b.get(*FORCES), p, u)
            assert b.get(*JACOBIANS) == [p[n] for n in COEFFICIENTS]
        with fmu.instance() as b:
            b.slave.setupExperiment(startTime=0.0)
            b.slave.enterInitializationMode()
            b.refused(lambda: b.set(Kyx=math.nan), match=("Kyx", "finite"))
            b.set(Kxx=1e308)
            b.slave.exitInitializationMode()
            b.refused(lambda: b.set(x=10.0), match=("Fx = -inf", "Kxx = 1e+308"))
            assert b.get(*FORCES) == [0.0, 0.0]


# --- cross-check reference results --------------------------------------------------------
def test_bearing_reference_results(fmu_dir: Path, bearing: InProcess) -> None:
    """LinearBearing_in.csv -> LinearBearing_ref.csv: set the interpolated inputs at every
    point, read F and the Jacobians (feedthrough: fmpy's simulate_fmu would show F one step
    late)."""
    with bearing.instance() as b:
        got, want, inp = component_reference_run(b, REF_DIR, FORCES + JACOBIANS,
                                                  fmu_dir / "LinearBearing.fmu")
    ref = read_csv(REF_DIR / "LinearBearing_ref.csv")
    assert np.abs(got - want).max() <= 1e-15
    # fmpy's own run: within the band of validate_result, but late by one step
    res = simulate_fmu(str(fmu_dir / "LinearBearing.fmu"), stop_time=10.0,
                       output_interval=0.1, input=inp, output=list(FORCES))
    for name in FORCES:
        late = np.interp(res["time"] - 0.1, ref["time"], ref[name])
        assert np.abs(res[name][1:] - late[1:]).max() <= 1e-12
