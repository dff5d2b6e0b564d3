"""The paper's rig as a system of FMUs: UnbalanceForcing drives the rotor (drive coupling).

Used by ``georotor sweep --rig`` (one co-simulated rig per sweep point) and by anyone who wants
the rig programmatically; georotor.build.systems.ROTOR_RIG describes the same rig as SSP.
:func:`described_system` makes any system that georotor.build.systems describes (AMBRig,
RubRig, ...) a :class:`georotor.host.cosim.System` of the built FMUs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .cosim import System, simulate
from .fmu import CosimError, settable

RIG_DRIVE = {"forcing.phi": "rotor.phi", "forcing.phi_dot": "rotor.phi_dot",
             "forcing.phi_ddot": "rotor.phi_ddot"}


def rig_system(rotor_fmu: str | Path, point: Mapping[str, Any],
               forcing_fmu: str | Path | None = None) -> System:
    """The paper's rig, drive-coupled: UnbalanceForcing (next to the rotor FMU unless given)
    -> the rotor (drive = true). A point's parameter goes to every component that has a
    settable variable of that name (Omega, alpha, phi0 to the forcing; m, k, c, method, h to
    the rotor; epsilon to both: the rotor makes the force from it)."""
    rotor_fmu = Path(rotor_fmu)
    forcing_fmu = Path(forcing_fmu) if forcing_fmu else rotor_fmu.with_name(
        "UnbalanceForcing.fmu")
    s = System().add("forcing", forcing_fmu).add("rotor", rotor_fmu, {"drive": True})
    for name, value in point.items():
        targets = [inst for inst in s.instances.values()
                   if name in inst.variables and settable(inst.variables[name])]
        if not targets:
            raise CosimError(f"no component of the rig has a settable variable {name!r}")
        for inst in targets:
            inst.start_values[name] = value
    return s.connect_all(RIG_DRIVE)


def described_system(description: Mapping[str, Any], fmu_dir: str | Path,
                     changes: Mapping[str, Mapping[str, Any]] | None = None) -> System:
    """The system of a georotor.build.systems description (its components with their
    parameters, its connections) from the FMUs in ``fmu_dir``; ``changes``: instance ->
    parameters that replace or add to the description's."""
    changes = changes or {}
    unknown = set(changes) - set(description["components"])
    if unknown:
        raise CosimError(f"no component {', '.join(sorted(unknown))} in "
                         f"{description['name']}")
    s = System()
    for name, (model, params) in description["components"].items():
        s.add(name, Path(fmu_dir) / f"{model}.fmu", {**params, **changes.get(name, {})})
    return s.connect_all(description["connections"])


def sweep_point(fmu: str, point: Mapping[str, Any], t_end: float, step: float,
                outputs: Sequence[str] = ("q1", "q2", "energy")
                ) -> tuple[np.ndarray, np.ndarray]:
    """One point of ``georotor sweep --rig``: the rig run to t_end at communication step
    ``step``; (the communication points, the rotor's ``outputs`` there, one column each)."""
    res = simulate(rig_system(fmu, point), t_end, step,
                   outputs=[f"rotor.{name}" for name in outputs])
    return (np.asarray(res["time"], float),
            np.column_stack([np.asarray(res[f"rotor.{name}"], float) for name in outputs]))
