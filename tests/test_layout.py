"""The layout keeps the runtime apart from the host tools: what an FMU carries imports no host
package, every FMU carries its own slave only, and a regular (non-editable) install finds its
package data and runs from any folder."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "fmu_src" / "georotor"
# Never inside an FMU: plotting, clusters, command lines, co-simulation masters.
HOST_ONLY = {"matplotlib", "dask", "distributed", "argparse", "libcosimpy", "fmpy", "pythonfmu"}
RUNTIME_DIRS = ("core", "rotor", "components", "fmi")


def imported(source: str) -> set[str]:
    """Top-level names of the absolute imports, and the relative ones as '.name'."""
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                out.add("." + (node.module or ""))
            else:
                out.add(node.module.split(".")[0])
    return out


def test_the_runtime_imports_no_host_tool() -> None:
    files = [PKG / "__init__.py", PKG / "errors.py"]
    files += [f for d in RUNTIME_DIRS for f in (PKG / d).rglob("*.py")]
    for f in files:
        names = imported(f.read_text(encoding="utf-8"))
        assert not names & HOST_ONLY, (f, names & HOST_ONLY)
        relative = {n.lstrip(".").split(".")[0] for n in names if n.startswith(".")}
        assert not relative & {"host", "sweeps", "paper", "analysis", "cli"}, (f, relative)
        assert "georotor" not in names, f  # relative imports only: the FMU renames it


@pytest.mark.parametrize("model", ["JeffcottRotor", "FERotor", "UnbalanceForcing",
                                   "SpeedProfile", "LinearBearing", "DCMotor",
                                   "FluidFilmBearing"])
def test_every_fmu_carries_its_runtime_only(fmu_dir: Path, model: str) -> None:
    with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as z:
        alias = z.read("resources/slavemodule.txt").decode().split(".")[0]
        sources = {n: z.read(n).decode() for n in z.namelist()
                   if n.startswith(f"resources/{alias}/") and n.endswith(".py")}
        slaves = {n.rsplit("/", 1)[1] for n in sources if "/fmi/slaves/" in n}
    assert slaves == {"__init__.py", f"{model}.py"}
    for name, text in sources.items():
        assert not imported(text) & HOST_ONLY, name
    assert all(n.split("/")[2] in ("__init__.py", "errors.py", *RUNTIME_DIRS) for n in sources)


def test_two_builds_never_share_modules(fmu_dir: Path) -> None:
    """Each FMU's package is named after its content: one name per FMU (every slave model and
    every variant with ports the systems use)."""
    from georotor.build.fmu import all_models
    from georotor.build.systems import variants

    aliases = set()
    for fmu in fmu_dir.glob("*.fmu"):
        with zipfile.ZipFile(fmu) as z:
            aliases.add(z.read("resources/slavemodule.txt").decode().split(".")[0])
    assert len(aliases) == len(list(fmu_dir.glob("*.fmu"))) == len(all_models()) + len(
        variants())


INSTALLED = """
import sys
sys.path.insert(0, sys.argv[1])
import georotor
from georotor.rotor.fedata import BUNDLED, load
from georotor.paper.figure import main
assert georotor.__file__.startswith(sys.argv[1]), georotor.__file__
print(*[f"{n} {load(n).ndof}" for n in BUNDLED], sep="\\n")
main(["--out", sys.argv[2], "--T", "300"])
"""


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """pip install (not -e) of a copy of the sources into a folder of its own (--target: the
    package, its data, its dist-info and bin/georotor)."""
    tmp = tmp_path_factory.mktemp("installed")
    src = tmp / "src"  # a copy: the build writes build/ and egg-info next to the sources
    shutil.copytree(ROOT / "fmu_src", src / "fmu_src",
                    ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, src / name)
    site = tmp / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                    "--no-build-isolation", "--target", str(site), str(src)],
                   check=True, capture_output=True, timeout=300)
    shutil.rmtree(src)  # nothing of the sources is left to find
    return site


def test_a_regular_install_runs_from_another_folder(installed: Path, tmp_path: Path) -> None:
    """From another folder the bundled FE models load by name (package data) and the paper's
    figure is written."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    res = subprocess.run([sys.executable, "-c", INSTALLED, str(installed), str(tmp_path / "out")],
                         cwd=elsewhere, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[:3] == ["rotor_example 28", "rotor_example_with_damping 136",
                                           "compressor_example 224"]
    assert (tmp_path / "out" / "paper_figure.png").stat().st_size > 20_000


def test_an_installed_package_builds_its_fmus_from_another_folder(installed: Path,
                                                                  tmp_path: Path) -> None:
    """Issue 19: ``georotor build-fmu`` of a regular install, run from another folder, builds
    every standard FMU and SSP, and a model's FERotor with ports; each validates (no source
    tree: no cross-check extras)."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(installed)}
    script = installed / "bin" / "georotor"
    for args in (["--out", "fmus"], ["--model", "rotor_example_with_damping", "--ports",
                                      "bearings", "--out", "fmus"]):
        res = subprocess.run([sys.executable, str(script), "build-fmu", *args], cwd=elsewhere,
                             env=env, capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stderr
    out = elsewhere / "fmus"
    fmus = sorted(p.name for p in out.glob("*.fmu"))
    # every standard FMU (each slave of the source tree, the systems' variants) and SSP, as
    # build_fmu.py builds them from the tree
    from georotor.build.fmu import all_models
    from georotor.build.systems import SYSTEMS, variants

    assert set(fmus) == {f"{m}.fmu" for m in (*all_models(), *(v.name for v in variants()),
                                              "FERotor_rotor_example_with_damping")}, fmus
    assert {"DCMotor.fmu", "JeffcottRotor.fmu", "FERotor.fmu"} <= set(fmus)
    ssps = {p.name for p in out.glob("*.ssp")}
    assert ssps == {f"{s['name']}.ssp" for s in SYSTEMS}, ssps
    assert {"RotorRig.ssp", "FERunup.ssp", "BearingPorts.ssp", "MotorStart.ssp"} <= ssps
    for name in ssps:
        with zipfile.ZipFile(out / name) as z:
            inside = z.namelist()
        assert "SystemStructure.ssd" in inside and any(n.endswith(".fmu") for n in inside), name
    for name in fmus:
        assert validate_fmu(str(out / name)) == [], name
        with zipfile.ZipFile(out / name) as z:
            assert not [n for n in z.namelist() if n.startswith("extra/")], name
            assert z.read("documentation/LICENSE.txt") == (ROOT / "LICENSE").read_bytes()
    md = read_model_description(str(out / "FERotor_rotor_example_with_damping.fmu"))
    names = {v.name for v in md.modelVariables}
    assert {"port1_x", "port2_vy", "port1_Fx", "port2_kxy", "port2_cyy", "port1_node"} <= names
    assert "model" not in names
