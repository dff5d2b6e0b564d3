"""The torque-driven shaft (issue 19, part 3; georotor.rotor.torque): its discrete energy
balance from the states alone, the balanced ramp, the monolithic equations solved by DOP853
(models/fe/torque_reference.py, an implementation of its own), second order, ports, states and
bad input."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from georotor.errors import GeorotorError
from georotor.rotor.fe import FERotorModel
from georotor.rotor.fedata import load

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "models" / "fe"))
import torque_reference as TR  # noqa: E402

EPS = float(np.finfo(float).eps)


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    """A small FE-like rotor (3 nodes, 4 dofs each) with every term: consistent-mass
    coupling, damping, cross-coupled (circulatory) stiffness, gyroscopics, its Ip; lowest
    natural frequency about 60 rad/s, highest about 900 (DOP853 solves it quickly)."""
    rng = np.random.default_rng(19)
    n = 12
    A = rng.normal(size=(n, n))
    M = np.eye(n) + 0.05 * (A @ A.T) / n
    B = rng.normal(size=(n, n))
    K = 4e3 * np.eye(n) + 1.5e4 * (B @ B.T) / n
    K[0, 1] += 300.0  # kxy != kyx at node 0: circulatory
    K[1, 0] -= 300.0
    C = 0.3 * np.eye(n)
    S = rng.normal(size=(n, n))
    G = 0.02 * (S - S.T)
    path = tmp_path_factory.mktemp("small") / "small.npz"
    np.savez(path, M=M, K=K, C=C, G=G, dofs_per_node=4, node_positions=np.arange(3.0),
             Ip=0.05, probe_node=1, unbalance_node=2)
    return path


def torque_model(fe, h: float = 1e-4, J: float = -1.0, me: float = 1e-2, W0: float = 0.0,
                 method: str = "midpoint", **kw) -> FERotorModel:
    return FERotorModel(fe, W0, method, h, shaft="torque", J=J, unbalance_me=me, **kw)


def balance_residual(m: FERotorModel, H: float, T: float, steps: int, JT: float = 0.0,
                     F: tuple[float, float] = (0.0, 0.0)) -> float:
    """The largest |E1 - E0 - work| / E over ``steps`` communication steps of one substep
    each, from the states alone: work = H Wm T + H vm^T F - H vm^T Csym(Wm) vm -
    H vm^T Kskew(Wm) qm + the speed dependence of Ksym between W0, Wm and W1."""
    fe, core = m.fe, m.core
    n = fe.ndof
    Fq = core.force_B[n:, :2] @ np.asarray(F)
    worst = 0.0
    for _ in range(steps):
        x0, W0 = core.x.copy(), core.W
        e0 = core.energy_terms(JT=JT)
        m.advance(H, F, torque=T, torque_inertia=JT)
        x1, W1 = core.x, core.W
        e1 = core.energy_terms(JT=JT)
        Wm = 0.5 * (W0 + W1)
        q0, q1 = x0[:n], x1[:n]
        vm, qm = (q1 - q0) / H, 0.5 * (q0 + q1)
        K0, _, _ = fe.matrices_at(W0)
        Km, Cm, _ = fe.matrices_at(Wm)
        K1, _, _ = fe.matrices_at(W1)

        def sym(A):
            return 0.5 * (A + A.T)

        work = (H * Wm * T + H * vm @ Fq - H * vm @ sym(Cm) @ vm
                - H * vm @ (0.5 * (Km - Km.T)) @ qm
                + 0.5 * q0 @ (sym(Km) - sym(K0)) @ q0 + 0.5 * q1 @ (sym(K1) - sym(Km)) @ q1)
        total = sum(abs(v) for v in e1.values()) + abs(work)
        worst = max(worst, abs(sum(e1.values()) - sum(e0.values()) - work) / total)
    return worst


def test_the_discrete_energy_balance_holds_to_round_off(small: Path) -> None:
    """Every substep: the change of lateral, rotational and coupling energy is the work of the
    torque and of the forces minus the dissipated and the circulatory, exactly (here: to a
    few eps of the energies), through a start-up with an unbalance and an external force."""
    m = torque_model(load(small), h=1e-3)
    assert balance_residual(m, 1e-3, 5.0, 400, F=(2.0, -1.0)) < 50 * EPS
    assert m.core.W > 30.0  # it did start up


def test_the_balance_holds_with_speed_dependent_seals_and_a_drive_inertia() -> None:
    """The compressor's seals (K(W), C(W) on a speed grid) and a drive's inertia: the balance
    with the dK/dW terms, across the grid's speeds."""
    comp = load("compressor_example")
    m = torque_model(comp, h=1e-4, me=1e-4, W0=float(comp.speed_grid[2]) - 1.0)
    assert balance_residual(m, 1e-4, 500.0, 30, JT=0.3) < 1e3 * EPS
    assert m.core.W > comp.speed_grid[2]  # it crossed a grid speed


def test_a_balanced_rotor_under_constant_torque_ramps_exactly() -> None:
    """me = 0, at rest: W(t) = W0 + T t / J and phi = W0 t + T t^2 / (2 J) to 1e-10 over a
    thousand steps, the lateral state staying zero (the drive inertia adds to J)."""
    fe = load("rotor_example_with_damping")
    J, JT, T, W0, H = fe.Ip, 0.01, 3.0, 10.0, 1e-3
    m = torque_model(fe, me=0.0, W0=W0)
    for _ in range(1000):
        m.advance(H, torque=T, torque_inertia=JT)
    t = 1000 * H
    assert abs(m.core.W - (W0 + T * t / (J + JT))) <= 1e-10 * abs(m.core.W)
    assert abs(m.core.phi - (W0 * t + 0.5 * T * t * t / (J + JT))) <= 1e-10 * m.core.phi
    assert not np.any(m.core.x)
    angle, speed = m.shaft_state()
    assert (angle, speed) == (m.core.phi, m.core.W)


def test_the_start_up_against_the_monolithic_equations(small: Path) -> None:
    """Against DOP853 (rtol 1e-12) on the monolithic equations, implemented apart from the
    stepper: second order in the probe and in the speed (the observed order between h and
    h/2 within 5 % of 2, twice)."""
    fe = load(small)
    T, me, tend, n_out = 5.0, 1e-2, 1.0, 50
    t = np.linspace(0.0, tend, n_out + 1)
    ref = TR.solve(small, t, fe.Ip, me, 2, torque=T, method="DOP853", rtol=1e-12, atol=1e-15)
    probe = ref["q"][:, 4 * 1]
    errs = {}
    for h in (1e-3, 5e-4, 2.5e-4):
        m = torque_model(fe, h=h, me=me)
        got, W = [0.0], [0.0]
        for _ in range(n_out):
            m.advance(tend / n_out, torque=T)
            got.append(m.probe()[0])
            W.append(m.core.W)
        errs[h] = (np.abs(np.array(got) - probe).max() / np.abs(probe).max(),
                   np.abs(np.array(W) - ref["W"]).max() / ref["W"].max())
    for h in (1e-3, 5e-4):
        for k in (0, 1):  # the probe, the speed
            order = math.log2(errs[h][k] / errs[h / 2][k])
            assert abs(order - 2.0) < 0.1, (order, errs)


@pytest.mark.parametrize("method, h, steps", [("midpoint", 1e-4, 300), ("torque-4", 2.5e-4, 60)])
def test_ports_in_torque_mode_are_the_monolithic_torque_shaft(method: str, h: float,
                                                              steps: int) -> None:
    """Torque mode with the bearings at ports (Kp, Cp passed on: the linear-implicit coupling)
    is the torque mode with the bearings inside, for the midpoint and its composition
    torque-4: exact coupling of a linear component, with the shaft a state."""
    fe = load("rotor_example_with_damping")
    ports = tuple(int(n) for n in fe.bearing_nodes)
    Kb, Cb = fe.bearing_K, fe.bearing_C
    kw = dict(h=h, me=1e-3, method=method)
    a = torque_model(fe, ports=ports, detach=True, port_K=Kb, port_C=Cb, **kw)
    b = torque_model(fe, **kw)
    assert a.stepped_method == f"torque shaft ({method})"
    H, T = 1e-3, 2.0
    pa, pb = [], []
    for _ in range(steps):
        y = np.array(a.port_values()).reshape(-1, 4)
        F = -np.einsum("pij,pj->pi", Kb, y[:, :2]) - np.einsum("pij,pj->pi", Cb, y[:, 2:])
        port = np.concatenate([F, Kb.reshape(-1, 4), Cb.reshape(-1, 4)], axis=1).ravel()
        a.advance(H, port=port.tolist(), torque=T)
        b.advance(H, torque=T)
        pa.append(a.probe())
        pb.append(b.probe())
    pa, pb = np.array(pa), np.array(pb)
    assert np.abs(pa - pb).max() < 1e-9 * np.abs(pb).max()
    assert abs(a.core.W - b.core.W) < 1e-12 * b.core.W


def test_a_state_continues_bit_identically_and_undo_restores_it(small: Path) -> None:
    fe = load(small)
    a = torque_model(fe)
    for _ in range(20):
        a.advance(1e-3, torque=4.0)
    state = a.get_state()
    assert {"W", "phi"} <= set(state)
    b = torque_model(fe)
    b.set_state(state)
    xa, xb = a.advance(1e-3, torque=4.0), b.advance(1e-3, torque=4.0)
    assert np.array_equal(xa, xb) and a.core.W == b.core.W and a.core.phi == b.core.phi
    a.undo()
    assert a.get_state() == state
    with pytest.raises(GeorotorError, match="phi"):
        b.set_state(dict(state, phi=math.inf))


@pytest.mark.parametrize("kw, variable", [
    (dict(J=0.0), "J"),
    (dict(J=-2.0), "J"),
    (dict(drive=True), "drive"),
    (dict(method="exact"), "method"),
    (dict(shaft="spinning"), "shaft"),
])
def test_bad_torque_parameters_are_refused(kw: dict, variable: str) -> None:
    fe = load("rotor_example")
    args = dict(shaft="torque", J=0.1, unbalance_me=1e-3) | kw
    method = args.pop("method", "midpoint")
    with pytest.raises(GeorotorError) as e:
        FERotorModel(fe, 0.0, method, 1e-4, **args)
    assert e.value.variable == variable


def test_j_from_a_model_without_ip_and_a_negative_total_inertia(small: Path, tmp_path) -> None:
    d = dict(np.load(small))
    d.pop("Ip")
    np.savez(tmp_path / "noip.npz", **d)
    with pytest.raises(GeorotorError, match="Ip") as e:
        torque_model(load(tmp_path / "noip.npz"))
    assert e.value.variable == "J"
    m = torque_model(load(small))
    before = m.get_state()
    with pytest.raises(GeorotorError) as e:
        m.advance(1e-3, torque=1.0, torque_inertia=-1.0)
    assert e.value.variable == "torque_inertia" and m.get_state() == before
    with pytest.raises(GeorotorError, match="torque"):
        m.advance(1e-3, torque=math.nan)
