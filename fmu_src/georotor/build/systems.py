"""The systems of georotor FMUs that ``georotor build-fmu`` writes as SSP files, described once
as data: their components (instance name -> (FMU, parameters: start values)), connections
("instance.output" -> "instance.input"), the experiment, and what the SSD says of them
(:mod:`georotor.build.ssp`). Their cross-check references and committed SSDs are in
models/<System>/ of the source tree.
"""

from __future__ import annotations

from ..analysis import oil_whirl
from .variants import Variant, variant

# The paper's rig, drive-coupled (our recommended coupling, see UnbalanceForcing.fmu):
# forcing.phi, phi_dot, phi_ddot -> rotor.phi, phi_dot, phi_ddot (rotor drive = true, its own
# epsilon; phi_ddot gives the tangential force in a run-up and is zero at constant speed).
# For a force-coupled variant set rotor.epsilon = 0 and wire forcing.F1, F2 to the rotor
# instead. Parameters: the paper's Table 1 (m = k = 1, c = 0, Omega = 1.02 rad/s, epsilon =
# 0.1 kg.m), exp-strang with h = 1e-3 s, communication step 0.2 s over [0, 2000] s.
ROTOR_RIG: dict = {
    "components": {
        "forcing": ("UnbalanceForcing", {"epsilon": 0.1, "Omega": 1.02, "alpha": 0.0,
                                         "phi0": 0.0}),
        "rotor": ("JeffcottRotor", {"m": 1.0, "k": 1.0, "c": 0.0, "epsilon": 0.1,
                                    "drive": True, "method": "exp-strang", "h": 0.001,
                                    "input_mode": "hold"}),
    },
    "connections": [
        ("forcing.phi", "rotor.phi"),
        ("forcing.phi_dot", "rotor.phi_dot"),
        ("forcing.phi_ddot", "rotor.phi_ddot"),
    ],
    "start": 0.0, "stop": 2000.0, "step": 0.2,
    # optional: {"component": step} for libcosim (osp:StepSizeHint), none in the rig
    "step_size_hints": {},
    # its name (also its parameter sets') and description (no quotes, < or &)
    "name": "RotorRig",
    "description": "Modin's unbalanced Jeffcott rotor driven by a shaft: UnbalanceForcing (phi, "
                   "phi_dot, phi_ddot) -> JeffcottRotor (drive = true)",
}

# A run-up and a coast-down of an FE rotor: SpeedProfile.fmu drives FERotor.fmu (drive
# coupling, drive = true): ROSS's rotor_example_with_damping (136 dofs) from rest, 0 -> 300
# rad/s in 0.6 s and back to 0 in 0.6 s, through its first critical speeds (181.8 / 187.6
# rad/s) twice; 1e-3 kg m at its default unbalance node, the probe at its default probe node;
# the run-up scheme with h = 1e-4 s, communication step 1e-3 s (SpeedProfile's speed is
# piecewise linear with corners at communication points, so the rotor's drive over each step
# is exact and H changes nothing but the output rate) over [0, 1.2] s. The table and the model
# are Strings that differ from the FMUs' start values, so they are bound: libcosim and ecos
# apply them, fmpy.ssp does not apply bindings (pass them) and OMSimulator does not read
# String bindings.
FE_RUNUP_TABLE = "0 0; 0.6 300; 1.2 0"  # [s rad/s]
FE_RUNUP: dict = {
    "components": {
        "drive": ("SpeedProfile", {"table": FE_RUNUP_TABLE, "phi0": 0.0, "epsilon": 0.0}),
        "rotor": ("FERotor", {"model": "rotor_example_with_damping", "drive": True,
                              "method": "midpoint", "h": 1e-4, "unbalance_me": 1e-3,
                              "unbalance_phase": 0.0}),
    },
    "connections": [
        ("drive.phi", "rotor.phi"),
        ("drive.phi_dot", "rotor.phi_dot"),
        ("drive.phi_ddot", "rotor.phi_ddot"),
    ],
    "start": 0.0, "stop": 1.2, "step": 1e-3,
    "step_size_hints": {},
    "name": "FERunup",
    "description": "A run-up and a coast-down of an FE rotor: SpeedProfile (phi, phi_dot, "
                   "phi_ddot) -> FERotor (drive = true), rotor_example_with_damping 0 -> 300 -> "
                   "0 rad/s",
}

# rotor_example_with_damping with its two bearings as LinearBearing FMUs at its ports: the
# variant FERotor_rotor_example_with_damping (--ports bearings: nodes 4 and 31, their
# coefficients out of K and C), each bearing with the model's own coefficients (constant in
# this model; the second is 1.09e8 N/m in y), the bearings' force and Jacobians into the
# ports. exact
# at its export speed 400 rad/s with 1e-3 kg.m of unbalance at its default node, H = 1e-3 s
# over 2 s; port_delay = 1: the SSD's masters are Jacobi (a feedthrough bearing stepped
# beside the rotor gives the force of its previous outputs), so the rotor linearizes there.
PORTED = "FERotor_rotor_example_with_damping"
# each bearing's coefficients, [[kxx, kxy], [kyx, kyy]] (N/m) and damping (N.s/m), as
# fe_models/rotor_example_with_damping.npz has them (bearing_K, bearing_C: ROSS's
# BearingElements at nodes 4 and 31; tests/test_systems.py checks they are the file's)
BEARINGS = (
    {"Kxx": 440000.0, "Kxy": 0.0, "Kyx": 0.0, "Kyy": 461140.0,
     "Cxx": 27.4, "Cxy": 0.0, "Cyx": 0.0, "Cyy": 2.505},
    {"Kxx": 950000.0, "Kxy": 0.0, "Kyx": 0.0, "Kyy": 109000000.0,
     "Cxx": 50.4, "Cxy": 0.0, "Cyx": 0.0, "Cyy": 100.4553},
)
PORT_WIRES = ("x", "y", "vx", "vy")
PORT_FORCES = ("Fx", "Fy", "kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")
BEARING_PORTS: dict = {
    "components": {
        "rotor": (PORTED, {"method": "exact", "Omega": 400.0, "unbalance_me": 1e-3,
                           "port_delay": 1}),
        "bearing1": ("LinearBearing", dict(BEARINGS[0])),
        "bearing2": ("LinearBearing", dict(BEARINGS[1])),
    },
    "connections": [
        *[(f"rotor.port{k}_{w}", f"bearing{k}.{w}") for k in (1, 2) for w in PORT_WIRES],
        *[(f"bearing{k}.{f}", f"rotor.port{k}_{f}") for k in (1, 2) for f in PORT_FORCES],
    ],
    "start": 0.0, "stop": 2.0, "step": 1e-3,
    "step_size_hints": {},
    "name": "BearingPorts",
    "description": "rotor_example_with_damping with its bearings as LinearBearing FMUs at its "
                   "ports: each port's displacement and velocity to a bearing, the bearing's "
                   "force and Jacobians back (linear-implicit coupling)",
}

# A DC motor starts rotor_example_with_damping in torque mode (FERotor shaft = "torque", J =
# the file's Ip, from rest) through its first critical speeds (181.8 / 187.6 rad/s): the
# motor's air-gap torque and its rotor's inertia to the shaft, the shaft's speed back (the
# motor's back-EMF). Both extrapolate their inputs from the last two communication points
# (second order in H: holding them is an O(H) coupling error, benchmarks/port_coupling.py);
# the rotor's substep h = 1.25e-5 s, 8 a step (its midpoint's error through the passage is
# second order in h: at this h below the issue's 1e-4 at H = 1e-4 s with the couplings'
# besides, with a margin; docs/ports.md has the split). The motor: 60 V on R = 0.5 Ohm,
# L = 5 mH (L/R = 10 ms), k_t = 0.2 N.m/A, J_m = 5e-3 kg.m2: stall torque 24 N.m, no-load
# speed 300 rad/s, mechanical time constant (J_m + Ip) R / k_t^2 = 0.25 s; 1e-3 kg.m of
# unbalance at the model's default node. H = 1e-4 s over 0.6 s.
MOTOR_START: dict = {
    "components": {
        "motor": ("DCMotor", {"R": 0.5, "L": 5e-3, "k_t": 0.2, "J_m": 5e-3, "i0": 0.0,
                              "V": 60.0, "input_mode": "extrapolate"}),
        "rotor": ("FERotor", {"model": "rotor_example_with_damping", "shaft": "torque",
                              "J": -1.0, "Omega": 0.0, "method": "midpoint", "h": 1.25e-5,
                              "unbalance_me": 1e-3, "input_mode": "extrapolate"}),
    },
    "connections": [
        ("motor.torque", "rotor.torque"),
        ("motor.inertia", "rotor.torque_inertia"),
        ("rotor.shaft_speed", "motor.shaft_speed"),
    ],
    "start": 0.0, "stop": 0.6, "step": 1e-4,
    "step_size_hints": {},
    "name": "MotorStart",
    "description": "A DC motor starts rotor_example_with_damping through its first critical "
                   "speeds: DCMotor (torque, inertia) -> FERotor (shaft = torque), its "
                   "shaft_speed back to the motor",
}

# Oil whirl (issue 20): the Jeffcott rotor of georotor.analysis.oil_whirl (its model file with
# ports at the journals, nodes 0 and 2) on two FluidFilmBearings, at 800 rad/s (below the
# linear onset, 852.4 rad/s), its weight at the disc (the rotor's Fy input, a start value),
# from rest at the bearings' centres: the journals drop onto the film and settle into their
# equilibrium, whirling forward at about half the speed. Each port's x, y, vx, vy to its
# bearing, the shaft's speed to its phi_dot, the film's force and Jacobians back; H = 5e-4 s
# (30 steps a whirl period) over 0.3 s, the rotor's midpoint at h = 5e-5 s (the drop excites
# the journals' fast modes on the film; at h = H the rotor's own error would exceed the
# coupling's), port_delay = 1 (Jacobi masters).
OIL_WHIRL: dict = {
    "components": {
        "rotor": (oil_whirl.VARIANT, {"Omega": 800.0, "method": "midpoint", "h": 5e-5,
                                      "unbalance_me": 0.0, "Fy": -oil_whirl.weight(),
                                      "port_delay": 1}),
        "bearing1": ("FluidFilmBearing", dict(oil_whirl.BEARING)),
        "bearing2": ("FluidFilmBearing", dict(oil_whirl.BEARING)),
    },
    "connections": [
        *[("rotor.shaft_speed", f"bearing{k}.phi_dot") for k in (1, 2)],
        *[(f"rotor.port{k}_{w}", f"bearing{k}.{w}") for k in (1, 2) for w in PORT_WIRES],
        *[(f"bearing{k}.{f}", f"rotor.port{k}_{f}") for k in (1, 2) for f in PORT_FORCES],
    ],
    "start": 0.0, "stop": 0.3, "step": 5e-4,
    "step_size_hints": {},
    "name": "OilWhirl",
    "description": "A Jeffcott rotor on two FluidFilmBearing FMUs at its journals, dropped onto "
                   "the film at 800 rad/s: each port's displacement and velocity and the "
                   "shaft speed to a bearing, the film's force and Jacobians back",
}

# ROSS's rotor_amb_example (the bundled rotor_amb_example.npz, 212 dofs) on its two active
# magnetic bearings (nodes 12 and 43), each a MagneticBearing (the actuator) and an
# AMBController (its digital PID) at a port of FERotor_rotor_amb_example (--ports bearings:
# the bearings' linearized coefficients taken out of K and C): the port's x, y to the sensor and
# the actuator, the controller's currents to the actuator, the actuator's force and Jacobians
# to the port. Parameters: ROSS's (rotor_assembly.py, rotor_amb_example: g0 = 1e-3 m, i0 = 1 A,
# ag = 1e-4 m2, nw = 200, alpha = 0.392 rad, Kp = 1000, Ki = 0, Kd = 5, k_amp = k_sense = 1;
# MagneticBearingElement's defaults n_f = 10000 rad/s, sensors_axis_rotation = 0.78539816
# rad), the current limit i_max = i0 = 1 A; 1e-6 kg.m of unbalance at the largest disk (node
# 29, the file's default), the orbit then within a few percent of g0 up to the first bending
# pair (ROSS's linear response: 27 um at 664 rad/s); 450 rad/s; H = 1e-4 s, the controller's
# sampling period; port_delay = 1 (Jacobi masters, as BearingPorts). The actuators give the
# ports their centre linearization (linearization = "centre", ROSS's ks I): with the local one
# the rotor would rebuild its exact step map every step (georotor.components.amb).
AMB_PORTED = "FERotor_rotor_amb_example"
AMB_ACTUATOR = {"g0": 1e-3, "i0": 1.0, "ag": 1e-4, "nw": 200.0, "alpha": 0.392,
                "sensors_axis_rotation": 0.78539816, "linearization": "centre"}
AMB_PID = {"kp_pid": 1000.0, "ki_pid": 0.0, "kd_pid": 5.0, "k_amp": 1.0, "k_sense": 1.0,
           "n_f": 10000.0, "sensors_axis_rotation": 0.78539816, "i_max": 1.0}
AMB_RIG: dict = {
    "components": {
        "rotor": (AMB_PORTED, {"method": "exact", "Omega": 450.0, "unbalance_me": 1e-6,
                               "port_delay": 1}),
        "amb1": ("MagneticBearing", dict(AMB_ACTUATOR)),
        "amb2": ("MagneticBearing", dict(AMB_ACTUATOR)),
        "ctrl1": ("AMBController", dict(AMB_PID)),
        "ctrl2": ("AMBController", dict(AMB_PID)),
    },
    "connections": [
        *[(f"rotor.port{k}_{w}", f"{c}{k}.{w}") for k in (1, 2) for c in ("amb", "ctrl")
          for w in ("x", "y")],
        *[(f"ctrl{k}.{i}", f"amb{k}.{i}") for k in (1, 2) for i in ("ix", "iy")],
        *[(f"amb{k}.{f}", f"rotor.port{k}_{f}") for k in (1, 2) for f in PORT_FORCES],
    ],
    "start": 0.0, "stop": 0.01, "step": 1e-4,
    "step_size_hints": {},
    "name": "AMBRig",
    "description": "ROSS's rotor_amb_example on two active magnetic bearings: at each bearing's "
                   "port a MagneticBearing actuator (nonlinear force, its Jacobians to the "
                   "port) and an AMBController (digital PID: the port's x, y in, the currents "
                   "to the actuator)",
}

# ROSS 2.3.0's run_rubbing case on rotor_example (28 dofs, bundled; its bearings at nodes 0 and
# 6 stay in K: the port adds the rub): a Rub at node 3, a port of FERotor_rotor_example
# (--ports 3), the port's x, y, vx, vy and the shaft's speed to the rub, the rub's force and
# Jacobians back (linear-implicit coupling; they switch with the contact: georotor.components.rub).
# Parameters: the case run with ROSS in benchmarks/rub_vs_ross.py (distance 1e-5 m,
# contact stiffness 1.1e6 N/m, damping 40 N.s/m, friction 0.3; the radius ROSS takes, the outer
# radius odl / 2 = 0.025 m of rotor_example's shaft element 3), 1e-3 kg.m of unbalance at node 2
# (phase 0), 500 rad/s, from rest, the probe at node 2; port_delay = 1 (Jacobi masters). The
# rotor by midpoint at h = H (a new port linearization every step in contact makes a new step
# map every step: one LU of midpoint's pencil costs less than exact's expm; its own error is
# second order in h, as the coupling's). The run, 0 .. 12 ms at H = 1e-5 s: the first contact
# and the orbit in contact up to its first peak (models/RubRig/README.md: the coupling error
# against H).
RUB_PORTED = "FERotor_rotor_example"
RUB_NODE = 3
RUB = {"distance": 1e-5, "contact_stiffness": 1.1e6, "contact_damping": 40.0,
       "friction_coeff": 0.3, "radius": 0.025}
RUB_RIG: dict = {
    "components": {
        "rotor": (RUB_PORTED, {"method": "midpoint", "h": 1e-5, "Omega": 500.0,
                               "unbalance_me": 1e-3, "unbalance_node": 2,
                               "unbalance_phase": 0.0, "probe_node": 2, "port_delay": 1}),
        "rub": ("Rub", dict(RUB)),
    },
    "connections": [
        ("rotor.shaft_speed", "rub.shaft_speed"),
        *[(f"rotor.port1_{w}", f"rub.{w}") for w in PORT_WIRES],
        *[(f"rub.{f}", f"rotor.port1_{f}") for f in PORT_FORCES],
    ],
    "start": 0.0, "stop": 0.012, "step": 1e-5,
    "step_size_hints": {},
    "name": "RubRig",
    "description": "ROSS's run_rubbing case: rotor_example with a Rub at its node 3 (a port): "
                   "the port's displacement and velocity and the shaft speed to the rub, the "
                   "contact's force and Jacobians back (linear-implicit coupling)",
}

SYSTEMS: tuple[dict, ...] = (ROTOR_RIG, FE_RUNUP, BEARING_PORTS, MOTOR_START, OIL_WHIRL,
                             AMB_RIG, RUB_RIG)


def variants() -> list[Variant]:
    """The FERotor variants with ports that the systems use (built with the standard FMUs)."""
    return [variant("rotor_example_with_damping", "bearings", PORTED),
            variant(oil_whirl.MODEL_FILE, "0,2", oil_whirl.VARIANT),
            variant("rotor_amb_example", "bearings", AMB_PORTED),
            variant("rotor_example", str(RUB_NODE), RUB_PORTED)]


def system(name: str) -> dict:
    """The system of this name."""
    for s in SYSTEMS:
        if s["name"] == name:
            return s
    raise KeyError(f"no system {name!r}; systems: {', '.join(s['name'] for s in SYSTEMS)}")


__all__ = ["AMB_RIG", "BEARING_PORTS", "FE_RUNUP", "MOTOR_START", "OIL_WHIRL", "ROTOR_RIG",
           "RUB_RIG", "SYSTEMS", "Variant", "system", "variant", "variants"]
