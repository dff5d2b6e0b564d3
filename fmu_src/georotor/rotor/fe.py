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

Ports (``ports``: nodes where a component outside the model acts, a bearing, a seal, a rub;
``detach``: the model's own bearings and seals at those nodes taken out of K and C). Over a
communication step [t_k, t_k + H] port j applies

    F_j(t) = F_jk - Kp_j (x_j(t) - x_jk) - Cp_j (v_j(t) - v_jk)

(F_jk the component's force, Kp_j = -dF/dx and Cp_j = -dF/dv its Jacobians, all inputs at
t_k; x_jk, v_jk the node's displacement and velocity at the state the component computed F
from: this step's start, or with ``port_delay`` 1 the communication point before it, where a
Jacobi master hands the rotor the force of its previous outputs). The part in Kp and Cp is
integrated implicitly, inside the rotor's own step: the step is the rotor's method applied to
the model with Kp_j and Cp_j added at node j (:meth:`FEModel.with_coefficients`) under the held
force F_jk + Kp_j x_jk + Cp_j v_jk. This is linear-implicit (interface-Jacobian) coupling
(Kuebler and Schiehlen 2000, Modular simulation in multibody system dynamics; Arnold,
Stability of sequential modular time integration methods for coupled multibody system models,
2010): for a linear component (F = -K x - C v, Kp = K, Cp = C) the held part vanishes and the
step is the monolithic one, exact coupling at any H; for a nonlinear one the error is of second
order in the change of the state over a step. A new (Kp, Cp) makes a new core (the step map,
pencil or factorization of the augmented model); the last PORT_CORES are kept. The energy
output stays the rotor's own (the port's stiffness belongs to the component).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable

import numpy as np
import scipy.linalg as sla

from ..core.cache import LRU
from ..core.methods import METHODS, get_method, stability_theta
from ..errors import FINITE, NONNEGATIVE, POSITIVE, GeorotorError, NonFiniteError, Range, checked
from .events import crossed, locate, speed_crossing
from .fedata import FEModel
from .model import DERIVED_MAX, EXTRAPOLATE, HOLD, RotorModel
from .runup import ERROR, SpeedPieces, check_outside_grid
from .runup_methods import RUNUP_METHODS, make_runup
from .sparse import DENSE_MAX_STATES, MidpointModel
from .torque import TORQUE_METHODS, TorqueModel

MODAL = "modal-strang"
# FERotor.fmu's default method: the most accurate one of the mode at the cost of midpoint
# (resolve_method).
AUTO = "auto"
FE_METHODS = (AUTO,) + tuple(sorted(METHODS)) + (MODAL,) + tuple(RUNUP_METHODS) + tuple(
    m for m in TORQUE_METHODS if m not in METHODS)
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
# What ``auto`` takes in drive = true (resolve_method): the fourth-order run-up method.
RUNUP_DEFAULT = "runup-4"
# Each port's inputs, in this order (FERotorModel.advance's ``port``: ten floats a port) and
# outputs. K = [[kxx, kxy], [kyx, kyy]] = -dF/dx, C alike = -dF/dv: ROSS's bearing convention.
PORT_INPUTS = ("Fx", "Fy", "kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")
PORT_OUTPUTS = ("x", "y", "vx", "vy")
# Communication steps between the port outputs a component reads and the force it returns:
# 0 when the force is of this step's start (a Gauss-Seidel master, or one that resolves direct
# feedthrough), 1 for a Jacobi master that steps the component beside the rotor (libcosim,
# fmpy.ssp, ecos: the component's outputs after its step are of its inputs before it).
PORT_DELAY = Range(0, 1, integer=True)
# The shaft: its speed prescribed (Omega, or the drive inputs) or a state driven by a torque
# (georotor.rotor.torque).
PRESCRIBED, TORQUE_SHAFT = "prescribed", "torque"
SHAFTS = (PRESCRIBED, TORQUE_SHAFT)
# J of this value takes the model file's own polar moment Ip.
J_FROM_MODEL = -1.0


def check_shaft(mode: str) -> str:
    if mode not in SHAFTS:
        raise GeorotorError("shaft", f"must be {PRESCRIBED!r} (the speed is Omega, or the "
                            f"drive inputs with drive = true) or {TORQUE_SHAFT!r} (the speed "
                            f"is a state driven by the input torque), got {mode!r}")
    return mode


def check_J(J: float) -> float:
    """J [kg.m2]: > 0, or J_FROM_MODEL."""
    J = FINITE.check("J", J)
    if not (J > 0 or J == J_FROM_MODEL):
        raise GeorotorError("J", f"must be > 0 (the polar moment of the rotating assembly, "
                            f"kg.m2) or {J_FROM_MODEL:g} (the model file's Ip), got {J:g}")
    return J


# Cores kept for distinct port linearizations (each holds its step maps or pencils): a linear
# component needs one; one that changes its Jacobians every step gains nothing from more.
PORT_CORES = 2


def fe_method(name: str) -> str:
    """A method name for an FE rotor: every core method, plus ``modal-strang``, the run-up
    methods (:data:`georotor.rotor.runup_methods.RUNUP_METHODS`, drive = true), the torque
    shaft's (:data:`georotor.rotor.torque.TORQUE_METHODS`) and ``auto``
    (:func:`resolve_method`)."""
    if name in (AUTO, MODAL) or name in RUNUP_METHODS or name in TORQUE_METHODS:
        return name
    try:
        return get_method(name).name
    except GeorotorError:
        raise GeorotorError("method", f"unknown method {name!r}; known methods: "
                            f"{', '.join(FE_METHODS)}") from None


def resolve_method(method: str, drive: bool = False, shaft: str = PRESCRIBED,
                   ndof: int = 0) -> str:
    """The method ``auto`` stands for (any other name: itself), per mode:

    * constant speed (drive = false, shaft prescribed): ``exact``, the exact flow, one
      exponential per communication step length, of the same O(n^3) class as midpoint's dense
      composed map (a few products and one solve) and exact to round-off where midpoint at
      h = 1e-4 has the phase error of the unresolved high modes. Above
      sparse.DENSE_MAX_STATES states (2 ndof), where midpoint stops building dense maps and
      loops sparse LU substeps instead, one dense exponential is no longer of midpoint's cost
      (nor memory): ``midpoint`` there;
    * drive = true: ``runup-4`` (order 4; its work-precision against runup-midpoint:
      benchmarks/runup_precision.py, docs/benchmarks.md). It keeps dense operators and refuses
      models above DENSE_MAX_STATES states: ``midpoint`` (runup-midpoint, whose banded LU path
      serves them) there;
    * shaft = "torque": ``midpoint``, the torque shaft's energy-keeping midpoint scheme
      (georotor.rotor.torque), A-stable. Its compositions torque-4 and torque-6 are more
      accurate at equal cost (benchmarks/torque_precision.py, docs/ports.md) but not
      A-stable: a real overdamped mode near their sliver is refused (at MotorStart's h on
      rotor_example_with_damping), so they are chosen by name.
    """
    if method != AUTO:
        return method
    dense = 2 * ndof <= DENSE_MAX_STATES
    if shaft == TORQUE_SHAFT or not dense:
        return RUNUP_METHOD
    return RUNUP_DEFAULT if drive else "exact"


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


def check_ports(fe: FEModel, ports: tuple[int, ...], detach: bool) -> tuple[int, ...]:
    """The port nodes as ints, each a node of the model, none repeated; with ``detach`` each
    must carry a bearing or seal to take out."""
    out = tuple(fe.check_node("ports", node) for node in ports)
    repeated = sorted({n for n in out if out.count(n) > 1})
    if repeated:
        raise GeorotorError("ports", f"node(s) {', '.join(map(str, repeated))} repeated: one "
                            "port per node")
    if detach:
        bare = [n for n in out if not fe.elements_at((n,))]
        if bare:
            at = ", ".join(str(int(n)) for n in sorted(set(fe.bearing_nodes))) or "none"
            raise GeorotorError("ports", f"node(s) {', '.join(map(str, bare))} of model "
                                f"{fe.name!r} carry no bearing or seal to take out (its "
                                f"bearings and seals are at nodes: {at}); a port that adds "
                                "to K and C does not detach")
    return out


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

    ``ports``: nodes where components act (module doc), with ``detach`` the model's bearings
    and seals there taken out; ``port_K``, ``port_C``: the ports' coupling linearizations at
    the start ((p, 2, 2) each, default 0); ``port_delay``: PORT_DELAY. modal-strang with ports
    keeps the modes of the model with the start's linearizations for every later one.

    ``shaft``: PRESCRIBED, or TORQUE_SHAFT: the speed and angle are states
    (:mod:`georotor.rotor.torque`: method midpoint, torque-4 or torque-6), starting at Omega
    and angle 0, ``J`` the polar moment (J_FROM_MODEL: the model file's Ip); the inputs
    ``torque`` and
    ``torque_inertia`` of :meth:`advance`; ``input_mode`` EXTRAPOLATE extrapolates the torque
    and the forces linearly from the last two communication points (second order in H).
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
        ports: tuple[int, ...] = (),
        detach: bool = False,
        port_K: np.ndarray | None = None,
        port_C: np.ndarray | None = None,
        port_delay: int = 0,
        shaft: str = PRESCRIBED,
        J: float = J_FROM_MODEL,
    ) -> None:
        p = checked(FE, Omega=Omega, h=h, modes=modes, unbalance_me=unbalance_me,
                    unbalance_phase=unbalance_phase, release_Fx=release[0],
                    release_Fy=release[1])
        self.Omega, self.h, me, phase = p["Omega"], p["h"], p["unbalance_me"], p["unbalance_phase"]
        self.modes = int(p["modes"])
        self.drive = bool(drive)
        # (check_shaft below names a bad shaft; resolve_method only compares it)
        self.method = resolve_method(fe_method(method), self.drive, shaft, fe.ndof)
        self.outside_grid = check_outside_grid(outside_grid)
        self.ports = check_ports(fe, tuple(ports), detach)
        self.port_delay = int(PORT_DELAY.check("port_delay", port_delay))
        if detach and self.ports:
            fe = fe.without_elements(fe.elements_at(self.ports))
        self.fe = fe
        self.notes: list[str] = []
        probe, unb, fnode = resolve_nodes(fe, probe_node, unbalance_node, force_node)
        self.nodes = {"probe_node": probe, "unbalance_node": unb, "force_node": fnode}
        release = (p["release_Fx"], p["release_Fy"])
        if shaft == TORQUE_SHAFT and not self.drive and self.method not in TORQUE_METHODS:
            raise GeorotorError("method", f"shaft = 'torque' steps the coupled rotation and "
                                f"lateral motion with its energy-keeping scheme, the "
                                f"{RUNUP_METHOD!r} rule's, or its compositions: method must "
                                f"be one of {', '.join(TORQUE_METHODS)} (no exact flow "
                                f"exists: the coupling is nonlinear); got {self.method!r}")
        if shaft != TORQUE_SHAFT and self.method in TORQUE_METHODS and \
                self.method != RUNUP_METHOD:
            raise GeorotorError("method", f"{self.method!r} steps the torque-driven shaft "
                                f"(shaft = 'torque'); with shaft = {shaft!r} take a core "
                                f"method, or a run-up method ({', '.join(RUNUP_METHODS)}) "
                                "with drive = true")
        if self.drive and self.method != RUNUP_METHOD and self.method not in RUNUP_METHODS:
            raise GeorotorError("method", f"drive = true steps the run-up equation (G scaled "
                                f"by the speed input, K(W), C(W), W' Ksdt) with a run-up "
                                f"method: {RUNUP_METHOD!r} (= 'runup-midpoint') or one of "
                                f"{', '.join(RUNUP_METHODS)}; got {self.method!r} (every "
                                "method runs at constant speed, drive = false)")
        if not self.drive and self.method in RUNUP_METHODS:
            raise GeorotorError("method", f"{self.method!r} steps a run-up (drive = true); at "
                                "constant speed (drive = false) take a core method, e.g. "
                                "'midpoint' (what runup-midpoint is there) or 'gauss4'")
        # the run-up method of drive = true ('midpoint': today's scheme)
        self.runup_method = "runup-midpoint" if self.method == RUNUP_METHOD else self.method
        if self.drive and input_mode != HOLD:
            raise GeorotorError("input_mode", f"drive = true holds the force inputs over a "
                                f"step ({HOLD!r}), got {input_mode!r}")
        self.shaft = check_shaft(shaft)
        self.torque = self.shaft == TORQUE_SHAFT
        if self.torque:
            if self.drive:
                raise GeorotorError("drive", "shaft = 'torque' makes the speed a state driven "
                                    "by the input torque; drive = true would prescribe it: "
                                    "use one of them")
            J = check_J(J)
            if J == J_FROM_MODEL:
                if not math.isfinite(fe.Ip):
                    raise GeorotorError("J", f"J = {J_FROM_MODEL:g} takes the model file's "
                                        f"polar moment Ip, and {fe.name!r} has none: set J "
                                        "(kg.m2)")
                J = fe.Ip
            self.J = J
        self._varying = self.drive or self.torque  # the speed changes along the run
        W = FINITE.check("phi_dot", W0) if self.drive else self.Omega
        if not fe.inside(W):
            what = ("phi_dot" if self.drive else "Omega", f"the speed {W:g} rad/s is outside "
                    f"the model's bearing coefficient grid {fe.grid_text()}")
            if not self.drive and self.outside_grid == ERROR:
                raise GeorotorError(what[0], f"{what[1]} (outside_grid = 'error'; 'hold' "
                                    "holds the end values)")
            if not self.drive:  # (a run-up says so at its first step outside)
                self.notes.append(f"{what[0]}: {what[1]}: K and C are held at the end values")
        self._W0, self._input_mode, self._me, self._phase = W, input_mode, me, phase
        # the force inputs: Fx, Fy at force_node, then x, y of each port
        self._force_nodes = (fnode,) + self.ports
        # The core's unbalance block is (F1, F2) = (-a cos th, a sin th), th = Omega t or phi
        # (the paper's form); ROSS's is Fx = a cos(th + phase), Fy = a sin(th + phase), so
        # Fx = -cos(phase) F1 - sin(phase) F2, Fy = -sin(phase) F1 + cos(phase) F2.
        c, s = math.cos(phase), math.sin(phase)
        self._Bq_unb = fe.selector(unb).T @ np.array([[-c, -s], [-s, c]])
        npt = len(self.ports)
        K0 = np.zeros((npt, 2, 2)) if port_K is None else np.asarray(port_K, float)
        C0 = np.zeros((npt, 2, 2)) if port_C is None else np.asarray(port_C, float)
        self.Phi: np.ndarray | None = None
        if self.method == MODAL and not self.drive:
            start = fe.with_coefficients(self.ports, K0, C0) if self.ports else fe
            _, self.Phi = start.at(W)[0].reduce(modes, self.Omega)
        self._cores: LRU[tuple] = LRU(PORT_CORES)
        self.core: RotorModel | None = None
        self._switch(K0, C0)
        self._probe = (fe.dof(probe, 0), fe.dof(probe, 1))
        self._reaction_rows()
        self._outputs, self._outputs_W = self._output_map(self.model_at.bearing_K[:len(
            fe.bearing_nodes)], self.model_at.bearing_C[:len(fe.bearing_nodes)]), W
        # |x| below which outputs() is certainly finite: each partial sum of a row is at most
        # |O|_F |x| (Cauchy-Schwarz), kept below model.DERIVED_MAX; a run-up's map changes with
        # W through the coefficients, linear between the grid speeds: its norm (convex in W)
        # is largest at a grid speed
        maps = [self._outputs, self._port_rows]
        if self._varying and fe.has_speed_grid:
            maps += [self._output_map(fe.bearing_K_grid[:, i], fe.bearing_C_grid[:, i])
                     for i in range(len(fe.speed_grid))]
        onorm = max(float(np.linalg.norm(O)) for O in maps)
        self._y_cert = DERIVED_MAX / max(onorm, 1e-300)
        self._cert = self._port_cert()
        self.reset(t0, release)

    # --- the cores: one per port linearization ------------------------------------------
    def _make_core(self, Kp: np.ndarray, Cp: np.ndarray) -> tuple:
        """(core, system, model_at, stepped method) of the model with the ports' Kp, Cp."""
        fe = self.fe.with_coefficients(self.ports, Kp, Cp) if self.ports else self.fe
        W = self._W0
        at, _ = fe.at(W)  # K(W), C(W): at Omega, or at the start of a run-up
        if self.Phi is not None:
            system, _ = at.reduce(self.modes, self.Omega, self.Phi)
            stepped, Tq = "exp-strang", self.Phi.T  # forces enter as Phi^T F
        else:
            system, stepped, Tq = at.rotor(W), self.method, None
        n, r = system.n, system.ndof

        def into_state(Bq: np.ndarray) -> np.ndarray:
            B = np.zeros((n, Bq.shape[1]))
            B[r:] = Bq if Tq is None else Tq @ Bq
            return B

        Bq_force = np.hstack([fe.selector(node).T for node in self._force_nodes])
        unb = self.nodes["unbalance_node"]
        dofs = tuple(fe.dof(node, d) for node in self._force_nodes for d in (0, 1))
        if self.torque:
            core: RotorModel = TorqueModel(
                system, SpeedPieces(fe), self.h, (fe.dof(unb, 0), fe.dof(unb, 1)), dofs,
                self._me, self._phase, self.J, self.outside_grid, W, fe.grid_text(),
                extrapolate=self._input_mode == EXTRAPOLATE, method=self.method)
            stepped = f"torque shaft ({self.method})"
        elif self.drive:
            core = make_runup(
                self.runup_method, system, SpeedPieces(fe), fe.Ksdt, self.h,
                (fe.dof(unb, 0), fe.dof(unb, 1)), dofs, self._me, self._phase,
                self.outside_grid, W, fe.grid_text())
            stepped = ("run-up (midpoint)" if self.runup_method == "runup-midpoint" else
                       f"run-up ({self.runup_method})")
        else:
            args = dict(epsilon=self._me, Omega=self.Omega, drive=False,
                        input_mode=self._input_mode, force_B=into_state(Bq_force),
                        unbalance_B=into_state(self._Bq_unb))
            if stepped == "midpoint":
                core = MidpointModel(system, self.h, **args)
            else:
                core = RotorModel(system, stepped, self.h, **args)
        return core, system, at, stepped

    def _switch(self, Kp: np.ndarray, Cp: np.ndarray, key: tuple | None = None) -> None:
        """Make the core of these port linearizations current (made, or kept from before),
        with the state of the current one. Atomic: a core that cannot be made changes
        nothing."""
        if key is None:  # (as advance_valid makes it: each port's K, then its C)
            key = tuple(np.concatenate([Kp.reshape(-1, 4), Cp.reshape(-1, 4)], axis=1)
                        .ravel().tolist())
        got = self._cores.get(key)
        if got is None:
            try:
                got = self._make_core(Kp, Cp)
            except GeorotorError as e:
                if not self.ports:
                    raise
                k = int(np.argmax(np.abs(key)))  # the largest coefficient: the likely cause
                name = f"port{k // 8 + 1}_{PORT_INPUTS[2 + k % 8]}"
                raise GeorotorError(name, f"the model with the ports' linearizations "
                                    f"(largest: {name} = {key[k]:g}) cannot be stepped: {e}"
                                    ) from None
            if self.core is not None:
                got[0].set_state(self.core.get_state())
            self._cores.put(key, got)
        elif got[0] is not self.core:
            got[0].set_state(self.core.get_state())
        self.core, self.system, self.model_at, self.stepped_method = got
        self._Kp, self._Cp, self._key = Kp, Cp, key
        if self.ports and hasattr(self, "_y_cert"):
            self._cert = self._port_cert()

    def _port_cert(self) -> float:
        """|x| below which the outputs and the rotor's own energy (the core's minus the ports'
        stiffness energy, each term at most |Kp|_F |P x|^2 / 2) are certainly finite."""
        if not self.ports:
            return self._y_cert
        kp = float(np.linalg.norm(self._Kp))
        rows = float(np.linalg.norm(self._port_rows))
        quad = 0.5 * kp * rows * rows
        return min(self._y_cert, math.sqrt(DERIVED_MAX / quad) if quad > 0 else math.inf)

    # --- outputs --------------------------------------------------------------------------
    def _reaction_rows(self) -> None:
        """The rows (on the stepped state) of q and v at each bearing's node, of the probe and
        of the ports: q = Tq x[:r], v = Tv x[r:] (full model v = M^-1 p; modal q = Phi eta,
        v = Phi eta')."""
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
        # x, y, vx, vy of each port, port after port
        self._port_rows = np.vstack(
            [np.vstack([qrows(fe.selector(nd)), vrows(fe.selector(nd))]) for nd in self.ports]
        ) if self.ports else np.zeros((0, sys.n))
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
        if self._varying and self.fe.has_speed_grid and self.core.W != self._outputs_W:
            W = self.core.W
            Kb, Cb, _ = self.fe.coefficients_at(W)
            self._outputs, self._outputs_W = self._output_map(Kb, Cb), W
        return self._outputs @ self.core.x

    def shaft_state(self) -> tuple[float, float]:
        """(angle, speed) of the shaft at the current state: the torque shaft's states, the
        drive's angle at the end of the last step (extrapolated as the step used it) and
        speed, or Omega t and Omega."""
        if self.torque:
            return self.core.phi, self.core.W
        if self.drive:
            return self._angle, self.core.W
        return self.Omega * self.core.t, self.Omega

    def port_values(self) -> list[float]:
        """x, y, vx, vy of each port at the current state, port after port."""
        return (self._port_rows @ self.core.x).tolist()

    def displacements(self) -> np.ndarray:
        """Every nodal displacement: the model's ndof generalized coordinates q (in its dof
        order, dofs_per_node per node) at the current state: x[:ndof] of the full model, Phi
        eta of the modal one (the rows of _reaction_rows)."""
        x = self.core.x
        if self.Phi is None:
            return x[:self.fe.ndof].copy()
        return self.Phi @ x[:self.Phi.shape[1]]

    def probe(self) -> tuple[float, float]:
        """(probe_x, probe_y) at the current state (the hot path of a step)."""
        x = self.core.x
        if self.Phi is None:
            i, j = self._probe
            return float(x[i]), float(x[j])
        y = self._probe_rows @ x
        return float(y[0]), float(y[1])

    def energy(self) -> float:
        """Kinetic plus potential energy (1/2) v^T M v + (1/2) q^T sym(K) q [J] of the rotor
        (in modal coordinates the same value: Phi^T M Phi = I); with ports without their
        coupling stiffness, which is the component's."""
        e = self.core.energy()
        if self.ports:
            y = (self._port_rows @ self.core.x).reshape(-1, 4)[:, :2]
            e -= 0.5 * float(np.einsum("pi,pij,pj->", y, self._Kp, y))
        return e

    def omega_max(self) -> float:
        """Highest undamped natural frequency of the stepped model (reduced for modal-strang;
        with the ports' current linearization)."""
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
            sysm = self.system
            # a free rigid-body mode (e.g. axial/torsional dofs of a 6-dof file) makes K singular;
            # LAPACK may not see it exactly, so ask for the lowest natural frequency: below 1e-6
            # of the highest (omega^2 ratio 1e-12, near the round-off of sym(K)) it is a rigid mode
            w2 = sla.eigh(0.5 * (sysm.K + sysm.K.T), sysm.M, eigvals_only=True,
                          subset_by_index=[0, 0])[0]
            if w2 <= 1e-12 * self.omega_max() ** 2:
                ports = (" (detached ports: give their kxx ... start values, the bearing that "
                         "holds the rotor)" if self.ports else "")
                raise GeorotorError("release_Fx", "K is singular (an unrestrained rigid-body "
                                    f"mode): no static deflection to release from{ports}")
            # per unit force, then times F (linear): a solve with a right-hand side near the
            # double range overflowed inside the LU and was refused as "x0"
            U = np.linalg.solve(sysm.K, self.core.force_B[self.system.ndof:, :2])
            with np.errstate(over="ignore", invalid="ignore"):
                q0 = U @ F
            if not np.all(np.isfinite(q0)):  # (half the range each: the two forces add)
                k = int(abs(F[1]) > abs(F[0]))
                name = ("release_Fx", "release_Fy")[k]
                raise GeorotorError(name, f"the static deflection K^-1 F is beyond the double "
                                    f"range: |{name}| must be below "
                                    f"{sys.float_info.max / 2 / np.abs(U[:, k]).max():.3g} N")
            x0 = np.concatenate([q0, np.zeros(self.system.ndof)])
        self.core.reset(t0, x0)
        self._x_lin = self._x_lin_undo = self.core.x
        self._angle = self._angle_undo = 0.0

    def advance(self, H: float, F: tuple[float, float] | None = None, phi: float = 0.0,
                phi_dot: float = 0.0, phi_ddot: float = 0.0,
                port: list[float] | None = None, torque: float = 0.0,
                torque_inertia: float = 0.0) -> np.ndarray:
        """One communication step H with the force inputs (Fx, Fy) at force_node held, the
        drive inputs (drive = true), with ports their inputs ``port`` (PORT_INPUTS, port after
        port; default 0), with the torque shaft its ``torque`` and ``torque_inertia``."""
        if not (self.ports or self.torque):
            return self.core.advance(H, F, phi, phi_dot, phi_ddot)
        Fl = [0.0, 0.0] if F is None else [float(f) for f in F]
        pin = [0.0] * (10 * len(self.ports)) if port is None else [float(v) for v in port]
        if len(pin) != 10 * len(self.ports) or not all(map(math.isfinite, pin + Fl)):
            raise GeorotorError("port", f"need {10 * len(self.ports)} finite port inputs "
                                f"({', '.join(PORT_INPUTS)} for each port) and 2 forces")
        if not math.isfinite(torque + torque_inertia):
            raise GeorotorError("torque", f"torque and torque_inertia must be finite, got "
                                f"{torque}, {torque_inertia}")
        if not (H > 0.0 and math.isfinite(H)):
            raise GeorotorError("communicationStepSize", f"must be finite and > 0, got {H}")
        return self.advance_valid(H, Fl, phi, phi_dot, phi_ddot, pin, torque, torque_inertia)

    def advance_valid(self, H: float, F: list[float], phi: float = 0.0, phi_dot: float = 0.0,
                      phi_ddot: float = 0.0, port: list[float] | None = None,
                      torque: float = 0.0, torque_inertia: float = 0.0) -> np.ndarray:
        """:meth:`advance` for inputs the caller has checked (RotorModel.advance_valid).
        Atomic: nothing changes on an error."""
        if self.drive:  # the angle at the step's end, as the step extrapolates it
            angle = phi + (phi_dot + 0.5 * phi_ddot * H) * H
            if not math.isfinite(angle):
                raise NonFiniteError("phi", "the shaft angle at the step's end, phi + (phi_dot "
                                     "+ phi_ddot H / 2) H, is not a finite number")
        if not self.ports:
            if self.torque:
                return self.core.advance_torque(H, F, torque, torque_inertia)
            x = self.core.advance_valid(H, F, phi, phi_dot, phi_ddot)
            if self.drive:
                self._angle_undo, self._angle = self._angle, angle
            return x
        a = np.asarray(port, float).reshape(-1, 10)
        key = tuple(a[:, 2:].ravel().tolist())
        if key != self._key:
            self._switch(a[:, 2:6].reshape(-1, 2, 2), a[:, 6:].reshape(-1, 2, 2), key)
        x0 = self.core.x
        y = (self._port_rows @ (x0 if self.port_delay == 0 else self._x_lin)).reshape(-1, 4)
        # the held part of F_j(t): F_jk + Kp_j x_jk + Cp_j v_jk
        with np.errstate(over="ignore", invalid="ignore"):
            u = (a[:, :2] + np.einsum("pij,pj->pi", self._Kp, y[:, :2])
                 + np.einsum("pij,pj->pi", self._Cp, y[:, 2:])).ravel().tolist()
        if not all(map(math.isfinite, u)):
            k = next(i for i, v in enumerate(u) if not math.isfinite(v)) // 2 + 1
            raise NonFiniteError(f"port{k}_Fx", "the port force over the step, F + Kp x + "
                                 "Cp v at the linearization point, is not a finite number")
        if self.torque:
            x = self.core.advance_torque(H, F + u, torque, torque_inertia)
        else:
            x = self.core.advance_valid(H, F + u, phi, phi_dot, phi_ddot)
            if self.drive:
                self._angle_undo, self._angle = self._angle, angle
        self._x_lin_undo, self._x_lin = self._x_lin, x0
        return x

    def advance_until(self, H: float, event_speed: float, event_radius: float,
                      resolution: float, F: list[float], phi: float = 0.0,
                      phi_dot: float = 0.0, phi_ddot: float = 0.0,
                      port: list[float] | None = None, torque: float = 0.0,
                      torque_inertia: float = 0.0) -> float:
        """:meth:`advance_valid` over at most H, ended early where the shaft speed reaches
        ``event_speed`` (0: none) or a port's node the radius ``event_radius`` (0: none; a
        variant with ports): :mod:`georotor.rotor.events`. Returns the length advanced (H:
        no event in the step). ``resolution``: the shortest step the caller's clock resolves;
        an event closer than that to either end of the step is taken at the end."""
        args = (F, phi, phi_dot, phi_ddot, port, torque, torque_inertia)
        s = H
        if event_speed != 0.0 and self.drive and not self.torque:
            s = speed_crossing(phi_dot, phi_ddot, event_speed, H) or H
        elif (event_speed != 0.0 and self.torque) or (event_radius > 0.0 and self.ports):
            g, scale = self._event_function(event_speed, event_radius)
            g0 = g()
            self.advance_valid(H, *args)
            gH = g()
            if not crossed(g0, gH, scale):
                return H
            self.undo()

            def g_after(length: float) -> float:
                self.advance_valid(length, *args)
                value = g()
                self.undo()
                return value

            s = locate(g_after, H, g0, gH, resolution)
        if not resolution < s < H - resolution:
            s = H
        self.advance_valid(s, *args)
        return s

    def _event_function(self, event_speed: float, event_radius: float
                        ) -> tuple[Callable[[], float], float]:
        """g of the current state and its scale (events module): the speed's or the ports'."""
        if event_speed != 0.0 and self.torque:
            return (lambda: self.core.W - event_speed), abs(event_speed)

        def radius() -> float:
            p = np.asarray(self.port_values()).reshape(-1, 4)
            return float(np.max(np.hypot(p[:, 0], p[:, 1]))) - event_radius

        return radius, event_radius

    def undo(self) -> None:
        self.core.undo()
        self._x_lin = self._x_lin_undo
        self._angle = self._angle_undo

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
        """outputs(), port_values() and energy() certainly finite at the current state."""
        return self.core.bounded and self.core.norm <= self._cert

    def get_state(self) -> dict:
        s = self.core.get_state()
        if self.ports:
            s["x_lin"] = self._x_lin.tolist()  # the last communication point's state
        if self.drive:
            s["angle"] = self._angle
        return s

    def set_state(self, state: dict) -> None:
        if not (self.ports or self.drive):
            self.core.set_state(state)
            return
        state = dict(state)
        x_lin, angle = self._x_lin, self._angle
        try:
            if self.ports:
                x_lin = np.array(state.pop("x_lin"), dtype=float)
            if self.drive:
                angle = float(state.pop("angle"))
        except (KeyError, TypeError, ValueError) as e:
            raise GeorotorError("state", f"malformed state: {e}") from None
        if x_lin.shape != (self.system.n,) or not np.all(np.isfinite(x_lin)):
            raise GeorotorError("state", f"x_lin must be {self.system.n} finite numbers")
        if not math.isfinite(angle):
            raise GeorotorError("state", "angle must be finite")
        self.core.set_state(state)
        self._x_lin = self._x_lin_undo = x_lin
        self._angle = self._angle_undo = angle
