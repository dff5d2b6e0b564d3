"""The systems of georotor FMUs that ``georotor build-fmu`` writes as SSP files, described once
as data: their components (instance name -> (FMU, parameters: start values)), connections
("instance.output" -> "instance.input"), the experiment, and what the SSD says of them
(:mod:`georotor.build.ssp`). Their cross-check references and committed SSDs are in
models/<System>/ of the source tree.
"""

from __future__ import annotations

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

SYSTEMS: tuple[dict, ...] = (ROTOR_RIG, FE_RUNUP)


def variants() -> list[Variant]:
    """The FERotor variants with ports that the systems use (built with the standard FMUs)."""
    return []


def system(name: str) -> dict:
    """The system of this name."""
    for s in SYSTEMS:
        if s["name"] == name:
            return s
    raise KeyError(f"no system {name!r}; systems: {', '.join(s['name'] for s in SYSTEMS)}")


__all__ = ["FE_RUNUP", "ROTOR_RIG", "SYSTEMS", "Variant", "system", "variant", "variants"]
