"""The object behind FERotor.fmu: a finite-element rotor (:mod:`georotor.rotor.fedata`) with
its stepper, advanced one communication step at a time.

Method choice (midpoint: dense composed map or sparse looped substeps, :mod:`georotor.rotor.sparse`;
modal-strang: modal truncation plus exp-strang; or any core method, ``exact`` among them: the
exact flow, one exponential per communication step), the unbalance, node forces and the outputs
(probe displacements, bearing reaction forces, energy).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from ..core.methods import METHODS, get_method, stability_theta
from ..errors import FINITE, NODE, NONNEGATIVE, POSITIVE, GeorotorError, Range, checked
from .fedata import FEModel
from .model import DERIVED_MAX, HOLD, RotorModel
from .sparse import MidpointModel

MODAL = "modal-strang"
FE_METHODS = tuple(sorted(METHODS)) + (MODAL,)
# The FE model's numeric parameters and their ranges (FERotor.fmu declares these); node numbers
# are further checked against the model (FEModel.check_node), modes against its dof count.
FE = {"Omega": FINITE, "h": POSITIVE, "modes": Range(1, integer=True), "probe_node": NODE,
      "unbalance_node": NODE, "force_node": NODE, "unbalance_me": NONNEGATIVE,
      "unbalance_phase": FINITE, "release_Fx": FINITE, "release_Fy": FINITE}


def fe_method(name: str) -> str:
    """A method name for an FE rotor: every core method, plus ``modal-strang``."""
    if name == MODAL:
        return name
    try:
        return get_method(name).name
    except GeorotorError:
        raise GeorotorError("method", f"unknown method {name!r}; known methods: "
                            f"{', '.join(FE_METHODS)}") from None


# --- the FMU's core object -------------------------------------------------------------------
OUTPUTS = ("probe_x", "probe_y", "bearing1_Fx", "bearing1_Fy", "bearing2_Fx", "bearing2_Fy",
           "support_Fx", "support_Fy")


class FERotorModel:
    """An FE rotor with its stepper, advanced one communication step at a time.

    ``method``: ``midpoint`` (implicit, unconditionally stable; dense composed map or sparse
    looped substeps, chosen per step size by operation count: :mod:`georotor.rotor.sparse`),
    ``modal-strang`` (the lowest ``modes`` undamped modes, exp-strang on the modal coordinates)
    or any other core method on the full model (explicit ones refuse an h beyond their limit).
    The unbalance follows ROSS: Fx = me W^2 cos(W t + phase), Fy = me W^2 sin(W t + phase) at
    ``unbalance_node`` (W = Omega, or the shaft angle inputs when ``drive``); the force inputs
    act at ``force_node``. ``release``: start at rest in the static deflection K q0 = F under
    this force at force_node (a release test), instead of q0 = 0.
    """

    def __init__(
        self,
        fe: FEModel,
        Omega: float,
        method: str = "midpoint",
        h: float = 1e-4,
        modes: int = 20,
        probe_node: int = 0,
        unbalance_node: int = 0,
        unbalance_me: float = 0.0,
        unbalance_phase: float = 0.0,
        force_node: int = 0,
        drive: bool = False,
        release: tuple[float, float] = (0.0, 0.0),
        input_mode: str = HOLD,
        t0: float = 0.0,
    ) -> None:
        self.fe = fe
        p = checked(FE, Omega=Omega, h=h, modes=modes, unbalance_me=unbalance_me,
                    unbalance_phase=unbalance_phase, release_Fx=release[0],
                    release_Fy=release[1])
        self.Omega, h, me, phase = p["Omega"], p["h"], p["unbalance_me"], p["unbalance_phase"]
        self.method = fe_method(method)
        probe = fe.check_node("probe_node", probe_node)
        unb = fe.check_node("unbalance_node", unbalance_node)
        fnode = fe.check_node("force_node", force_node)
        release = (p["release_Fx"], p["release_Fy"])
        Bq_force = fe.selector(fnode).T  # (ndof, 2): Fx, Fy at force_node
        # The core's unbalance block is (F1, F2) = (-a cos th, a sin th), th = Omega t or phi
        # (the paper's form); ROSS's is Fx = a cos(th + phase), Fy = a sin(th + phase), so
        # Fx = -cos(phase) F1 - sin(phase) F2, Fy = -sin(phase) F1 + cos(phase) F2.
        c, s = math.cos(phase), math.sin(phase)
        Bq_unb = fe.selector(unb).T @ np.array([[-c, -s], [-s, c]])
        self.Phi: np.ndarray | None = None
        if self.method == MODAL:
            system, Phi = fe.reduce(modes, self.Omega)
            self.Phi = Phi
            stepped, Tq = "exp-strang", Phi.T  # forces enter as Phi^T F
        else:
            system, stepped, Tq = fe.rotor(self.Omega), self.method, None
        self.system = system
        n, r = system.n, system.ndof

        def into_state(Bq: np.ndarray) -> np.ndarray:
            B = np.zeros((n, Bq.shape[1]))
            B[r:] = Bq if Tq is None else Tq @ Bq
            return B

        args = dict(epsilon=me, Omega=self.Omega, drive=drive, input_mode=input_mode,
                    force_B=into_state(Bq_force), unbalance_B=into_state(Bq_unb))
        if stepped == "midpoint":
            self.core: RotorModel = MidpointModel(system, h, **args)
        else:
            self.core = RotorModel(system, stepped, h, **args)
        self.stepped_method = stepped
        # the FMI layer's step, for inputs it has validated (finite): the core's own
        self.advance_valid = self.core.advance_valid
        self._outputs = self._output_map(probe)
        self._outputs_dot = self._outputs.dot  # (ndarray.dot: the least call overhead)
        # |x| below which outputs() is certainly finite: each partial sum of a row is at most
        # |O|_F |x| (Cauchy-Schwarz), kept below model.DERIVED_MAX
        self._y_cert = DERIVED_MAX / max(float(np.linalg.norm(self._outputs)), 1e-300)
        self.reset(t0, release)

    # --- outputs --------------------------------------------------------------------------
    def _output_map(self, probe: int) -> np.ndarray:
        """Rows of OUTPUTS as a matrix on the stepped state (q, p) (or (eta, eta'))."""
        fe, sys = self.fe, self.system
        r = sys.ndof
        # q = Tq x[:r], v = Tv x[r:]: full model v = M^-1 p; modal q = Phi eta, v = Phi eta'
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

        rows = [qrows(fe.selector(probe))]
        reac = []
        for b in range(len(fe.bearing_nodes)):  # F_b = -(K_b q_b + C_b v_b): on the shaft
            P = fe.selector(int(fe.bearing_nodes[b]))
            reac.append(-(fe.bearing_K[b] @ qrows(P) + fe.bearing_C[b] @ vrows(P)))
        main = self.fe.bearing_elements()
        self.bearing_nodes_out = [int(fe.bearing_nodes[i]) for i in main[:2]]
        for k in range(2):
            rows.append(reac[main[k]] if k < len(main) else np.zeros((2, sys.n)))
        rows.append(sum(reac) if reac else np.zeros((2, sys.n)))
        return np.vstack(rows)

    def outputs(self) -> np.ndarray:
        """Values of OUTPUTS at the current state."""
        return self._outputs_dot(self.core.x)

    def energy(self) -> float:
        """Kinetic plus potential energy (1/2) v^T M v + (1/2) q^T sym(K) q [J] (in modal
        coordinates the same value: Phi^T M Phi = I)."""
        return self.core.energy()

    def omega_max(self) -> float:
        """Highest undamped natural frequency of the stepped model (reduced for modal-strang)."""
        if self.Phi is None:
            return self.fe.omega_max()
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

