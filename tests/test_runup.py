"""Run-ups and coast-downs of FE rotors (FERotor.fmu, drive = true; georotor.rotor.runup).

Against independent references: scipy's DOP853 on the run-up equation read straight from the
.npz (models/fe/runup_reference.py), ROSS 2.3.0's own run-up (stored in
models/fe/ross_reference.json, and live where ROSS is installed), today's midpoint at constant
speed, the discrete energy balance computed from the states alone, and the mirror symmetry of
reverse rotation. Bad input: a speed outside the coefficient grid (warned once, or refused), a
model without Ksdt.
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from fmuhelp import InProcess, in_process_session, unzip_session

from georotor.errors import GeorotorError
from georotor.rotor import fedata
from georotor.rotor.fe import FERotorModel
from georotor.rotor.runup import Pencil, RunupModel, SpeedPieces, make_pencil

ROOT = Path(__file__).resolve().parent.parent
FE_DIR = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models"
REF = json.loads((ROOT / "models" / "fe" / "ross_reference.json").read_text())["models"]


def _module(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # (a dataclass looks its module up)
    spec.loader.exec_module(mod)
    return mod


RR = _module(ROOT / "models" / "fe" / "runup_reference.py", "runup_reference")


@pytest.fixture(scope="module")
def ferotor():
    yield from in_process_session("FERotor")


def drive_run(inst, ramp, H: float, n: int, names=("probe_x", "probe_y")) -> np.ndarray:
    """n steps of H from t = 0 with the shaft inputs of ``ramp`` at each step's start (what
    SpeedProfile.fmu hands over): the outputs after each step."""
    rows = []
    for k in range(n):
        phi, W, a = ramp.state(k * H)
        inst.set(phi=phi, phi_dot=W, phi_ddot=a)
        inst.slave.doStep(k * H, H)
        rows.append(inst.get(*names))
    return np.asarray(rows)


# --- against DOP853 on the run-up equation ---------------------------------------------------
# rotor_example (undamped, 28 dofs) from rest through its first critical speeds (91.8 and
# 96.3 rad/s): 0 -> 150 rad/s in 0.2 s (W' = 750 rad/s^2), 1e-3 kg m at node 2, probe node 3.
SHORT = RR.Ramp((0.0, 0.2), (0.0, 150.0))
H_SHORT, N_SHORT = 1e-4, 2000


@pytest.fixture(scope="module")
def short_reference() -> np.ndarray:
    t = np.arange(N_SHORT + 1) * H_SHORT
    r = RR.reference(FE_DIR / "rotor_example.npz", SHORT, t, unbalance=2, rtol=1e-11)
    return r["q"][1:, 12:14]  # probe node 3: dofs 12, 13


def test_the_built_fmu_against_dop853(fmu_dir: Path, short_reference) -> None:
    """The same run-up through the built FERotor.fmu (fmpy, the C layer): the FMU's probe
    response equals DOP853's to the scheme's error (as in-process: 2.0e-4, measured 1.2e-4)."""
    for fmu in unzip_session(fmu_dir, "FERotor"):
        with fmu.instance() as inst:
            inst.init(model="rotor_example", method="midpoint", drive=True, h=1e-4,
                      unbalance_me=1e-3)
            y = drive_run(inst, SHORT, H_SHORT, N_SHORT)
    err = float(np.abs(y - short_reference).max() / np.abs(short_reference).max())
    assert err < 2e-4, err


def test_runup_against_dop853_and_second_order(ferotor: InProcess, short_reference) -> None:
    """The FMU's probe response equals DOP853's (rtol 1e-11) to the scheme's error, which is
    second order: 2.0e-4 of the peak at h = 1e-4 (measured 1.2e-4: the midpoint rule's phase
    error (omega h)^2 / 12 on the response's highest frequencies), and halving h divides it by
    4 (+-10 %)."""
    errs = []
    for h in (1e-4, 5e-5):
        with ferotor.instance() as inst:
            inst.init(model="rotor_example", method="midpoint", drive=True, h=h,
                      unbalance_me=1e-3)
            y = drive_run(inst, SHORT, H_SHORT, N_SHORT)
        errs.append(float(np.abs(y - short_reference).max() / np.abs(short_reference).max()))
    assert errs[0] < 2e-4, errs
    assert 3.6 < errs[0] / errs[1] < 4.4, errs


# --- the exact solve for every speed --------------------------------------------------------
@pytest.mark.parametrize("name", fedata.BUNDLED)
def test_the_pencil_solve_is_exact_for_every_speed(name: str) -> None:
    """S(W)^-1 b from one decomposition per grid interval equals a dense LU solve of
    S(W) = M + h/2 (C(W) + W G) + h^2/4 K(W) at speeds across and beyond each interval
    (relative 1e-11; the banded LU path: test_pencil_and_banded_paths_are_the_same_map)."""
    fe = fedata.load(name)
    pc = SpeedPieces(fe)
    h = 1e-4
    rng = np.random.default_rng(1)
    b = rng.standard_normal(fe.ndof)
    grid = pc.grid if pc.grid.size else np.array([0.0, 1000.0])
    for j in range(pc.count):
        Kb, Ks, Cb, Cs = pc.piece(j)
        S0 = fe.M + 0.5 * h * Cb + 0.25 * h * h * Kb
        B = 0.5 * h * (fe.G + Cs) + 0.25 * h * h * Ks
        pl = make_pencil(S0, B, h)
        assert isinstance(pl, Pencil) and pl.cond < 1e3, (j, None if pl is None else pl.cond)
        lo = grid[max(j - 1, 0)] if pc.count > 1 else -grid[-1]
        hi = grid[min(j, len(grid) - 1)] if pc.count > 1 else grid[-1]
        for W in (lo, 0.5 * (lo + hi), hi, -300.0, 3000.0):
            K, C = pc.K(W), pc.C(W)
            exact = np.linalg.solve(fe.M + 0.5 * h * (C + W * fe.G) + 0.25 * h * h * K, b)
            S = S0 + W * B  # (the pencil of interval j, wherever W is)
            exact = np.linalg.solve(S, b)
            got = pl.solve(W, b)
            assert np.abs(got - exact).max() <= 1e-11 * np.abs(exact).max(), (j, W)


def _runup_model(name: str, solver: str | None = None, h: float = 1e-4) -> RunupModel:
    fe = fedata.load(name)
    u, p = fe.defaults["unbalance_node"], fe.defaults["probe_node"]
    return FERotorModel(fe, 0.0, "midpoint", h, probe_node=p, unbalance_node=u,
                        unbalance_me=1e-3, drive=True, W0=0.0).core if solver is None else \
        RunupModel(FERotorModel(fe, 0.0, probe_node=p, unbalance_node=u).system,
                   SpeedPieces(fe), fe.Ksdt, h, (fe.dof(u, 0), fe.dof(u, 1)),
                   (fe.dof(p, 0), fe.dof(p, 1)), 1e-3, 0.0, solver=solver)


@pytest.mark.parametrize("name,W0,W1", [("rotor_example_with_damping", 150.0, 250.0),
                                        ("compressor_example", 900.0, 1100.0)])
def test_pencil_and_banded_paths_are_the_same_map(name: str, W0: float, W1: float) -> None:
    """The two solvers of a substep (the pencil's products, the banded LU every substep) give
    the same run-up to rounding (relative 1e-10 over 300 steps, across the compressor's grid
    speeds)."""
    ramp = RR.Ramp((0.0, 0.03), (W0, W1))
    out = []
    for solver in ("pencil", "banded"):
        m = _runup_model(name, solver)
        for k in range(300):
            m.advance(1e-4, None, *ramp.state(k * 1e-4))
        out.append(m.x.copy())
    assert np.abs(out[0] - out[1]).max() <= 1e-10 * np.abs(out[1]).max()


# --- at constant speed: today's midpoint -------------------------------------------------------
@pytest.mark.parametrize("name,W", [("rotor_example", 500.0), ("rotor_example_with_damping", 181.0),
                                    ("compressor_example", 1000.0)])
@pytest.mark.parametrize("H", [1e-4, 3e-4])
def test_at_constant_speed_the_runup_is_todays_midpoint(name: str, W: float, H: float) -> None:
    """drive = true with phi_dot = W, phi_ddot = 0 is the implicit midpoint of drive = false at
    Omega = W (K(W), C(W) too; MidpointModel's dense composed map or sparse substeps): the
    same map, so the same states to rounding over 300 steps (relative 1e-9: two computations
    of one map, each rounding about cond(S) eps a substep; measured 1e-13 .. 1.1e-11). H = 3 h
    takes three substeps a step."""
    fe = fedata.load(name)
    kw = dict(unbalance_me=1e-3, h=1e-4)
    const = FERotorModel(fe, W, "midpoint", **kw)
    run = FERotorModel(fe, W, "midpoint", drive=True, W0=W, **kw)
    for k in range(300):
        const.advance(H)
        run.advance(H, None, W * k * H, W, 0.0)
    a, b = const.core.x, run.core.x
    assert np.abs(a - b).max() <= 1e-9 * np.abs(a).max()
    assert run.energy() == pytest.approx(const.energy(), rel=1e-8)


# --- the discrete energy balance ---------------------------------------------------------------
def _balance(fe: fedata.FEModel, states: list[np.ndarray], ramp, h: float, unb: int,
             me: float) -> tuple[np.ndarray, dict[str, float]]:
    """Per substep (one a step), from the states alone (module doc of georotor.rotor.runup):
    dE - (work_F - dissipated - circulatory + kicks + parametric); and the sums of the terms."""
    n = fe.ndof
    Minv = np.linalg.inv(fe.M)
    Ks = fe.Ksdt
    pc = SpeedPieces(fe)

    def sym(A):
        return 0.5 * (A + A.T)

    def E(x, W):
        q, p = x[:n], x[n:]
        return 0.5 * p @ Minv @ p + 0.5 * q @ sym(pc.K(W)) @ q

    res, sums = [], dict(work=0.0, dissipated=0.0, circulatory=0.0, kicks=0.0, parametric=0.0)
    for k in range(len(states) - 1):
        x0, x1 = states[k], states[k + 1]
        q0, p0, q1, p1 = x0[:n], x0[n:], x1[:n], x1[n:]
        phi, Wn, a = ramp.state(k * h)
        tm = 0.5 * h
        Wm, W1 = Wn + a * tm, Wn + a * h
        ang = phi + Wn * tm + 0.5 * a * tm * tm
        F = np.zeros(n)
        F[fe.dof(unb, 0)] = me * (Wm * Wm * math.cos(ang) + a * math.sin(ang))
        F[fe.dof(unb, 1)] = me * (Wm * Wm * math.sin(ang) - a * math.cos(ang))
        vm, qm = (q1 - q0) / h, 0.5 * (q0 + q1)
        K, C = pc.K(Wm), pc.C(Wm)
        sig = 0.5 * h * a
        pa = p0 - sig * Ks @ q0  # after the first half kick
        pb = p1 + sig * Ks @ q1  # before the second
        terms = dict(
            work=h * vm @ F,
            dissipated=h * vm @ sym(C) @ vm,
            circulatory=h * vm @ (0.5 * (K - K.T)) @ qm,
            kicks=(pa - p0) @ Minv @ (0.5 * (pa + p0)) + (p1 - pb) @ Minv @ (0.5 * (p1 + pb)),
            parametric=0.5 * q0 @ sym(K - pc.K(Wn)) @ q0 + 0.5 * q1 @ sym(pc.K(W1) - K) @ q1)
        for key, v in terms.items():
            sums[key] += float(v)
        dE = E(x1, W1) - E(x0, Wn)
        res.append(dE - (terms["work"] - terms["dissipated"] - terms["circulatory"]
                         + terms["kicks"] + terms["parametric"]))
    return np.asarray(res), sums


@pytest.mark.parametrize("name,ramp,n", [
    ("rotor_example", RR.Ramp((0.0, 0.2), (0.0, 150.0)), 2000),  # undamped, through 92/96
    ("compressor_example", RR.Ramp((0.0, 0.02), (1020.0, 1080.0)), 200),  # all terms, 1 grid speed
])
def test_the_discrete_energy_balance_holds_term_by_term(name: str, ramp, n: int) -> None:
    """E(x_n+1; W_n+1) - E(x_n; W_n) equals the work of the unbalance, minus the dissipated
    and the circulatory work, plus the W' Ksdt kicks' work and the dK/dW term, every step:
    residual below 1e-11 of the largest energy a step and over the run (measured 8.6e-15 ..
    3.1e-13 a step: rounding of E). The gyroscopic term does no work. The W' Ksdt term is not zero
    during a run-up: "change of energy = work minus damping" alone would be off by it."""
    fe = fedata.load(name)
    h = 1e-4
    m = FERotorModel(fe, 0.0, "midpoint", h, unbalance_me=1e-3, drive=True,
                     W0=ramp.state(0.0)[1])
    states = [m.core.x.copy()]
    for k in range(n):
        m.advance(h, None, *ramp.state(k * h))
        states.append(m.core.x.copy())
    res, sums = _balance(fe, states, ramp, h, fe.defaults["unbalance_node"], 1e-3)
    Emax = max(float(m.system.energy(x)) for x in states)
    assert np.abs(res).max() <= 1e-11 * Emax, np.abs(res).max() / Emax
    assert abs(res.sum()) <= 1e-11 * Emax
    assert abs(sums["kicks"]) > 1e4 * np.abs(res).max()  # the Ksdt work is there
    if name == "rotor_example":  # undamped, symmetric constant K: work and kicks only
        assert sums["dissipated"] == sums["circulatory"] == sums["parametric"] == 0.0
    else:
        assert min(abs(sums[k]) for k in ("dissipated", "circulatory", "parametric")) > 0


# --- reverse rotation ---------------------------------------------------------------------
def test_reverse_rotation_mirrors_the_response(ferotor: InProcess) -> None:
    """A negative phi_dot is allowed: rotor_example's bearings are isotropic, so spinning it
    the other way (phi -> -phi, W -> -W, W' -> -W') mirrors the response in y (x equal, y
    negated) to rounding."""
    ramp = RR.Ramp((0.0, 0.05), (0.0, 150.0))
    out = []
    for sign in (1.0, -1.0):
        with ferotor.instance() as inst:
            inst.init(model="rotor_example", method="midpoint", drive=True, unbalance_me=1e-3)
            rows = []
            for k in range(500):
                phi, W, a = ramp.state(k * 1e-4)
                inst.set(phi=sign * phi, phi_dot=sign * W, phi_ddot=sign * a)
                inst.slave.doStep(k * 1e-4, 1e-4)
                rows.append(inst.get("probe_x", "probe_y"))
            out.append(np.asarray(rows))
    scale = np.abs(out[0]).max()
    assert scale > 0
    np.testing.assert_allclose(out[1][:, 0], out[0][:, 0], rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(out[1][:, 1], -out[0][:, 1], rtol=0, atol=1e-12 * scale)


# --- FMU state, undo ------------------------------------------------------------------------
def test_a_runup_state_continues_bit_identically(ferotor: InProcess) -> None:
    ramp = RR.Ramp((0.0, 0.1), (900.0, 1100.0))  # the compressor, across its grid speeds
    with ferotor.instance() as inst:
        inst.init(model="compressor_example", method="midpoint", drive=True, unbalance_me=1e-3,
                  phi_dot=ramp.state(0.0)[1])
        for k in range(20):
            inst.set(**dict(zip(("phi", "phi_dot", "phi_ddot"), ramp.state(k * 1e-4))))
            inst.slave.doStep(k * 1e-4, 1e-4)
        state = inst.slave.getFMUstate()
        blob = inst.slave.serializeFMUstate(state)

        def go():
            rows = []
            for k in range(20, 40):
                inst.set(**dict(zip(("phi", "phi_dot", "phi_ddot"), ramp.state(k * 1e-4))))
                inst.slave.doStep(k * 1e-4, 1e-4)
                rows.append(inst.get("probe_x", "probe_y", "energy", "support_Fx"))
            return rows

        a = go()
        inst.slave.setFMUstate(state)
        assert go() == a
        s2 = inst.slave.deSerializeFMUstate(blob)
        inst.slave.setFMUstate(s2)
        assert go() == a


# --- bad input ----------------------------------------------------------------------------
def test_a_model_without_ksdt_refuses_an_acceleration(ferotor: InProcess, tmp_path: Path
                                                      ) -> None:
    """fmi2Error naming phi_ddot and the missing Ksdt; at constant speed it runs."""
    fe = fedata.load("rotor_example")
    path = tmp_path / "noksdt.npz"
    np.savez(path, M=fe.M, K=fe.K, C=fe.C, G=fe.G, dofs_per_node=4,
             node_positions=fe.node_positions, probe_node=3, unbalance_node=2)
    with ferotor.instance() as inst:
        inst.init(model=str(path), method="midpoint", drive=True, unbalance_me=1e-3)
        inst.set(phi=0.0, phi_dot=100.0, phi_ddot=0.0)
        inst.slave.doStep(0.0, 1e-4)  # constant speed: no Ksdt needed
        inst.set(phi_ddot=500.0)
        inst.refused(inst.slave.doStep, 1e-4, 1e-4, match=("phi_ddot", "Ksdt", "not have"))
        inst.set(phi_ddot=0.0)
        inst.slave.doStep(1e-4, 1e-4)  # the instance goes on


def test_a_speed_outside_the_grid_warns_once_or_is_refused(ferotor: InProcess) -> None:
    """The compressor's coefficients are tabulated over 418.9 .. 1151.9 rad/s: a coast-down
    below it holds the end values with one warning; outside_grid = 'error' refuses the step
    (fmi2Error naming phi_dot and the grid) and leaves the instance as it was; at constant
    speed the same at initialization."""
    ramp = RR.Ramp((0.0, 0.01), (430.0, 400.0))  # leaves the grid at t = 0.0037 s
    with ferotor.instance() as inst:
        inst.init(model="compressor_example", method="midpoint", drive=True,
                  unbalance_me=1e-3, phi_dot=430.0)
        drive_run(inst, ramp, 1e-4, 100)
        warnings = [m for s, _, m in inst.log if s == 1]
        assert len(warnings) == 1 and "outside the model's bearing coefficient grid" in \
            warnings[0] and "418.879" in warnings[0], warnings
    with ferotor.instance() as inst:
        inst.init(model="compressor_example", method="midpoint", drive=True,
                  unbalance_me=1e-3, phi_dot=430.0, outside_grid="error")
        y = drive_run(inst, ramp, 1e-4, 37)  # inside the grid (down to 418.9 rad/s)
        before = inst.get("probe_x", "probe_y")
        phi, W, a = ramp.state(37e-4)
        inst.set(phi=phi, phi_dot=W, phi_ddot=a)
        inst.refused(inst.slave.doStep, 37e-4, 1e-4,
                     match=("phi_dot", "outside the model's bearing coefficient grid",
                            "418.879"))
        assert inst.get("probe_x", "probe_y") == before == list(y[-1])
    with ferotor.instance() as inst:
        inst.init(model="compressor_example", Omega=300.0)
        assert sum("outside the model's bearing coefficient grid" in m
                   for s, _, m in inst.log if s == 1) == 1
    with ferotor.instance() as inst:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(model="compressor_example", Omega=300.0, outside_grid="error")
        inst.refused(inst.slave.exitInitializationMode, match=("Omega", "418.879"))
    with ferotor.instance() as inst:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.refused(inst.slave.setString, [ferotor.vars["outside_grid"].valueReference],
                     ["ignore"], match=("outside_grid", "'hold'", "'error'"))


def test_drive_mode_takes_the_runup_scheme_only(ferotor: InProcess) -> None:
    with ferotor.instance() as inst:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(drive=True, method="gauss4")
        inst.refused(inst.slave.exitInitializationMode, match=("method", "drive = true",
                                                               "'midpoint'"))


def test_default_nodes_come_from_the_model_file(ferotor: InProcess, tmp_path: Path) -> None:
    """probe_node, unbalance_node = -1 (the start values): the file's own; force_node = -1: the
    probe's. A file without them: fmi2Error naming the parameter and the model's nodes."""
    for name in fedata.BUNDLED:
        d = fedata.load(name).defaults
        with ferotor.instance() as a, ferotor.instance() as b:
            a.init(model=name, Omega=REF[name]["export_speed"], unbalance_me=1e-3)
            b.init(model=name, Omega=REF[name]["export_speed"], unbalance_me=1e-3,
                   probe_node=d["probe_node"], unbalance_node=d["unbalance_node"],
                   force_node=d["probe_node"])
            names = ("probe_x", "probe_y", "support_Fx")
            assert a.run(1e-4, 5, names=names) == b.run(1e-4, 5, names=names)
        assert (d["unbalance_node"], d["probe_node"]) == (
            REF[name]["unbalance_response"]["unbalance_node"],
            REF[name]["unbalance_response"]["probe_node"])
    fe = fedata.load("rotor_example")
    path = tmp_path / "plain.npz"
    np.savez(path, M=fe.M, K=fe.K, C=fe.C, G=fe.G, dofs_per_node=4,
             node_positions=fe.node_positions)
    with ferotor.instance() as inst:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(model=str(path))
        inst.refused(inst.slave.exitInitializationMode,
                     match=("probe_node", "-1 takes the model file's own", "0..6"))
    with pytest.raises(GeorotorError, match="unbalance_node"):
        FERotorModel(fedata.load(path), 100.0, probe_node=3)
