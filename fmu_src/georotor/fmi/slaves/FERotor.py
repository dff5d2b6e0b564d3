"""FERotor.fmu: a finite-element rotor-bearing model (M, C(W), K(W), G, Ksdt matrices) with a
structure-preserving stepper inside.

    M q'' + (C(W) + W G) q' + (K(W) + W' Ksdt) q = F_node(t) + F_unbalance(t)

q: the lateral dofs of every node, ROSS numbering (0-based), dofs_per_node 4 ([x, y, alpha,
beta]) or 6; x of node k is dof dpn*k, y is dpn*k + 1. The matrices come from ``model``: a
bundled name (rotor_example, rotor_example_with_damping, compressor_example: ROSS 2.3.0's
example rotors, exported by models/fe/export_ross.py) or a path to a user's .npz (loaded as
data, never unpickled). K(W) and C(W): the model's, its bearing and seal coefficients
interpolated linearly over its speed grid (held at the end values outside it, warned once, or
refused with outside_grid = "error").

Constant speed (drive = false): W = Omega, W' = 0, any method. Driven (drive = true): the
shaft's angle, speed and acceleration inputs, used over a step as W = phi_dot + phi_ddot tau,
phi + phi_dot tau + phi_ddot tau^2 / 2 (a run-up or a coast-down; negative phi_dot: reverse
rotation), stepped by the run-up method: method = midpoint or runup-midpoint (order 2;
georotor.rotor.runup), runup-4 (order 4, what auto takes) or runup-6 (order 6: runup-4
composed as Suzuki's five substeps; both georotor.rotor.runup_methods).
Unbalance (ROSS's
unbalance_force_over_time): Fx = me (W^2 cos th + W' sin th), Fy = me (W^2 sin th - W' cos th),
th = the shaft angle + phase, at unbalance_node. External forces Fx, Fy act at force_node,
held over each communication step. Nodes -1 (the start values): the model file's own
probe_node and unbalance_node (force_node: the probe's).

The default method, auto (the calculated parameter resolved_method says what it took): exact at
constant speed, runup-4 with drive = true, midpoint with shaft = "torque" (A-stable);
above sparse.DENSE_MAX_STATES states (where one dense exponential is no longer of midpoint's
cost and runup-4 refuses the model) midpoint in every mode; georotor.rotor.fe.resolve_method.
Every method name selects that method.

Methods at constant speed: midpoint (implicit, unconditionally stable; the dense
composed map of a communication step or a sparse LU looped over the substeps, whichever costs
fewer operations), exact (the exact flow with the unbalance and the held inputs as exosystem:
one exponential exp(H [[A, E], [0, S]]) per communication step, exact to round-off, h unused),
modal-strang (the lowest ``modes`` undamped modes, exp-strang on them), gyro-strang (kick /
exact gyroscopic+damping drift / kick; explicit: h < 2/omega_max) or any core method. Each
communication step H takes ceil(H/h) equal substeps (exact: none).

Outputs: probe_x, probe_y at probe_node; bearing reaction forces on the shaft,
F_b = -(K_b(W) q_b + C_b(W) v_b), of the first two BearingElements in node order (bearing1_*,
bearing2_*: drive and non-drive end in ROSS's examples; their nodes are calculated parameters,
-1 if absent) and the sum over every bearing and seal element (support_*); energy
(v^T M v + q^T sym(K(W)) q) / 2.

A torque-driven shaft (shaft = "torque"): the speed and angle are states (the outputs
shaft_speed, shaft_angle), starting at Omega, driven by the input torque (drive minus load)
with the inertia J (-1: the model file's Ip) plus torque_inertia (a motor's rotor); the
lateral motion and the rotation are coupled through the unbalance and the gyroscopic terms
and stepped by an energy-keeping midpoint scheme (method = midpoint) or its compositions by
Suzuki's five substeps, torque-4 (order 4) and torque-6 (order 6), which keep its energy
balance in every stage (georotor.rotor.torque, whose docstring has the equations, their
derivation and the compositions' sliver of growth).

Variants with ports (``georotor build-fmu --model M --ports bearings|N,...``: a subclass made by
:func:`with_ports`, one model file and its port nodes fixed): port k has the outputs
port<k>_x, _y, _vx, _vy (the node's displacement and velocity), the inputs port<k>_Fx, _Fy (the
component's force on the shaft) and its linearization port<k>_kxx, _kxy, _kyx, _kyy (-dF/dx)
and port<k>_cxx, ... (-dF/dv), integrated implicitly inside the step
(:mod:`georotor.rotor.fe`, "Ports"), and the calculated parameter port<k>_node; the parameter
port_delay says which state the master's forces are of.

FMI 3.0 early return (where the master allows it): a step ends where the shaft speed reaches
the input event_speed (drive = true or shaft = "torque") or, with ports, a port's node the
radius event_radius (georotor.rotor.events; FERotorModel.advance_until). FMI 2.0 does not
declare these inputs.

This class only maps FMI variables to a :class:`georotor.rotor.fe.FERotorModel`; the numerics and
the checks live in the core.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...errors import FINITE, NONNEGATIVE
from ...rotor.fe import (
    AUTO,
    FE,
    FE_METHODS,
    J_FROM_MODEL,
    MODEL_DEFAULT,
    OUTPUTS,
    PORT_DELAY,
    PORT_INPUTS,
    PORT_OUTPUTS,
    PRESCRIBED,
    FERotorModel,
    check_J,
    check_shaft,
    fe_method,
)
from ...rotor.fedata import BUNDLED, MEMORY_BUDGET, load, memory_need
from ...rotor.model import check_input_mode
from ...rotor.runup import HOLD, check_outside_grid
from ..slave import MIN_STEP_ABS, MIN_STEP_REL, WARNING, Slave

# What each port variable is (PORT_INPUTS, PORT_OUTPUTS): description and unit.
PORT_VARIABLES = {
    "x": ("displacement x of the port's node", "m"),
    "y": ("displacement y of the port's node", "m"),
    "vx": ("velocity x of the port's node", "m/s"),
    "vy": ("velocity y of the port's node", "m/s"),
    "Fx": ("force x of the connected component on the shaft at the port's node", "N"),
    "Fy": ("force y of the connected component on the shaft at the port's node", "N"),
    **{f"k{ij}": (f"the component's stiffness linearization -dF{ij[0]}/d{ij[1]} (0: the force "
                  "is held over a step)", "N/m") for ij in ("xx", "xy", "yx", "yy")},
    **{f"c{ij}": (f"the component's damping linearization -dF{ij[0]}/dv{ij[1]} (0: the force "
                  "is held over a step)", "N.s/m") for ij in ("xx", "xy", "yx", "yy")},
}


class FERotor(Slave):
    description_text = ("Finite-element rotor-bearing model (M, C, K, G) integrated by a "
                        "structure-preserving method")
    default_start, default_stop, default_step = 0.0, 1.0, 1e-3
    extra_methods = {"modal-strang": "the lowest `modes` undamped modes (M-orthonormal), "
                     "exp-strang on the modal coordinates: explicit geometric stepping with the "
                     "reduced model's stability limit (see omega_max)",
                     "runup-midpoint": "drive = true: the run-up scheme kick o midpoint o kick, "
                     "order 2 (what 'midpoint' selects in drive mode)",
                     "runup-4": "drive = true: commutator-free Magnus CF4 with Pade (2,2) "
                     "factors, order 4, A-stable, symmetric (georotor.rotor.runup_methods)",
                     "runup-6": "drive = true: runup-4 composed as Suzuki's five substeps "
                     "(one of negative length), order 6, symmetric, |R| <= 1 on the real axis "
                     "(georotor.rotor.runup_methods)",
                     "torque-4": "shaft = 'torque': the energy-keeping midpoint substep "
                     "composed as Suzuki's five substeps, order 4, symmetric, the energy "
                     "balance of every stage; not A-stable: h lambda near -3.04 of a real mode "
                     "grows, refused at the start speed (georotor.rotor.torque)",
                     "torque-6": "shaft = 'torque': torque-4 composed as Suzuki's five "
                     "substeps, order 6 (slivers of growth near h lambda = -8.15 and -9.80; "
                     "georotor.rotor.torque)"}

    might_return_early = True  # at an event asked for (event_speed, event_radius)
    _early = False  # early return allowed and meaningful (build)
    _y_of = None  # the state _y was computed from
    # A variant with ports (with_ports): its model file (a name in its own package's
    # rotor/fe_models/, or a path in-process), its port nodes and whether the model's bearings
    # and seals there are taken out of K and C.
    model_file: str = ""
    port_nodes: tuple[int, ...] = ()
    detach: bool = False

    def declare(self) -> None:
        P = self.parameter
        if not self.model_file:
            P("model", "rotor_example", "bundled model (" + ", ".join(BUNDLED) + ") or path to "
              "a .npz with M, K, C, G, dofs_per_node, node_positions (absolute, or relative to "
              "the host's working directory)", None, None, type="String")
        P("Omega", 500.0, "shaft speed at drive = false (gyroscopic term, K(W), C(W) and "
          "unbalance)", "rad/s", FE["Omega"])
        P("method", AUTO, "integrator: " + ", ".join(FE_METHODS) + " (auto: exact at "
          "constant speed, runup-4 with drive = true, midpoint with shaft = 'torque'; the "
          "calculated parameter resolved_method says which)", None, fe_method, type="String")
        P("modes", 20, "number of modes kept by modal-strang", None, FE["modes"],
          type="Integer")
        P("h", 1e-4, "largest internal step of midpoint, the run-up methods and the torque "
          "shaft (exact: unused); a communication step H takes ceil(H/h) substeps", "s",
          FE["h"])
        P("probe_node", MODEL_DEFAULT, "node of the probe outputs (ROSS numbering, 0-based; "
          "-1: the model file's own probe_node)", None, FE["probe_node"], type="Integer")
        P("unbalance_node", MODEL_DEFAULT, "node of the unbalance (-1: the model file's own "
          "unbalance_node)", None, FE["unbalance_node"], type="Integer")
        P("unbalance_me", 1e-3, "unbalance magnitude m e (0 switches it off)", "kg.m",
          FE["unbalance_me"])
        P("unbalance_phase", 0.0, "unbalance phase", "rad", FE["unbalance_phase"])
        P("force_node", MODEL_DEFAULT, "node where the inputs Fx, Fy act (-1: the probe's "
          "node)", None, FE["force_node"], type="Integer")
        P("outside_grid", HOLD, "a speed outside the model's bearing coefficient grid: "
          "'hold' (the end values, warned once) or 'error' (refused)", None,
          check_outside_grid, type="String")
        P("release_Fx", 0.0, "start at rest in the static deflection under this force at "
          "force_node (a release test); 0 with release_Fy = 0: start at q = 0", "N",
          FE["release_Fx"])
        P("release_Fy", 0.0, "see release_Fx", "N", FE["release_Fy"])
        P("memory_budget", 0.0, "bytes the model may take (0: half the memory available at "
          "initialization, /proc/meminfo MemAvailable); a model needing more is refused before "
          "it is read", None, MEMORY_BUDGET)
        P("shaft", PRESCRIBED, "'prescribed': the speed is Omega (or the drive inputs, drive "
          "= true); 'torque': the speed and angle are states driven by the input torque, "
          "starting at Omega and 0", None, check_shaft, type="String")
        P("J", J_FROM_MODEL, "polar moment of inertia of the rotating assembly, for shaft = "
          "'torque' (-1: the model file's Ip)", "kg.m2", check_J)
        P("input_mode", HOLD, "force (and, shaft = 'torque', torque) inputs over a step: "
          "'hold' (constant) or 'extrapolate' (linear, from the last two communication "
          "points; not with drive = true)", None, check_input_mode, type="String")
        self.input("Fx", "external force in x at force_node", "N")
        self.input("Fy", "external force in y at force_node", "N")
        self.drive_inputs()
        self.input("torque", "drive torque minus load torque on the shaft (shaft = 'torque'), "
                   "held over a step", "N.m")
        self.input("torque_inertia", "inertia of the drive turning with the shaft (a motor's "
                   "rotor: the torque's -dT/dW'), added to J over a step (shaft = 'torque')",
                   "kg.m2")
        self._port_in = [f"port{k}_{n}" for k in range(1, len(self.port_nodes) + 1)
                         for n in PORT_INPUTS]
        self._port_out = [f"port{k}_{n}" for k in range(1, len(self.port_nodes) + 1)
                          for n in PORT_OUTPUTS]
        if self.port_nodes:
            P("port_delay", 0, "communication steps between the port outputs a component "
              "reads and the force it returns: 0 if the master gives the force of this step's "
              "start (Gauss-Seidel, or direct feedthrough resolved), 1 for a Jacobi master "
              "(libcosim, fmpy.ssp, ecos)", None, PORT_DELAY, type="Integer")
        for name in self._port_in:
            self.input(name, *PORT_VARIABLES[name.split("_", 1)[1]])
        what = {"probe_x": ("displacement x at probe_node", "m"),
                "probe_y": ("displacement y at probe_node", "m"),
                "bearing1_Fx": ("reaction force x of the first bearing on the shaft", "N"),
                "bearing1_Fy": ("reaction force y of the first bearing on the shaft", "N"),
                "bearing2_Fx": ("reaction force x of the second bearing on the shaft", "N"),
                "bearing2_Fy": ("reaction force y of the second bearing on the shaft", "N"),
                "support_Fx": ("sum of the x reaction forces of all bearings and seals", "N"),
                "support_Fy": ("sum of the y reaction forces of all bearings and seals", "N")}
        for name in OUTPUTS:
            self.output(name, *what[name])
        for name in self._port_out:
            self.output(name, *PORT_VARIABLES[name.split("_", 1)[1]])
        self.output("shaft_angle", "shaft angle: the state (shaft = 'torque'), the drive's at "
                    "the step's end (drive = true) or Omega t", "rad")
        self.output("shaft_speed", "shaft speed: the state (shaft = 'torque'), phi_dot "
                    "(drive = true) or Omega", "rad/s")
        self.output("energy", "kinetic plus potential energy", "J")
        self.lazy("energy", lambda: self.core.energy())
        self.certify("outputs_bounded", ("energy", *OUTPUTS, *self._port_out))
        for i, name in enumerate(OUTPUTS[2:], start=2):
            self.lazy(name, lambda i=i: float(self._reactions()[i]))
        C = self.calculated_parameter
        C("resolved_method", "the method stepping the model: method, or what auto stands "
          "for in this mode", type="String")
        C("ndof", "degrees of freedom of the model", type="Integer")
        C("bearing1_node", "node of the first bearing (-1: none)", type="Integer")
        C("bearing2_node", "node of the second bearing (-1: none)", type="Integer")
        self.calculated_parameter("export_speed", "speed at which the model's K and C were "
                                  "evaluated (0 if the file does not say)", "rad/s")
        self.calculated_parameter("omega_max", "highest undamped natural frequency of the "
                                  "stepped model (explicit methods need h < 2/omega_max)",
                                  "rad/s")
        for k in range(1, len(self.port_nodes) + 1):
            C(f"port{k}_node", f"node of port {k}", type="Integer")
        # FMI 3.0 only (FMI 2.0 has no early return): georotor.rotor.events
        self.add("event_speed", "Real", "input", "continuous", 0.0, "where the master "
                 "allows early return (earlyReturnAllowed): a step ends early where the "
                 "shaft speed reaches this, with drive = true or shaft = 'torque' (0: no "
                 "speed event)", "rad/s", check=FINITE).fmi3_only = True
        if self.port_nodes:
            self.add("event_radius", "Real", "input", "continuous", 0.0, "where the master "
                     "allows early return: a step ends early where a port's node reaches "
                     "this radial displacement from the centre (a stator's clearance, where "
                     "a rub starts; 0: no radius event)", "m", check=NONNEGATIVE
                     ).fmi3_only = True

    def declare3(self) -> None:
        """FMI 3.0: q, every nodal displacement, one array of the model's ndof elements (the
        model this FMU is built with: its Dimension is fixed, so another model of a different
        ndof is refused; FMI 3.0 sizes an array from a structural parameter, which the
        importer sets, while ndof follows from the model file); and, with ports, the port
        variables as arrays of n_ports rows (fixed by the variant)."""
        ndof = memory_need(self._model(), self.package_path("rotor", "fe_models"))[1]
        self.array_output("q", ndof, "every nodal displacement: the model's generalized "
                          "coordinates in its dof order (x, y and the rotations of each node, "
                          "dofs_per_node per node; m and rad)",
                          lambda: self.core.displacements())
        n = len(self.port_nodes)
        if not n:
            return
        # the ports as arrays (row k: port k + 1), views of the scalars port<k>_*: the same
        # values, checks and FMU state; either form may be set (the later set wins)
        A = self.array_view
        ports = range(1, n + 1)
        A("port_x", (n, 2), [f"port{k}_{c}" for k in ports for c in ("x", "y")],
          "displacement (x, y) of each port's node")
        A("port_v", (n, 2), [f"port{k}_{c}" for k in ports for c in ("vx", "vy")],
          "velocity (vx, vy) of each port's node")
        A("port_F", (n, 2), [f"port{k}_{c}" for k in ports for c in ("Fx", "Fy")],
          "force (Fx, Fy) of each port's component on the shaft at the port's node")
        for m, what, unit in (("k", "stiffness", "d"), ("c", "damping", "dv")):
            A(f"port_{m.upper()}", (n, 2, 2),
              [f"port{k}_{m}{ij}" for k in ports for ij in ("xx", "xy", "yx", "yy")],
              f"each port's component {what} linearization, row-major "
              f"[[{m}xx, {m}xy], [{m}yx, {m}yy]]: {m}ij = -dFi/{unit}j (0: the force is held "
              "over a step)")

    def _reactions(self):
        """The outputs with the reactions, computed once per state (they are lazy)."""
        x = self.core.core.x
        if self._y_of is not x:
            self._y, self._y_of = self.core.outputs(), x
        return self._y

    def _model(self) -> str:
        """The model file: the parameter, or a variant's own."""
        if not self.model_file:
            return self.v("model")
        where = self.package_path("rotor", "fe_models")
        return str(where / self.model_file) if where is not None else self.model_file

    def build(self) -> FERotorModel:
        v = self.v
        fe = load(self._model(), self.package_path("rotor", "fe_models"),
                  fe_method(v("method")), v("memory_budget"), drive=v("drive"))
        ports = {}
        if self.port_nodes:
            a = np.array([v(n) for n in self._port_in]).reshape(-1, 10)
            ports = dict(ports=self.port_nodes, detach=self.detach, port_delay=v("port_delay"),
                         port_K=a[:, 2:6].reshape(-1, 2, 2), port_C=a[:, 6:].reshape(-1, 2, 2))
        model = FERotorModel(
            fe, v("Omega"), v("method"), v("h"), v("modes"), v("probe_node"),
            v("unbalance_node"), v("unbalance_me"), v("unbalance_phase"), v("force_node"),
            v("drive"), (v("release_Fx"), v("release_Fy")), v("input_mode"), t0=self.time,
            outside_grid=v("outside_grid"), W0=v("phi_dot"), shaft=v("shaft"), J=v("J"),
            **ports)
        vals = self.values
        vals["resolved_method"] = model.method
        vals["ndof"] = fe.ndof
        b = model.bearing_nodes_out + [-1, -1]
        vals["bearing1_node"], vals["bearing2_node"] = b[0], b[1]
        vals["export_speed"] = fe.speed if math.isfinite(fe.speed) else 0.0
        vals["omega_max"] = model.omega_max()
        for k, node in enumerate(model.ports, start=1):
            vals[f"port{k}_node"] = node
        # (without ports at a prescribed speed FERotorModel.advance_valid is the core's: one
        # call less)
        self._advance = (model.advance_valid if self.port_nodes or model.torque else
                         model.core.advance_valid)
        self._torque = model.torque
        self._early = self.fmi_version == 3 and self.early_return_allowed()
        for note in model.notes:
            self.log(f"model {fe.name!r}: {note}", WARNING)
        return model

    def step(self, t: float, H: float) -> float | None:
        v = self.values
        if self._early and (v["event_speed"] != 0.0 or v.get("event_radius", 0.0) > 0.0):
            return self._step_until(t, H)
        # the inputs are valid: the FMI layer accepts finite Reals only
        if self.port_nodes or self._torque:
            self._advance(H, [v["Fx"], v["Fy"]], v["phi"], v["phi_dot"], v["phi_ddot"],
                          [v[n] for n in self._port_in], v["torque"], v["torque_inertia"])
        else:
            self._advance(H, [v["Fx"], v["Fy"]], v["phi"], v["phi_dot"], v["phi_ddot"])
        if v["drive"]:
            self._log_notes("fmi2DoStep")

    def _step_until(self, t: float, H: float) -> float | None:
        """A step that may end early at an event (FMI 3.0, early return allowed): the time
        reached, or None at t + H."""
        v = self.values
        # the shortest step the clock resolves here, for this step and the master's rest
        # of it (Slave._fmi_do_step's limit at the step's end)
        resolution = (MIN_STEP_REL * (abs(t) + H) + MIN_STEP_REL * abs(self.start_time)
                      + MIN_STEP_ABS)
        s = self.core.advance_until(
            H, v["event_speed"], v.get("event_radius", 0.0), resolution, [v["Fx"], v["Fy"]],
            v["phi"], v["phi_dot"], v["phi_ddot"], [v[n] for n in self._port_in] or None,
            v["torque"], v["torque_inertia"])
        if v["drive"]:
            self._log_notes("fmi3DoStep")
        return None if s == H else t + s

    def _log_notes(self, where: str) -> None:
        """A run-up's warnings (outside the coefficient grid), each once."""
        notes = self.core.core.notes
        while notes:
            self.log(f"{where}: {notes.pop(0)}", WARNING)

    def read(self) -> None:
        vals = self.values
        vals["probe_x"], vals["probe_y"] = self.core.probe()
        vals["shaft_angle"], vals["shaft_speed"] = self.core.shaft_state()
        if self.port_nodes:
            vals.update(zip(self._port_out, self.core.port_values()))


def with_ports(name: str, model_file: str | Path, ports: tuple[int, ...], detach: bool,
               module: str | None = None) -> type[FERotor]:
    """The FERotor variant ``name`` for one model file with ports at these nodes (``detach``:
    the model's bearings and seals there taken out of K and C, the component supplies them);
    ``module``: where the class is defined (a variant FMU's generated slave module)."""
    doc = (f"{name}: FERotor of the model {Path(model_file).stem} with ports at nodes "
           f"{', '.join(map(str, ports))}" + (" (its bearings and seals there taken out of K "
                                               "and C)" if detach else ""))
    return type(name, (FERotor,), {"model_file": str(model_file), "port_nodes": tuple(ports),
                                   "detach": bool(detach), "__doc__": doc,
                                   "__module__": module or FERotor.__module__,
                                   "description_text": doc})
