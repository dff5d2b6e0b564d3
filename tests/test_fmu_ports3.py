"""FERotor's ports as FMI 3.0 arrays (issue 21, "Arrays"): the FMI 3.0 build of a ported variant
declares port_x, port_v (outputs, n_ports x 2), port_F (n_ports x 2), port_K and port_C
(n_ports x 2 x 2, row-major) beside the scalars port<k>_*, which they view: the BearingPorts
coupling through the arrays is the FMI 2.0 variant's through the scalars bit for bit; a set of
the wrong count or with a non-finite element is refused, naming the array, and has no effect;
the arrays come back with an FMU state."""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from georotor.build.systems import BEARING_PORTS, BEARINGS, PORT_FORCES, PORT_WIRES, PORTED

ARRAYS = {"port_x": ("output", "m"), "port_v": ("output", "m/s"), "port_F": ("input", "N"),
          "port_K": ("input", "N/m"), "port_C": ("input", "N.s/m")}
N_PORTS = 2  # FERotor_rotor_example_with_damping: ports at the bearings' nodes 4 and 31
STEPS = 40  # of BearingPorts' H: the bearings' forces and Jacobians change every step
H = BEARING_PORTS["step"]


class Slave:
    """One fmpy instance (FMI 2.0 or 3.0) with its log; ``raw`` calls return the status."""

    def __init__(self, fmu: Path, where: Path, name: str) -> None:
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        cls = FMU3Slave if self.md.fmiVersion.startswith("3") else FMU2Slave
        self.s = cls(guid=self.md.guid, unzipDirectory=extract(str(fmu), unzipdir=str(where)),
                     modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.log: list[str] = []
        if cls is FMU3Slave:
            self.s.instantiate(logMessage=lambda env, st, cat, msg: self.log.append(
                msg.decode()))
        else:
            self.s.instantiate()

    def raw_set(self, names: list[str], values: list[float]) -> int:
        vrs = (ctypes.c_uint32 * len(names))(*[self.vr[n] for n in names])
        vals = (ctypes.c_double * len(values))(*values)
        return self.s.dll.fmi3SetFloat64(self.s.component, vrs, ctypes.c_size_t(len(names)),
                                         vals, ctypes.c_size_t(len(values)))

    def get(self, names: list[str], n: int | None = None) -> list[float]:
        vrs = [self.vr[k] for k in names]
        return list(self.s.getFloat64(vrs, n) if n is not None else (
            self.s.getFloat64(vrs) if isinstance(self.s, FMU3Slave) else self.s.getReal(vrs)))

    def close(self) -> None:
        self.s.terminate()
        self.s.freeInstance()


def _start(s: Slave, real: dict, integer: dict, string: dict | None = None) -> None:
    fmi3 = isinstance(s.s, FMU3Slave)
    if fmi3:
        s.s.enterInitializationMode(startTime=0.0)
    else:
        s.s.setupExperiment(startTime=0.0)
        s.s.enterInitializationMode()
    for name, value in real.items():
        (s.s.setFloat64 if fmi3 else s.s.setReal)([s.vr[name]], [value])
    for name, value in integer.items():
        (s.s.setInt32 if fmi3 else s.s.setInteger)([s.vr[name]], [value])
    for name, value in (string or {}).items():
        s.s.setString([s.vr[name]], [value])
    s.s.exitInitializationMode()


def _rotor(fmu: Path, where: Path) -> Slave:
    s = Slave(fmu, where, "rotor")
    params = BEARING_PORTS["components"]["rotor"][1]
    _start(s, {k: params[k] for k in ("Omega", "unbalance_me")},
           {"port_delay": params["port_delay"]}, {"method": params["method"]})
    return s


SCALAR_OUT = [f"port{k}_{w}" for k in (1, 2) for w in PORT_WIRES]
SCALAR_IN = [f"port{k}_{f}" for k in (1, 2) for f in PORT_FORCES]


def _as_arrays(forces: np.ndarray) -> list[float]:
    """BearingPorts' (port, Fx Fy kxx kxy kyx kyy cxx cxy cyx cyy) rows as port_F, port_K and
    port_C, each row-major, one after the other."""
    return [*forces[:, 0:2].ravel(), *forces[:, 2:6].ravel(), *forces[:, 6:10].ravel()]


def _coupled(rotor_fmu: Path, bearing_fmu: Path, where: Path, arrays: bool) -> np.ndarray:
    """BearingPorts' Jacobi coupling (port_delay 1) for STEPS steps: the rotor's port outputs
    to the LinearBearings, their forces and Jacobians back, through the arrays or the scalars;
    each step's rotor outputs (its scalar Float64 outputs) as rows."""
    rotor = _rotor(rotor_fmu, where / ("r3" if arrays else "r2"))
    bearings = []
    for k, params in enumerate(BEARINGS, start=1):
        b = Slave(bearing_fmu, where / f"b{k}{arrays}", f"bearing{k}")
        _start(b, params, {})
        bearings.append(b)
    outputs = [v.name for v in read_model_description(str(rotor_fmu)).modelVariables
               if v.causality == "output" and v.type in ("Real", "Float64")
               and not v.dimensions]
    rows, t = [], 0.0
    try:
        for _ in range(STEPS):
            if arrays:
                y = np.array(rotor.get(["port_x", "port_v"], 4 * N_PORTS)).reshape(2, N_PORTS, 2)
                wires = np.concatenate([y[0], y[1]], axis=1)  # per port: x, y, vx, vy
            else:
                wires = np.array(rotor.get(SCALAR_OUT)).reshape(N_PORTS, 4)
            forces = np.array([b.get(list(PORT_FORCES)) for b in bearings])
            for b, w in zip(bearings, wires):
                b.s.setReal([b.vr[n] for n in PORT_WIRES], list(w))
            if arrays:
                rotor.s.setFloat64([rotor.vr[n] for n in ("port_F", "port_K", "port_C")],
                                   _as_arrays(forces))
            else:
                rotor.s.setReal([rotor.vr[n] for n in SCALAR_IN], list(forces.ravel()))
            for s in (rotor, *bearings):
                s.s.doStep(t, H)
            t += H
            rows.append(rotor.get(outputs))
        if arrays:  # the arrays view the scalars: port_x then port_v, each row a port
            order = [f"port{k}_{c}" for pair in (("x", "y"), ("vx", "vy")) for k in (1, 2)
                     for c in pair]
            assert rotor.get(["port_x", "port_v"], 8) == rotor.get(order)
    finally:
        for s in (rotor, *bearings):
            s.close()
    return np.array(rows)


@pytest.fixture
def rotor3(fmu3_dir: Path, tmp_path: Path):
    s = _rotor(fmu3_dir / f"{PORTED}.fmu", tmp_path)
    yield s
    s.close()


def test_the_variant_declares_the_port_arrays(fmu_dir: Path, fmu3_dir: Path) -> None:
    """The FMI 3.0 variant validates and declares each array with its causality, unit,
    Dimensions (n_ports x 2, or x 2 x 2) and zero starts; the FMI 2.0 variant has none."""
    fmu = fmu3_dir / f"{PORTED}.fmu"
    assert validate_fmu(str(fmu)) == []
    by_name = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    for name, (causality, unit) in ARRAYS.items():
        v = by_name[name]
        shape = [N_PORTS, 2] if name in ("port_x", "port_v", "port_F") else [N_PORTS, 2, 2]
        assert (v.causality, v.unit, [int(d.start) for d in v.dimensions]) == (
            causality, unit, shape)
        if causality == "input":
            assert [float(x) for x in v.start.split()] == [0.0] * math.prod(shape)
    assert {"port1_Fx", "port2_kyx", "port1_vy"} <= by_name.keys()  # the scalars stay
    names2 = {v.name for v in read_model_description(str(fmu_dir / f"{PORTED}.fmu"))
              .modelVariables}
    assert not names2 & ARRAYS.keys()


def test_bearing_ports_through_the_arrays_is_the_fmi2_run_bit_for_bit(
        fmu_dir: Path, fmu3_dir: Path, tmp_path: Path) -> None:
    """The BearingPorts coupling with the forces and Jacobians through port_F, port_K, port_C
    and the displacements and velocities through port_x, port_v (FMI 3.0) gives every rotor
    output of every step as the FMI 2.0 variant driven through the scalars, bit for bit."""
    bearing = fmu_dir / "LinearBearing.fmu"
    got = _coupled(fmu3_dir / f"{PORTED}.fmu", bearing, tmp_path, arrays=True)
    want = _coupled(fmu_dir / f"{PORTED}.fmu", bearing, tmp_path, arrays=False)
    assert got.shape == want.shape and np.abs(want).max() > 0
    assert np.array_equal(got, want)


def test_the_later_set_wins_and_a_get_sees_either_form(rotor3: Slave) -> None:
    """An array and its scalars are one storage: a set of either is seen by a get of both
    (port_K and port_C element by element in row-major order); in one call the later of the
    two wins."""
    r = rotor3
    F = [1.0, 2.0, 3.0, 4.0]
    r.s.setFloat64([r.vr["port_F"]], F)
    assert r.get(["port1_Fx", "port1_Fy", "port2_Fx", "port2_Fy"]) == F
    r.s.setFloat64([r.vr["port2_Fy"]], [5.0])
    assert r.get(["port_F"], 4) == [1.0, 2.0, 3.0, 5.0]
    r.s.setFloat64([r.vr["port1_Fx"], r.vr["port_F"]], [9.0, 6.0, 7.0, 8.0, 9.5])
    assert r.get(["port_F"], 4) == [6.0, 7.0, 8.0, 9.5]
    r.s.setFloat64([r.vr["port_F"], r.vr["port1_Fx"]], [1.0, 2.0, 3.0, 4.0, -1.0])
    assert r.get(["port_F"], 4) == [-1.0, 2.0, 3.0, 4.0]
    K, C = [float(i) for i in range(1, 9)], [float(i) for i in range(11, 19)]
    r.s.setFloat64([r.vr["port_K"], r.vr["port_C"]], K + C)  # row-major: [[xx, xy], [yx, yy]]
    for m, want in (("k", K), ("c", C)):
        assert r.get([f"port{k}_{m}{ij}" for k in (1, 2)
                      for ij in ("xx", "xy", "yx", "yy")]) == want


def test_a_wrong_count_or_a_nan_is_refused_without_effect(rotor3: Slave) -> None:
    """A set of port_K with 7 values (8 elements) or of port_F and port_K with a NaN at
    port_K's element 5 is an fmi3Error naming the array, the count or the element; nothing
    of it is set (port_F's valid part neither)."""
    r = rotor3
    K = [float(i) for i in range(1, 9)]
    r.s.setFloat64([r.vr["port_K"]], K)
    assert r.raw_set(["port_K"], K[:7]) == 3
    assert r.log[-1] == ("fmi3SetFloat64: nValues is 7, but the 1 variables referenced have "
                         "8 values (elements: 'port_K' 8)")
    bad = [*K[:5], float("nan"), *K[6:]]
    assert r.raw_set(["port_F", "port_K"], [1.0, 2.0, 3.0, 4.0, *bad]) == 3
    assert r.log[-1] == ("fmi3SetFloat64: port_K[5] (element 5 of 8, row-major from 0, shape "
                         "2 x 2 x 2: port2_kxy) must be a finite number, got nan")
    assert r.get(["port_K"], 8) == K and r.get(["port_F"], 4) == [0.0] * 4
    assert r.raw_set(["port_x"], [0.0] * 4) == 3
    assert r.log[-1] == "fmi3SetFloat64: 'port_x' cannot be set (an output)"


def test_the_arrays_come_back_with_an_fmu_state(rotor3: Slave) -> None:
    """port_F, port_K, port_C set, the state taken (and serialized), other values set: the
    restored state (either) gives the arrays as they were, and the next step's port outputs
    as the step from the first state."""
    r = rotor3
    names = ["port_F", "port_K", "port_C"]
    values = [float(i) for i in range(20)]
    r.s.setFloat64([r.vr[n] for n in names], values)
    state = r.s.getFMUState()
    blob = r.s.serializeFMUState(state)
    r.s.doStep(0.0, H)
    after = r.get(["port_x", "port_v"], 8)
    r.s.setFloat64([r.vr[n] for n in names], [0.5] * 20)
    for restore in (state, r.s.deserializeFMUState(blob)):
        r.s.setFMUState(restore)
        assert r.get(names, 20) == values
        r.s.doStep(0.0, H)
        assert r.get(["port_x", "port_v"], 8) == after
