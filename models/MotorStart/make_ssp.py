"""Assemble models/MotorStart.ssp: a DC motor starting rotor_example_with_damping in torque
mode (DCMotor -> FERotor), as SSP 1.0.

    python models/MotorStart/make_ssp.py [--fmu-dir models] [--out models/MotorStart.ssp]
                                          [--write-ssd]

The system is described once, in georotor.build.systems (MOTOR_START); georotor.build.ssp
writes its SystemStructure.ssd from it and the built FMUs and zips them with this folder's
reference (`MotorStart_ref.*`, as extra/) into the .ssp; `python build_fmu.py` and
`georotor build-fmu` build it with the FMUs. `--write-ssd` refreshes the committed copy
SystemStructure.ssd (a test checks it equals what is written).
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))

from georotor.build import ssp  # noqa: E402
from georotor.build.ssp import SET_NAME, _literal  # noqa: E402, F401  (the tests read them)
from georotor.build.systems import MOTOR_START as RIG  # noqa: E402

SSD_COPY = HERE / "SystemStructure.ssd"


def ssd_text(fmu_dir: Path, rig: dict = RIG) -> str:
    return ssp.ssd_text(Path(fmu_dir), rig)


def build(fmu_dir: Path, out: Path | None = None, rig: dict = RIG) -> Path:
    """Write the .ssp (default: MotorStart.ssp next to the FMUs); returns its path."""
    return ssp.build(Path(fmu_dir), out, rig)


def main(argv: list[str] | None = None) -> None:
    ssp.script_main(argv, RIG, SSD_COPY, ROOT)


if __name__ == "__main__":
    main()
