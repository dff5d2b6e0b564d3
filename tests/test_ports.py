"""Ports of FE rotors (issue 19): a component's force at a node with its linearization Kp, Cp
integrated implicitly inside the rotor's step (georotor.rotor.fe, "Ports").

The reference is always the monolithic model: the same FE rotor with the component's
coefficients inside K and C (for a linear bearing, the model file as ROSS exported it), stepped
by the same method; the master loops here are plain Python over the core, as a master would
drive the FMU (the FMUs themselves: tests/test_systems.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from georotor.errors import GeorotorError
from georotor.rotor.fe import FERotorModel, check_ports
from georotor.rotor.fedata import PORT, load

FE = load("rotor_example_with_damping")  # bearings at nodes 4 and 31, constant coefficients
PORTS = tuple(int(n) for n in FE.bearing_nodes)
KB, CB = FE.bearing_K, FE.bearing_C
OMEGA, ME = 400.0, 1e-3


def bearing(y: np.ndarray, K: np.ndarray = KB, C: np.ndarray = CB) -> np.ndarray:
    """A linear bearing at each port: F = -(K x + C v) from (x, y, vx, vy) rows."""
    return -np.einsum("pij,pj->pi", K, y[:, :2]) - np.einsum("pij,pj->pi", C, y[:, 2:])


def port_inputs(F: np.ndarray, K: np.ndarray, C: np.ndarray) -> list[float]:
    """PORT_INPUTS of every port: Fx, Fy, kxx, kxy, kyx, kyy, cxx, cxy, cyx, cyy."""
    return np.concatenate([F, K.reshape(-1, 4), C.reshape(-1, 4)], axis=1).ravel().tolist()


def run(model: FERotorModel, H: float, n: int, delay: int = 0, linearize: bool = True,
        **drive) -> tuple[np.ndarray, np.ndarray]:
    """n steps of a master that gives the bearing the port's outputs and the rotor the
    bearing's force and Jacobians; ``delay`` 1: the force of the previous outputs (a Jacobi
    master with the bearing stepped beside the rotor). (probe rows, port rows)."""
    probe, ports = [], []
    prev = np.array(model.port_values()).reshape(-1, 4)
    zero = np.zeros_like(KB)
    for _ in range(n):
        y = np.array(model.port_values()).reshape(-1, 4)
        F = bearing(prev if delay else y)
        K, C = (KB, CB) if linearize else (zero, zero)
        model.advance(H, port=port_inputs(F, K, C), **drive)
        prev = y
        probe.append(model.probe())
        ports.append(model.port_values())
    return np.array(probe), np.array(ports)


def monolithic(method: str, H: float, n: int, h: float = 1e-4, **kw) -> np.ndarray:
    ref = FERotorModel(FE, OMEGA, method, h, unbalance_me=ME, **kw)
    out = []
    for _ in range(n):
        ref.advance(H)
        out.append(ref.probe())
    return np.array(out)


def ported(method: str = "exact", delay: int = 0, h: float = 1e-4, **kw) -> FERotorModel:
    return FERotorModel(FE, OMEGA, method, h, unbalance_me=ME, ports=PORTS, detach=True,
                        port_K=KB, port_C=CB, port_delay=delay, **kw)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize("delay", [0, 1])
def test_bearings_at_the_ports_are_the_monolithic_rotor(delay: int) -> None:
    """The issue's case: exact, H = 1e-3 s over 2 s, the bearings at the ports with Kp, Cp
    passed on: the rotor with the bearings inside to 1e-8 of the peak (round-off: the
    augmented K, C differ from the file's in the last bits), with the force of this step's
    start or, port_delay = 1, of the previous one."""
    H, n = 1e-3, 2000
    got, _ = run(ported("exact", delay), H, n, delay)
    assert rel(got, monolithic("exact", H, n)) < 1e-8


def test_midpoint_at_the_ports_is_the_monolithic_midpoint() -> None:
    """With Kp and Cp constant the step is the rotor's method on the rotor with the bearing
    added: midpoint's map, to round-off."""
    H, n = 5e-4, 400
    got, _ = run(ported("midpoint"), H, n)
    assert rel(got, monolithic("midpoint", H, n)) < 1e-12


def test_modal_strang_at_the_ports_keeps_the_start_modes() -> None:
    """modal-strang's basis is the modes of the model with the start's linearization: with
    the bearings' own, the monolithic model's modes, so the same reduced rotor."""
    H, n = 1e-3, 300
    got, _ = run(ported("modal-strang", modes=12, h=2e-6), H, n)
    ref = monolithic("modal-strang", H, n, modes=12, h=2e-6)
    assert rel(got, ref) < 1e-9


def test_a_run_up_at_the_ports_is_the_monolithic_run_up() -> None:
    """drive = true: the run-up scheme on the model with the ports' coefficients added."""
    H, n, a = 1e-3, 300, 500.0
    mk = dict(drive=True, unbalance_me=ME)
    got_m = FERotorModel(FE, 0.0, "midpoint", 1e-4, ports=PORTS, detach=True, port_K=KB,
                         port_C=CB, **mk)
    ref_m = FERotorModel(FE, 0.0, "midpoint", 1e-4, **mk)
    got, ref = [], []
    for k in range(n):
        t = k * H
        drive = dict(phi=0.5 * a * t * t, phi_dot=a * t, phi_ddot=a)
        y = np.array(got_m.port_values()).reshape(-1, 4)
        got_m.advance(H, port=port_inputs(bearing(y), KB, CB), **drive)
        ref_m.advance(H, **drive)
        got.append(got_m.probe())
        ref.append(ref_m.probe())
    assert rel(np.array(got), np.array(ref)) < 1e-10


def test_ports_that_add_to_the_model() -> None:
    """--ports N keeps K and C whole: a stiffness and damping at node 10 through a port is
    the model with those coefficients added (FEModel.with_coefficients)."""
    K = np.array([[[2e6, 1e5], [-1e5, 1.5e6]]])
    C = np.array([[[50.0, 0.0], [5.0, 40.0]]])
    H, n = 1e-3, 500
    m = FERotorModel(FE, OMEGA, "exact", 1e-4, unbalance_me=ME, ports=(10,), port_K=K,
                     port_C=C)
    ref = FERotorModel(FE.with_coefficients((10,), K, C), OMEGA, "exact", 1e-4, unbalance_me=ME)
    got, want = [], []
    for _ in range(n):
        y = np.array(m.port_values()).reshape(-1, 4)
        m.advance(H, port=port_inputs(bearing(y, K, C), K, C))
        ref.advance(H)
        got.append(m.probe())
        want.append(ref.probe())
    assert rel(np.array(got), np.array(want)) < 1e-9


def test_without_the_linearization_a_stiff_bearing_is_unstable_at_this_step() -> None:
    """What Kp and Cp buy: the same bearings with their force held over H = 1e-3 s (Kp = Cp =
    0: explicit coupling) diverge, where the linearized coupling at the same H is exact
    (above); benchmarks/port_coupling.py measures the largest stable H of both."""
    H, n = 1e-3, 100
    m = FERotorModel(FE, OMEGA, "exact", 1e-4, unbalance_me=ME, ports=PORTS, detach=True)
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            probe, _ = run(m, H, n, linearize=False)
        grew = np.abs(probe).max() > 1e6 * np.abs(monolithic("exact", H, n)).max()
    except GeorotorError:  # the state overflowed: refused, never inf
        grew = True
    assert grew


def test_the_energy_output_is_the_rotors_own() -> None:
    """The port's stiffness belongs to the component: the ports model's energy is the
    monolithic one minus the bearings' (1/2) x^T sym(Kb) x, at every step."""
    H = 1e-3
    m, ref = ported("exact"), FERotorModel(FE, OMEGA, "exact", 1e-4, unbalance_me=ME)
    for _ in range(50):
        y = np.array(m.port_values()).reshape(-1, 4)
        m.advance(H, port=port_inputs(bearing(y), KB, CB))
        ref.advance(H)
        y = np.array(m.port_values()).reshape(-1, 4)[:, :2]
        Ks = 0.5 * (KB + KB.transpose(0, 2, 1))
        want = ref.energy() - 0.5 * float(np.einsum("pi,pij,pj->", y, Ks, y))
        assert math.isclose(m.energy(), want, rel_tol=1e-7)


def test_a_state_continues_bit_identically_with_its_linearization_point() -> None:
    """With port_delay = 1 the state carries the last communication point (x_lin): a fresh
    model set to the state continues bit for bit; undo takes the step and x_lin back."""
    H = 1e-3
    a = ported("exact", delay=1)
    run(a, H, 20, delay=1)
    state = a.get_state()
    b = ported("exact", delay=1)
    b.set_state(state)
    F = port_inputs(bearing(np.array(a.port_values()).reshape(-1, 4)), KB, CB)
    xa, xb = a.advance(H, port=F), b.advance(H, port=F)
    assert np.array_equal(xa, xb)
    a.undo()
    assert a.get_state() == state
    bad = dict(state, x_lin=state["x_lin"][:-1])
    with pytest.raises(GeorotorError, match="x_lin"):
        b.set_state(bad)


def test_a_new_linearization_switches_cores_and_keeps_the_state() -> None:
    """A changed Kp makes a new core (the augmented model's), with the state carried over;
    going back finds the first one kept."""
    H = 1e-3
    m = ported("midpoint")
    first = m.core
    y = np.array(m.port_values()).reshape(-1, 4)
    m.advance(H, port=port_inputs(bearing(y), 2 * KB, CB))
    second = m.core
    assert second is not first and second.t == m.t == H
    x = m.core.x.copy()
    m.advance(H, port=port_inputs(bearing(np.array(m.port_values()).reshape(-1, 4)), KB, CB))
    assert m.core is first and first.t == 2 * H
    assert not np.array_equal(m.core.x, x)


def test_port_coefficients_are_elements_outside_the_outputs() -> None:
    """with_coefficients adds elements of type PORT, constant on a speed grid; the reaction
    outputs are those of the model's own bearings and seals (a detached model: none)."""
    comp = load("compressor_example")
    K = np.ones((1, 2, 2))
    aug = comp.with_coefficients((3,), K, 2 * K)
    assert aug.bearing_types[-1] == PORT and aug.bearing_K_grid.shape[0] == len(aug.bearing_nodes)
    assert np.array_equal(aug.bearing_K_grid[-1], np.ones((len(comp.speed_grid), 2, 2)))
    W = float(comp.speed_grid[3])
    Ka, _, _ = aug.matrices_at(W)
    Kc, _, _ = comp.matrices_at(W)
    i = comp.dof(3)
    assert np.array_equal((Ka - Kc)[i:i + 2, i:i + 2], np.ones((2, 2)))
    m = ported("exact")
    assert m.bearing_nodes_out == [] and np.all(m.outputs()[2:] == 0.0)


def test_detaching_takes_every_element_at_the_node_out() -> None:
    """without_elements: K and C lose exactly those elements' coefficients."""
    det = FE.without_elements(FE.elements_at(PORTS))
    assert len(det.bearing_nodes) == 0
    assert np.allclose(det.K + det.scatter(KB, np.array(PORTS)), FE.K, rtol=0, atol=1e-9)
    assert np.array_equal(det.K, FE.shaft_matrices()[0])


@pytest.mark.parametrize("ports, detach, match", [
    ((4, 4), True, "repeated"),
    ((34,), False, "out of range"),
    ((10,), True, "no bearing or seal"),
    ((-1,), False, "out of range"),
])
def test_bad_ports_are_refused_naming_them(ports, detach, match) -> None:
    with pytest.raises(GeorotorError, match=match) as e:
        check_ports(FE, ports, detach)
    assert e.value.variable == "ports"


def test_a_bad_port_delay_and_an_overflowing_port_force_are_refused() -> None:
    with pytest.raises(GeorotorError, match="port_delay"):
        ported(delay=2)
    m = ported()
    m.advance(1e-3, port=port_inputs(np.zeros((2, 2)), KB, CB))
    before = m.get_state()
    huge = KB.copy()
    huge[1, 0, 1] = 1e308
    with pytest.raises(GeorotorError, match="port2_kxy"):  # the model itself overflows
        m.advance(1e-3, port=port_inputs(np.zeros((2, 2)), huge, CB))
    assert m.get_state() == before
    # a finite state far out, a finite force: their sum F + Kp x overflows
    far = dict(before, x=list(before["x"]))
    far["x"][FE.dof(PORTS[0])] = 1e303
    m.set_state(far)
    with pytest.raises(GeorotorError, match="port1_Fx"):
        m.advance(1e-3, port=port_inputs(np.array([[1.7e308, 0.0], [0.0, 0.0]]), KB, CB))
    assert m.get_state() == far
    with pytest.raises(GeorotorError, match="finite port inputs"):
        m.advance(1e-3, port=[math.nan] * 20)
