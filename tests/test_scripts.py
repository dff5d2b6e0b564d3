"""The scripts beside the package (benchmarks, examples, model makers) import only names that
exist: most import georotor inside their functions, so a renamed name shows only when a user
runs them (benchmarks/sweep_scaling.py imported a dask_client that the layout had moved)."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = sorted([*ROOT.glob("benchmarks/*.py"), *ROOT.glob("examples/*.py"),
                  *ROOT.glob("models/**/*.py"), ROOT / "build_fmu.py"])


def georotor_imports(path: Path) -> list[tuple[int, str, str | None]]:
    """(line, module, name or None) of every import of georotor in the file, at any depth."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and (
                node.module == "georotor" or node.module.startswith("georotor.")):
            found += [(node.lineno, node.module, a.name) for a in node.names]
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name, None) for a in node.names
                      if a.name == "georotor" or a.name.startswith("georotor.")]
    return found


def test_the_scripts_are_found():
    names = {p.name for p in SCRIPTS}
    assert {"sweep_scaling.py", "fe_vs_ross.py", "demo.py", "build_fmu.py"} <= names


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_georotor_names_exist(path: Path):
    missing = []
    for line, module, name in georotor_imports(path):
        try:
            mod = importlib.import_module(module)
        except ImportError as e:
            missing.append(f"line {line}: import {module}: {e}")
            continue
        if name is None or name == "*" or hasattr(mod, name):
            continue
        try:  # a submodule: from georotor.core import tableaus
            importlib.import_module(f"{module}.{name}")
        except ImportError:
            missing.append(f"line {line}: {module} has no {name!r}")
    assert not missing, f"{path.relative_to(ROOT)}: " + "; ".join(missing)


RUNNABLE = sorted([*ROOT.glob("benchmarks/*.py"), *ROOT.glob("examples/*.py"),
                   ROOT / "build_fmu.py"])


def help_description(text: str) -> str:
    """The description argparse prints in --help: the paragraph after the usage."""
    paragraphs = [" ".join(p.split()) for p in text.strip().split("\n\n")]
    assert paragraphs[0].startswith("usage:") and len(paragraphs) > 2, text[:300]
    return paragraphs[1]


@pytest.mark.parametrize("path", RUNNABLE, ids=lambda p: str(p.relative_to(ROOT)))
def test_help_runs_nothing_and_exits_0(path: Path):
    """``--help`` of every benchmark and example prints its usage and exits 0 (long_steps.py
    ran its whole benchmark): module-level imports and the argument parser work. Its
    description is a whole sentence: four benchmarks' stopped mid-sentence ("...against
    speed (the"), the docstring's first line where the sentence went on."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, str(path), "--help"], capture_output=True, text=True,
                       timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.lstrip().startswith("usage:"), r.stdout[:300]
    description = help_description(r.stdout)
    assert description[-1] in ".!?", description
    assert description.count("(") == description.count(")"), description


def test_the_paper_runs_help_describes_in_a_sentence():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "georotor.paper", "--help"], capture_output=True,
                       text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    assert help_description(r.stdout)[-1] in ".!?"


def test_first_sentence():
    from georotor.host.console import first_sentence

    doc = """Run-ups: the envelope against speed (the
    peak-hold curve), e.g. at two rates. Writes a picture.

    More."""
    assert first_sentence(doc) == ("Run-ups: the envelope against speed (the peak-hold "
                                   "curve), e.g. at two rates.")
    assert first_sentence("Modin, Sec. 5, reproduced. Then") == "Modin, Sec. 5, reproduced."
    assert first_sentence("No full stop\n\nanother paragraph.") == "No full stop"
