"""The exact response of an FE rotor at constant speed from rest, read straight from a model's
.npz with numpy and scipy alone (not through georotor's loader or stepper).

    M q'' + (C + W G) q' + K q = F(t),   F_x = me W^2 cos(W t + ph), F_y = me W^2 sin(W t + ph)

at the unbalance node (ROSS's unbalance_force_over_time at constant speed; K, C the .npz's,
evaluated at its export speed). Its exact solution is the harmonic particular solution
q_p = Re(X e^{iWt}), (K - W^2 M + i W (C + W G)) X = F^ with Re(F^ e^{iWt}) = F(t), plus the
homogeneous solution from minus its initial state, propagated exactly in z = (q, p), p = M q',
by E = expm(A dt), A = [[0, M^-1], [-K, -(C + W G) M^-1]], computed on the balanced matrix
(scipy's matrix_balance: a diagonal similarity of powers of 2). The balancing is what makes it
accurate on stiff models: on rotor_example_with_damping (eigenvalues to -7.3e6 1/s, M and K
over many decades) expm of the unbalanced A in (q, q') errs by 1e-6 of the transient, the
balanced one in (q, p) and in (q, q') agree to 6e-10 and with the modal solution
(V e^(Lambda t) V^-1, cond V 4e8) to its 1e-9. On an output grid of N steps N products of E
accumulate their rounding: relative 1e-13 or so for N up to a thousand.

Used by models/FERotor/make_ref.py and models/BearingPorts/make_ref.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.linalg import expm, matrix_balance


def response(npz: Path, W: float, me: float, unbalance_node: int, phase: float,
             t: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
    """(q, v, the .npz's arrays) at the equally spaced times t (t[0] = 0: from rest)."""
    d = np.load(npz, allow_pickle=False)
    data = {k: d[k] for k in d.files}
    M, K, C, G = (np.asarray(data[k], float) for k in ("M", "K", "C", "G"))
    dpn = int(data["dofs_per_node"])
    n = M.shape[0]
    F = np.zeros(n, complex)  # Re(F e^{iWt}) = me W^2 (cos(Wt + phase), sin(Wt + phase))
    F[dpn * unbalance_node] = me * W**2 * np.exp(1j * phase)
    F[dpn * unbalance_node + 1] = -1j * me * W**2 * np.exp(1j * phase)
    D = C + W * G
    X = np.linalg.solve(K - W**2 * M + 1j * W * D, F)
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), Minv], [-K, -D @ Minv]])
    Ab, (scale, _) = matrix_balance(A * (t[1] - t[0]), permute=False, separate=True)
    E = scale[:, None] * expm(Ab) / scale[None, :]  # A = S Ab S^-1: expm(A) = S expm(Ab) S^-1
    qh, vh = -X.real, -(1j * W * X).real  # z_h(0) = -z_p(0): from rest
    z = np.concatenate([qh, M @ vh])
    hom = np.empty((len(t), 2 * n))
    for k in range(len(t)):
        hom[k] = z
        z = E @ z
    ph = np.exp(1j * W * t)[:, None]
    q = (X[None, :] * ph).real + hom[:, :n]
    v = (1j * W * X[None, :] * ph).real + hom[:, n:] @ Minv.T
    return q, v, data
