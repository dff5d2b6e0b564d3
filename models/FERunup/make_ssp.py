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

import argparse
import importlib.util
import sys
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
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "models",
                    help="where the built FMUs are (python build_fmu.py)")
    ap.add_argument("--out", type=Path, default=None, help="default: FMU-DIR/FERunup.ssp")
    ap.add_argument("--write-ssd", action="store_true",
                    help=f"also refresh the committed copy {SSD_COPY.relative_to(ROOT)}")
    args = ap.parse_args(argv)
    missing = [m for m, _ in RIG["components"].values()
               if not (args.fmu_dir / f"{m}.fmu").is_file()]
    if missing:
        sys.exit(f"make_ssp.py: build the FMUs first (python build_fmu.py): missing "
                 f"{', '.join(missing)} in {args.fmu_dir}")
    print(f"wrote {build(args.fmu_dir, args.out)}")
    if args.write_ssd:
        SSD_COPY.write_text(ssd_text(args.fmu_dir), encoding="utf-8")
        print(f"wrote {SSD_COPY}")


if __name__ == "__main__":
    main()
