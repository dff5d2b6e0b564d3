"""The accuracy of a long communication step: the composed step map S^N against the closed
form of the method's N-th power, for N up to 1e12 (what model.ROUNDING_WORK_MAX promises: a
relative error of at most 2 W eps, W = N max(1, theta) the step's rounding work; for the
exact flow, one exponential over H = N h, W = EXACT_WORK max(1, H rho)).

The reference: the method's extended one-step matrix written from its definition
(exp-strang: exact flow h/2, forcing kick h, exact flow h/2 on the extended generator;
midpoint: (I - h A/2)^-1 (I + h A/2) and its forcing at the midpoint) and raised to the N-th
power in 50-digit arithmetic (mpmath), whose own rounding, N 1e-50, is negligible; for the
exact flow the 50-digit exponential of the extended generator at H. Printed: the relative
error (largest entry of the difference over the largest entry) and its ratio to W eps, for
the Jeffcott rotor (exp-strang, midpoint, exact; h = 0.01, Omega = 1.02) and the FE dense path
(rotor.sparse.MidpointModel on a small gyroscopic, damped rotor; h = 1e-4) and the same rotor
with the exact flow.

    python benchmarks/long_steps.py
"""

from __future__ import annotations

import argparse

import mpmath as mp
import numpy as np

from georotor.core.systems import rotor
from georotor.rotor.model import EXACT_WORK, RotorModel, jeffcott_model
from georotor.rotor.sparse import MidpointModel

EPS = float(np.finfo(float).eps)
NS = [10**k for k in range(2, 13)] + [3 * 10**11 + 7, 999_999_999_989]
# the exact flow's steps H = N h: four lengths a decade, N from 1 to 1.2e12 (its error is not a
# power's: it varies with the exponential's number of squarings, so finer than NS)
NS_EXACT = sorted({round(1.234 * 10 ** (k / 4)) for k in range(49)})
mp.mp.dps = 50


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
    """The method's extended one-step matrix on Z = (x, u), from its definition, in mp (the
    exact flow: its generator [[A, E], [0, S]])."""
    fo = model.exo_forcing(*model.exo_state([0.0] * model._nf, 0.0, 0.0, 0.0))
    Sg, E = fo.generator()
    n, m = model.system.n, Sg.shape[0]
    A, Sm, Em, hh = _mp(model.system.A), _mp(Sg), _mp(E), mp.mpf(h)
    if method == "exact":
        return _block(n, m, {(0, 0): A, (0, n): Em, (n, n): Sm}), fo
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


def errors(model: RotorModel, method: str, h: float) -> list[tuple[int, float, float]]:
    """(N, relative error of the step map, the promised bound 2 W eps) for each N."""
    S, fo = reference_S(model, method, h)
    omega = fo.blocks[-1].omega if len(fo.blocks) > 1 else 0.0
    n, out = model.system.n, []
    rho = max(model._rate, abs(omega))
    for N in NS_EXACT if method == "exact" else NS:
        model.cache.clear()
        H = N * h
        Phi = model.step_map(H, omega, fo)
        if method == "exact":  # exp(H L) at the same (rounded) H
            ref, W = mp.expm(S * mp.mpf(H)), EXACT_WORK * max(1.0, H * rho)
        else:
            ref, W = mp_power(S, N), N * max(1.0, h * rho)
        R = np.array([[float(ref[i, j]) for j in range(ref.cols)] for i in range(n)])
        out.append((N, float(np.abs(Phi - R).max() / np.abs(R).max()), 2.0 * W * EPS))
    return out


def _fe_rotor():
    """A small gyroscopic, damped rotor-bearing model."""
    M = np.diag([1.0, 1.0, 0.01, 0.01])
    K = np.array([[2e4, 0, -1e3, 0], [0, 2e4, 0, -1e3], [-1e3, 0, 1e3, 0], [0, -1e3, 0, 1e3]])
    G = np.zeros((4, 4))
    G[2, 3], G[3, 2] = 0.02, -0.02
    return rotor(M, K, 1e-3 * K, G, 300.0)


def fe_dense_model() -> tuple[MidpointModel, float]:
    """A small gyroscopic, damped rotor-bearing model with an unbalance on the dense path."""
    h = 1e-4
    return MidpointModel(_fe_rotor(), h, force="dense", epsilon=1e-3, Omega=300.0,
                         unbalance_dofs=(0, 1)), h


def fe_exact_model() -> tuple[RotorModel, float]:
    """The same rotor and unbalance with the exact flow."""
    h = 1e-4
    return RotorModel(_fe_rotor(), "exact", h, epsilon=1e-3, Omega=300.0,
                      unbalance_dofs=(0, 1)), h


def cases() -> dict[str, tuple[RotorModel, str, float]]:
    fe, h = fe_dense_model()
    fe_exact, _ = fe_exact_model()
    return {"Jeffcott exp-strang": (jeffcott_model(method="exp-strang", h=0.01), "exp-strang",
                                    0.01),
            "Jeffcott midpoint": (jeffcott_model(method="midpoint", h=0.01), "midpoint", 0.01),
            "Jeffcott exact": (jeffcott_model(method="exact", h=0.01), "exact", 0.01),
            "FE dense midpoint": (fe, "midpoint", h),
            "FE exact": (fe_exact, "exact", h)}


def main(argv: list[str] | None = None) -> None:
    from georotor.host.console import first_sentence

    argparse.ArgumentParser(description=first_sentence(__doc__)).parse_args(argv)
    for label, (model, method, h) in cases().items():
        print(label)
        worst = 0.0
        for N, err, bound in errors(model, method, h):
            ratio = err / (bound / 2)
            worst = max(worst, ratio)
            print(f"  N = {N:<16d} relative error {err:9.2e}   / (W eps) = {ratio:6.3f}")
        print(f"  largest error / (W eps): {worst:.3f} (promised: at most 2)")


if __name__ == "__main__":
    main()
