"""Assemble models/FERunup.ssp: a run-up and a coast-down of an FE rotor as SSP 1.0.

    python models/FERunup/make_ssp.py [--fmu-dir models] [--out models/FERunup.ssp] [--write-ssd]

SpeedProfile.fmu drives FERotor.fmu (drive coupling: phi, phi_dot, phi_ddot -> the rotor, drive =
true): ROSS's rotor_example_with_damping (136 dofs) from rest, 0 -> 300 rad/s in 0.6 s and back
to 0 in 0.6 s, through its first critical speeds (181.8 / 187.6 rad/s) twice; 1e-3 kg m at
its default unbalance node, the probe at its default probe node; the run-up scheme with
h = 1e-4 s, communication step 1e-3 s (SpeedProfile's speed is piecewise linear with corners at
communication points, so the rotor's drive over each step is exact and H changes nothing but
the output rate) over [0, 1.2] s.

The SSD is written by models/RotorRig/make_ssp.py's functions (one SSD for libcosim, fmpy.ssp,
ecos and OMSimulator: one parameter-set name, OMSimulator's annotation, no bindings for Strings
equal to the FMU's start; its README); this script only describes the system. The table and
the model are Strings that differ from the FMUs' start values, so they are bound: libcosim and
ecos apply them, fmpy.ssp does not apply bindings (pass them, as tests/test_cosim_runup.py
does) and OMSimulator does not read String bindings (it would run the FMUs' default table and
model). The committed copy is models/FERunup/SystemStructure.ssd.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
SSD_COPY = HERE / "SystemStructure.ssd"


def _rotor_rig():
    spec = importlib.util.spec_from_file_location("rotor_rig_make_ssp",
                                                  ROOT / "models" / "RotorRig" / "make_ssp.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


RR = _rotor_rig()
TABLE = "0 0; 0.6 300; 1.2 0"  # [s rad/s]
RIG: dict = {
    "components": {
        "drive": ("SpeedProfile", {"table": TABLE, "phi0": 0.0, "epsilon": 0.0}),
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
    "tool": "models/FERunup/make_ssp.py",
    "ref_dir": str(HERE),
}


def ssd_text(fmu_dir: Path) -> str:
    return RR.ssd_text(Path(fmu_dir), RIG)


def build(fmu_dir: Path, out: Path | None = None, rig: dict = RIG) -> Path:
    """Write the .ssp (default: FERunup.ssp next to the FMUs); returns its path."""
    return RR.build(Path(fmu_dir), out, rig)


def main(argv: list[str] | None = None) -> None:
    RR.main(argv, RIG, SSD_COPY)


if __name__ == "__main__":
    main()
