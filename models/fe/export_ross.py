"""Export finite-element rotor models from ROSS to plain ``.npz`` files, plus ROSS reference data.

ROSS is an *optional* tool here: it is needed only to run this script, never by georotor at run
time or inside an FMU. Run it with a Python that has ROSS installed, for example::

    python3 -m venv /tmp/rossenv
    /tmp/rossenv/bin/pip install 'ross-rotordynamics==2.3.0' 'plotly<6'
    /tmp/rossenv/bin/python models/fe/export_ross.py            # writes into models/fe/

(``ross-rotordynamics`` 3.x needs Python >= 3.13; 2.3.0 is the newest that installs on 3.11 and
it imports only with ``plotly<6``.) Options: ``--models NAME ...``, ``--out-dir DIR``,
``--repeats N`` (ROSS Newmark timing runs), ``--also-6dof`` (also write ``<name>_6dof.npz``),
``--no-time-response`` (skip the slow time-response references, keeping those already in the
json), ``--frequency-domain-only`` (write only the Campbell and unbalance-response references
below into the json, leaving the .npz files and every other reference as they are),
``--runup-only`` (write only the run-up references, ROSS's run-ups and their DOP853 solutions,
about 15 minutes).

What is written
---------------
``<name>.npz`` for ``rotor_example``, ``rotor_example_with_damping`` and ``compressor_example``
(``np.savez_compressed``; every entry loads with ``np.load(..., allow_pickle=False)``):

``M, K, C, G, Ksdt``   ndof x ndof float64. Equation of motion at constant speed W:
                       ``M q'' + (C + W G) q' + K q = F``; ``Ksdt`` multiplies the angular
                       acceleration W' (``+ W' Ksdt q``) when the speed varies.
``dofs_per_node``      4: per node ``[x, y, alpha, beta]``, global index ``4 * node + local``.
``node_positions``     axial node positions [m]; node numbers are ROSS's (0-based).
``speed``              the export speed [rad/s]: speed-dependent bearing/seal K, C (and M) were
                       evaluated at ``frequency = speed`` (what ROSS does for a run at that speed).
``speed_dependent``    bool: whether any bearing/seal coefficient depends on speed.
``provenance``         str: tool, version, functions and arguments.
``bearing_nodes, bearing_tags, bearing_types, bearing_K, bearing_C``
                       each bearing/seal element: node, ROSS tag, class name, and its lateral 2x2
                       stiffness ``[[kxx, kxy], [kyx, kyy]]`` / damping at ``speed``
                       (acting on dofs ``4 n + 0, 4 n + 1``; none of these models links nodes).
``K_shaft, C_shaft``   K and C without bearings/seals (shaft and disks only), so that
                       ``K(W) = K_shaft + sum_b P_b^T bearing_K(W) P_b`` (and the same for C).
``coef_speed_grid, bearing_K_grid, bearing_C_grid``
                       only for speed-dependent models: ROSS's interpolated coefficients on a
                       speed grid inside every element's table (no extrapolation), shape
                       (n_bearings, n_speeds, 2, 2), for a user who wants K(W), C(W) over speed.
``omega_max``          highest undamped natural frequency sqrt(max eig(sym(K), M)) [rad/s].
``Ip``                 polar moment of inertia of the rotating assembly about the shaft axis
                       [kg m2] (FERotor.fmu's default J): ROSS's ``rotor.Ip``, the sum of the
                       shaft elements' ``Im`` and the disks' ``Ip`` (georotor.host.ross).
``probe_node, unbalance_node``
                       the model's own default nodes (FERotor.fmu's -1), MODELS below.

The .npz is written by ``georotor.host.ross.export_arrays`` (what ``georotor export-ross``
writes for any ROSS rotor): this script adds the models' settings and the references.

``ross_reference.json``: ROSS ``run_modal`` natural frequencies, critical speeds, unbalance
responses at a probe node and ``run_time_response`` references (with wall times), per model;
see its ``conventions`` entry. ``campbell`` and ``unbalance_bode`` (the references of
``georotor campbell`` and ``georotor unbalance``): ROSS's ``run_campbell`` and the
``run_modal`` eigenvalues at the same speeds, and ``run_unbalance_response`` over speed with
the orbit's major axis from ROSS's ``Orbit``, all on ROSS's own 4-DOF rotor
(``convert_6dof_to_4dof``: bearing and seal coefficients at each speed, ROSS's spline).

Why 4 DOF per node (lateral only) and not ROSS's 6
--------------------------------------------------
ROSS 2.3.0 assembles 6 DOF per node ``[x, y, z, alpha, beta, theta]``. In all three models the
axial/torsional block (z, theta) is *exactly* uncoupled from the lateral block in M, K, C, G and
Ksdt (every cross entry is 0.0), and no bearing has axial stiffness and nothing restrains torsion,
so K is singular: two rigid-body modes (axial translation, torsional rotation) at 0 rad/s.
Keeping them would (a) make K singular (no static solution, zero-frequency modes that a modal
truncation must special-case), (b) put axial/torsional modes that an unbalance never excites
into the modal list and the modal basis, and (c) in ``rotor_example`` and ``compressor_example``
raise the highest natural frequency (the explicit stability limit 2/omega_max) through the very
stiff axial bar modes: 5.89e4 vs 5.19e4 rad/s and 9.29e5 vs 8.03e5 rad/s. Removing z and theta
(``ross.utils.remove_dofs``, i.e. ``ross.utils.convert_6dof_to_4dof``) changes nothing in the
lateral dynamics: the unbalance response is identical to round-off (checked: ROSS's Newmark on the
6-DOF and 4-DOF rotors agree to ~1e-18 m) and the lateral natural frequencies of ROSS's
``run_modal`` are reproduced exactly; ROSS's modal list on the 6-DOF rotor additionally contains
the first axial/torsional modes, which ``ross_reference.json`` marks with ``lateral: false``.
``--also-6dof`` writes the full 6-DOF matrices as well (``<name>_6dof.npz``, singular K).

Speed-dependent coefficients
----------------------------
Only ``compressor_example`` has speed-dependent elements (2 bearings and 12 seals, tables over
418.9-1151.9 rad/s for the bearings). It is exported at 1047.1976 rad/s (10 000 rpm), a node of
every table and close to the first critical speed; the other two models have constant
coefficients and their ``speed`` is only the speed of their reference responses. ROSS
interpolates tables with ``scipy.interpolate.UnivariateSpline`` and *extrapolates* outside them,
so ROSS's ``run_modal(0)`` on the compressor uses extrapolated coefficients; the reference file
gives that (``ross_6dof``/``ross_4dof``) and also the frequencies with coefficients frozen at the
export speed (``frozen``), which are the ones the exported matrices must reproduce.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import datetime
import io
import json
import os
import platform
import sys
import time
import types
import warnings
from pathlib import Path

import numpy as np
import scipy
import scipy.linalg as sla

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent / "fmu_src"))

from georotor.host.ross import export_arrays, lateral_dofs, omega_max  # noqa: E402

ROSS_VERSION_PINNED = "2.3.0"

# Per model: export speed [rad/s], unbalance and probe nodes (ROSS node numbers, 0-based), and the
# speeds of the harmonic unbalance references (the near-critical ones are added from ROSS's
# run_critical_speed).
MODELS = {
    "rotor_example": dict(
        speed=500.0,
        unbalance_node=2,  # disk 0
        probe_node=3,  # mid-span
        speeds=[50.0, 200.0, 400.0, 500.0, 800.0],
    ),
    "rotor_example_with_damping": dict(
        speed=400.0,
        unbalance_node=12,  # disk 0
        probe_node=18,  # mid-span between the bearings (nodes 4 and 31)
        speeds=[100.0, 300.0, 400.0, 700.0],
    ),
    "compressor_example": dict(
        speed=2 * np.pi * 10000 / 60,  # 10 000 rpm, a node of every coefficient table
        unbalance_node=29,  # central impeller
        probe_node=28,
        speeds=[450.0, 600.0, 800.0, 1047.1975511965977, 1150.0],
    ),
}
# Speeds [rad/s] of the frequency-domain references (georotor campbell / unbalance). The
# compressor's are the nodes of its exported coefficient grid (where georotor's linear K(W),
# C(W) equal ROSS's spline exactly) and, for the unbalance, also the midpoints between them
# (where they differ by the interpolation); the others cover 0 to past the 6th mode's
# critical speed.
CAMPBELL_MODES = 6  # run_campbell(frequencies=6), ROSS's default
FREQUENCY_DOMAIN = {
    "rotor_example": dict(campbell=np.linspace(0.0, 1000.0, 11),
                          unbalance=np.linspace(10.0, 1000.0, 12)),
    "rotor_example_with_damping": dict(campbell=np.linspace(0.0, 800.0, 9),
                                       unbalance=np.linspace(20.0, 1200.0, 12)),
    "compressor_example": dict(campbell="grid", unbalance="grid+mid"),
}
# Run-ups and coast-downs (the references of FERotor.fmu's drive mode, tests/test_runup.py and
# benchmarks/fe_runup.py): per model, (name, speed ramp as (t, W) points, T) from rest, the
# unbalance and probe of MODELS, dt = DT; ROSS's own run-up and a tight DOP853 reference
# (models/fe/runup_reference.py) at every RUNUP_DECIMATE-th step. rotor_example passes its
# first critical speeds (91.8 / 96.3 rad/s), rotor_example_with_damping its (181.8 / 187.6).
RUNUPS = {
    "rotor_example": [("runup", ((0.0, 0.0), (0.6, 150.0)))],
    "rotor_example_with_damping": [("runup", ((0.0, 0.0), (0.6, 300.0))),
                                   ("coastdown", ((0.0, 300.0), (0.6, 0.0)))],
}
RUNUP_DECIMATE = 10
# DOP853's tolerance: the prototype's check against 1e-11 differed by 1e-12 of the peak, far
# below the schemes' errors (1e-4 .. 1e-3) it measures.
RUNUP_RTOL = 1e-10
UNBALANCE_ME = 1e-3  # kg m
UNBALANCE_PHASE = 0.0  # rad
T_END = 1.0  # s
DT = 1e-4  # s
DECIMATE = 10
NUM_MODES = 16  # ROSS run_modal num_modes -> num_modes // 2 = 8 natural frequencies

def modal_dict(modal, ndof6: int | None = None) -> dict:
    """Plain-data view of a ROSS ModalResults (first num_modes // 2 modes)."""
    n = len(modal.wn)
    ev = np.asarray(modal.evalues)[:n]
    d = dict(
        speed=float(modal.speed),
        wn=[float(x) for x in modal.wn],
        wd=[float(x) for x in modal.wd],
        damping_ratio=[float(x) for x in modal.damping_ratio],
        evalues_real=[float(x) for x in ev.real],
        evalues_imag=[float(x) for x in ev.imag],
    )
    if ndof6 is not None:  # mark lateral vs axial/torsional modes of the 6-DOF rotor
        vec = np.asarray(modal.evectors)[:ndof6, :n]
        lat = lateral_dofs(ndof6)
        share = np.linalg.norm(vec[lat], axis=0) / np.linalg.norm(vec, axis=0)
        d["lateral"] = [bool(s > 0.5) for s in share]
    return d


def frozen_rotor(rotor4, M, K, C):
    """A ROSS rotor (4-DOF view) whose M, K, C are fixed to the exported matrices.

    Made the way ``ross.utils.convert_6dof_to_4dof`` makes its rotor (replacing the matrix methods
    and unwrapping the cached methods), so that ROSS's own run_modal / run_unbalance_response /
    run_time_response run on exactly the exported matrices at any speed.
    """
    new = copy.copy(rotor4)
    new.M = lambda frequency=None, synchronous=False: M.copy()
    new.K = lambda frequency=None: K.copy()
    new.C = lambda frequency=None: C.copy()
    for name in ("run_modal", "_run_freq_response"):
        meth = getattr(rotor4, name)
        fn = getattr(meth, "__wrapped__", meth)
        fn = getattr(fn, "__func__", fn)
        new.__dict__[name] = types.MethodType(fn, new)
    return new


def unbalance_probe(rotor, speeds, unb_node, probe_node, ndof_per_node):
    resp = rotor.run_unbalance_response(
        node=[unb_node],
        unbalance_magnitude=[UNBALANCE_ME],
        unbalance_phase=[UNBALANCE_PHASE],
        frequency=np.asarray(speeds, dtype=float),
    )
    fr = np.asarray(resp.forced_resp)
    X = fr[ndof_per_node * probe_node + 0]
    Y = fr[ndof_per_node * probe_node + 1]
    return dict(
        x_magnitude=[float(v) for v in np.abs(X)],
        x_phase=[float(v) for v in np.angle(X)],
        y_magnitude=[float(v) for v in np.abs(Y)],
        y_phase=[float(v) for v in np.angle(Y)],
    )


def exact_unbalance_time_response(M, K, C, G, W, node, me, phase, t_out):
    """Exact response from rest to F = me W^2 (cos(Wt+phase), sin(Wt+phase)) at `node`.

    Computed with numpy/scipy from the exported matrices (not by ROSS):
    q(t) = Re(X e^{iWt}) - [e^{At} z_p(0)]_q, with (K - W^2 M + iW(C + W G)) X = F_hat.
    """
    n = M.shape[0]
    Fh = np.zeros(n, dtype=complex)
    Fh[4 * node + 0] = me * W**2 * np.exp(1j * phase)
    Fh[4 * node + 1] = -1j * me * W**2 * np.exp(1j * phase)
    X = np.linalg.solve(K - W**2 * M + 1j * W * (C + W * G), Fh)
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ (C + W * G)]])
    zp0 = np.concatenate([X.real, (1j * W * X).real])
    dt_out = t_out[1] - t_out[0]
    E = sla.expm(A * dt_out)
    hom = np.empty((len(t_out), n))
    w = -zp0
    for k in range(len(t_out)):
        hom[k] = w[:n]
        w = E @ w
    q = (X[None, :] * np.exp(1j * W * t_out)[:, None]).real + hom
    return q


@contextlib.contextmanager
def quiet():
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def export_model(rs, name: str, cfg: dict, args) -> dict:
    from ross.utils import convert_6dof_to_4dof  # ROSS is optional: imported only here

    rotor = getattr(rs, name)()
    W = float(cfg["speed"])
    ndof6 = rotor.ndof
    assert rotor.number_dof == 6, "expected ROSS's 6-DOF elements"
    nodes_pos = np.asarray(rotor.nodes_pos, dtype=np.float64)
    n_nodes = len(nodes_pos)
    assert ndof6 == 6 * n_nodes

    # --- the .npz: georotor.host.ross.export_arrays (what `georotor export-ross` writes) -------
    brgs = list(rotor.bearing_elements)
    speed_dependent = any(b.frequency is not None for b in brgs)
    arrays, _ = export_arrays(rotor, coefficient_grid(rotor) if speed_dependent else None, W,
                              cfg["probe_node"], cfg["unbalance_node"], f"ross.{name}()")
    M, K, C, G = (arrays[k] for k in ("M", "K", "C", "G"))
    # the full 6-DOF matrices (--also-6dof and omega_max_6dof)
    M6 = np.asarray(rotor.M(frequency=W), dtype=np.float64)
    K6 = np.asarray(rotor.K(W), dtype=np.float64)
    C6 = np.asarray(rotor.C(W), dtype=np.float64)
    G6 = np.asarray(rotor.G(), dtype=np.float64)
    Ks6 = np.asarray(rotor.Ksdt(), dtype=np.float64)
    wmax4 = float(arrays["omega_max"])
    wmax6 = omega_max(K6, M6)
    provenance = str(arrays["provenance"])
    out = Path(args.out_dir) / f"{name}.npz"
    np.savez_compressed(out, **arrays)
    check_npz(out, arrays)
    print(f"  wrote {out} ({out.stat().st_size / 1e6:.2f} MB), ndof {M.shape[0]}")
    if args.also_6dof:
        arr6 = dict(arrays)
        arr6.update(
            M=M6,
            K=K6,
            C=C6,
            G=G6,
            Ksdt=Ks6,
            K_shaft=np.asarray(rotor.K0, dtype=np.float64),
            C_shaft=np.asarray(rotor.C0, dtype=np.float64),
            dofs_per_node=np.array(6, dtype=np.int64),
            omega_max=np.array(wmax6, dtype=np.float64),
            provenance=np.array(
                provenance.replace(
                    "reduced from 6 to 4 DOF per node by deleting the uncoupled z and theta DOFs "
                    "(as ross.utils.remove_dofs / convert_6dof_to_4dof), order [x, y, alpha, "
                    "beta], index 4*node+local",
                    "full 6 DOF per node [x, y, z, alpha, beta, theta], index 6*node+local "
                    "(singular K: axial and torsional rigid-body modes)",
                )
            ),
        )
        for k in ("bearing_K", "bearing_C", "coef_speed_grid", "bearing_K_grid", "bearing_C_grid"):
            arr6.pop(k, None)  # 2x2 lateral blocks are the same; keep the 6-DOF file lean
        out6 = Path(args.out_dir) / f"{name}_6dof.npz"
        np.savez_compressed(out6, **arr6)
        check_npz(out6, arr6)
        print(f"  wrote {out6} ({out6.stat().st_size / 1e6:.2f} MB), ndof {ndof6}")

    # --- ROSS reference data --------------------------------------------------------------------
    rotor4 = convert_6dof_to_4dof(rotor)
    frozen = frozen_rotor(rotor4, M, K, C)
    ref: dict = dict(
        npz=f"{name}.npz",
        ross_function=f"ross.{name}()",
        n_nodes=n_nodes,
        ndof=int(M.shape[0]),
        ndof_ross_6dof=int(ndof6),
        dofs_per_node=4,
        export_speed=W,
        speed_dependent_coefficients=bool(speed_dependent),
        omega_max=wmax4,
        omega_max_6dof=wmax6,
        explicit_step_limit_2_over_omega_max=2.0 / wmax4,
        bearings=[
            dict(
                tag=str(b.tag),
                type=type(b).__name__,
                node=int(b.n),
                table_speeds=None if b.frequency is None else [float(f) for f in b.frequency],
            )
            for b in brgs
        ],
        K_asymmetry=float(np.abs(K - K.T).max() / np.abs(K).max()),
    )
    print("  run_modal ...")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        modal = dict(
            num_modes_arg=NUM_MODES,
            note=(
                "ross_6dof: rotor.run_modal(speed, num_modes=16) on ROSS's 6-DOF rotor "
                "(coefficients evaluated at each speed; 'lateral' marks lateral modes); "
                "ross_4dof: the same on ross.utils.convert_6dof_to_4dof(rotor); frozen: the same "
                "on that rotor with M, K, C fixed to the exported matrices (coefficients at "
                "export_speed), which is what the .npz reproduces at any speed. Selection as "
                "in ROSS 2.3.0 (sparse=True): the 2*num_modes eigenvalues of the state matrix "
                "nearest 1 (ARPACK, sigma=1), |lambda| > 0.1, sorted by wd = Im(lambda) with "
                "wd > 0 first; wn = |lambda|, so wn is not monotone when modes are damped. "
                "Select the same way (smallest |lambda| first) when comparing: sorting the "
                "whole spectrum by wd picks overdamped near-real eigenvalues of "
                "rotor_example_with_damping (shaft proportional damping) at speed > 0"
            ),
            ross_6dof={},
            ross_4dof={},
            frozen={},
        )
        for s in sorted({0.0, W}):
            key = repr(float(s))
            modal["ross_6dof"][key] = modal_dict(rotor.run_modal(s, num_modes=NUM_MODES), ndof6)
            modal["ross_4dof"][key] = modal_dict(rotor4.run_modal(s, num_modes=NUM_MODES))
            modal["frozen"][key] = modal_dict(frozen.run_modal(s, num_modes=NUM_MODES))
        ref["modal"] = modal
        crit = rotor4.run_critical_speed(num_modes=NUM_MODES)
        ref["critical_speeds_ross_4dof"] = dict(
            note="rotor4.run_critical_speed(num_modes=16): speeds where wn (or wd) = speed",
            wn=[float(x) for x in crit.wn()],
            wd=[float(x) for x in crit.wd()],
        )

    # --- harmonic unbalance response at the probe -------------------------------------------
    print("  unbalance responses ...")
    unb, probe = int(cfg["unbalance_node"]), int(cfg["probe_node"])
    cw = np.asarray(ref["critical_speeds_ross_4dof"]["wn"])
    near = float(cw[0])
    if not np.any(C):  # undamped: the response is singular at a critical speed; stay 2 % below
        near *= 0.98
    speeds = sorted(set([float(s) for s in cfg["speeds"]] + [near, W]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ub = dict(
            note=(
                "complex amplitudes of q(t) = Re(Q exp(i W t)) at the probe node (x: dof "
                "4*probe_node, y: dof 4*probe_node+1) for the unbalance force Fx = me W^2 cos(W t "
                "+ phase), Fy = me W^2 sin(W t + phase); 'frozen' solves (K - W^2 M + i W (C + W "
                "G)) Q = F with the exported matrices (ROSS run_unbalance_response on the frozen "
                "rotor); 'ross' is ROSS's own run_unbalance_response with K(W), C(W) evaluated "
                "at each W (identical to 'frozen' for constant coefficients)"
            ),
            unbalance_node=unb,
            unbalance_magnitude=UNBALANCE_ME,
            unbalance_phase=UNBALANCE_PHASE,
            probe_node=probe,
            speeds=speeds,
            near_critical_speed=near,
            frozen=unbalance_probe(frozen, speeds, unb, probe, 4),
            ross=unbalance_probe(rotor4, speeds, unb, probe, 4),
        )
    ref["unbalance_response"] = ub

    # --- time response ------------------------------------------------------------------------
    if not args.no_time_response:
        ref["time_response"] = time_response_refs(rotor, rotor4, M, K, C, G, W, unb, probe, args)
    return ref


def coefficient_grid(rotor) -> np.ndarray:
    """The speed grid export_model writes for a speed-dependent rotor (inside every table)."""
    brgs = [b for b in rotor.bearing_elements if b.frequency is not None]
    lo = max(min(b.frequency) for b in brgs)
    hi = min(max(b.frequency) for b in brgs)
    return np.linspace(lo, hi, 15)


def frequency_domain_refs(rs, name: str, cfg: dict) -> dict:
    """ROSS's run_campbell (with the run_modal eigenvalue pool at the same speeds) and
    run_unbalance_response over speed (with the orbit's major axis), on ROSS's 4-DOF rotor."""
    from ross.results import Orbit
    from ross.utils import convert_6dof_to_4dof

    with warnings.catch_warnings(), quiet():
        warnings.simplefilter("ignore")
        rotor4 = convert_6dof_to_4dof(getattr(rs, name)())
    spec = FREQUENCY_DOMAIN[name]
    if isinstance(spec["campbell"], str):  # "grid": the coefficient grid's speeds
        grid = coefficient_grid(rotor4)
        camp_speeds = grid
        unb_speeds = np.sort(np.concatenate([grid, 0.5 * (grid[1:] + grid[:-1])]))
    else:
        camp_speeds, unb_speeds = spec["campbell"], spec["unbalance"]
    k = CAMPBELL_MODES
    print(f"  run_campbell ({len(camp_speeds)} speeds) ...")
    with warnings.catch_warnings(), quiet():
        warnings.simplefilter("ignore")
        camp = rotor4.run_campbell(np.asarray(camp_speeds, float), frequencies=k)
        whirl = {0.0: "forward", 0.5: "mixed", 1.0: "backward"}
        pools = []
        for w in camp_speeds:  # the eigenvalues run_campbell chose from (its num_modes)
            m = rotor4.run_modal(float(w), num_modes=2 * (k + 2))
            ev = np.asarray(m.evalues)
            pools.append(dict(evalues_real=[float(x) for x in ev.real],
                              evalues_imag=[float(x) for x in ev.imag]))
    campbell = dict(
        note=(
            "rotor4 = ross.utils.convert_6dof_to_4dof(ross.<name>()) (lateral DOFs only, as the "
            ".npz; bearing and seal coefficients at each speed from ROSS's splines). "
            f"run_campbell(speeds, frequencies={k}): wd [rad/s] (damped natural frequency, "
            "Im lambda), log_dec (2 pi zeta / sqrt(1 - zeta^2), zeta = -Re lambda / |lambda|) "
            "and whirl (forward/backward: every node's orbit kappa > 0 / < 0, else mixed) per "
            "speed and mode, modes followed by ROSS's MAC tracking (threshold 0.9; a mode not "
            "found is replaced by an unused one). pool: rotor4.run_modal(speed, num_modes="
            f"{2 * (k + 2)}).evalues at the same speeds, the eigenvalues run_campbell selects "
            "from (ARPACK, the 2 num_modes nearest 1, |lambda| > 0.1, sorted by wd)"
        ),
        frequencies=k,
        speeds=[float(w) for w in camp_speeds],
        wd=np.asarray(camp.wd).tolist(),
        log_dec=np.asarray(camp.log_dec).tolist(),
        whirl=[[whirl[float(v)] for v in row] for row in np.asarray(camp.whirl_values)],
        pool=pools,
    )
    unb, probe = int(cfg["unbalance_node"]), int(cfg["probe_node"])
    print(f"  run_unbalance_response ({len(unb_speeds)} speeds) ...")
    with warnings.catch_warnings(), quiet():
        warnings.simplefilter("ignore")
        resp = rotor4.run_unbalance_response(
            node=[unb], unbalance_magnitude=[UNBALANCE_ME], unbalance_phase=[UNBALANCE_PHASE],
            frequency=np.asarray(unb_speeds, dtype=float))
    fr = np.asarray(resp.forced_resp)
    X, Y = fr[4 * probe], fr[4 * probe + 1]
    pos = float(rotor4.nodes_pos[probe])
    major = [float(Orbit(node=probe, node_pos=pos, ru_e=x, rv_e=y).major_axis)
             for x, y in zip(X, Y)]
    bode = dict(
        note=(
            "rotor4.run_unbalance_response(node=[unbalance_node], unbalance_magnitude=[me], "
            "unbalance_phase=[phase], frequency=speeds) (K(W), C(W) at each speed, ROSS's "
            "splines); at the probe node x = Re(X exp(iWt)), y = Re(Y exp(iWt)): |X|, arg X, "
            "|Y|, arg Y, and ross.results.Orbit(ru_e=X, rv_e=Y).major_axis, the orbit's "
            "semi-major axis (sqrt of the largest eigenvalue of T T^T)"
            + ("; speeds: the 15 nodes of the exported coefficient grid and the 14 midpoints"
               if isinstance(spec["unbalance"], str) else "")
        ),
        unbalance_node=unb,
        unbalance_magnitude=UNBALANCE_ME,
        unbalance_phase=UNBALANCE_PHASE,
        probe_node=probe,
        speeds=[float(w) for w in unb_speeds],
        x_magnitude=[float(v) for v in np.abs(X)],
        x_phase=[float(v) for v in np.angle(X)],
        y_magnitude=[float(v) for v in np.abs(Y)],
        y_phase=[float(v) for v in np.angle(Y)],
        major_axis=major,
    )
    return dict(campbell=campbell, unbalance_bode=bode)


def runup_refs(rs, name: str, cfg: dict, repeats: int) -> dict:
    """ROSS's run-up (run_time_response with a speed array: its Newmark with K(W), C(W) + W G,
    K + W' Ksdt) on ROSS's 4-DOF rotor, and DOP853 on the run-up equation from the .npz."""
    from ross.utils import convert_6dof_to_4dof

    sys.path.insert(0, str(HERE))
    from runup_reference import Ramp, reference

    with warnings.catch_warnings(), quiet():
        warnings.simplefilter("ignore")
        rotor4 = convert_6dof_to_4dof(getattr(rs, name)())
    unb, probe = int(cfg["unbalance_node"]), int(cfg["probe_node"])
    out = {}
    for label, pts in RUNUPS[name]:
        ramp = Ramp(tuple(p[0] for p in pts), tuple(p[1] for p in pts))
        n = int(round((pts[-1][0] - pts[0][0]) / DT))
        t = np.arange(n + 1) * DT
        speed = np.array([ramp.state(tk)[1] for tk in t])
        with warnings.catch_warnings(), quiet():
            warnings.simplefilter("ignore")
            F = rotor4.unbalance_force_over_time([unb], [UNBALANCE_ME], [UNBALANCE_PHASE],
                                                 speed, t).T
            rotor4.run_time_response(speed[:5], F[:5], t[:5])  # numba warm-up
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                res = rotor4.run_time_response(speed, F, t)
                times.append(time.perf_counter() - t0)
        y = np.asarray(res.yout)
        print(f"  {label}: ROSS {min(times):.3f} s; DOP853 ...")
        ref = reference(HERE.parent.parent / "fmu_src" / "georotor" / "rotor" / "fe_models"
                        / f"{name}.npz", ramp, t, unb, UNBALANCE_ME, UNBALANCE_PHASE,
                        rtol=RUNUP_RTOL)
        print(f"    {ref['nfev']} evaluations, {ref['wall']:.0f} s")
        sl = slice(0, n + 1, RUNUP_DECIMATE)
        px, py = 4 * probe, 4 * probe + 1
        rx, ry = ref["q"][sl, px], ref["q"][sl, py]
        scale = float(max(np.abs(rx).max(), np.abs(ry).max()))
        err = float(max(np.abs(y[sl, px] - rx).max(), np.abs(y[sl, py] - ry).max()) / scale)
        out[label] = dict(
            note=(
                "from rest at t = 0, the shaft speed linear through 'speed_points' (t [s], W "
                "[rad/s]); ROSS: rotor4 = convert_6dof_to_4dof(ross.<name>()), F = rotor4."
                "unbalance_force_over_time([unbalance_node], [me], [phase], speed, t).T (ROSS's "
                "own phi and W'), rotor4.run_time_response(speed, F, t) (a speed array: its "
                "Newmark on M q'' + (C(W) + W G) q' + (K(W) + W' Ksdt) q = F), probe x, y every "
                "'decimation'-th step, wall time min over repeats after a numba warm-up; "
                "reference: scipy DOP853 at rtol on the same equation from the .npz "
                "(models/fe/runup_reference.py), not ROSS; ross_rel_error: max |ROSS - "
                "reference| / max |reference| over the samples (x and y)"
            ),
            speed_points=[list(p) for p in pts],
            unbalance_node=unb,
            unbalance_magnitude=UNBALANCE_ME,
            unbalance_phase=UNBALANCE_PHASE,
            probe_node=probe,
            dt=DT,
            n_steps=n,
            decimation=RUNUP_DECIMATE,
            ross=dict(x=[float(v) for v in y[sl, px]], y=[float(v) for v in y[sl, py]],
                      wall_time_s=times, wall_time_s_min=min(times)),
            reference=dict(x=[float(v) for v in rx], y=[float(v) for v in ry],
                           method="DOP853", rtol=RUNUP_RTOL, nfev=int(ref["nfev"]),
                           wall_time_s=float(ref["wall"])),
            ross_rel_error=err,
        )
        print(f"    ROSS's error against it: {err:.3e}")
    return out


def check_npz(path: Path, arrays: dict) -> None:
    with np.load(path, allow_pickle=False) as z:
        assert set(z.files) == set(arrays)
        for k, v in arrays.items():
            assert z[k].dtype != object, k
            assert np.array_equal(z[k], v), k
        assert isinstance(z["provenance"][()], str)
        assert z["provenance"].dtype.kind == "U" and z["provenance"].ndim == 0


def time_response_refs(rotor, rotor4, M, K, C, G, W, unb, probe, args) -> dict:
    nt = int(round(T_END / DT)) + 1
    t = np.arange(nt) * DT
    sl = slice(0, nt, DECIMATE)
    F4 = rotor4.unbalance_force_over_time([unb], [UNBALANCE_ME], [UNBALANCE_PHASE], W, t).T
    F6 = rotor.unbalance_force_over_time([unb], [UNBALANCE_ME], [UNBALANCE_PHASE], W, t).T
    px, py = 4 * probe, 4 * probe + 1
    tr = dict(
        note=(
            "ROSS rotor.run_time_response(speed, F, t, method=...) from rest, F from "
            "rotor.unbalance_force_over_time([unbalance_node], [me], [phase], speed, t).T, "
            "t = arange(n_steps + 1) * dt; probe x, y [m] every 'decimation'-th sample "
            "(t_out). 'newmark' runs on the 4-DOF rotor (ross.utils.convert_6dof_to_4dof, the "
            "exported matrices); 'newmark_6dof' is the same on ROSS's 6-DOF rotor (timing, and "
            "max difference at the probe); 'default' is scipy.signal.lsim (linearly interpolated "
            "input) on the 4-DOF state space; 'exact' is not from ROSS: the exact solution for "
            "the continuous harmonic force from rest, computed with numpy/scipy from the "
            "exported matrices. Wall times in seconds, measured after a numba warm-up. ROSS's "
            "Newmark (gamma 1/2, beta 1/4, Newton loop with a dense solve every step) starts "
            "from zero acceleration instead of M^-1 F(0), part of its error against 'exact'."
        ),
        speed=W,
        unbalance_node=unb,
        unbalance_magnitude=UNBALANCE_ME,
        unbalance_phase=UNBALANCE_PHASE,
        probe_node=probe,
        dt=DT,
        t_end=T_END,
        n_steps=nt - 1,
        decimation=DECIMATE,
        t_out=[float(x) for x in t[sl]],
    )
    tr["load_average_1min_before_timing"] = os.getloadavg()[0]  # timings are noisy under load
    # warm up numba's Newmark kernel for this matrix size (excluded from timings)
    with quiet():
        rotor4.run_time_response(W, F4[:5], t[:5], method="newmark")
        rotor.run_time_response(W, F6[:5], t[:5], method="newmark")

    def timed(r, F, method, repeats):
        times, res = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            with quiet():
                res = r.run_time_response(W, F, t, method=method)
            times.append(time.perf_counter() - t0)
        return times, np.asarray(res.yout)

    print("  newmark (4 DOF) ...")
    tn, y4 = timed(rotor4, F4, "newmark", args.repeats)
    tr["newmark"] = dict(
        ndof=int(M.shape[0]),
        wall_time_s=tn,
        wall_time_s_min=min(tn),
        x=[float(v) for v in y4[sl, px]],
        y=[float(v) for v in y4[sl, py]],
        max_abs_x=float(np.abs(y4[:, px]).max()),
        max_abs_y=float(np.abs(y4[:, py]).max()),
    )
    print(f"    {[round(x, 3) for x in tn]} s")
    print("  newmark (6 DOF) ...")
    tn6, y6 = timed(rotor, F6, "newmark", args.repeats)
    tr["newmark_6dof"] = dict(
        ndof=int(rotor.ndof),
        wall_time_s=tn6,
        wall_time_s_min=min(tn6),
        max_abs_diff_probe_vs_4dof=float(
            max(
                np.abs(y6[:, 6 * probe] - y4[:, px]).max(),
                np.abs(y6[:, 6 * probe + 1] - y4[:, py]).max(),
            )
        ),
    )
    print(f"    {[round(x, 3) for x in tn6]} s")
    print("  default (lsim, 4 DOF) ...")
    td, yd = timed(rotor4, F4, "default", 1)
    tr["default"] = dict(
        ndof=int(M.shape[0]),
        wall_time_s=td,
        wall_time_s_min=min(td),
        x=[float(v) for v in yd[sl, px]],
        y=[float(v) for v in yd[sl, py]],
    )
    print(f"    {[round(x, 3) for x in td]} s")
    qe = exact_unbalance_time_response(M, K, C, G, W, unb, UNBALANCE_ME, UNBALANCE_PHASE, t[sl])
    tr["exact"] = dict(x=[float(v) for v in qe[:, px]], y=[float(v) for v in qe[:, py]])
    scale = float(np.abs(qe[:, [px, py]]).max())
    for k, yy in (("newmark", y4), ("default", yd)):
        err = max(np.abs(yy[sl, px] - qe[:, px]).max(), np.abs(yy[sl, py] - qe[:, py]).max())
        tr[k]["max_abs_error_vs_exact"] = float(err)
        tr[k]["rel_error_vs_exact"] = float(err / scale)
    return tr


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    p.add_argument("--out-dir", default=str(HERE))
    p.add_argument("--repeats", type=int, default=3, help="ROSS Newmark timing runs")
    p.add_argument("--also-6dof", action="store_true", help="also write <name>_6dof.npz")
    p.add_argument("--no-time-response", action="store_true")
    p.add_argument("--frequency-domain-only", action="store_true",
                   help="only (re)write the campbell and unbalance_bode references of the json; "
                   "the .npz files and the other references stay as they are")
    p.add_argument("--runup-only", action="store_true",
                   help="only (re)write the runup references of the json (ROSS's run-ups and "
                   "their DOP853 references, about 40 minutes); the rest stays as it is")
    args = p.parse_args(argv)

    try:
        with warnings.catch_warnings(), quiet():
            warnings.simplefilter("ignore")
            import ross as rs  # optional: only this script needs ROSS
    except ImportError:
        print(
            "ROSS is not installed in this Python. Run this script with a venv that has it:\n"
            "  python3 -m venv /tmp/rossenv && /tmp/rossenv/bin/pip install "
            f"'ross-rotordynamics=={ROSS_VERSION_PINNED}' 'plotly<6'\n"
            "  /tmp/rossenv/bin/python models/fe/export_ross.py",
            file=sys.stderr,
        )
        return 2
    if rs.__version__ != ROSS_VERSION_PINNED:
        print(
            f"warning: ROSS {rs.__version__}, the references were made with "
            f"{ROSS_VERSION_PINNED} (compressor_example differs between versions)",
            file=sys.stderr,
        )
    import numba

    Path(args.out_dir).mkdir(parents=True, exist_ok=True)
    ref_path = Path(args.out_dir) / "ross_reference.json"
    doc = json.loads(ref_path.read_text()) if ref_path.exists() else {}
    header = dict(
        description=(
            "ROSS reference data for the finite-element rotors in models/fe/*.npz, written by "
            "models/fe/export_ross.py"
        ),
        versions=dict(
            ross=rs.__version__,
            numpy=np.__version__,
            scipy=scipy.__version__,
            numba=numba.__version__,
            python=platform.python_version(),
        ),
        machine=dict(
            platform=platform.platform(),
            processor=platform.processor(),
            machine=platform.machine(),
            cpu_count=os.cpu_count(),
        ),
        generated=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        conventions=(
            "SI units (m, kg, s, rad, rad/s). Node numbers are ROSS's (0-based). The .npz are "
            "lateral-only: 4 DOF per node [x, y, alpha, beta], dof = 4*node + local. "
            "Equation: M q'' + (C + W G) q' + K q = F. Unbalance force (ROSS "
            "unbalance_force_over_time, constant speed): Fx = me W^2 cos(W t + phase), "
            "Fy = me W^2 sin(W t + phase). Harmonic amplitudes: q(t) = Re(Q exp(i W t)), "
            "magnitude |Q|, phase arg(Q) [rad]. Modal keys are repr(speed)."
        ),
    )
    if args.frequency_domain_only:  # the rest of the file stays as its own run wrote it
        doc["frequency_domain"] = {k: header[k] for k in ("versions", "machine", "generated")}
    elif args.runup_only:
        doc["runup"] = {k: header[k] for k in ("versions", "machine", "generated")}
    else:
        doc.update(header)
    doc.setdefault("models", {})
    for name in args.models:
        print(f"{name}:")
        old = doc["models"].get(name, {})
        if args.runup_only:
            if not old:
                print(f"  {name} has no entry in {ref_path} yet: run a full export first",
                      file=sys.stderr)
                return 2
            if name in RUNUPS:
                doc["models"][name] = dict(old, runup=runup_refs(rs, name, MODELS[name],
                                                                 args.repeats))
                ref_path.write_text(json.dumps(doc, indent=1) + "\n")
            continue
        if name in RUNUPS and "runup" in old:
            keep_runup = old["runup"]  # a full export keeps the (slow) run-up references
        else:
            keep_runup = None
        if args.frequency_domain_only:
            if not old:
                print(f"  {name} has no entry in {ref_path} yet: run a full export first",
                      file=sys.stderr)
                return 2
            entry = dict(old)
        else:
            entry = export_model(rs, name, MODELS[name], args)
            if args.no_time_response and "time_response" in old:
                entry["time_response"] = old["time_response"]  # keep the earlier (slow) ones
        entry.update(frequency_domain_refs(rs, name, MODELS[name]))
        if keep_runup is not None:
            entry["runup"] = keep_runup
        doc["models"][name] = entry
        ref_path.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {ref_path} ({ref_path.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
