"""The object behind FERotor.fmu: a finite-element rotor (:mod:`georotor.rotor.fedata`) with
its stepper, advanced one communication step at a time.

At constant speed Omega (``drive`` false) the model is the one at Omega, K(Omega) and C(Omega)
(:meth:`FEModel.at`: a model's bearing and seal coefficients interpolated over its speed grid),
stepped by any method (midpoint: dense composed map or sparse looped substeps,
:mod:`georotor.rotor.sparse`; modal-strang: modal truncation plus exp-strang; or any core
method, ``exact`` among them: the exact flow, one exponential per communication step).
Driven (``drive`` true: the shaft angle, speed and acceleration inputs), the speed-dependent
run-up equation with G scaled by W, Ksdt by W' and K(W), C(W), stepped by the run-up scheme
of :mod:`georotor.rotor.runup` (the midpoint rule's). The unbalance, node forces and the
outputs (probe displacements, bearing reaction forces, energy) are the same in both.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from ..core.methods import METHODS, get_method, stability_theta
from ..errors import FINITE, NONNEGATIVE, POSITIVE, GeorotorError, Range, checked
from .fedata import FEModel
from .model import DERIVED_MAX, HOLD, RotorModel
from .runup import ERROR, RunupModel, SpeedPieces, check_outside_grid
from .sparse import MidpointModel

MODAL = "modal-strang"
FE_METHODS = tuple(sorted(METHODS)) + (MODAL,)
# A node parameter of this value takes the model file's own node (its probe_node or
# unbalance_node; force_node: the probe's node).
MODEL_DEFAULT = -1
NODE_OR_DEFAULT = Range(MODEL_DEFAULT, integer=True)
# The FE model's numeric parameters and their ranges (FERotor.fmu declares these); node numbers
# are further checked against the model (FEModel.check_node), modes against its dof count.
FE = {"Omega": FINITE, "h": POSITIVE, "modes": Range(1, integer=True),
      "probe_node": NODE_OR_DEFAULT, "unbalance_node": NODE_OR_DEFAULT,
      "force_node": NODE_OR_DEFAULT, "unbalance_me": NONNEGATIVE, "unbalance_phase": FINITE,
      "release_Fx": FINITE, "release_Fy": FINITE}
# The method that steps a run-up (drive = true): the run-up scheme is the midpoint rule's.
RUNUP_METHOD = "midpoint"


def fe_method(name: str) -> str:
    """A method name for an FE rotor: every core method, plus ``modal-strang``."""
    if name == MODAL:
        return name
    try:
        return get_method(name).name
    except GeorotorError:
        raise GeorotorError("method", f"unknown method {name!r}; known methods: "
                            f"{', '.join(FE_METHODS)}") from None


def resolve_nodes(fe: FEModel, probe_node: int, unbalance_node: int, force_node: int
                  ) -> tuple[int, int, int]:
    """(probe, unbalance, force) nodes: MODEL_DEFAULT takes the model file's own (force_node:
    the probe's); each checked against the model's nodes."""
    out = {}
    for key, node in (("probe_node", probe_node), ("unbalance_node", unbalance_node)):
        node = NODE_OR_DEFAULT.check(key, node)
        if node == MODEL_DEFAULT:
            if key not in fe.defaults:
                raise GeorotorError(key, f"-1 takes the model file's own {key}, and "
                                    f"{fe.name!r} has none: set {key} (its nodes are "
                                    f"0..{fe.n_nodes - 1})")
            node = fe.defaults[key]
        out[key] = fe.check_node(key, node)
    force = NODE_OR_DEFAULT.check("force_node", force_node)
    force = out["probe_node"] if force == MODEL_DEFAULT else fe.check_node("force_node", force)
    return out["probe_node"], out["unbalance_node"], force


# --- the FMU's core object -------------------------------------------------------------------
OUTPUTS = ("probe_x", "probe_y", "bearing1_Fx", "bearing1_Fy", "bearing2_Fx", "bearing2_Fy",
           "support_Fx", "support_Fy")


class FERotorModel:
    """An FE rotor with its stepper, advanced one communication step at a time.

    ``method``: ``midpoint`` (implicit, unconditionally stable; dense composed map or sparse
    looped substeps, chosen per step size by operation count: :mod:`georotor.rotor.sparse`),
    ``modal-strang`` (the lowest ``modes`` undamped modes, exp-strang on the modal coordinates)
    or any other core method on the full model (explicit ones refuse an h beyond their limit).
    At constant speed (``drive`` false) K and C are the model's at Omega; driven, the run-up
    equation (:mod:`georotor.rotor.runup`, midpoint only) at the shaft's speed W = phi_dot,
    starting at ``W0`` (the speed input at the start). The unbalance follows ROSS:
    Fx = me (W^2 cos th + W' sin th), Fy = me (W^2 sin th - W' cos th), th = W t + phase or
    phi + phase, at ``unbalance_node``; the force inputs act at ``force_node``. Nodes
    MODEL_DEFAULT (-1): the model file's own. ``release``: start at rest in the static
    deflection K q0 = F under this force at force_node (a release test), instead of q0 = 0.
    ``outside_grid``: a speed outside the model's coefficient grid holds the end values with
    a note (``notes``, warned once) or is refused (``"error"``).
    """

    def __init__(
        self,
        fe: FEModel,
        Omega: float,
        method: str = "midpoint",
        h: float = 1e-4,
        modes: int = 20,
        probe_node: int = MODEL_DEFAULT,
        unbalance_node: int = MODEL_DEFAULT,
        unbalance_me: float = 0.0,
        unbalance_phase: float = 0.0,
        force_node: int = MODEL_DEFAULT,
        drive: bool = False,
        release: tuple[float, float] = (0.0, 0.0),
        input_mode: str = HOLD,
        t0: float = 0.0,
        outside_grid: str = "hold",
        W0: float = 0.0,
    ) -> None:
        self.fe = fe
        p = checked(FE, Omega=Omega, h=h, modes=modes, unbalance_me=unbalance_me,
                    unbalance_phase=unbalance_phase, release_Fx=release[0],
                    release_Fy=release[1])
        self.Omega, h, me, phase = p["Omega"], p["h"], p["unbalance_me"], p["unbalance_phase"]
        self.method = fe_method(method)
        self.drive = bool(drive)
        self.outside_grid = check_outside_grid(outside_grid)
        self.notes: list[str] = []
        probe, unb, fnode = resolve_nodes(fe, probe_node, unbalance_node, force_node)
        self.nodes = {"probe_node": probe, "unbalance_node": unb, "force_node": fnode}
        release = (p["release_Fx"], p["release_Fy"])
        if self.drive and self.method != RUNUP_METHOD:
            raise GeorotorError("method", f"drive = true steps the run-up equation (G scaled "
                                f"by the speed input, K(W), C(W), W' Ksdt) with the run-up "
                                f"scheme, which is the {RUNUP_METHOD!r} rule's; got "
                                f"{self.method!r} (every method runs at constant speed, drive "
                                "= false)")
        if self.drive and input_mode != HOLD:
            raise GeorotorError("input_mode", f"drive = true holds the force inputs over a "
                                f"step ({HOLD!r}), got {input_mode!r}")
        W = FINITE.check("phi_dot", W0) if self.drive else self.Omega
        at, inside = fe.at(W)  # K(W), C(W): at Omega, or at the start of a run-up
        if not inside:
            what = ("phi_dot" if self.drive else "Omega", f"the speed {W:g} rad/s is outside "
                    f"the model's bearing coefficient grid {fe.grid_text()}")
            if not self.drive and self.outside_grid == ERROR:
                raise GeorotorError(what[0], f"{what[1]} (outside_grid = 'error'; 'hold' "
                                    "holds the end values)")
            if not self.drive:  # (a run-up says so at its first step outside)
                self.notes.append(f"{what[0]}: {what[1]}: K and C are held at the end values")
        self.model_at = at
        Bq_force = fe.selector(fnode).T  # (ndof, 2): Fx, Fy at force_node
        # The core's unbalance block is (F1, F2) = (-a cos th, a sin th), th = Omega t or phi
        # (the paper's form); ROSS's is Fx = a cos(th + phase), Fy = a sin(th + phase), so
        # Fx = -cos(phase) F1 - sin(phase) F2, Fy = -sin(phase) F1 + cos(phase) F2.
        c, s = math.cos(phase), math.sin(phase)
        Bq_unb = fe.selector(unb).T @ np.array([[-c, -s], [-s, c]])
        self.Phi: np.ndarray | None = None
        if self.method == MODAL and not self.drive:
            system, Phi = at.reduce(modes, self.Omega)
            self.Phi = Phi
            stepped, Tq = "exp-strang", Phi.T  # forces enter as Phi^T F
        else:
            system, stepped, Tq = at.rotor(W), self.method, None
        self.system = system
        n, r = system.n, system.ndof

        def into_state(Bq: np.ndarray) -> np.ndarray:
            B = np.zeros((n, Bq.shape[1]))
            B[r:] = Bq if Tq is None else Tq @ Bq
            return B

        args = dict(epsilon=me, Omega=self.Omega, drive=drive, input_mode=input_mode,
                    force_B=into_state(Bq_force), unbalance_B=into_state(Bq_unb))
        if self.drive:
            self.core: RotorModel = RunupModel(
                system, SpeedPieces(fe), fe.Ksdt, h, (fe.dof(unb, 0), fe.dof(unb, 1)),
                (fe.dof(fnode, 0), fe.dof(fnode, 1)), me, phase, self.outside_grid, W,
                fe.grid_text())
            stepped = "run-up (midpoint)"
        elif stepped == "midpoint":
            self.core = MidpointModel(system, h, **args)
        else:
            self.core = RotorModel(system, stepped, h, **args)
        self.stepped_method = stepped
        self._probe = (fe.dof(probe, 0), fe.dof(probe, 1))
        self._reaction_rows()
        self._outputs, self._outputs_W = self._output_map(at.bearing_K, at.bearing_C), W
        # |x| below which outputs() is certainly finite: each partial sum of a row is at most
        # |O|_F |x| (Cauchy-Schwarz), kept below model.DERIVED_MAX; a run-up's map changes with
        # W through the coefficients, linear between the grid speeds: its norm (convex in W)
        # is largest at a grid speed
        maps = [self._outputs]
        if self.drive and fe.has_speed_grid:
            maps += [self._output_map(fe.bearing_K_grid[:, i], fe.bearing_C_grid[:, i])
                     for i in range(len(fe.speed_grid))]
        onorm = max(float(np.linalg.norm(O)) for O in maps)
        self._y_cert = DERIVED_MAX / max(onorm, 1e-300)
        self.reset(t0, release)

    # --- outputs --------------------------------------------------------------------------
    def _reaction_rows(self) -> None:
        """The rows (on the stepped state) of q and v at each bearing's node, and of the probe:
        q = Tq x[:r], v = Tv x[r:] (full model v = M^-1 p; modal q = Phi eta, v = Phi eta')."""
        fe, sys = self.fe, self.system
        r = sys.ndof
        if self.Phi is None:
            def qrows(P):
                return np.hstack([P, np.zeros_like(P)])

            def vrows(P):
                return np.hstack([np.zeros_like(P), P @ sys.Minv])
        else:
            Phi = self.Phi

            def qrows(P):
                return np.hstack([P @ Phi, np.zeros((P.shape[0], r))])

            def vrows(P):
                return np.hstack([np.zeros((P.shape[0], r)), P @ Phi])

        self._probe_rows = qrows(fe.selector(self.nodes["probe_node"]))
        self._rows = [(qrows(fe.selector(int(nd))), vrows(fe.selector(int(nd))))
                      for nd in fe.bearing_nodes]
        main = fe.bearing_elements()
        self.bearing_nodes_out = [int(fe.bearing_nodes[i]) for i in main[:2]]
        self._main = main

    def _output_map(self, bearing_K: np.ndarray, bearing_C: np.ndarray) -> np.ndarray:
        """Rows of OUTPUTS as a matrix on the stepped state (q, p) (or (eta, eta')), with these
        bearing and seal coefficients ((n_b, 2, 2) each): F_b = -(K_b q_b + C_b v_b) on the
        shaft."""
        n = self.system.n
        reac = [-(bearing_K[b] @ qr + bearing_C[b] @ vr) for b, (qr, vr) in enumerate(self._rows)]
        rows = [self._probe_rows]
        for k in range(2):
            rows.append(reac[self._main[k]] if k < len(self._main) else np.zeros((2, n)))
        rows.append(sum(reac) if reac else np.zeros((2, n)))
        return np.vstack(rows)

    def outputs(self) -> np.ndarray:
        """Values of OUTPUTS at the current state (a run-up's reactions with the bearings'
        coefficients at the state's speed)."""
        if self.drive and self.fe.has_speed_grid and self.core.W != self._outputs_W:
            W = self.core.W
            Kb, Cb, _ = self.fe.coefficients_at(W)
            self._outputs, self._outputs_W = self._output_map(Kb, Cb), W
        return self._outputs @ self.core.x

    def probe(self) -> tuple[float, float]:
        """(probe_x, probe_y) at the current state (the hot path of a step)."""
        x = self.core.x
        if self.Phi is None:
            i, j = self._probe
            return float(x[i]), float(x[j])
        y = self._probe_rows @ x
        return float(y[0]), float(y[1])

    def energy(self) -> float:
        """Kinetic plus potential energy (1/2) v^T M v + (1/2) q^T sym(K) q [J] (in modal
        coordinates the same value: Phi^T M Phi = I)."""
        return self.core.energy()

    def omega_max(self) -> float:
        """Highest undamped natural frequency of the stepped model (reduced for modal-strang)."""
        if self.Phi is None:
            return self.model_at.omega_max()
        w2 = np.linalg.eigvalsh(0.5 * (self.system.K + self.system.K.T))  # M_r = I
        return float(math.sqrt(max(w2.max(), 0.0)))

    def explicit_limits(self) -> dict[str, float]:
        """Stability limits theta_max / omega_max [s] of the explicit geometric methods on the
        stepped model (for modal-strang: what verlet or gyro-strang would allow on it)."""
        wmax = self.omega_max()
        return {m: stability_theta(m) / wmax for m in ("verlet", "gyro-strang")}

    # --- state and stepping (delegated to the core's RotorModel) -------------------------------
    def reset(self, t0: float = 0.0, release: tuple[float, float] = (0.0, 0.0)) -> None:
        x0 = None
        if any(release):
            F = np.asarray(release, float)
            Fq = self.core.force_B[self.system.ndof:] @ F  # the force in stepped coordinates
            sysm = self.system
            # a free rigid-body mode (e.g. axial/torsional dofs of a 6-dof file) makes K singular;
            # LAPACK may not see it exactly, so ask for the lowest natural frequency: below 1e-6
            # of the highest (omega^2 ratio 1e-12, near the round-off of sym(K)) it is a rigid mode
            w2 = sla.eigh(0.5 * (sysm.K + sysm.K.T), sysm.M, eigvals_only=True,
                          subset_by_index=[0, 0])[0]
            if w2 <= 1e-12 * self.omega_max() ** 2:
                raise GeorotorError("release_Fx", "K is singular (an unrestrained rigid-body "
                                    "mode): no static deflection to release from")
            q0 = np.linalg.solve(sysm.K, Fq)
            x0 = np.concatenate([q0, np.zeros(self.system.ndof)])
        self.core.reset(t0, x0)

    def advance(self, H: float, F: tuple[float, float] | None = None, phi: float = 0.0,
                phi_dot: float = 0.0, phi_ddot: float = 0.0) -> np.ndarray:
        """One communication step H with the force inputs (Fx, Fy) at force_node held."""
        return self.core.advance(H, F, phi, phi_dot, phi_ddot)

    def advance_valid(self, H: float, F: list[float], phi: float = 0.0, phi_dot: float = 0.0,
                      phi_ddot: float = 0.0) -> np.ndarray:
        """:meth:`advance` for inputs the caller has checked (RotorModel.advance_valid)."""
        return self.core.advance_valid(H, F, phi, phi_dot, phi_ddot)

    def undo(self) -> None:
        self.core.undo()

    @property
    def t(self) -> float:
        """The time of the state (the core's)."""
        return self.core.t

    @t.setter
    def t(self, t: float) -> None:
        self.core.t = t

    @property
    def bounded(self) -> bool:
        """The core's certificate: energy and velocities certainly finite."""
        return self.core.bounded

    @property
    def outputs_bounded(self) -> bool:
        """outputs() and energy() certainly finite at the current state."""
        return self.core.bounded and self.core.norm <= self._y_cert

    def get_state(self) -> dict:
        return self.core.get_state()

    def set_state(self, state: dict) -> None:
        self.core.set_state(state)

