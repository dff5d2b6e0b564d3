"""The torque shaft's higher-order methods torque-4 and torque-6 (issue 22; georotor.rotor.
torque: the symmetric midpoint substep composed as Suzuki's five substeps, once and twice),
each property from the states against an independent reference: the discrete energy balance
of every stage summed over the substep, a substep back, the order against DOP853 at rtol 1e-12
on the monolithic equations (models/fe/torque_reference.py, tests/test_torque.py's), the
balanced ramp's closed form, the stability function's closed form (the midpoint's R composed)
and its sliver, the built FMU against the core, ports, and the refused combinations."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from test_torque import TR, small, torque_model  # noqa: F401 (small: the fixture)

from georotor.core.tableaus import suzuki
from georotor.errors import GeorotorError
from georotor.rotor.fe import FERotorModel
from georotor.rotor.fedata import load
from georotor.rotor.torque import TORQUE_METHODS

EPS = float(np.finfo(float).eps)
HIGH = ["torque-4", "torque-6"]
G4 = 1.0 / (4.0 - 4.0 ** (1.0 / 3.0))  # Suzuki's g for order 2 -> 4 (GNI II.4)


def R_mid(z):
    """The implicit midpoint's stability function, closed form."""
    return (1 + z / 2) / (1 - z / 2)


def R4(z):
    """torque-4's, written from Suzuki's stages g, g, 1 - 4 g, g, g (not from the table)."""
    return R_mid(G4 * z) ** 4 * R_mid((1 - 4 * G4) * z)


def test_the_rows() -> None:
    """midpoint is one stage; torque-4 is Suzuki's five (g = 1/(4 - 4^(1/3)), the third
    negative), torque-6 torque-4's composed (g = 1/(4 - 4^(1/5))): stages summing to the
    substep, palindromes, the odd error terms cancelled (sum g^3 = 0 for torque-4); each
    stability function matches exp(z) to O(z^(p+1)): the error falls by 2^(p+1) a halving of
    z (within 0.3)."""
    assert TORQUE_METHODS["midpoint"].composition == (1.0,)
    m4, m6 = TORQUE_METHODS["torque-4"], TORQUE_METHODS["torque-6"]
    assert m4.composition == (G4, G4, 1 - 4 * G4, G4, G4)
    assert abs(sum(g ** 3 for g in m4.composition)) <= 1e-15
    g6 = 1.0 / (4.0 - 4.0 ** 0.2)
    assert m6.composition == tuple(a * b for a in (g6, g6, 1 - 4 * g6, g6, g6)
                                   for b in m4.composition) == suzuki(m4.composition, 4)
    for m in (m4, m6):
        assert sum(m.composition) == pytest.approx(1.0, abs=1e-15)
        assert m.composition == m.composition[::-1] and min(m.composition) < 0.0
        e = [abs(m.stability(z) - np.exp(z)) for z in (0.2, 0.1)]
        assert abs(math.log2(e[0] / e[1]) - (m.order + 1)) <= 0.3, (m.name, e)
    for z in (-1.0, 0.3 + 2j, -40.0):
        assert m4.stability(z) == pytest.approx(R4(z), rel=1e-13)


def _stage_work(fe, Fq: np.ndarray, T: float, hs: float, x0, W0, x1, W1) -> float:
    """The module doc's right-hand side of one midpoint stage hs from its end states alone:
    hs Wm T + hs vm^T F - hs vm^T Csym(Wm) vm - hs vm^T Kskew(Wm) qm + the speed dependence
    of Ksym between W0, Wm and W1 (tests/test_torque.py's balance, per stage)."""
    n = fe.ndof
    Wm = 0.5 * (W0 + W1)
    q0, q1 = x0[:n], x1[:n]
    vm, qm = (q1 - q0) / hs, 0.5 * (q0 + q1)
    K0, _, _ = fe.matrices_at(W0)
    Km, Cm, _ = fe.matrices_at(Wm)
    K1, _, _ = fe.matrices_at(W1)

    def sym(A):
        return 0.5 * (A + A.T)

    return (hs * Wm * T + hs * vm @ Fq - hs * vm @ sym(Cm) @ vm
            - hs * vm @ (0.5 * (Km - Km.T)) @ qm
            + 0.5 * q0 @ (sym(Km) - sym(K0)) @ q0 + 0.5 * q1 @ (sym(K1) - sym(Km)) @ q1)


@pytest.mark.parametrize("method", HIGH)
def test_the_energy_balance_of_every_stage_sums_over_the_substep(small: Path,  # noqa: F811
                                                                  method: str) -> None:
    """Through a start-up with torque, an external force, damping, a circulatory stiffness and
    an unbalance: each communication step is one substep, whose stages (core.substep: the
    stepper's own; its end is the step's, bit for bit) each keep the midpoint's balance, so
    E1 - E0 is the sum of the stage terms from the states alone, to a few eps of the energies
    (bound 100 eps)."""
    h, T, F = 2e-3, 5.0, (2.0, -1.0)
    m = FERotorModel(load(small), 0.0, method, h, shaft="torque", J=-1.0, unbalance_me=1e-2)
    fe, core = m.fe, m.core
    Fq = core.force_B[fe.ndof:, :2] @ np.asarray(F)
    fr = [g for g in TORQUE_METHODS[method].composition]
    worst = 0.0
    for _ in range(100):
        x, W, phi = core.x.copy(), core.W, core.phi
        stages = core.substep(x, W, phi, h, T, F)
        e0 = sum(core.energy_terms(x, W, phi).values())
        m.advance(h, F, torque=T)
        assert np.array_equal(stages[-1][0], core.x) and stages[-1][1:] == (core.W, core.phi)
        work, scale = 0.0, abs(e0)
        for g, (x1, W1, phi1) in zip(fr, stages):
            work += _stage_work(fe, Fq, T, g * h, x, W, x1, W1)
            x, W, phi = x1, W1, phi1
            scale += sum(abs(v) for v in core.energy_terms(x, W, phi).values())
        e1 = sum(core.energy_terms().values())
        worst = max(worst, abs(e1 - e0 - work) / (scale + abs(work)))
    assert worst < 100 * EPS, worst
    assert core.W > 10.0  # it did start up


@pytest.mark.parametrize("method", HIGH)
def test_a_substep_back_returns_the_start(small: Path, method: str) -> None:  # noqa: F811
    """Symmetry: the composed substep by h, then by -h from where it ended (the negative
    stages' pencils of their own), returns q, p, W and phi to rounding (1e-12 of their size),
    from a state with lateral motion, speed and the unbalance; a substep of 2 h differs from
    it at the method's error, so the return is not the identity's."""
    m = torque_model(load(small), method=method, h=1e-3)
    for _ in range(40):
        m.advance(1e-3, (1.0, 0.5), torque=6.0)
    core = m.core
    x, W, phi = core.x.copy(), core.W, core.phi
    for hs in (2e-3, 5e-3):
        x1, W1, phi1 = core.substep(x, W, phi, hs, 6.0, (1.0, 0.5))[-1]
        x2, W2, phi2 = core.substep(x1, W1, phi1, -hs, 6.0, (1.0, 0.5))[-1]
        assert np.abs(x2 - x).max() <= 1e-12 * np.abs(x).max()
        assert abs(W2 - W) <= 1e-12 * W and abs(phi2 - phi) <= 1e-12 * phi
        assert np.abs(x1 - x).max() > 1e-3 * np.abs(x).max()


START = dict(T=5.0, me=1e-2, tend=1.0, n_out=50)  # a start-up of the small rotor


@pytest.fixture(scope="module")
def start_ref(small: Path) -> dict:  # noqa: F811
    """DOP853 (rtol 1e-12) on the monolithic equations, implemented apart from the stepper
    (tests/test_torque.py's reference), at the communication points of START."""
    t = np.linspace(0.0, START["tend"], START["n_out"] + 1)
    return TR.solve(small, t, load(small).Ip, START["me"], 2, torque=START["T"],
                    method="DOP853", rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("method, hs", [("torque-4", (2e-3, 1e-3)),
                                        ("torque-6", (5e-3, 2.5e-3))])
def test_the_order_against_the_monolithic_equations(small: Path, start_ref: dict,  # noqa: F811
                                                     method: str, hs: tuple[float, float]
                                                     ) -> None:
    """Against the DOP853 reference: the observed order between h and h/2 within 5 % of 4
    (torque-4) or 6 (torque-6), in the probe and in the speed, through a start-up with the
    unbalance."""
    fe = load(small)
    T, me, tend, n_out = START["T"], START["me"], START["tend"], START["n_out"]
    ref = start_ref
    probe = ref["q"][:, 4 * 1]
    errs = []
    for h in hs:
        m = torque_model(fe, method=method, h=h, me=me)
        got, W = [0.0], [0.0]
        for _ in range(n_out):
            m.advance(tend / n_out, torque=T)
            got.append(m.probe()[0])
            W.append(m.core.W)
        errs.append((np.abs(np.array(got) - probe).max() / np.abs(probe).max(),
                     np.abs(np.array(W) - ref["W"]).max() / ref["W"].max()))
    p = TORQUE_METHODS[method].order
    for k in (0, 1):  # the probe, the speed
        order = math.log2(errs[0][k] / errs[1][k])
        assert abs(order - p) < 0.05 * p, (order, errs)


@pytest.mark.parametrize("method", HIGH)
def test_a_balanced_rotor_under_constant_torque_ramps_exactly(method: str) -> None:
    """me = 0, at rest: every stage's first iterate is exact, so W(t) = W0 + T t / J and phi =
    W0 t + T t^2 / (2 J) to 1e-12 over 200 steps, the lateral state staying zero."""
    fe = load("rotor_example_with_damping")
    J, JT, T, W0, H = fe.Ip, 0.01, 3.0, 10.0, 1e-3
    m = torque_model(fe, method=method, h=1e-3, me=0.0, W0=W0)
    for _ in range(200):
        m.advance(H, torque=T, torque_inertia=JT)
    t = 200 * H
    assert abs(m.core.W - (W0 + T * t / (J + JT))) <= 1e-12 * abs(m.core.W)
    assert abs(m.core.phi - (W0 * t + 0.5 * T * t * t / (J + JT))) <= 1e-12 * m.core.phi
    assert not np.any(m.core.x)


# --- stability -----------------------------------------------------------------------------
def _sliver(R, pole: float) -> tuple[float, float]:
    """The interval around the pole on the negative real axis where |R(x)| > 1."""
    f = lambda x: abs(R(x)) - 1.0  # noqa: E731
    return brentq(f, pole * 1.1, pole * (1 + 1e-9), xtol=1e-14), \
        brentq(f, pole * (1 - 1e-9), pole * 0.9, xtol=1e-14)


def test_the_stability_function_grows_only_in_the_sliver() -> None:
    """The negative stage (1 - 4 g) h puts the midpoint's pole z = 2 at h lambda = 2/(1 - 4 g)
    = -3.0397 on the negative real axis: |R4| > 1 exactly on (-3.0552, -3.0228) (the module
    doc's figures, to 1e-4), <= 1 elsewhere on the negative real axis (h lambda from -1e-3 to
    -1e9) and 1 on the imaginary axis; torque-6's two slivers alike (around its negative
    stages' poles -8.148 and -9.802)."""
    pole = 2.0 / (1.0 - 4.0 * G4)
    assert pole == pytest.approx(-3.0397, abs=1e-4)
    a, b = _sliver(R4, pole)
    assert (a, b) == (pytest.approx(-3.0552, abs=1e-4), pytest.approx(-3.0228, abs=1e-4))
    x = -np.geomspace(1e-3, 1e9, 200001)
    r = np.abs(R4(x))
    assert r[(x < a) | (x > b)].max() <= 1.0 + 1e-13
    assert r[(x > a) & (x < b)].min() > 1.0 and abs(R4(pole * (1 + 1e-6))) > 1e3
    y = np.geomspace(1e-3, 1e6, 20001)
    assert np.abs(np.abs(R4(1j * y)) - 1.0).max() <= 1e-12
    m6 = TORQUE_METHODS["torque-6"]
    neg = sorted({round(g, 15) for g in m6.composition if g < 0})
    poles = sorted(2.0 / g for g in neg)
    assert poles == [pytest.approx(-9.8021, abs=1e-4), pytest.approx(-8.1478, abs=1e-4)]
    slivers = [_sliver(m6.stability, p) for p in poles]
    assert slivers[0] == (pytest.approx(-9.8503, abs=1e-4), pytest.approx(-9.7429, abs=1e-4))
    assert slivers[1] == (pytest.approx(-8.4210, abs=1e-4), pytest.approx(-7.8429, abs=1e-4))
    r6 = np.abs(m6.stability(x))
    off = np.ones(x.size, bool)
    for lo, hi in slivers:
        off &= (x < lo) | (x > hi)
    assert r6[off].max() <= 1.0 + 1e-13
    assert np.abs(np.abs(m6.stability(1j * y)) - 1.0).max() <= 1e-12


@pytest.fixture(scope="module")
def modes(tmp_path_factory) -> Path:
    """Uncoupled dofs (M = I, G = 0, diagonal C and K, 4 dofs a node): velocity modes with the
    real eigenvalue -c (K = 0 rows) and undamped oscillators (C = 0 rows)."""
    n = 8
    path = tmp_path_factory.mktemp("modes") / "modes.npz"
    C = np.diag([1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    K = np.diag([0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0])
    np.savez(path, M=np.eye(n), K=K, C=C, G=np.zeros((n, n)), dofs_per_node=4,
             node_positions=np.arange(2.0), Ip=0.05, probe_node=0, unbalance_node=1)
    return path


@pytest.mark.parametrize("method", HIGH)
def test_the_stepper_amplifies_a_real_mode_by_the_stability_function(modes: Path,
                                                                      method: str) -> None:
    """From the states: one substep h of a velocity mode v' = -c v (C = 1: h lambda = -h) and
    of an undamped oscillator (omega = 1: h lambda = +-i h) multiplies v by R(-h) (the
    closed form: > 1 in the sliver, e.g. 1.71 at h lambda = -3.03 for torque-4, <= 1 off it)
    and keeps the oscillator's energy (|R(i h)| = 1), to 1e-12. FERotor refuses an h in the
    sliver (naming h and the method), and takes the others."""
    m = TORQUE_METHODS[method]
    fe = load(modes)
    core = FERotorModel(fe, 0.0, method, 0.1, shaft="torque", J=-1.0, unbalance_me=0.0).core
    for z in ((-0.5, -3.03, -3.1, -40.0) if method == "torque-4" else (-0.5, -8.0, -9.8, -40.0)):
        h = -z
        x = np.zeros(16)
        x[8:] = 1.0  # p = v = 1 on every dof, q = 0
        x1 = core.substep(x, 0.0, 0.0, h, 0.0, (0.0, 0.0))[-1][0]
        got = x1[8:12]
        want = m.stability(z).real
        assert np.abs(got - want).max() <= 1e-12 * max(1.0, abs(want)), (z, got, want)
        grows = method == "torque-4" and z == -3.03 or method == "torque-6" and z in (-8.0, -9.8)
        assert (abs(want) > 1.0) == grows
        e = 0.5 * (x1[4:8] ** 2 + x1[12:] ** 2)  # the oscillators' energy, 1/2 at the start
        assert np.abs(e - 0.5).max() <= 1e-12
        if grows:
            with pytest.raises(GeorotorError) as err:
                FERotorModel(fe, 0.0, method, h, shaft="torque", J=-1.0)
            assert err.value.variable == "h" and method in str(err.value)
        else:
            FERotorModel(fe, 0.0, method, h, shaft="torque", J=-1.0)


def test_a_stored_models_mode_in_the_sliver_is_refused() -> None:
    """rotor_example_with_damping at MotorStart's h = 1.25e-5 s: the real mode at -2.44e5 1/s
    has h lambda = -3.052 at rest, in torque-4's sliver: refused naming h and torque-4, also a
    communication step whose substep lands there; midpoint and torque-4 at h = 5e-5 s step."""
    fe = load("rotor_example_with_damping")
    with pytest.raises(GeorotorError, match="torque-4.*1.25e-05") as e:
        torque_model(fe, method="torque-4", h=1.25e-5)
    assert e.value.variable == "h" and "-3.05" in str(e.value)
    torque_model(fe, method="midpoint", h=1.25e-5)
    m = torque_model(fe, method="torque-4", h=5e-5)
    before = m.get_state()
    with pytest.raises(GeorotorError, match="1.25e-05") as e:
        m.advance(1.25e-5, torque=1.0)  # one substep of 1.25e-5 s
    assert e.value.variable == "h" and m.get_state() == before


# --- FERotor, its FMU, ports, bad input ----------------------------------------------------
def _fmu_run(inst_or_model, steps: int, fmu: bool) -> np.ndarray:
    rows = []
    for k in range(steps):
        T = 40.0 + 0.1 * k
        if fmu:
            inst_or_model.set(torque=T)
            inst_or_model.slave.doStep(k * 1e-3, 1e-3)
            rows.append(inst_or_model.get("probe_x", "probe_y", "shaft_speed", "shaft_angle"))
        else:
            inst_or_model.advance(1e-3, torque=T)
            rows.append([*inst_or_model.probe(), *inst_or_model.shaft_state()[::-1]])
    return np.asarray(rows)


def test_the_built_fmu_steps_torque4_as_the_core(fmu_dir: Path) -> None:
    """FERotor.fmu (fmpy, the C layer, the FMU's own copy of the package) with shaft = torque,
    method = torque-4: resolved_method says so, and its outputs are the core's in-process, bit
    for bit, over 60 steps of a start-up of rotor_example with the unbalance."""
    from fmuhelp import unzip_session

    kw = dict(h=2.5e-4, unbalance_me=1e-3, unbalance_node=2, probe_node=3)
    want = _fmu_run(FERotorModel(load("rotor_example"), 0.0, "torque-4", shaft="torque",
                                 J=-1.0, **kw), 60, False)
    for fmu in unzip_session(fmu_dir, "FERotor"):
        with fmu.instance() as inst:
            inst.init(model="rotor_example", shaft="torque", method="torque-4", Omega=0.0,
                      **kw)
            assert inst.get("resolved_method") == ["torque-4"]
            got = _fmu_run(inst, 60, True)
    assert np.array_equal(got, want)
    assert want[-1, 2] > 1.0


@pytest.mark.parametrize("method, kw, words", [
    ("torque-4", dict(), ("torque-4", "shaft = 'torque'")),
    ("torque-6", dict(drive=True), ("torque-6", "runup-4")),
    ("runup-4", dict(shaft="torque"), ("midpoint, torque-4, torque-6", "runup-4")),
    ("exact", dict(shaft="torque"), ("midpoint, torque-4, torque-6",)),
    ("torque-5", dict(shaft="torque"), ("torque-4",)),
])
def test_wrong_combinations_are_refused_naming_method(method: str, kw: dict,
                                                      words: tuple[str, ...]) -> None:
    fe = load("rotor_example")
    with pytest.raises(GeorotorError) as e:
        FERotorModel(fe, 0.0, method, 1e-4, J=0.1, **kw)
    assert e.value.variable == "method"
    for w in words:
        assert w in str(e.value), (w, str(e.value))
