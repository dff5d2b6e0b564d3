"""Finite-element rotors in the core (georotor.rotor.fedata, fe, sparse), against ROSS's
reference data.

ROSS itself is not needed: ``models/fe/ross_reference.json`` holds ROSS 2.3.0's run_modal and
run_unbalance_response results for the exported matrices (written by models/fe/export_ross.py).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from georotor.core.methods import Stepper, stability_theta
from georotor.core.simulate import simulate
from georotor.errors import GeorotorError
from georotor.rotor import fe, fedata
from georotor.rotor.model import EXACT_WORK, RotorModel
from georotor.rotor.sparse import MidpointModel

ROOT = Path(__file__).resolve().parent.parent
REF = json.loads((ROOT / "models" / "fe" / "ross_reference.json").read_text())["models"]
MODELS = fedata.BUNDLED
NDOF = {"rotor_example": 28, "rotor_example_with_damping": 136, "compressor_example": 224}


@pytest.fixture(scope="module")
def models() -> dict[str, fedata.FEModel]:
    return {name: fedata.load(name) for name in MODELS}


def test_bundled_models_load(models) -> None:
    for name, m in models.items():
        assert m.ndof == NDOF[name] == REF[name]["ndof"]
        assert m.dofs_per_node == 4 and m.n_nodes == REF[name]["n_nodes"]
        assert "ross-rotordynamics 2.3.0" in m.provenance
        assert m.speed == REF[name]["export_speed"]
        # the dof mapping is ROSS's: x = 4 node, y = 4 node + 1
        assert (m.dof(5, 0), m.dof(5, 1)) == (20, 21)
        assert math.isclose(m.omega_max(), REF[name]["omega_max"], rel_tol=1e-9)


# --- natural frequencies and the harmonic solution against ROSS ----------------------------
@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("which", ["zero", "export"])
def test_natural_frequencies_equal_ross_run_modal(models, name: str, which: str) -> None:
    """Damped eigenvalues of the state matrix at the speed (gyroscopics included, as ROSS's
    run_modal at speed) equal ROSS's run_modal on the same (frozen) matrices to 0.1 % (the
    issue's tolerance; measured: 2e-8 or better)."""
    m, ref = models[name], REF[name]
    speed = 0.0 if which == "zero" else ref["export_speed"]
    rm = ref["modal"]["frozen"][repr(speed)]
    ours = m.modal_frequencies(speed, num_modes=len(rm["wn"]))
    np.testing.assert_allclose(ours["wn"], rm["wn"], rtol=1e-3)
    np.testing.assert_allclose(ours["wd"], rm["wd"], rtol=1e-3)
    assert np.abs(ours["wn"] / np.asarray(rm["wn"]) - 1).max() < 1e-7  # what is measured
    if which == "export":  # ROSS's own 4-DOF rotor (coefficients at that speed): the same
        np.testing.assert_allclose(ours["wn"], ref["modal"]["ross_4dof"][repr(speed)]["wn"],
                                   rtol=1e-7)


@pytest.mark.parametrize("name", MODELS)
def test_harmonic_solution_equals_ross_unbalance_response(models, name: str) -> None:
    """(K - W^2 M + i W (C + W G)) X = F with ROSS's unbalance convention (Fx = me W^2
    cos(W t + phase), Fy = me W^2 sin(...)) reproduces ROSS's run_unbalance_response on the
    exported matrices, magnitude and phase: G's sign and the forward whirl agree with ROSS."""
    m, u = models[name], REF[name]["unbalance_response"]
    for k, W in enumerate(u["speeds"]):
        F = m.unbalance_phasor(u["unbalance_node"], u["unbalance_magnitude"],
                               u["unbalance_phase"], W)
        X = m.harmonic_response(W, F)
        for d, axis in ((0, "x"), (1, "y")):
            ours = X[m.dof(u["probe_node"], d)]
            fr = u["frozen"]
            ross = fr[f"{axis}_magnitude"][k] * np.exp(1j * fr[f"{axis}_phase"][k])
            assert abs(ours - ross) <= 1e-8 * abs(ross), (W, axis, ours, ross)


def test_unbalance_force_is_rosss(models) -> None:
    """The model's exosystem forcing at time t is ROSS's unbalance_force_over_time."""
    m = models["rotor_example"]
    me, phase, W = 2e-3, 0.7, 321.0
    mod = fe.FERotorModel(m, W, "midpoint", 1e-4, unbalance_node=2, unbalance_me=me,
                          unbalance_phase=phase)
    mod.advance(3e-3)  # the forcing is referenced at the model's time
    f = mod.core.forcing()
    nd = m.ndof
    for tau in (0.0, 1.3e-4, 7e-4):
        t = mod.core.t + tau
        Fq = f(tau)[nd:]
        a = me * W * W
        np.testing.assert_allclose(Fq[[8, 9]], [a * math.cos(W * t + phase),
                                                a * math.sin(W * t + phase)], rtol=1e-12)
        assert np.count_nonzero(Fq) == 2


# --- structure: symplectic form, volume ----------------------------------------------------
def _modal_scaling(m: fedata.FEModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A canonical (symplectic) change of variables in which a one-step map is O(1):
    eta = S^1/2 Phi^T M q, pi = S^-1/2 Phi^T p (all modes, S = diag(omega)). Returns
    (T, T^-1, Phi^T G Phi / sqrt(omega_i omega_j))."""
    n = m.ndof
    w, Phi = m.modes(n)
    s = np.sqrt(w)
    z = np.zeros((n, n))
    T = np.block([[s[:, None] * (Phi.T @ m.M), z], [z, Phi.T / s[:, None]]])
    Ti = np.block([[Phi / s[None, :], z], [z, (m.M @ Phi) * s[None, :]]])
    return T, Ti, (Phi.T @ m.G @ Phi) / np.outer(s, s)


def _form_defect(R: np.ndarray, T, Ti, Gs, W: float, gyro: bool = True) -> float:
    """max |R^T J_G R - J_G| / max |J_G| in the scaled coordinates, J_G = [[W G, I], [-I, 0]]."""
    n = Gs.shape[0]
    JG = np.block([[W * Gs if gyro else np.zeros((n, n)), np.eye(n)],
                   [-np.eye(n), np.zeros((n, n))]])
    Rt = T @ R @ Ti
    return float(np.abs(Rt.T @ JG @ Rt - JG).max() / np.abs(JG).max())


@pytest.mark.parametrize("name", ["rotor_example", "rotor_example_with_damping"])
def test_gyro_strang_preserves_the_gyroscopic_symplectic_form(models, name: str) -> None:
    """For x = (q, p = M v) the flow of M q'' + W G q' + K q = 0 (K symmetric) preserves
    omega = dq ^ dp + (W/2) sum G_ij dq_i ^ dq_j, i.e. R^T J_G R = J_G with J_G = [[W G, I],
    [-I, 0]] (the canonical momentum is p + (W/2) G q). Checked first on the exact flow
    expm(h A), then on gyro-strang's one-step matrix: both to round-off (measured 1e-14 to
    3e-14; bound 1e-12 = a few hundred n eps for 2n = 272 states). Without the G term in J,
    or for methods that do not preserve it (verlet with its momentum flow, RK4), the defect is
    O(h W |G|) or larger (measured >= 3.8e-4). C is set to 0 (a dissipative flow preserves no
    form)."""
    m = dataclasses.replace(models[name], C=np.zeros_like(models[name].C))
    W = REF[name]["export_speed"]
    r = m.rotor(W)
    T, Ti, Gs = _modal_scaling(m)
    h = 0.5 * stability_theta("gyro-strang") / m.omega_max()  # half the explicit limit
    exact = expm(h * r.A)
    gs = Stepper(r, "gyro-strang", h).one_step_matrix()
    assert _form_defect(exact, T, Ti, Gs, W) < 1e-12
    assert _form_defect(gs, T, Ti, Gs, W) < 1e-12
    assert _form_defect(gs, T, Ti, Gs, W, gyro=False) > 1e-4  # the G term is needed
    for other in ("verlet", "rk4"):
        R = Stepper(r, other, h).one_step_matrix()
        assert _form_defect(R, T, Ti, Gs, W) > 1e-4, other


@pytest.mark.parametrize("name", ["rotor_example_with_damping", "compressor_example"])
def test_damping_contracts_volume_like_the_exact_flow(models, name: str) -> None:
    """det R = exp(-h tr(M^-1 C)) for the exact flow and for gyro-strang (kicks are shears with
    det 1; the exact damped gyroscopic drift has det exp(-h tr D), tr(G M^-1) = 0 for skew G).
    log det to 1e-10 relative (measured 1e-13 to 3e-12)."""
    m = models[name]
    r = m.rotor(REF[name]["export_speed"])
    h = 0.5 * stability_theta("gyro-strang") / m.omega_max()
    target = -h * float(np.trace(np.linalg.solve(m.M, m.C)))
    assert target < -0.1  # damping is there
    for R in (expm(h * r.A), Stepper(r, "gyro-strang", h).one_step_matrix()):
        sign, logdet = np.linalg.slogdet(R)
        assert sign > 0 and abs(logdet - target) <= 1e-10 * abs(target)


# --- energy ------------------------------------------------------------------------------
def _energies(mod: fe.FERotorModel, H: float, n: int) -> np.ndarray:
    out = [mod.energy()]
    for _ in range(n):
        mod.advance(H)
        out.append(mod.energy())
    return np.asarray(out)


@pytest.mark.parametrize("method,h,bound", [
    # midpoint preserves every quadratic invariant of a linear flow: round-off only
    ("midpoint", 1e-4, 1e-11),
    # exp-strang on the modal model without forcing is the exact flow: round-off only
    ("modal-strang", 1e-4, 1e-11),
    # kick-drift-kick preserves a modified energy: a bounded oscillation O((omega h)^2) of the
    # excited modes, no drift (measured 1.5e-5 at h omega_max = 1, the static release excites
    # the high modes little)
    ("gyro-strang", 1.0 / 51948.0, 1e-3),
])
def test_energy_conserved_without_damping(models, method: str, h: float, bound: float) -> None:
    """rotor_example has C = 0: released from a static deflection (no forcing afterwards) the
    energy (gyroscopic forces do no work) stays at its start value over 2000 communication
    steps (measured: midpoint 7.1e-14, modal-strang 4.5e-13); for gyro-strang the error does
    not grow (no drift)."""
    m = models["rotor_example"]
    assert not np.any(m.C)
    mod = fe.FERotorModel(m, 500.0, method, h, modes=12, force_node=3, release=(100.0, 50.0))
    E = _energies(mod, 1e-4, 2000)
    rel = np.abs(E / E[0] - 1)
    assert rel.max() < bound
    if method == "gyro-strang":  # no drift: the second half is not worse than the first
        assert rel[1000:].max() < 1.5 * rel[:1000].max()


@pytest.mark.parametrize("path", ["dense", "sparse"])
def test_energy_conserved_with_gyroscopics_on_the_compressor(models, path: str) -> None:
    """The same on the compressor with C = 0 and K symmetrized (its seals' non-symmetric K is
    circulatory: it does work), at 10 000 rpm: only the gyroscopic term remains (W G = 1047 G).
    Over 300 communication steps of 10 midpoint substeps the energy moves by round-off only:
    measured 2.4e-12 on the dense composed map (its rounding acts the same way every step and
    accumulates linearly; 3.1e-10 before the stage solve was balanced, see
    methods._rk_matrices) and 8.1e-12 on the sparse path."""
    m0 = models["compressor_example"]
    m = dataclasses.replace(m0, C=np.zeros_like(m0.C), K=m0.K_sym)
    mod = fe.FERotorModel(m, m0.speed, "midpoint", 1e-4, force_node=29, release=(1e3, 0.0))
    mod.core.force = path
    E = _energies(mod, 1e-3, 300)
    assert np.abs(E / E[0] - 1).max() < 1e-10


# --- sparse == dense midpoint, and the path choice --------------------------------------------
@pytest.mark.parametrize("name", MODELS)
def test_sparse_midpoint_equals_dense_midpoint(models, name: str) -> None:
    """The sparse looped substeps and the dense composed map are the same midpoint map: one
    communication step of 10 substeps with a held force and the unbalance, from a random state,
    agree to 1e-11 of the state's size (measured 7e-15 to 2e-13)."""
    m = models[name]
    W = m.speed
    out = {}
    for force in ("dense", "sparse"):
        mod = fe.FERotorModel(m, W, "midpoint", 1e-4, unbalance_node=2, unbalance_me=1e-3,
                              force_node=3)
        mod.core.force = force
        rng = np.random.default_rng(5)
        x0 = np.concatenate([1e-5 * rng.standard_normal(m.ndof),
                             1e-3 * rng.standard_normal(m.ndof)])
        mod.core.reset(0.0, x0)
        mod.advance(1e-3, (3.0, -2.0))
        mod.advance(1e-3, (1.0, 0.5))
        assert mod.core.paths == {1e-3: force}
        out[force] = mod.core.x
    scale = np.abs(out["dense"]).max()
    assert np.abs(out["sparse"] - out["dense"]).max() <= 1e-11 * scale


def _stacked(m: fedata.FEModel, copies: int) -> fedata.FEModel:
    """``copies`` uncoupled copies of a model: a larger sparse (block-banded) rotor."""
    def bd(A):
        return np.kron(np.eye(copies), A)
    return dataclasses.replace(m, name=f"{m.name}x{copies}", M=bd(m.M), K=bd(m.K), C=bd(m.C),
                               G=bd(m.G), node_positions=np.arange(m.n_nodes * copies, dtype=float),
                               bearing_nodes=np.zeros(0, int), bearing_tags=(), bearing_types=(),
                               bearing_K=np.zeros((0, 2, 2)), bearing_C=np.zeros((0, 2, 2)))


# --- the exact flow -----------------------------------------------------------------------
EPS = float(np.finfo(float).eps)


def _exact_reference():
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    import fe_vs_ross

    return fe_vs_ross


def _round_off(model: fe.FERotorModel, H: float, steps: int, cond: float, anchors: int
               ) -> float:
    """What rounding allows a run of ``steps`` exact steps of H against the eigen reference:
    2 W eps, W = steps EXACT_WORK max(1, H rho) the run's rounding work (model.py), plus
    2 cond(V) eps per propagation of the reference (its eigenvectors' condition)."""
    rho = max(model.core._rate, model.Omega)
    return 2 * EPS * (steps * EXACT_WORK * max(1.0, H * rho) + anchors * cond)


@pytest.mark.parametrize("name", MODELS)
def test_exact_method_is_the_exact_unbalance_response(models, name: str) -> None:
    """``exact`` on the full FE model, the unbalance response from rest at the reference speed
    (ROSS's time_response case): every displacement q and velocity v = M^-1 p after each step
    equals the independent exact solution (the harmonic particular solution plus the
    homogeneous part propagated by the eigen-decomposition of A in (q, v), at every t
    directly: benchmarks/fe_vs_ross.py) to round-off, at H = h = 1e-4 (2000 steps) and at
    H = 1e-2 (20 steps, one exponential each whatever h). A method of finite order is off by
    its truncation error at these steps, orders of magnitude more (benchmarks/fe_vs_ross.py
    prints midpoint's and gauss4's)."""
    ref_mod = _exact_reference()
    m, c = models[name], ref_mod.case(name)
    modes = ref_mod.Modes(m, c["W"])
    nd = m.ndof
    for H, steps in ((1e-4, 2000), (1e-2, 20)):
        mod = fe.FERotorModel(m, c["W"], "exact", 1e-4, probe_node=c["probe"],
                              unbalance_node=c["unb"], unbalance_me=ref_mod.ME)
        t = H * np.arange(1, steps + 1)
        ref = ref_mod.exact_response(m, c["W"], c["unb"], t, list(range(2 * nd)), modes)
        x = np.array([mod.advance(H) for _ in range(steps)])
        q, v = x[:, :nd], np.linalg.solve(m.M, x[:, nd:].T).T
        bound = _round_off(mod, H, steps, modes.cond, 1)  # the reference: each t directly
        assert np.abs(q - ref[:, :nd]).max() <= bound * np.abs(ref[:, :nd]).max(), (name, H)
        assert np.abs(v - ref[:, nd:]).max() <= bound * np.abs(ref[:, nd:]).max(), (name, H)


@pytest.mark.parametrize("name", MODELS)
def test_exact_bulk_outputs_are_the_exact_unbalance_response(models, name: str) -> None:
    """The in-process bulk path (core.simulate.simulate with outputs: the probe rows of the exact
    step map's powers, b points at a time) on the same case, 10 000 points of 1e-4 s: the
    exact solution to the same round-off."""
    ref_mod = _exact_reference()
    m, c = models[name], ref_mod.case(name)
    modes = ref_mod.Modes(m, c["W"])
    mod = fe.FERotorModel(m, c["W"], "exact", 1e-4, probe_node=c["probe"],
                          unbalance_node=c["unb"], unbalance_me=ref_mod.ME)
    run = simulate(mod.system, "exact", 1e-4, mod.core.x, mod.core.forcing(), 1.0,
                   outputs=mod._outputs[:2])
    ref = ref_mod.exact_response(m, c["W"], c["unb"], run.t,
                                 [m.dof(c["probe"], 0), m.dof(c["probe"], 1)], modes)
    bound = _round_off(mod, 1e-4, len(run.t) - 1, modes.cond, 1)
    assert np.abs(run.x - ref).max() <= bound * np.abs(ref).max()


@pytest.mark.parametrize("mode", ["hold", "extrapolate"])
@pytest.mark.parametrize("name", MODELS)
def test_exact_method_is_exact_for_held_and_extrapolated_forces(models, name: str,
                                                                 mode: str) -> None:
    """Force inputs at force_node held over each communication step (a constant exosystem
    block) or extrapolated from the last two points (a ramp): the exact step is the exact
    solution of that piecewise constant or linear forcing, the reference computed per step
    from the closed-form particular solution z_p = alpha + beta tau of z' = A z + b + r tau
    (beta = (K^-1 B s, 0), alpha = (K^-1 (B F - D K^-1 B s), K^-1 B s), s the slope) plus the
    homogeneous part propagated by the eigen-decomposition, to round-off over 20 steps."""
    ref_mod = _exact_reference()
    m, c = models[name], ref_mod.case(name)
    modes = ref_mod.Modes(m, c["W"])
    nd, node, H, steps = m.ndof, c["probe"], 1e-3, 20
    B = m.selector(node).T
    D = m.C + c["W"] * m.G
    Fs = [np.array([100 * math.sin(k + 0.3), 50 * math.cos(2 * k)]) for k in range(steps)]
    mod = fe.FERotorModel(m, c["W"], "exact", 1e-4, force_node=node, input_mode=mode)
    z = np.zeros(2 * nd)
    err = np.zeros(2)
    peak = np.zeros(2)
    for k, F in enumerate(Fs):
        s = (F - Fs[k - 1]) / H if mode == "extrapolate" and k else np.zeros(2)
        cs = np.linalg.solve(m.K, B @ s)
        alpha = np.concatenate([np.linalg.solve(m.K, B @ F - D @ cs), cs])
        beta = np.concatenate([cs, np.zeros(nd)])
        z = modes.propagate(z - alpha, np.array([H]), list(range(2 * nd)))[0].real
        z += alpha + beta * H
        x = mod.advance(H, tuple(F))
        y = np.concatenate([x[:nd], np.linalg.solve(m.M, x[nd:])])
        for i, sl in enumerate((slice(0, nd), slice(nd, None))):
            err[i] = max(err[i], np.abs(y[sl] - z[sl]).max())
            peak[i] = max(peak[i], np.abs(z[sl]).max())
    bound = _round_off(mod, H, steps, modes.cond, steps)  # the reference: step by step
    assert np.all(err <= bound * peak), (err / peak, bound)


@pytest.mark.parametrize("method", ["midpoint", "exp-strang", "gauss4", "gyro-strang", "rk4"])
def test_the_other_methods_composed_maps_are_unchanged(models, method: str) -> None:
    """The exact flow added a path (Stepper.extended_power) that every method's composed map
    now takes: for the others it is the N-th power of the extended one-step matrix by binary
    powering, as before, bit for bit."""
    m = models["rotor_example"]
    h = 1e-6 if method in ("gyro-strang", "rk4") else 1e-4
    mod = fe.FERotorModel(m, 500.0, method, h, unbalance_node=2, unbalance_me=1e-3)
    core = mod.core
    fz = core.forcing()
    H = 7 * h
    Phi = RotorModel.step_map(core, H, 500.0, fz)
    S = core.stepper(H / 7).extended_matrix(fz)
    np.testing.assert_array_equal(Phi, np.linalg.matrix_power(S, 7)[: core.system.n])


def test_path_choice_by_operation_count(models) -> None:
    """Dense when one composed product (n_s (n_s + m)) is cheaper than N sparse substeps, sparse
    otherwise: a small model is dense, a large one sparse at one substep, and a step of many
    substeps goes dense again."""
    small = MidpointModel(models["rotor_example"].rotor(500.0), 1e-4)
    assert small.choose(1e-4, 2) == "dense"
    big = _stacked(models["compressor_example"], 4)  # 896 dof, 1792 states
    mod = MidpointModel(big.rotor(big.speed), 1e-4)
    assert mod.choose(1e-4, 2) == "sparse"
    assert mod.choose(1e-4 * 200, 2) == "dense"


# --- modal reduction ---------------------------------------------------------------------
def test_modal_basis_and_reduced_stability_limit(models) -> None:
    """Phi is M-orthonormal, the reduced model has M = I, and its omega_max is that of the
    kept modes: the explicit limit 2/omega_max grows from 2.3 us (full) to 0.23 ms (16 modes)."""
    m = models["rotor_example_with_damping"]
    w, Phi = m.modes(16)
    np.testing.assert_allclose(Phi.T @ m.M @ Phi, np.eye(16), atol=1e-10)
    mod = fe.FERotorModel(m, 400.0, "modal-strang", 1e-4, modes=16)
    assert mod.stepped_method == "exp-strang"
    assert math.isclose(mod.omega_max(), w[-1], rel_tol=1e-6)
    lim = mod.explicit_limits()
    assert lim["gyro-strang"] > 50 * 2.0 / m.omega_max()
    assert math.isclose(lim["verlet"], 2.0 / w[-1], rel_tol=1e-6)


def test_modal_reduction_converges_to_the_full_harmonic_response(models) -> None:
    """The reduced model's steady unbalance response tends to the full one as r grows
    (measured at the probe, 300 rad/s: 2.7e-2, 8.2e-3, 2.0e-3, 2.0e-5, 1.7e-6 for r = 2..32)."""
    m = models["rotor_example_with_damping"]
    u = REF[m.name]["unbalance_response"]
    W = 300.0
    F = m.unbalance_phasor(u["unbalance_node"], 1e-3, 0.0, W)
    probe = [m.dof(u["probe_node"], 0), m.dof(u["probe_node"], 1)]
    X = m.harmonic_response(W, F)[probe]
    errs = []
    for r in (2, 4, 8, 16, 32):
        R, Phi = m.reduce(r, W)
        eta = np.linalg.solve(R.K - W * W * np.eye(r) + 1j * W * (R.C + W * R.G), Phi.T @ F)
        errs.append(np.abs((Phi @ eta)[probe] - X).max() / np.abs(X).max())
    assert all(b < a for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < 1e-5


# --- stability limits ---------------------------------------------------------------------
def test_explicit_methods_refuse_h_beyond_the_limit(models) -> None:
    m = models["rotor_example"]
    with pytest.raises(GeorotorError, match=r"h must be below 3\.85\d*e-05"):
        fe.FERotorModel(m, 500.0, "gyro-strang", 1e-4)
    fe.FERotorModel(m, 500.0, "gyro-strang", 3.8e-5)  # below the limit: fine
    fe.FERotorModel(m, 500.0, "midpoint", 1e-2)  # implicit: any h


# --- speed-dependent bearings ------------------------------------------------------------------
def test_speed_dependent_matrices(models) -> None:
    """K(W), C(W) of the compressor (bearings and seals tabulated over speed): the exported K
    and C at the export speed; each grid point's coefficients there; linear in between; the
    end values held outside the grid (reported); the models without a grid: K, C."""
    m = models["compressor_example"]
    with np.load(fedata.bundled_path("compressor_example"), allow_pickle=False) as d:
        K_shaft, C_shaft = d["K_shaft"], d["C_shaft"]  # ROSS's matrices without the bearings
    K, C, inside = m.matrices_at(m.speed)
    assert inside
    np.testing.assert_allclose(K, m.K, rtol=0, atol=1e-12 * np.abs(m.K).max())
    np.testing.assert_allclose(C, m.C, rtol=0, atol=1e-12 * np.abs(m.C).max())
    g = m.speed_grid
    for i in (0, 5, len(g) - 1):
        K, C, inside = m.matrices_at(g[i])
        assert inside
        np.testing.assert_allclose(K - K_shaft, m.scatter(m.bearing_K_grid[:, i]),
                                   rtol=0, atol=1e-9 * np.abs(m.K).max())
        np.testing.assert_allclose(C - C_shaft, m.scatter(m.bearing_C_grid[:, i]),
                                   rtol=0, atol=1e-9 * np.abs(m.C).max())
    mid = 0.5 * (g[3] + g[4])
    Kb, Cb, _ = m.coefficients_at(mid)
    np.testing.assert_allclose(Kb, 0.5 * (m.bearing_K_grid[:, 3] + m.bearing_K_grid[:, 4]))
    for W, end in ((0.0, 0), (g[0] - 1.0, 0), (3 * g[-1], -1)):
        Kb, Cb, inside = m.coefficients_at(W)
        assert not inside
        np.testing.assert_array_equal(Kb, m.bearing_K_grid[:, end])
    r = models["rotor_example"]
    K, C, inside = r.matrices_at(123.0)
    assert K is r.K and C is r.C and inside and r.Ksdt is not None


# --- bad input ------------------------------------------------------------------------------
def _save(path: Path, **arrays) -> Path:
    np.savez(path, **arrays)
    return path


@pytest.fixture
def good(models) -> dict[str, np.ndarray]:
    m = models["rotor_example"]
    return {"M": m.M, "K": m.K, "C": m.C, "G": m.G, "dofs_per_node": np.int64(4),
            "node_positions": m.node_positions}


def test_a_users_npz_loads(tmp_path: Path, good) -> None:
    m = fedata.load(_save(tmp_path / "mine.npz", **good))
    assert m.name == "mine" and m.ndof == 28 and m.bearing_elements() == []


@pytest.mark.parametrize("change,match", [
    (lambda d: d.pop("K"), r"lacks the key\(s\) K"),
    (lambda d: d.update(M=d["M"] + np.triu(np.full((28, 28), 1e-3), 1)),
     r"model\['M'\].*symmetric"),
    (lambda d: d.update(M=-d["M"]), r"model\['M'\].*positive definite"),
    (lambda d: d.update(M=np.zeros((28, 28))),
     r"model\['M'\]: is all zero: must be positive definite"),
    (lambda d: d.update(G=np.abs(d["G"])), r"model\['G'\].*skew"),
    (lambda d: d.update(K=d["K"][:20, :20]), r"model\['K'\].*shape of M, \(28, 28\)"),
    (lambda d: d.update(C=np.zeros((28, 27))), r"model\['C'\].*square"),
    (lambda d: d.update(K=d["K"].astype(np.float32)), r"model\['K'\].*float64"),
    (lambda d: d.update(K=np.where(np.eye(28) > 0, np.nan, d["K"])), r"model\['K'\].*finite"),
    (lambda d: d.update(dofs_per_node=np.int64(5)), r"dofs_per_node.*4 .*or 6"),
    (lambda d: d.update(node_positions=np.zeros(6)), r"node_positions.*7 numbers"),
    (lambda d: d.update(bearing_nodes=np.array([0, 9]), bearing_K=np.zeros((2, 2, 2)),
                        bearing_C=np.zeros((2, 2, 2))), r"bearing_nodes.*0\.\.6"),
    (lambda d: d.update(Ksdt=np.zeros((28, 3))), r"model\['Ksdt'\].*square"),
    (lambda d: d.update(coef_speed_grid=np.array([1.0, 2.0])), r"speed grid needs all of"),
    (lambda d: d.update(bearing_nodes=np.array([0]), bearing_K=np.zeros((1, 2, 2)),
                        bearing_C=np.zeros((1, 2, 2)), coef_speed_grid=np.array([2.0, 1.0]),
                        bearing_K_grid=np.zeros((1, 2, 2, 2)),
                        bearing_C_grid=np.zeros((1, 2, 2, 2))), r"strictly increasing"),
    (lambda d: d.update(bearing_nodes=np.array([0]), bearing_K=np.zeros((1, 2, 2)),
                        bearing_C=np.zeros((1, 2, 2)), coef_speed_grid=np.array([1.0, 2.0]),
                        bearing_K_grid=np.zeros((1, 3, 2, 2)),
                        bearing_C_grid=np.zeros((1, 2, 2, 2))), r"bearing_K_grid.*\(1, 2, 2, 2\)"),
    (lambda d: d.update(probe_node=np.int64(7)), r"probe_node.*0\.\.6"),
])
def test_malformed_models_are_refused_naming_the_key(tmp_path: Path, good, change, match) -> None:
    change(good)
    with pytest.raises(GeorotorError, match=match):
        fedata.load(_save(tmp_path / "bad.npz", **good))


def test_missing_and_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(GeorotorError, match="not found"):
        fedata.load(tmp_path / "nope.npz")
    with pytest.raises(GeorotorError, match="no bundled model 'nope'.*rotor_example"):
        fedata.load("nope")
    (tmp_path / "junk.npz").write_bytes(b"this is not a zip archive")
    with pytest.raises(GeorotorError, match="not a readable .npz"):
        fedata.load(tmp_path / "junk.npz")
    np.save(tmp_path / "one.npy", np.eye(3))
    with pytest.raises(GeorotorError, match="single .npy array"):
        fedata.load(tmp_path / "one.npy")


class _Bomb:
    """Unpickling this would create the file ``marker``: it must never happen."""

    marker = ""

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


def test_a_pickled_object_array_is_refused_and_never_runs(tmp_path: Path, good) -> None:
    bomb = _Bomb()
    bomb.marker = str(tmp_path / "exploded")
    good["K"] = np.array([bomb], dtype=object)
    path = tmp_path / "evil.npz"
    np.savez(path, **good)  # numpy pickles the object array
    assert b"exploded" in path.read_bytes()  # the pickle is in there
    with pytest.raises(GeorotorError, match=r"model\['K'\].*refused.*never unpickled"):
        fedata.load(path)
    assert not (tmp_path / "exploded").exists()


def test_nodes_modes_and_methods_out_of_range(models) -> None:
    m = models["rotor_example"]
    with pytest.raises(GeorotorError, match=r"probe_node: node 7 out of range.*0\.\.6"):
        fe.FERotorModel(m, 500.0, probe_node=7)
    with pytest.raises(GeorotorError, match=r"unbalance_node: must be >= -1, got -2"):
        fe.FERotorModel(m, 500.0, unbalance_node=-2)  # (-1: the model file's own node)
    with pytest.raises(GeorotorError, match=r"modes: must be in 1\.\.28"):
        fe.FERotorModel(m, 500.0, "modal-strang", modes=29)
    with pytest.raises(GeorotorError, match=r"unknown method 'nope'.*modal-strang"):
        fe.FERotorModel(m, 500.0, "nope")


def test_release_from_a_singular_k_is_refused(models) -> None:
    """A release test needs K q0 = F solvable: the free-free shaft (K_shaft, no bearings) has
    rigid-body modes, so it is refused with a message instead of a meaningless deflection."""
    m = models["rotor_example"]
    with np.load(fedata.bundled_path("rotor_example"), allow_pickle=False) as d:
        free = dataclasses.replace(m, K=d["K_shaft"])
    with pytest.raises(GeorotorError, match="release_Fx: K is singular"):
        fe.FERotorModel(free, 500.0, release=(1.0, 0.0))
    fe.FERotorModel(free, 500.0)  # without a release it runs (from q = 0)
