"""Write the cross-check reference of FERotor.fmu: the exact solution of its default FE model.

    python models/FERotor/make_ref.py [--check]

At the FMU's start values: ROSS's rotor_example (28 DOF, the bundled
fmu_src/georotor/rotor/fe_models/rotor_example.npz, read here with numpy alone), shaft speed
W = Omega = 500 rad/s, unbalance me = 1e-3 kg.m at node 2 (phase 0), probe at node 3, from
rest, no external force, over the DefaultExperiment 0 .. 1 s:

    M q'' + (C + W G) q' + K q = F(t),   F_x = me W^2 cos(W t), F_y = me W^2 sin(W t) at node 2

(ROSS's unbalance_force_over_time at constant speed). Its exact solution is the harmonic
particular solution q_p = Re(X e^{iWt}), (K - W^2 M + i W (C + W G)) X = F^ with
Re(F^ e^{iWt}) = F(t), plus the homogeneous solution from minus its initial state, propagated
exactly (models/fe/exact_reference.py, independent of the FMU and of georotor's core).
Every output at every OUTPUT_STEP = 2 ms (501 rows; a cross-check reference should have at
most 1000; at most 1000 substeps of E's rounding accumulate, relative 1e-12 or so):

* probe_x, probe_y: q at node 3 (dofs 4 * 3 + 0, 1);
* bearing<k>_Fx/Fy = -(K_b q_b + C_b q'_b) at the k-th BearingElement in node order
  (rotor_example: nodes 0 and 6), support_Fx/Fy their sum over every bearing and seal;
* energy = (q'^T M q' + q^T sym(K) q) / 2;
* shaft_angle = W t, shaft_speed = W (the prescribed shaft).

Files: ``FERotor_ref.csv``, ``FERotor_ref.opt`` (StartTime 0, StopTime 1, StepSize 1e-3: the
DefaultExperiment), ``FERotor_in.csv`` (the inputs Fx, Fy, phi, phi_dot, phi_ddot: zero).
models/fe/ross_reference.json holds the same exact probe response every 1 ms, computed when
the model was exported from ROSS, and ROSS's own lsim and Newmark runs; tests/test_crosscheck.py
checks this reference against them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))
sys.path.insert(0, str(ROOT / "models" / "fe"))

import exact_reference  # noqa: E402

from georotor.host import crosscheck  # noqa: E402

MODEL = "FERotor"
NPZ = ROOT / "fmu_src" / "georotor" / "rotor" / "fe_models" / "rotor_example.npz"
START, STOP, STEP = 0.0, 1.0, 1e-3  # the FMU's DefaultExperiment
OUTPUT_STEP = 2e-3
W, ME, PHASE = 500.0, 1e-3, 0.0  # the FMU's Omega, unbalance_me, unbalance_phase
UNBALANCE_NODE, PROBE_NODE = 2, 3  # the FMU's unbalance_node, probe_node
REL_TOL = 1e-6  # the cross-check layout's solver tolerance; unused by an exact solution
# a regeneration with another BLAS or LAPACK rounds differently: expm and 500 products of it
# agree to ~1e-12 of the largest value; far below every tolerance the tests use
CHECK_TOL = 1e-9
OUTPUTS = ("probe_x", "probe_y", "bearing1_Fx", "bearing1_Fy", "bearing2_Fx", "bearing2_Fy",
           "support_Fx", "support_Fy", "energy", "shaft_angle", "shaft_speed")
COLUMNS = ("time", *OUTPUTS)
INPUTS = ("Fx", "Fy", "phi", "phi_dot", "phi_ddot", "torque", "torque_inertia")


def reference() -> np.ndarray:
    t = START + OUTPUT_STEP * np.arange(int(round((STOP - START) / OUTPUT_STEP)) + 1)
    q, v, d = exact_reference.response(NPZ, W, ME, UNBALANCE_NODE, PHASE, t)
    M, K = (np.asarray(d[k], float) for k in ("M", "K"))
    dpn = int(d["dofs_per_node"])

    def xy(node: int) -> list[int]:
        return [dpn * node, dpn * node + 1]

    nodes = [int(b) for b in d["bearing_nodes"]]
    types = [str(s) for s in d["bearing_types"]] if "bearing_types" in d else None
    reaction = [-(q[:, xy(b)] @ Kb.T + v[:, xy(b)] @ Cb.T)
                for b, Kb, Cb in zip(nodes, d["bearing_K"], d["bearing_C"])]
    main = sorted((i for i in range(len(nodes)) if types is None
                   or types[i] == "BearingElement"), key=lambda i: (nodes[i], i))
    energy = 0.5 * (np.einsum("ti,ij,tj->t", v, M, v)
                    + np.einsum("ti,ij,tj->t", q, 0.5 * (K + K.T), q))
    cols = [t, *q[:, xy(PROBE_NODE)].T, *reaction[main[0]].T, *reaction[main[1]].T,
            *sum(reaction).T, energy, W * t, np.full_like(t, W)]
    return crosscheck.table(COLUMNS, np.column_stack(cols))


def files() -> crosscheck.Files:
    return {f"{MODEL}_ref.csv": reference(),
            f"{MODEL}_ref.opt": crosscheck.opt_text(START, STOP, STEP, REL_TOL),
            f"{MODEL}_in.csv": crosscheck.constant_inputs(INPUTS, START, STOP)}


# how --check compares (georotor.host.crosscheck.differing): per column the values span
# 1e-5 m to 1e3 N, so relative to each file's largest value
OPTIONS = {"tol": CHECK_TOL, "relative": True, "exact_time": True}


def main(argv: list[str] | None = None) -> None:
    crosscheck.main(files, HERE, __doc__.splitlines()[0], argv, **OPTIONS)


if __name__ == "__main__":
    main()
