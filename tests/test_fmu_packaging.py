"""Packaging as the Reference-FMUs and FMPy expect: sources/ with the C code and a
buildDescription.xml, an icon, documentation with the reference plot and the license, unit
definitions with SI base-unit exponents, min/max equal to what is accepted, no build-time
pythonfmu code under resources/, and binaries any host can load (the loader has no Python
symbol; the layer exports one entry point)."""

from __future__ import annotations

import math
import shutil
import subprocess
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.model_description import read_build_description
from fmuhelp import InProcess, in_process_session

MODELS = ("JeffcottRotor", "UnbalanceForcing", "SpeedProfile", "LinearBearing", "FERotor",
          "DCMotor")
# SI base-unit exponents of every unit the FMUs use, by dimensional analysis
SI = {"m": {"m": 1}, "s": {"s": 1}, "kg": {"kg": 1}, "J": {"kg": 1, "m": 2, "s": -2},
      "N": {"kg": 1, "m": 1, "s": -2}, "N/m": {"kg": 1, "s": -2}, "N.s/m": {"kg": 1, "s": -1},
      "kg.m": {"kg": 1, "m": 1}, "kg.m/s": {"kg": 1, "m": 1, "s": -1}, "m/s": {"m": 1, "s": -1},
      "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
      # torque N.m = J; V = W/A with W = J/s; Ohm = V/A; H = V.s/A; N.m/A = V.s
      "N.m": {"kg": 1, "m": 2, "s": -2}, "kg.m2": {"kg": 1, "m": 2}, "A": {"A": 1},
      "W": {"kg": 1, "m": 2, "s": -3}, "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
      "Ohm": {"kg": 1, "m": 2, "s": -3, "A": -2}, "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
      "N.m/A": {"kg": 1, "m": 2, "s": -2, "A": -1}}
PYTHONFMU_BUILD_FILES = {"builder.py", "deploy.py", "csvbuilder.py", "__main__.py"}


def names(fmu: Path) -> set[str]:
    with zipfile.ZipFile(fmu) as z:
        return set(z.namelist())


@pytest.mark.parametrize("model", MODELS)
def test_sources_and_build_description(fmu_dir: Path, model: str) -> None:
    fmu = fmu_dir / f"{model}.fmu"
    (config,) = read_build_description(str(fmu), validate=True)  # fmi3BuildDescription.xsd
    assert config.modelIdentifier == model
    listed = {f for s in config.sourceFileSets for f in s.sourceFiles}
    assert listed == {"fmi2_loader.c"}
    assert {f"sources/{f}" for f in ("fmi2_loader.c", "fmi2_python.c", "georotor_fmi2.h",
                                     "buildDescription.xml")} <= names(fmu)


@pytest.mark.parametrize("model", MODELS)
def test_icon_documentation_and_license(fmu_dir: Path, model: str) -> None:
    with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as z:
        icon = z.read("model.png")
        doc = z.read("documentation/index.html").decode()
        plot = z.read("documentation/reference.png")
        license_text = z.read("documentation/LICENSE.txt").decode()
    for png in (icon, plot):
        assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 500
    assert '<img src="reference.png"' in doc and 'href="LICENSE.txt"' in doc
    assert license_text.startswith("MIT License")


@pytest.mark.parametrize("model", MODELS)
def test_units_carry_si_base_units(fmu_dir: Path, model: str) -> None:
    md = read_model_description(str(fmu_dir / f"{model}.fmu"))
    units = {u.name: u for u in md.unitDefinitions}
    used = {v.unit for v in md.modelVariables if v.unit}
    assert used and used <= set(units)
    for name in used:
        b = units[name].baseUnit
        got = {k: getattr(b, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
               if getattr(b, k)}
        assert got == SI[name], name


@pytest.mark.parametrize("model", MODELS)
def test_no_build_time_pythonfmu_code(fmu_dir: Path, model: str) -> None:
    resources = [n for n in names(fmu_dir / f"{model}.fmu") if n.startswith("resources/")]
    assert not {n.rsplit("/", 1)[-1] for n in resources} & PYTHONFMU_BUILD_FILES
    assert not any("pythonfmu" in n for n in resources)


def test_binaries_any_host_can_load(fmu_dir: Path, tmp_path: Path) -> None:
    if shutil.which("nm") is None or shutil.which("readelf") is None:
        pytest.skip("binutils (nm, readelf) not found")
    with zipfile.ZipFile(fmu_dir / "JeffcottRotor.fmu") as z:
        z.extract("binaries/linux64/JeffcottRotor.so", tmp_path)
        z.extract("resources/georotor_layer.so", tmp_path)
    loader = tmp_path / "binaries/linux64/JeffcottRotor.so"
    layer = tmp_path / "resources/georotor_layer.so"
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(loader)], check=True,
                               capture_output=True, text=True).stdout.split()
    assert not [s for s in undefined if s.startswith(("Py", "_Py"))]
    needed = subprocess.run(["readelf", "-d", str(loader)], check=True, capture_output=True,
                            text=True).stdout
    assert "libpython" not in needed
    defined = subprocess.run(["nm", "-D", "--defined-only", str(loader)], check=True,
                             capture_output=True, text=True).stdout
    assert "fmi2DoStep" in defined and "fmi2Instantiate" in defined
    exported = [line.split()[-1] for line in subprocess.run(
        ["nm", "-D", "--defined-only", str(layer)], check=True, capture_output=True,
        text=True).stdout.splitlines() if line.split()[1] in "TDB"]
    assert [s for s in exported if not s.startswith("_")] == ["georotor_fmi2_layer_v1"]


# --- min/max: exactly the accepted values -----------------------------------------------
@pytest.fixture(scope="module", params=MODELS)
def slave(request) -> Iterator[InProcess]:
    yield from in_process_session(request.param)


def _below(v, bound: float) -> float | int:
    return bound - 1 if v.type == "Integer" else math.nextafter(bound, -math.inf)


def _above(v, bound: float) -> float | int:
    return bound + 1 if v.type == "Integer" else math.nextafter(bound, math.inf)


def test_min_max_are_what_is_accepted(slave: InProcess) -> None:
    """Every declared min and max is accepted, and the next value beyond it refused (with a
    message naming the variable), so min/max say exactly what the FMU accepts."""
    bounded = [v for v in slave.md.modelVariables if v.type in ("Real", "Integer")
               and (v.min is not None or v.max is not None)]
    if not bounded:
        pytest.skip("no bounded variable")
    for v in bounded:
        for bound, beyond in ((v.min, _below), (v.max, _above)):
            if bound is None:
                continue
            bound = int(bound) if v.type == "Integer" else float(bound)
            with slave.instance() as inst:
                inst.set(**{v.name: bound})  # accepted: no exception
                out = beyond(v, bound)
                if v.type == "Real" and not math.isfinite(out):
                    continue  # max = the largest double: nothing finite lies beyond
                with pytest.raises(FMICallException):
                    inst.set(**{v.name: out})
                assert v.name in inst.errors()[-1], inst.errors()
