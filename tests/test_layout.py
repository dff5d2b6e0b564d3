"""The layout keeps the runtime apart from the host tools: what an FMU carries imports no host
package, every FMU carries its own slave only, and a regular (non-editable) install finds its
package data and runs from any folder."""

from __future__ import annotations

import ast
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
                                   "SpeedProfile", "LinearBearing"])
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
    """Each FMU's package is named after its content: five FMUs, five names."""
    aliases = set()
    for fmu in fmu_dir.glob("*.fmu"):
        with zipfile.ZipFile(fmu) as z:
            aliases.add(z.read("resources/slavemodule.txt").decode().split(".")[0])
    assert len(aliases) == len(list(fmu_dir.glob("*.fmu"))) == 5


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


def test_a_regular_install_runs_from_another_folder(tmp_path: Path) -> None:
    """pip install (not -e) into a folder of its own; from another folder the bundled FE
    models load by name (package data) and the paper's figure is written."""
    src = tmp_path / "src"  # a copy: the build writes build/ and egg-info next to the sources
    shutil.copytree(ROOT / "fmu_src", src / "fmu_src",
                    ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                    "--no-build-isolation", "--target", str(site), str(src)],
                   check=True, capture_output=True, timeout=300)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    res = subprocess.run([sys.executable, "-c", INSTALLED, str(site), str(tmp_path / "out")],
                         cwd=elsewhere, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[:3] == ["rotor_example 28", "rotor_example_with_damping 136",
                                           "compressor_example 224"]
    assert (tmp_path / "out" / "paper_figure.png").stat().st_size > 20_000
