"""The fourth-order run-up method runup-4 (georotor.rotor.runup_methods, issue 22), each
property against an independent reference: scipy's DOP853 at rtol 1e-12 on the monolithic
run-up equation read straight from the .npz (models/fe/runup_reference.py), the Pade (2,2)
map's closed form computed densely, the exact eigenvalues of the constant-speed system, the
states stepped back, the energy balance integrated from the states alone, and the DOP853
run-up stored with ROSS's in models/fe/ross_reference.json.

The small model: 2 nodes of 4 dofs (x, y, alpha, beta), random symmetric positive definite M
and K (eigenfrequencies about 60..2000 rad/s), a gyroscopic G on the tilts, a random Ksdt of
G's size, and C = 0 or a small symmetric positive semidefinite damping.
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from georotor.errors import GeorotorError
from georotor.rotor import fedata
from georotor.rotor.fe import FERotorModel
from georotor.rotor.runup import SpeedPieces
from georotor.rotor.runup_methods import (
    PADE22,
    PENCIL_AFTER,
    RUNUP_METHODS,
    HighOrderRunup,
    get_runup_method,
    make_runup,
)

ROOT = Path(__file__).resolve().parent.parent


def _module(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # (a dataclass looks its module up)
    spec.loader.exec_module(mod)
    return mod


RR = _module(ROOT / "models" / "fe" / "runup_reference.py", "runup_reference")
EPS = np.finfo(float).eps
# the higher-order rows, for the properties they share (runup-6's own: tests/test_runup_six.py)
HIGH = [m for m in RUNUP_METHODS if m != "runup-midpoint"]


def _small_npz(path: Path, damped: bool) -> Path:
    """The module doc's small model, written as a model file (the loader's and the reference's
    common input)."""
    rng = np.random.default_rng(22)
    n = 8
    Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    M = Q @ np.diag(rng.uniform(0.5, 2.0, n)) @ Q.T
    L = np.linalg.cholesky(M)
    # K = L diag(omega^2) L^T: the undamped frequencies at rest are omega
    P = np.linalg.qr(rng.standard_normal((n, n)))[0]
    omega = np.geomspace(60.0, 2000.0, n)
    K = L @ P @ np.diag(omega ** 2) @ P.T @ L.T
    G = np.zeros((n, n))
    for node in range(2):  # the tilts (alpha, beta) of each node: J_p W coupling
        a, b = 4 * node + 2, 4 * node + 3
        G[a, b], G[b, a] = 0.8, -0.8
    Ksdt = 0.8 * rng.standard_normal((n, n))
    C = np.zeros((n, n))
    if damped:
        R = rng.standard_normal((n, n))
        C = 0.02 * R @ R.T
    np.savez(path, M=M, K=K, C=C, G=G, Ksdt=Ksdt, dofs_per_node=4,
             node_positions=np.array([0.0, 0.5]))
    return path


# [rad/s]: the ramp 40 -> 90 meets four, each inside a substep (off the 0.05 rad/s lattice of
# the substeps' end speeds)
GRID = np.array([0.0, 55.037, 62.0713, 71.0481, 83.0291, 200.0])


def _grid_npz(path: Path) -> Path:
    """The damped small model with a bearing at each node whose coefficients are tabulated on
    GRID (kxx, kyy changing slope at every grid speed, cross-coupled kxy = -kyx, damping):
    K(W), C(W) piecewise linear with kinks, as a bearing table gives them."""
    _small_npz(path, True)
    d = dict(np.load(path))
    rng = np.random.default_rng(7)
    ng = len(GRID)
    Kg, Cg = np.zeros((2, ng, 2, 2)), np.zeros((2, ng, 2, 2))
    for b in range(2):
        k = 2e5 * (1 + 0.5 * rng.uniform(-1, 1, ng))  # slopes jump at every grid speed
        Kg[b, :, 0, 0], Kg[b, :, 1, 1] = k, 1.2 * k
        Kg[b, :, 0, 1], Kg[b, :, 1, 0] = 2e4 * rng.uniform(0, 1, ng), -2e4 * rng.uniform(0, 1, ng)
        Cg[b, :, 0, 0] = Cg[b, :, 1, 1] = 20.0 * (1 + 0.5 * rng.uniform(-1, 1, ng))
    nodes = np.array([0, 1])
    sel = [np.r_[4 * nd, 4 * nd + 1] for nd in nodes]
    K, C = d["K"].copy(), d["C"].copy()
    for b, ix in enumerate(sel):  # the file's K, C: the shaft plus the bearings at GRID[0]
        K[np.ix_(ix, ix)] += Kg[b, 0]
        C[np.ix_(ix, ix)] += Cg[b, 0]
    np.savez(path, **{**d, "K": K, "C": C, "K_shaft": d["K"], "C_shaft": d["C"],
                      "bearing_nodes": nodes, "bearing_K": Kg[:, 0].copy(),
                      "bearing_C": Cg[:, 0].copy(), "coef_speed_grid": GRID,
                      "bearing_K_grid": Kg, "bearing_C_grid": Cg})
    return path


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> dict:
    d = tmp_path_factory.mktemp("small")
    out = {k: _small_npz(d / f"{k}.npz", k == "damped") for k in ("undamped", "damped")}
    out["grid"] = _grid_npz(d / "grid.npz")
    return out


def _core(fe: fedata.FEModel, method: str, h: float, me: float = 1e-3, unb: int = 0,
          probe: int = 1, W0: float = 0.0):
    system = FERotorModel(fe, W0, probe_node=probe, unbalance_node=unb).system
    return make_runup(method, system, SpeedPieces(fe), fe.Ksdt, h, (fe.dof(unb, 0),
                      fe.dof(unb, 1)), (fe.dof(probe, 0), fe.dof(probe, 1)), me, W0=W0)


def _run(core, ramp, H: float, n: int, dofs, F=None) -> np.ndarray:
    rows = []
    for k in range(n):
        core.advance(H, F, *ramp.state(k * H))
        rows.append(core.x[list(dofs)].copy())
    return np.asarray(rows)


def test_the_table() -> None:
    """Each row names its order, nodes and factors; CF4's factor weights sum to the substep
    (consistency) and its nodes are the Gauss points; the Pade (2,2) partial fractions equal
    the rational function."""
    m = get_runup_method("runup-4")
    assert m.order == 4 and RUNUP_METHODS["runup-midpoint"].order == 2
    assert sum(map(sum, m.factors)) == pytest.approx(1.0, abs=1e-15)
    assert np.allclose(np.polynomial.legendre.leggauss(2)[0] / 2 + 0.5, m.nodes, atol=1e-15)
    for z in (0.3, -5.0 + 2j, 7j, -1e4):
        exact = (1 + z / 2 + z * z / 12) / (1 - z / 2 + z * z / 12)
        assert abs(PADE22(z) - exact) <= 1e-14 * abs(exact)


@pytest.mark.parametrize("name", ["rotor_example_with_damping", "compressor_example"])
def test_the_complex_pencil_solve_is_exact_for_every_speed(name: str) -> None:
    """S_tau(W)^-1 b from one complex eigen-decomposition per (tau, a, interval) equals a dense
    LU solve of S0 + W B (relative 1e-10) at speeds across and beyond the interval, for the
    Pade (2,2) pole's tau = (h/2)/c at h = 1e-4 and a run-up's acceleration (the null space of
    B, G's and the slopes' zero rows, taken apart)."""
    from georotor.rotor.runup_methods import make_complex_pencil

    fe = fedata.load(name)
    pc = SpeedPieces(fe)
    tau = 0.5e-4 / PADE22.poles[0]
    rng = np.random.default_rng(2)
    b = rng.standard_normal(fe.ndof) + 1j * rng.standard_normal(fe.ndof)
    for j in sorted({0, pc.count // 2, pc.count - 1}):
        Kb, Ks, Cb, Cs = pc.piece(j)
        S0 = fe.M + tau * Cb + tau * tau * (Kb + 500.0 * fe.Ksdt)
        B = tau * (fe.G + Cs) + tau * tau * Ks
        pl = make_complex_pencil(S0, B)
        assert pl is not None and pl.cond < 1e4, (j, None if pl is None else pl.cond)
        for W in (-300.0, 0.0, 150.0, 1000.0, 3000.0):
            exact = np.linalg.solve(S0 + W * B, b)
            assert np.abs(pl.solve(W, b) - exact).max() <= 1e-10 * np.abs(exact).max(), (j, W)


# --- (1) order 4 against DOP853 ------------------------------------------------------------
def _errors_against_dop853(path: Path, ref: dict | None = None) -> tuple[list[float],
                                                                         fedata.FEModel, dict]:
    """runup-4's probe errors (node 1, max / peak) at h = 2e-4 and 1e-4 over the ramp
    40 -> 90 rad/s in 0.1 s (unbalance at node 0), against DOP853 at rtol 1e-12 (``ref``: the
    reference made before); also the model and the reference."""
    ramp = RR.Ramp((0.0, 0.1), (40.0, 90.0))
    H, n = 2e-4, 500
    if ref is None:
        ref = RR.reference(path, ramp, np.arange(n + 1) * H, unbalance=0, rtol=1e-12,
                           atol_q=1e-20)
    fe = fedata.load(path)
    dofs = (fe.dof(1, 0), fe.dof(1, 1))
    want = ref["q"][1:][:, list(dofs)]
    errs = []
    for h in (2e-4, 1e-4):
        y = _run(_core(fe, "runup-4", h, W0=40.0), ramp, H, n, dofs)
        errs.append(float(np.abs(y - want).max() / np.abs(want).max()))
    return errs, fe, ref


def test_observed_order_is_four_against_dop853(small) -> None:
    """A run-up across the small model's first resonance (40 -> 90 rad/s in 0.1 s, constant
    acceleration 500 rad/s^2; the lowest undamped frequency is 60 rad/s) with the unbalance
    at node 0, probe node 1: the error against DOP853 (rtol 1e-12) falls by 2^4 (observed
    order log2(e_h / e_h/2) within 5 % of 4) from h = 2e-4 to 1e-4."""
    errs = _errors_against_dop853(small["undamped"])[0]
    order = math.log2(errs[0] / errs[1])
    assert abs(order - 4.0) <= 0.2, (errs, order)
    assert errs[1] < 1e-6, errs  # (well above DOP853's 1e-12: the order is the method's)


def test_across_grid_speeds_the_order_stays_four(small, monkeypatch) -> None:
    """The model with speed-tabulated bearings (K(W), C(W) kinked at four grid speeds inside
    the ramp 40 -> 90 rad/s, linear between): each substep is cut where W meets a grid speed,
    so every piece lies within one interval and the observed order against DOP853 (rtol
    1e-12, on K(W), C(W) interpolated from the file's tables) stays within 5 % of 4 from
    h = 2e-4 to 1e-4, and the error is below half of what the same steps make uncut (the
    substeps across a kink with the affine law of one interval); at constant speed no cut."""
    errs, fe, ref = _errors_against_dop853(small["grid"])
    assert np.array_equal(fe.speed_grid, GRID)
    order = math.log2(errs[0] / errs[1])
    assert abs(order - 4.0) <= 0.2, (errs, order)
    monkeypatch.setattr(HighOrderRunup, "crossings", lambda self, *args: [])
    uncut = _errors_against_dop853(small["grid"], ref)[0]
    assert errs[0] < 0.5 * uncut[0] and errs[1] < 0.5 * uncut[1], (errs, uncut)
    monkeypatch.undo()
    core = _core(fe, "runup-4", 1e-4, W0=40.0)
    assert core.crossings(0.0, 1e-3, 55.0, 500.0) == [pytest.approx(0.074e-3)]
    assert core.crossings(0.0, 1e-3, 60.0, 0.0) == []


# --- (2) constant speed, no damping or forcing: the Pade (2,2) map and the energy ------------
def _A(fe: fedata.FEModel, W: float) -> np.ndarray:
    """x' = A x in x = (q, p) at constant speed W (no forcing)."""
    Mi = np.linalg.inv(fe.M)
    n = fe.ndof
    return np.block([[np.zeros((n, n)), Mi], [-fe.K, -(fe.C + W * fe.G) @ Mi]])


@pytest.mark.parametrize("method", HIGH)
def test_at_constant_speed_the_step_is_the_composed_pade22_map_and_keeps_the_energy(
        small, method: str) -> None:
    """a = 0, C = 0, me = 0: one substep equals the product over the composition's stages g
    of R(g h A/2)^2, R(Z) = (I - Z/2 + Z^2/12)^-1 (I + Z/2 + Z^2/12) computed densely
    (relative 1e-12; runup-4: the one stage g = 1); over 3000 substeps the energy
    p^T M^-1 p / 2 + q^T K q / 2 is kept to rounding (relative 3000 * 1e3 eps a stage: each
    stage rounds about cond eps, cond of the pencil's T and of S below 1e3 here), while the
    step is far from the identity (h omega_max = 0.4)."""
    fe = fedata.load(small["undamped"])
    W, h = 300.0, 2e-4
    stages = get_runup_method(method).composition
    core = _core(fe, method, h, me=0.0, W0=W)
    rng = np.random.default_rng(3)
    x0 = rng.standard_normal(2 * fe.ndof) * np.r_[np.full(fe.ndof, 1e-3), np.ones(fe.ndof)]
    eye = np.eye(2 * fe.ndof)
    want = x0
    for g in stages:
        Z = 0.5 * g * h * _A(fe, W)
        R = np.linalg.solve(eye - Z / 2 + Z @ Z / 12, eye + Z / 2 + Z @ Z / 12)
        want = R @ R @ want
    core.reset(0.0, x0)
    core.advance(h, None, 0.0, W, 0.0)
    assert np.abs(core.x - want).max() <= 1e-12 * np.abs(want).max()
    assert np.abs(core.x - x0).max() > 1e-2 * np.abs(x0).max()

    def E(x: np.ndarray) -> float:
        q, p = x[: fe.ndof], x[fe.ndof:]
        return float(0.5 * p @ np.linalg.solve(fe.M, p) + 0.5 * q @ fe.K @ q)

    core.advance(3000 * h, None, 0.0, W, 0.0)
    assert abs(E(core.x) - E(x0)) <= 3000 * 1e3 * len(stages) * EPS * E(x0)


# --- (3) stability on the stiff overdamped modes ---------------------------------------------
@pytest.mark.parametrize("method, hs", [("runup-4", (1e-3, 1e-2)),
                                        ("runup-6", (1e-5, 1e-3, 1e-2))])
def test_stiff_overdamped_modes_do_not_grow(method: str, hs: tuple[float, ...]) -> None:
    """rotor_example_with_damping (real eigenvalues to -7.3e6 1/s; K, C symmetric, C positive
    definite, so dE/dt = -v^T C v <= 0 at constant speed) at h |lambda| up to 7e4 (runup-6
    from 73, through its negative stage's g h |lambda| of Pade (2,2)'s largest growth,
    sqrt(12)): the one-substep map has spectral radius <= 1, and from a random state (every
    mode excited) the energy after 40 substeps is below its start. With positive stages only
    (runup-4) it never grows in any substep (to rounding, relative 1e-12 a substep): each
    factor is the 2-stage Gauss-Legendre method, which is algebraically stable (Burrage &
    Butcher 1979), so it keeps E_n+1 <= E_n whenever the flow does; a negative stage (runup-6)
    is a step back in time, where that does not hold."""
    fe = fedata.load("rotor_example_with_damping")
    W = 200.0
    lam = np.linalg.eigvals(_A(fe, W))
    assert lam.real.max() <= 0.0 and lam.real.min() < -1e6
    n2 = 2 * fe.ndof
    Mi = np.linalg.inv(fe.M)
    monotone = min(get_runup_method(method).composition) > 0.0

    def E(x: np.ndarray) -> float:
        q, p = x[: fe.ndof], x[fe.ndof:]
        return float(0.5 * p @ Mi @ p + 0.5 * q @ fe.K @ q)

    rng = np.random.default_rng(5)
    for h in hs:
        core = _core(fe, method, h, me=0.0, unb=12, probe=18, W0=W)
        assert isinstance(core, HighOrderRunup)
        F, u = np.zeros(2), np.array([1.0, 0.0])
        Phi = np.column_stack([core.substep(e, u, F, 0.0, h, W, 0.0)[0] for e in np.eye(n2)])
        rho = float(np.abs(np.linalg.eigvals(Phi)).max())
        assert rho <= 1.0 + 1e-9, (h, rho)
        x = x0 = rng.standard_normal(n2) * np.r_[np.full(fe.ndof, 1e-6), np.full(fe.ndof, 1e-3)]
        for _ in range(40):
            x1 = core.substep(x, u, F, 0.0, h, W, 0.0)[0]
            if monotone:
                assert E(x1) <= E(x) * (1 + 1e-12), (h, E(x1), E(x))
            x = x1
        assert E(x) < E(x0), h


# --- (4) symmetry ---------------------------------------------------------------------------
@pytest.mark.parametrize("method", HIGH)
def test_a_substep_back_returns_the_start(small, method: str) -> None:
    """runup-4 is symmetric, and runup-6 a palindrome of its stages: a substep h from t_n and
    then -h from t_n+1 returns the extended state (q, p, u) to rounding, during a run-up, with
    damping, unbalance and a held force. Rounding: four factors a stage, each about n eps
    cond(T) of the largest entry it carries (the intermediate state's; n = 8 dofs, cond(T) of
    the pencils made): 100 cond eps max |x1| a stage."""
    fe = fedata.load(small["damped"])
    core = _core(fe, method, 1e-3, W0=50.0)
    stages = get_runup_method(method).composition
    rng = np.random.default_rng(4)
    x0 = rng.standard_normal(2 * fe.ndof)
    u0 = np.array([math.cos(0.7), math.sin(0.7)])
    F = np.array([3.0, -2.0])
    W0, a, h = 50.0, 800.0, 1e-3
    x1, u1 = core.substep(x0, u0, F, 0.0, h, W0, a)
    assert np.abs(x1 - x0).max() > 1e-2 * np.abs(x0).max()
    x2, u2 = core.substep(x1, u1, F, h, -h, W0, a)
    assert np.abs(x2 - x0).max() <= 100 * len(stages) * core._fcond * EPS * np.abs(x1).max()
    assert np.abs(u2 - u0).max() <= 1e-14


# --- (5) the discrete energy balance to O(h^4) ---------------------------------------------
def _power(fe: fedata.FEModel, x: np.ndarray, phi: float, W: float, a: float,
           me: float) -> tuple[float, float]:
    """(P, dP/dt) of dE/dt = P = v^T f - v^T Csym v - v^T Kskew q - a v^T Ksdt q along the
    flow (K constant), f the unbalance at node 0, from the state alone."""
    n = fe.ndof
    q, p = x[:n], x[n:]
    v = np.linalg.solve(fe.M, p)
    Cs, Kk = 0.5 * (fe.C + fe.C.T), 0.5 * (fe.K - fe.K.T)
    c, s = math.cos(phi), math.sin(phi)
    f, df = np.zeros(n), np.zeros(n)
    ix, iy = fe.dof(0, 0), fe.dof(0, 1)
    f[ix], f[iy] = me * (W * W * c + a * s), me * (W * W * s - a * c)
    df[ix], df[iy] = me * (3 * a * W * c - W ** 3 * s), me * (3 * a * W * s + W ** 3 * c)
    dv = np.linalg.solve(fe.M, f - (fe.C + W * fe.G) @ v - (fe.K + a * fe.Ksdt) @ q)
    P = v @ f - v @ Cs @ v - v @ Kk @ q - a * (v @ fe.Ksdt @ q)
    dP = (dv @ f + v @ df - 2 * dv @ Cs @ v - dv @ Kk @ q - v @ Kk @ v
          - a * (dv @ fe.Ksdt @ q + v @ fe.Ksdt @ v))
    return float(P), float(dP)


def test_the_discrete_energy_balance_holds_to_fourth_order(small) -> None:
    """E(x_N) - E(x_0) - sum of the steps' integrals of P (the corrected trapezoidal rule
    h/2 (P_n + P_n+1) + h^2/12 (P'_n - P'_n+1), fourth order, P and P' from each state and the
    equation): the defect of runup-4 over a damped run-up with unbalance falls by 2^4 (observed
    order within 10 % of 4) from h = 4e-4 to 2e-4; runup-midpoint's (order 2) only by about
    2^2 in this integral form (it keeps its own discrete identity, tests/test_runup.py)."""
    fe = fedata.load(small["damped"])
    ramp = RR.Ramp((0.0, 0.1), (40.0, 90.0))
    me, T = 1e-3, 0.1

    def E(x: np.ndarray) -> float:
        q, p = x[: fe.ndof], x[fe.ndof:]
        return float(0.5 * p @ np.linalg.solve(fe.M, p) + 0.5 * q @ (0.5 * (fe.K + fe.K.T)) @ q)

    def defect(method: str, h: float) -> float:
        core = _core(fe, method, h, me=me, W0=40.0)
        n = int(round(T / h))
        x = core.x.copy()
        work = 0.0
        P0 = _power(fe, x, *ramp.state(0.0), me)
        for k in range(n):
            phi, W, a = ramp.state(k * h)
            core.advance(h, None, phi, W, a)
            # at the step's end with the step's own a (the ramp's end is a kink of W)
            P1 = _power(fe, core.x, phi + W * h + 0.5 * a * h * h, W + a * h, a, me)
            work += 0.5 * h * (P0[0] + P1[0]) + h * h / 12 * (P0[1] - P1[1])
            P0 = P1
        return abs(E(core.x) - E(x) - work) / max(abs(work), E(core.x))

    d = [defect("runup-4", h) for h in (4e-4, 2e-4)]
    assert abs(math.log2(d[0] / d[1]) - 4.0) <= 0.4, d
    m = [defect("runup-midpoint", h) for h in (4e-4, 2e-4)]
    assert abs(math.log2(m[0] / m[1]) - 2.0) <= 0.4, m
    assert d[1] < 1e-2 * m[1], (d, m)


# --- the stored run-up references ----------------------------------------------------------
REF = json.loads((ROOT / "models" / "fe" / "ross_reference.json").read_text())["models"]


def test_the_stored_runup_reference_at_dt_1e4() -> None:
    """rotor_example's stored run-up (0 -> 150 rad/s in 0.6 s through its first critical
    speeds, DOP853 at rtol 1e-10 from the .npz; ROSS's Newmark at dt = 1e-4 is 1.3e-4 of the
    peak off it): runup-4 at h = 1e-4 within 1e-7 of the peak, and between h = 2e-4 and 1e-4
    the observed order within 5 % of 4."""
    r = REF["rotor_example"]["runup"]["runup"]
    fe = fedata.load("rotor_example")
    pts = r["speed_points"]
    ramp = RR.Ramp(tuple(p[0] for p in pts), tuple(p[1] for p in pts))
    u, p, dec = r["unbalance_node"], r["probe_node"], r["decimation"]
    want = np.column_stack([r["reference"]["x"], r["reference"]["y"]])[1:]
    peak = np.abs(want).max()
    H = r["dt"] * dec
    errs = []
    for h in (2e-4, 1e-4):
        core = _core(fe, "runup-4", h, me=r["unbalance_magnitude"], unb=u, probe=p)
        y = _run(core, ramp, H, r["n_steps"] // dec, (fe.dof(p, 0), fe.dof(p, 1)))
        errs.append(float(np.abs(y - want).max() / peak))
    assert errs[1] <= 1e-7, errs
    assert abs(math.log2(errs[0] / errs[1]) - 4.0) <= 0.2, errs


# --- FERotor's drive mode selects it by ``method`` ------------------------------------------
@pytest.mark.parametrize("method", HIGH)
def test_ferotor_drive_mode_steps_the_method_by_its_parameter(method: str) -> None:
    """FERotor.fmu (in-process slave) with drive = true and this method steps the same map as
    the core stepped directly (relative 1e-12 over 200 steps of a ramp through
    rotor_example's first critical speeds); the method at drive = false is refused naming the
    parameter."""
    from fmuhelp import in_process_session

    ramp = RR.Ramp((0.0, 0.02), (85.0, 100.0))
    fe = fedata.load("rotor_example")
    core = _core(fe, method, 1e-4, unb=2, probe=3, W0=85.0)
    want = _run(core, ramp, 1e-4, 200, (fe.dof(3, 0), fe.dof(3, 1)))
    for ferotor in in_process_session("FERotor"):
        with ferotor.instance() as inst:
            inst.init(model="rotor_example", drive=True, method=method, h=1e-4,
                      unbalance_me=1e-3, unbalance_node=2, probe_node=3)
            assert inst.get("resolved_method") == [method]
            rows = []
            for k in range(200):
                phi, W, a = ramp.state(k * 1e-4)
                inst.set(phi=phi, phi_dot=W, phi_ddot=a)
                inst.slave.doStep(k * 1e-4, 1e-4)
                rows.append(inst.get("probe_x", "probe_y"))
        y = np.asarray(rows)
        assert np.abs(y - want).max() <= 1e-12 * np.abs(want).max()
        with ferotor.instance() as inst:
            inst.slave.setupExperiment(startTime=0.0)
            inst.slave.enterInitializationMode()
            inst.set(drive=False, method=method)
            inst.refused(inst.slave.exitInitializationMode, match=("method", "drive = true"))


@pytest.mark.parametrize("method", HIGH)
def test_the_built_fmu_steps_the_method(fmu_dir: Path, method: str) -> None:
    """The same through the built FERotor.fmu (fmpy, the C layer, the FMU's own copy of the
    package): the method in drive mode gives the core's states (relative 1e-12 over 100
    steps of a ramp through rotor_example's first critical speeds)."""
    from fmuhelp import unzip_session

    ramp = RR.Ramp((0.0, 0.01), (85.0, 95.0))
    fe = fedata.load("rotor_example")
    core = _core(fe, method, 1e-4, unb=2, probe=3, W0=85.0)
    want = _run(core, ramp, 1e-4, 100, (fe.dof(3, 0), fe.dof(3, 1)))
    for fmu in unzip_session(fmu_dir, "FERotor"):
        with fmu.instance() as inst:
            inst.init(model="rotor_example", drive=True, method=method, h=1e-4,
                      unbalance_me=1e-3, unbalance_node=2, probe_node=3)
            rows = []
            for k in range(100):
                phi, W, a = ramp.state(k * 1e-4)
                inst.set(phi=phi, phi_dot=W, phi_ddot=a)
                inst.slave.doStep(k * 1e-4, 1e-4)
                rows.append(inst.get("probe_x", "probe_y"))
    y = np.asarray(rows)
    assert np.abs(y - want).max() <= 1e-12 * np.abs(want).max()


def _varying(k: int) -> float:
    """[rad/s2]: an acceleration new at every step (a drive from a master's model)."""
    return 50.0 + 20.0 * math.sin(0.7 * k) + 3.0 * math.cos(2.3 * k)


def _drive(accel: list[float], H: float, W0: float) -> list[tuple[float, float, float]]:
    """(phi, phi_dot, phi_ddot) at the start of each step of H with these accelerations, the
    angle and speed their exact integrals from (0, W0)."""
    out, phi, W = [], 0.0, W0
    for a in accel:
        out.append((phi, W, a))
        phi, W = phi + (W + 0.5 * a * H) * H, W + a * H
    return out


def _varying_drive(n: int, H: float, W0: float) -> list[tuple[float, float, float]]:
    """n steps of H of an acceleration new at every step (_varying)."""
    return _drive([_varying(k) for k in range(n)], H, W0)


@pytest.mark.parametrize("method", HIGH)
def test_the_built_fmu_with_a_varying_acceleration_continues_from_a_serialized_state(
        fmu_dir: Path, method: str) -> None:
    """Through the built FERotor.fmu, an acceleration new at every step: the core's states
    (relative 1e-12 over 60 steps), and after fmi2SerializeFMUstate at step 30, deserialized
    and set, the same 30 steps again bit for bit (the state carries the pencils'
    acceleration: the path of each step is the state's and the inputs')."""
    from fmuhelp import unzip_session

    H, n = 1e-4, 60
    drive = _varying_drive(n, H, 85.0)
    fe = fedata.load("rotor_example")
    core = _core(fe, method, H, unb=2, probe=3, W0=85.0)
    want = []
    for phi, W, a in drive:
        core.advance(H, None, phi, W, a)
        want.append(core.x[[fe.dof(3, 0), fe.dof(3, 1)]].copy())
    want = np.asarray(want)
    settings = dict(model="rotor_example", drive=True, method=method, h=H, unbalance_me=1e-3,
                    unbalance_node=2, probe_node=3, phi_dot=85.0)

    def steps(inst, k0: int, k1: int) -> list[list[float]]:
        rows = []
        for k in range(k0, k1):
            phi, W, a = drive[k]
            inst.set(phi=phi, phi_dot=W, phi_ddot=a)
            inst.slave.doStep(k * H, H)
            rows.append(inst.get("probe_x", "probe_y"))
        return rows

    for fmu in unzip_session(fmu_dir, "FERotor"):
        with fmu.instance() as inst:
            inst.init(**settings)
            head = steps(inst, 0, 30)
            blob = inst.slave.serializeFMUstate(inst.slave.getFMUstate())
            rest = steps(inst, 30, n)
        with fmu.instance() as fresh:  # a new instance: no pencils, none of the run's caches
            fresh.init(**settings)
            state = fresh.slave.deSerializeFMUstate(blob)
            fresh.slave.setFMUstate(state)
            again = steps(fresh, 30, n)
            fresh.slave.freeFMUstate(state)
    y = np.asarray(head + rest)
    assert np.abs(y - want).max() <= 1e-12 * np.abs(want).max()
    assert again == rest


@pytest.mark.parametrize("method", HIGH)
def test_the_memory_estimate_is_above_what_the_method_takes(tmp_path: Path, method: str
                                                           ) -> None:
    """fedata's estimate for a run-up with this method (RUNUP_HIGH_WORK; runup-6 also
    RUNUP_FACTOR_WORK for its further factors) against tracemalloc's peak over load, build,
    a first step and a second at another acceleration (its iteration makes the pencils'
    P = Y Ksdt T) of a 160-dof model (benchmarks/fe_memory.py's)."""
    import tracemalloc

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from fe_memory import synthetic_model

    path = tmp_path / "m.npz"
    synthetic_model(160, str(path), ksdt=True)
    tracemalloc.start()
    try:
        fe = fedata.load(path, method=method, drive=True)
        model = FERotorModel(fe, 100.0, method, 1e-4, probe_node=0, unbalance_node=1,
                             drive=True, W0=100.0)
        model.advance(1e-4, None, 0.0, 100.0, 0.0)
        model.advance(1e-4, None, 0.01, 100.0, 50.0)
        assert all(f.pencil.P is not None for fs in model.core._factors._d.values()
                   for f in fs[0])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= fedata.memory_need(path, method=method, drive=True)[0]


@pytest.mark.parametrize("profile", ["ramp", "varying"])
@pytest.mark.parametrize("method", HIGH)
def test_a_state_continues_bit_identically(small, method: str, profile: str) -> None:
    """get_state after 30 steps of a run-up, set_state into a fresh core: the next 30 steps
    are bit-identical to the first core's, on a ramp and with an acceleration new at every
    step (u is reset from phi at each communication point, so (q, p, t, W) and the pencils'
    acceleration bookkeeping are the whole state)."""
    fe = fedata.load(small["damped"])
    H = 2e-4
    ramp = RR.Ramp((0.0, 0.1), (40.0, 90.0))
    drive = ([ramp.state(k * H) for k in range(60)] if profile == "ramp" else
             _varying_drive(60, H, 40.0))
    a = _core(fe, method, 1e-4, W0=40.0)
    for inp in drive[:30]:
        a.advance(H, None, *inp)
    b = _core(fe, method, 1e-4, W0=40.0)
    b.set_state(a.get_state())
    for k in range(30, 60):
        for core in (a, b):
            core.advance(H, [1.0, -0.5], *drive[k])
        assert np.array_equal(a.x, b.x), k


@pytest.mark.parametrize("method", HIGH)
def test_a_ramps_repeated_step_checks_the_rounding_work_as_a_first_step_does(small,
                                                                             method: str) -> None:
    """A step with the last step's H, acceleration and interval reuses its plan and checks
    the rounding work only beyond the speed the limit allows (speed_limit): at a speed whose
    rate bound takes the work past ROUNDING_WORK_MAX it is refused, naming phi_dot, as a
    fresh core's first step there is, and the state is as before; the ramp then goes on."""
    fe = fedata.load(small["undamped"])
    H, a = 2e-4, 50.0
    core = _core(fe, method, 1e-4, W0=40.0)
    for k in range(3):
        core.advance(H, None, 0.0, 40.0 + a * k * H, a)
    x, t, W = core.x.copy(), core.t, core.W
    fast = 1e18  # [rad/s]: hs rW |W| far beyond the limit, the work at rest within it
    with pytest.raises(GeorotorError) as hot:
        core.advance(H, None, 0.0, fast, a)
    with pytest.raises(GeorotorError) as cold:
        _core(fe, method, 1e-4, W0=40.0).advance(H, None, 0.0, fast, a)
    for e in (hot.value, cold.value):
        assert e.variable == "phi_dot" and f"{fast:.6g} rad/s" in str(e), str(e)
    assert np.array_equal(core.x, x) and (core.t, core.W) == (t, W)
    core.advance(H, None, 0.0, 40.0 + a * 3 * H, a)
    assert np.all(np.isfinite(core.x)) and core.t == t + H


def _reference_step(ref, x: np.ndarray, H: float, N: int, F, phi: float, W0: float,
                    a: float) -> np.ndarray:
    """One communication step by the substep reference form (HighOrderRunup.substep: the
    factors at the step's own acceleration, not the hot loop), u from phi as a step does."""
    u = np.array([math.cos(phi + ref.phase), math.sin(phi + ref.phase)])
    for k in range(N):
        x, u = ref.substep(x, u, np.asarray(F, float), k * H / N, H / N, W0, a)
    return x


@pytest.mark.parametrize("method", HIGH)
def test_an_acceleration_new_at_every_step_keeps_one_pencil_and_the_methods_map(
        small, method: str) -> None:
    """A drive whose acceleration changes at every step: the plan path keeps the pencils of
    the first acceleration and completes each solve by the iteration on the difference
    (HighOrderRunup._correct), so the cache holds one entry (runup-6's two stage lengths in
    it), not one a step; and each step is the method's map at the step's own acceleration, as
    the substep reference form computes it with pencils at that acceleration, to rounding:
    both solve the same linear systems, through pencils whose cond(T) (at most _fcond) bounds
    how much of eps each solve's error is, over the run's steps and factors."""
    fe = fedata.load(small["damped"])
    H, N, nsteps = 2e-4, 2, 40
    core = _core(fe, method, H / N, W0=40.0)
    ref = _core(fe, method, H / N, W0=40.0)
    x, worst = core.x.copy(), 0.0
    for k, (phi, W, a) in enumerate(_varying_drive(nsteps, H, 40.0)):
        F = [0.3 * math.sin(k), -0.2]
        got = core.advance(H, F, phi, W, a)
        x = _reference_step(ref, x, H, N, F, phi, W, a)
        worst = max(worst, float(np.abs(got - x).max() / np.abs(x).max()))
    lengths = len(set(RUNUP_METHODS[method].composition))  # a cache entry each
    assert len(core._factors) == lengths
    factors = len(RUNUP_METHODS[method].factors) * lengths
    assert worst <= 10 * nsteps * N * factors * max(core._fcond, ref._fcond) * EPS, worst


@pytest.mark.parametrize("method", HIGH)
def test_a_table_of_accelerations_takes_each_segments_pencils_from_its_third_step(
        small, method: str) -> None:
    """Segments of constant acceleration (SpeedProfile's table): a segment's first
    PENCIL_AFTER - 1 steps are iterated from the last segment's pencils, the next ones take
    their own (one cache entry a segment and stage length), and the run equals the reference
    form to rounding. An acceleration too far from the pencils' for the iteration to settle
    (1e8 rad/s2 against -30: the correction is then near w's size) is taken with pencils at
    its own acceleration at once."""
    fe = fedata.load(small["damped"])
    H, nsteps = 2e-4, 30
    core = _core(fe, method, H, W0=40.0)
    ref = _core(fe, method, H, W0=40.0)
    x, worst = core.x.copy(), 0.0
    entries = []
    for phi, W, a in _drive([50.0] * 10 + [-30.0] * 10 + [1e8] + [-30.0] * 9, H, 40.0):
        got = core.advance(H, None, phi, W, a)
        x = _reference_step(ref, x, H, 1, [0.0, 0.0], phi, W, a)
        worst = max(worst, float(np.abs(got - x).max() / np.abs(x).max()))
        entries.append(len(core._factors))
    # in cache entries of one per stage length: 50's at the first step; -30 iterated from
    # them at steps 10 and 11, its own at step 12 (PENCIL_AFTER = 3); 1e8's at once at step
    # 20; -30's again at step 21 (1e8's too far to iterate from: -30's are still kept)
    assert PENCIL_AFTER == 3
    L = len(set(RUNUP_METHODS[method].composition))
    assert entries[:12] == [L] * 12 and entries[12] == 2 * L
    assert entries[20] == 3 * L and entries[-1] == 3 * L
    assert worst <= 10 * nsteps * 10 * max(core._fcond, ref._fcond) * EPS, worst
