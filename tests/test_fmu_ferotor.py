"""FERotor.fmu as a user gets it, through fmpy only: ROSS's natural frequencies from the free
response, the steady unbalance response against the harmonic solution, energy, bearing
reactions, modal truncation, state save/restore and bad input.

The FMU is built by the session fixture ``fmu_dir`` (tests/conftest.py). The reference numbers
are ROSS 2.3.0's (models/fe/ross_reference.json) and the core's harmonic solution, never the FMU.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from fmuhelp import InProcess, Unzipped, in_process_session, unzip_session

from georotor.rotor import fedata

ROOT = Path(__file__).resolve().parent.parent
REF = json.loads((ROOT / "models" / "fe" / "ross_reference.json").read_text())["models"]
REACTIONS = ("bearing1_Fx", "bearing1_Fy", "bearing2_Fx", "bearing2_Fy", "support_Fx",
             "support_Fy")


@pytest.fixture(scope="module")
def ferotor():
    """The slave in-process (the FMI semantics); the default run also goes through the FMU."""
    yield from in_process_session("FERotor")


@pytest.fixture(scope="module")
def ferotor_fmu(fmu_dir: Path):
    yield from unzip_session(fmu_dir, "FERotor")


@pytest.fixture(scope="module")
def models() -> dict[str, fedata.FEModel]:
    return {name: fedata.load(name) for name in fedata.BUNDLED}


def run(inst, H: float, n: int, names=("probe_x", "probe_y")) -> np.ndarray:
    """Outputs at t = 0 and after each of n communication steps of H."""
    rows = [inst.get(*names)]
    rows += inst.run(H, n, names=names)
    return np.asarray(rows)


# --- the FMU's files and interface --------------------------------------------------------
def test_fmu_validates_and_has_the_interface(fmu_dir: Path) -> None:
    path = fmu_dir / "FERotor.fmu"
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    v = {x.name: x for x in md.modelVariables}
    params = {"model": "String", "Omega": "Real", "method": "String", "modes": "Integer",
              "h": "Real", "probe_node": "Integer", "unbalance_node": "Integer",
              "unbalance_me": "Real", "unbalance_phase": "Real", "force_node": "Integer",
              "drive": "Boolean"}
    for name, typ in params.items():
        assert v[name].causality == "parameter" and v[name].type == typ, name
    for name in ("Fx", "Fy", "phi", "phi_dot"):
        assert v[name].causality == "input"
    for name in ("probe_x", "probe_y", "energy") + REACTIONS:
        assert v[name].causality == "output"
    units = {"Omega": "rad/s", "h": "s", "unbalance_me": "kg.m", "unbalance_phase": "rad",
             "Fx": "N", "probe_x": "m", "energy": "J", "bearing1_Fx": "N"}
    assert {n: v[n].unit for n in units} == units
    assert (v["model"].start, v["method"].start, float(v["h"].start)) == (
        "rotor_example", "auto", 1e-4)
    de = md.defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 1.0, 1e-3)
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        alias = z.read("resources/slavemodule.txt").decode().split(".")[0]
    for name in fedata.BUNDLED:  # the package data, inside the FMU's own copy of the package
        assert f"resources/{alias}/rotor/fe_models/{name}.npz" in names


@pytest.mark.parametrize("method,h,bound", [
    # measured 0.98 %: the step-started unbalance excites the undamped high modes (up to 5.2e4
    # rad/s), which midpoint at omega h up to 5 renders with the wrong phase; ROSS's Newmark on
    # the same grid is off by 2.7 % (ross_reference.json)
    ("midpoint", 1e-4, 1.5e-2),
    ("midpoint", 2.5e-6, 5e-4),  # measured 1.5e-4 (second order once omega_max h < 1)
    ("gauss4", 1e-5, 1e-6),  # any core method: the 4th-order Gauss method, measured 1.5e-7
    # the exact flow: round-off, 2 W eps = 3.9e-10 for its 1000 steps (W = 1000 EXACT_WORK
    # H rho, rotor.model), and the stored solution's own rounding
    ("exact", 1e-4, 1e-9),
])
def test_default_run_is_rosss_reference_case(ferotor_fmu: Unzipped, method: str, h: float,
                                             bound: float) -> None:
    """The defaults are ROSS's rotor_example reference case (W = 500 rad/s, 1e-3 kg m at node 2,
    probe at node 3): the FMU's response from rest equals the exact solution stored in
    ross_reference.json (every 1 ms over 1 s), relative to its peak."""
    ex = REF["rotor_example"]["time_response"]["exact"]
    exact = np.column_stack([ex["x"], ex["y"]])
    with ferotor_fmu.instance() as inst:
        inst.init(method=method, h=h)
        y = run(inst, 1e-3, 1000)
    err = np.abs(y - exact).max() / np.abs(exact).max()
    assert err < bound, err


# --- the default method: auto -------------------------------------------------------------
@pytest.mark.parametrize("values,resolved", [
    ({}, "exact"),  # constant speed
    ({"drive": True}, "runup-4"),
    ({"shaft": "torque"}, "midpoint"),  # the torque shaft's only scheme
    ({"model": "compressor_example", "Omega": 1047.2}, "exact"),
    ({"method": "midpoint"}, "midpoint"),  # a name given: that method
    ({"method": "runup-midpoint", "drive": True}, "runup-midpoint"),
    ({"method": "gauss4"}, "gauss4"),
])
def test_the_default_method_resolves_per_mode(ferotor_fmu: Unzipped, values: dict,
                                              resolved: str) -> None:
    """method = auto (the start value) takes exact at constant speed, runup-4 with drive =
    true, midpoint with the torque shaft; the calculated parameter resolved_method says so
    after initialization, and every explicit name is itself. A step runs."""
    with ferotor_fmu.instance() as inst:
        inst.init(**values)
        assert inst.get("resolved_method") == [resolved]
        if values.get("drive"):
            inst.set(phi_dot=10.0)
        inst.slave.doStep(0.0, 1e-3)
        assert all(math.isfinite(x) for x in inst.get("probe_x", "probe_y", "energy"))


def test_the_default_method_of_the_ported_variant_is_exact(fmu_dir: Path) -> None:
    """The variant with ports (build.systems' PORTED) at its defaults steps with exact too, and
    a new port linearization (a new core) each step runs."""
    from georotor.build.systems import BEARINGS, PORTED

    for u in unzip_session(fmu_dir, PORTED):
        with u.instance() as inst:
            inst.init(Omega=400.0, unbalance_me=1e-3,
                      **{f"port{p}_k{ij}": b[f"K{ij}"] for p, b in enumerate(BEARINGS, start=1)
                         for ij in ("xx", "xy", "yx", "yy")})
            assert inst.get("resolved_method") == ["exact"]
            for k in range(3):
                for p, b in enumerate(BEARINGS, start=1):
                    inst.set(**{f"port{p}_k{ij}": b[f"K{ij}"] * (1 + 1e-3 * k)
                                for ij in ("xx", "xy", "yx", "yy")})
                inst.slave.doStep(k * 1e-3, 1e-3)
            assert all(math.isfinite(x) for x in inst.get("port1_x", "port2_y", "energy"))


def test_resolve_method_above_the_dense_size_takes_midpoint() -> None:
    """Above sparse.DENSE_MAX_STATES states midpoint loops sparse substeps and one dense
    exponential is no longer of its cost, and runup-4 (dense operators) refuses the model:
    auto takes midpoint there (runup-midpoint in drive mode), exact and runup-4 up to it."""
    from georotor.rotor.fe import AUTO, resolve_method
    from georotor.rotor.sparse import DENSE_MAX_STATES

    edge = DENSE_MAX_STATES // 2  # dofs: 2 ndof states
    assert resolve_method(AUTO, ndof=edge) == "exact"
    assert resolve_method(AUTO, ndof=edge + 1) == "midpoint"
    assert resolve_method(AUTO, drive=True, ndof=edge) == "runup-4"
    assert resolve_method(AUTO, drive=True, ndof=edge + 1) == "midpoint"
    assert resolve_method(AUTO, shaft="torque", ndof=edge) == "midpoint"
    assert fedata.work_matrices(AUTO, edge) == fedata.work_matrices("exact", edge)
    assert fedata.work_matrices(AUTO, edge + 1) == fedata.work_matrices("midpoint", edge + 1)
    assert fedata.work_matrices(AUTO, edge, drive=True) == fedata.work_matrices(
        "runup-4", edge, drive=True)
    assert fedata.work_matrices(AUTO, edge + 1, drive=True) == fedata.work_matrices(
        "midpoint", edge + 1, drive=True)


# --- natural frequencies from the free response ------------------------------------------
def matrix_pencil(Y: np.ndarray, dt: float, order: int) -> np.ndarray:
    """Continuous eigenvalues lambda of a sum of damped exponentials sampled at dt (Hua and
    Sarkar's matrix pencil, all channels of Y (nt, nc) stacked, SVD truncated to ``order``)."""
    nt, nc = Y.shape
    L = nt // 2
    H0 = np.vstack([np.array([Y[i:i + L, c] for i in range(nt - L)]) for c in range(nc)])
    H1 = np.vstack([np.array([Y[i + 1:i + L + 1, c] for i in range(nt - L)]) for c in range(nc)])
    U, s, Vt = np.linalg.svd(H0, full_matrices=False)
    U, s, Vt = U[:, :order], s[:order], Vt[:order]
    z = np.linalg.eigvals((U.T @ H1 @ Vt.T) / s[None, :])
    return np.log(z.astype(complex)) / dt


# (release force [N], record length [s], sampling = communication step [s]): 600 samples,
# about 3-4 periods of the first mode pair's beat; h = H / 10 keeps midpoint's frequency error
# (omega h)^2 / 12 below 1e-6.
FREE = {"rotor_example": (100.0, 0.3, 5e-4), "rotor_example_with_damping": (100.0, 0.3, 5e-4),
        "compressor_example": (1000.0, 0.06, 1e-4)}


@pytest.mark.parametrize("name", fedata.BUNDLED)
def test_free_response_frequencies_equal_ross_run_modal(ferotor: InProcess, name: str) -> None:
    """Released from static deflections in x and in y at the probe node (no unbalance), the FMU's
    probe signals (4 channels) contain the first two modes at speed at ROSS's run_modal wn and wd
    to 0.1 % (measured with a 24-term matrix pencil: 1.9e-6, 7.4e-6, 1.8e-5)."""
    ref = REF[name]
    W = ref["export_speed"]
    probe = ref["unbalance_response"]["probe_node"]
    F, T, H = FREE[name]
    chans = []
    for rel in ({"release_Fx": F}, {"release_Fy": F}):
        with ferotor.instance() as inst:
            inst.init(model=name, Omega=W, method="midpoint", h=H / 10, probe_node=probe,
                      force_node=probe, unbalance_me=0.0, **rel)
            chans.append(run(inst, H, int(round(T / H))))
    Y = np.hstack(chans)
    lam = matrix_pencil(Y / np.abs(Y).max(axis=0), H, 24)
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(lam.imag)][:2]  # the two lowest damped frequencies
    rm = ref["modal"]["frozen"][repr(W)]
    np.testing.assert_allclose(np.abs(lam), rm["wn"][:2], rtol=1e-3)
    np.testing.assert_allclose(lam.imag, rm["wd"][:2], rtol=1e-3)


# --- steady unbalance response ------------------------------------------------------------
def steady_amplitude(inst, W: float, H: float, t_settle: float, periods: int) -> np.ndarray:
    """Complex amplitudes (x, y) of the probe at frequency W: least squares fit of
    Re(X e^{iWt}) over ``periods`` periods after t_settle."""
    n0 = int(round(t_settle / H))
    inst.run(H, n0, names=("probe_x",))
    n = int(round(periods * 2 * math.pi / W / H))
    Y = np.asarray(inst.run(H, n, t0=n0 * H, names=("probe_x", "probe_y")))
    t = (n0 + 1 + np.arange(n)) * H
    A = np.column_stack([np.cos(W * t), -np.sin(W * t)])
    c, *_ = np.linalg.lstsq(A, Y, rcond=None)
    return c[0] + 1j * c[1]


# (model, speed [rad/s]); the near-critical speeds are ROSS's run_critical_speed values used in
# ross_reference.json (181.36: first critical of rotor_example_with_damping; 1053.18: the
# compressor's), the others below and above. Settling: the slowest transient decays as
# exp(-1.07 t) (with_damping, ROSS's first eigenvalue), so after 9 s it is below 1e-4 of its
# start; the compressor's (zeta >= 0.1, Re lambda <= -106) after 0.3 s below 1e-13.
STEADY = [("rotor_example_with_damping", 100.0), ("rotor_example_with_damping", 181.3613618102382),
          ("rotor_example_with_damping", 400.0), ("compressor_example", 600.0),
          ("compressor_example", 1053.1791283562995), ("compressor_example", 1150.0)]


@pytest.mark.parametrize("name,W", STEADY)
def test_steady_unbalance_amplitude_equals_harmonic_solution(ferotor: InProcess, models,
                                                             name: str, W: float) -> None:
    """The FMU's probe amplitude after the transient equals |X| of (K(W) - W^2 M + i W (C(W) +
    W G)) X = F to 0.5 % (midpoint, h = 2.5e-5: its error (W h)^2/12-like, amplified near the
    critical speed by 1/(2 zeta); measured amplitude 1.2e-6 .. 3.2e-4, phase <= 5.8e-4 rad).
    K(W), C(W): the compressor's bearings and seals at W (FEModel.at), which the FMU uses at
    its Omega."""
    m = models[name].at(W)[0]
    u = REF[name]["unbalance_response"]
    probe, unb = u["probe_node"], u["unbalance_node"]
    X = m.harmonic_response(W, m.unbalance_phasor(unb, 1e-3, 0.0, W))
    X = X[[m.dof(probe, 0), m.dof(probe, 1)]]
    H, settle = (1e-3, 9.0) if name == "rotor_example_with_damping" else (2e-4, 0.3)
    with ferotor.instance() as inst:
        inst.init(model=name, Omega=W, method="midpoint", h=2.5e-5, probe_node=probe,
                  unbalance_node=unb, force_node=probe, unbalance_me=1e-3)
        Xs = steady_amplitude(inst, W, H, settle, 10 if W < 500 else 20)
    np.testing.assert_allclose(np.abs(Xs), np.abs(X), rtol=5e-3)
    np.testing.assert_allclose(np.angle(Xs / X), 0.0, atol=5e-3)  # the phase too [rad]


def test_modal_strang_converges_to_the_full_response(ferotor: InProcess, models) -> None:
    """modal-strang's steady amplitude tends to the full model's harmonic solution as the number
    of modes grows (rotor_example_with_damping at 300 rad/s; measured 8.2e-3, 2.0e-3, 1.4e-5 for
    4, 8, 16 modes): the truncation error dominates and falls with r."""
    name, W = "rotor_example_with_damping", 300.0
    m = models[name]
    u = REF[name]["unbalance_response"]
    probe, unb = u["probe_node"], u["unbalance_node"]
    X = m.harmonic_response(W, m.unbalance_phasor(unb, 1e-3, 0.0, W))
    X = X[[m.dof(probe, 0), m.dof(probe, 1)]]
    errs = []
    for r in (4, 8, 16):
        with ferotor.instance() as inst:
            inst.init(model=name, Omega=W, method="modal-strang", modes=r, h=2.5e-5,
                      probe_node=probe, unbalance_node=unb, unbalance_me=1e-3)
            Xs = steady_amplitude(inst, W, 1e-3, 9.0, 10)
        errs.append(float(np.abs(Xs - X).max() / np.abs(X).max()))
    assert errs[0] > errs[1] > errs[2], errs
    assert errs[2] < 5e-3


# --- energy, bearing reactions ---------------------------------------------------------------
@pytest.mark.parametrize("method,h,bound", [("midpoint", 1e-4, 1e-11),
                                            ("gyro-strang", 1.0 / 51948.0, 1e-3),
                                            ("modal-strang", 1e-4, 1e-11)])
def test_energy_output_conserved_without_damping(ferotor: InProcess, method: str, h: float,
                                                 bound: float) -> None:
    """rotor_example (C = 0) released from a static load, no unbalance: the energy output stays
    at its start value (the bounds and measured values are those of tests/test_fe.py's
    in-process test: midpoint and modal-strang round-off, gyro-strang a bounded O((omega h)^2)
    oscillation without drift)."""
    with ferotor.instance() as inst:
        inst.init(method=method, h=h, unbalance_me=0.0, release_Fx=100.0, release_Fy=50.0,
                  modes=12)
        E = run(inst, 1e-4, 2000, names=("energy",))[:, 0]
    rel = np.abs(E / E[0] - 1)
    assert E[0] > 0 and rel.max() < bound
    if method == "gyro-strang":
        assert rel[1000:].max() < 1.5 * rel[:1000].max()


@pytest.mark.parametrize("name", ["rotor_example", "compressor_example"])
def test_bearing_reactions_balance_a_static_load(ferotor: InProcess, models, name: str) -> None:
    """At rest in the static deflection under (Fx, Fy) the supports carry the load: the sum of
    all bearing and seal reactions is -F (the shaft's own elastic forces sum to zero: rigid
    translation is in the null space of K_shaft); for rotor_example (two bearings, nothing
    else) bearing1 + bearing2 = support. Relative 1e-8 (measured 1e-14 .. 2e-13)."""
    m = models[name]
    Fx, Fy = 120.0, -45.0
    with ferotor.instance() as inst:
        inst.init(model=name, Omega=m.speed, unbalance_me=0.0, force_node=m.n_nodes // 2,
                  release_Fx=Fx, release_Fy=Fy)
        r = dict(zip(REACTIONS, inst.get(*REACTIONS)))
        nodes = inst.get("bearing1_node", "bearing2_node")
    np.testing.assert_allclose([r["support_Fx"], r["support_Fy"]], [-Fx, -Fy], rtol=1e-8)
    main = m.bearing_elements()
    assert nodes == [int(m.bearing_nodes[i]) for i in main[:2]]
    if name == "rotor_example":
        assert nodes == [0, 6]
        np.testing.assert_allclose(r["bearing1_Fx"] + r["bearing2_Fx"], -Fx, rtol=1e-8)
        np.testing.assert_allclose(r["bearing1_Fy"] + r["bearing2_Fy"], -Fy, rtol=1e-8)


def test_drive_inputs_reproduce_the_internal_unbalance(ferotor: InProcess) -> None:
    """drive = true with phi = W t, phi_dot = W (exact for constant speed) gives the internal
    unbalance's response to rounding (midpoint: the run-up scheme at constant speed is it)."""
    W, H, n = 500.0, 1e-3, 50
    with ferotor.instance() as a:
        a.init(method="midpoint")
        ya = run(a, H, n)
    with ferotor.instance() as b:
        b.init(drive=True, method="midpoint")
        rows = []
        for k in range(n):
            b.set(phi=W * k * H, phi_dot=W)
            b.slave.doStep(k * H, H)
            rows.append(b.get("probe_x", "probe_y"))
    np.testing.assert_allclose(np.asarray(rows), ya[1:], rtol=0, atol=1e-12 * np.abs(ya).max())


@pytest.mark.parametrize("method", ["midpoint", "exact"])
def test_state_save_restore_and_serialize_are_bit_identical(ferotor: InProcess,
                                                            method: str) -> None:
    with ferotor.instance() as inst:
        inst.init(model="compressor_example", Omega=1047.2, probe_node=28, unbalance_node=29,
                  force_node=28, method=method)
        run(inst, 1e-4, 20)
        state = inst.slave.getFMUstate()
        blob = inst.slave.serializeFMUstate(state)
        a = inst.run(1e-4, 20, t0=20e-4, names=("probe_x", "probe_y", "energy"))
        inst.slave.setFMUstate(state)
        b = inst.run(1e-4, 20, t0=20e-4, names=("probe_x", "probe_y", "energy"))
        inst.slave.freeFMUstate(state)
    assert a == b
    with ferotor.instance() as fresh:
        fresh.init(method=method)
        s2 = fresh.slave.deSerializeFMUstate(blob)
        fresh.slave.setFMUstate(s2)
        c = fresh.run(1e-4, 20, t0=20e-4, names=("probe_x", "probe_y", "energy"))
    assert c == a


# --- bad input ----------------------------------------------------------------------------
def _npz(tmp: Path, name: str, **change) -> str:
    m = fedata.load("rotor_example")
    d = {"M": m.M, "K": m.K, "C": m.C, "G": m.G, "dofs_per_node": np.int64(4),
         "node_positions": m.node_positions}
    d.update(change)
    for k in [k for k, v in d.items() if v is None]:
        d.pop(k)
    np.savez(tmp / name, **d)
    return str(tmp / name)


def _bad_cases(tmp: Path) -> list[tuple[dict, tuple[str, ...]]]:
    m = fedata.load("rotor_example")
    skewed = m.M.copy()
    skewed[0, 1] += 1.0
    (tmp / "junk.npz").write_bytes(b"not an archive")
    return [
        ({"model": str(tmp / "missing.npz")}, ("model", "not found")),
        ({"model": "no_such_model"}, ("no bundled model", "rotor_example")),
        ({"model": str(tmp / "junk.npz")}, ("not a readable .npz",)),
        ({"model": _npz(tmp, "nok.npz", K=None)}, ("lacks the key(s) K",)),
        ({"model": _npz(tmp, "asym.npz", M=skewed)}, ("model['M']", "symmetric")),
        ({"model": _npz(tmp, "shape.npz", G=np.zeros((27, 27)))}, ("model['G']", "(28, 28)")),
        ({"model": _npz(tmp, "pickle.npz", C=np.array([{"a": 1}], dtype=object))},
         ("model['C']", "refused", "never unpickled")),
        ({"probe_node": 7}, ("probe_node", "out of range", "0..6")),
        ({"force_node": 99}, ("force_node", "0..6")),
        ({"method": "modal-strang", "modes": 40}, ("modes", "1..28")),
        ({"method": "gyro-strang"}, ("stability limit", "h must be below 3.85")),
    ]


def test_bad_input_gives_fmi2error_and_a_message(ferotor: InProcess, tmp_path: Path) -> None:
    """Each bad model file or parameter: fmi2ExitInitializationMode returns fmi2Error with a log
    message naming the key or variable and what is allowed; the host goes on."""
    for values, match in _bad_cases(tmp_path):
        with ferotor.instance() as inst:
            inst.slave.setupExperiment(startTime=0.0)
            inst.slave.enterInitializationMode()
            inst.set(**values)
            inst.refused(inst.slave.exitInitializationMode, match=match)
    with ferotor.instance() as inst:  # set-time checks
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.refused(inst.slave.setString, [ferotor.vars["method"].valueReference], ["nope"],
                     match=("unknown method 'nope'", "auto", "exact", "modal-strang",
                            "runup-4"))
        inst.refused(inst.slave.setInteger, [ferotor.vars["probe_node"].valueReference], [-2],
                     match="probe_node")
        inst.refused(inst.slave.setReal, [ferotor.vars["unbalance_me"].valueReference], [-1.0],
                     match="unbalance_me")
