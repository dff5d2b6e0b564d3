"""Long communication steps (issue 11, item 3): the composed step map S^N is as accurate as
model.ROUNDING_WORK_MAX promises, against the closed form of the method's N-th power, for
N up to 1e12; a step beyond the limit is refused with a message naming it, and has no effect.

The reference is independent of the code under test: the method's extended one-step matrix
written from its definition (exp-strang: exact flow h/2, forcing kick h, exact flow h/2 on
the extended generator; midpoint: (I - h A/2)^-1 (I + h A/2) and its forcing at the midpoint)
and raised to the N-th power in 50-digit arithmetic (mpmath), whose own rounding, N 1e-50,
is negligible."""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest
from fmuhelp import InProcess, in_process_session

from georotor.core.systems import rotor
from georotor.rotor.model import ROUNDING_WORK_MAX, RotorModel, jeffcott_model
from georotor.rotor.sparse import MidpointModel

EPS = np.finfo(float).eps
mp.mp.dps = 50
NS = [10**k for k in range(2, 13)] + [3 * 10**11 + 7, 999_999_999_989]


@pytest.fixture(scope="module")
def rotor_fmu():
    yield from in_process_session("JeffcottRotor")


def _mp(a: np.ndarray) -> mp.matrix:
    return mp.matrix(np.asarray(a, float).tolist())


def _block(n: int, m: int, parts: dict) -> mp.matrix:
    out = mp.zeros(n + m, n + m)
    for (r0, c0), X in parts.items():
        for i in range(X.rows):
            for j in range(X.cols):
                out[r0 + i, c0 + j] = X[i, j]
    return out


def reference_S(model: RotorModel, method: str, h: float) -> tuple[mp.matrix, object]:
    """The method's extended one-step matrix on Z = (x, u), from its definition, in mp."""
    fo = model.exo_forcing(*model.exo_state([0.0] * model._nf, 0.0, 0.0, 0.0))
    Sg, E = fo.generator()
    n, m = model.system.n, Sg.shape[0]
    A, Sm, Em, hh = _mp(model.system.A), _mp(Sg), _mp(E), mp.mpf(h)
    if method == "exp-strang":  # flow(h/2) kick(h) flow(h/2); u advances with the flows
        flow = mp.expm(_block(n, m, {(0, 0): A, (n, n): Sm}) * (hh / 2))
        kick = mp.eye(n + m) + _block(n, m, {(0, n): Em * hh})
        return flow * kick * flow, fo
    assert method == "midpoint"  # x1 = x0 + h (A (x0 + x1)/2 + E u(h/2))
    eye = mp.eye(n)
    L = (eye - A * (hh / 2)) ** -1
    return _block(n, m, {(0, 0): L * (eye + A * (hh / 2)),
                         (0, n): L * Em * mp.expm(Sm * (hh / 2)) * hh,
                         (n, n): mp.expm(Sm * hh)}), fo


def mp_power(S: mp.matrix, N: int) -> mp.matrix:
    out, base = mp.eye(S.rows), S
    while N:
        if N & 1:
            out = out * base
        base, N = base * base, N >> 1
    return out


def _errors(model: RotorModel, method: str, h: float) -> list[tuple[int, float, float]]:
    """(N, relative error of the step map, the promised bound 2 W eps) for each N."""
    S, fo = reference_S(model, method, h)
    omega = fo.blocks[-1].omega if len(fo.blocks) > 1 else 0.0
    n, out = model.system.n, []
    for N in NS:
        model.cache.clear()
        Phi = model.step_map(N * h, omega, fo)
        ref = mp_power(S, N)
        R = np.array([[float(ref[i, j]) for j in range(ref.cols)] for i in range(n)])
        theta = h * max(model._rate, abs(omega))
        out.append((N, float(np.abs(Phi - R).max() / np.abs(R).max()),
                    2.0 * N * max(1.0, theta) * EPS))
    return out


@pytest.mark.parametrize("method", ["exp-strang", "midpoint"])
def test_jeffcott_step_of_n_substeps_is_as_accurate_as_promised(method: str) -> None:
    """The paper's rotor with its unbalance (Omega = 1.02, h = 0.01): the relative error of a
    step of N substeps is at most 2 N max(1, theta) eps for N up to 1e12 (so at most 4.4e-4,
    and it stays bounded: no growth of the amplitude)."""
    for N, err, bound in _errors(jeffcott_model(method=method, h=0.01), method, 0.01):
        assert err <= bound, (N, err, bound)


def test_fe_dense_path_step_of_n_substeps_is_as_accurate_as_promised() -> None:
    """The FE dense path (rotor.sparse.MidpointModel, composed map) on a small gyroscopic,
    damped rotor-bearing model with an unbalance: the same bound up to N = 1e12."""
    M = np.diag([1.0, 1.0, 0.01, 0.01])
    K = np.array([[2e4, 0, -1e3, 0], [0, 2e4, 0, -1e3], [-1e3, 0, 1e3, 0], [0, -1e3, 0, 1e3]])
    G = np.zeros((4, 4))
    G[2, 3], G[3, 2] = 0.02, -0.02
    sysm = rotor(M, K, 1e-3 * K, G, 300.0)
    h = 1e-4
    model = MidpointModel(sysm, h, force="dense", epsilon=1e-3, Omega=300.0,
                          unbalance_dofs=(0, 1))
    for N, err, bound in _errors(model, "midpoint", h):
        assert err <= bound, (N, err, bound)
    assert set(model.paths.values()) == {"dense"}


@pytest.mark.parametrize("method,H", [("exp-strang", 1e15), ("exp-strang", 1e16),
                                      ("midpoint", 1e14), ("midpoint", 1e17)])
def test_a_step_beyond_the_limit_is_refused_and_has_no_effect(rotor_fmu: InProcess,
                                                              method: str, H: float) -> None:
    """(Issue 11, item 3: exp-strang doStep(0, 1e15) gave |q2| = 1.6e4 and 1e16 1.2e38,
    midpoint H = 1e17 4e256, exact |q| < 5.15.) h = 0.01: these are 1e16 substeps or more,
    rounding work beyond ROUNDING_WORK_MAX: refused, naming the limit; then the instance
    goes on as if the call had not been made, and a step at the limit stays bounded."""
    with rotor_fmu.instance() as inst, rotor_fmu.instance() as ref:
        inst.init(method=method)
        ref.init(method=method)
        inst.refused(inst.slave.doStep, 0.0, H, match=("communicationStepSize",
                                                       f"at most {ROUNDING_WORK_MAX:g}"))
        assert inst.slave.getRealStatus(2) == 0.0
        H_ok = ROUNDING_WORK_MAX * 0.01 / 2  # 5e11 substeps
        inst.slave.doStep(0.0, H_ok)
        ref.slave.doStep(0.0, H_ok)
        q = inst.get("q1", "q2")
        assert q == ref.get("q1", "q2") and math.hypot(*q) < 5.15
