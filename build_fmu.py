"""Build every georotor FMU: ``python build_fmu.py [--out DIR] [--demo]``.

For each slave ``fmu_src/slaves/<Model>.py`` (class ``<Model>``, a :class:`georotor.fmi.Slave`):

1. pythonfmu 0.7.0 packs the slave script and the ``georotor`` package into resources/;
2. its binaries are replaced by georotor's own FMI C layer (``fmu_src/fmi2shim``), compiled
   here against this Python's headers (pythonfmu's binary turns Python errors into fmi2Fatal
   and can never return fmi2Error; see that file's header). linux64 only;
3. resources/requirements.txt, documentation/index.html, the files a slave lists in its
   ``resource_files`` (under resources/, same relative path) and, where ``models/<Model>/`` has
   cross-check reference results, a copy of them under extra/ are added;
4. ``fmpy.validation.validate_fmu`` must return [] for the result.

``--demo`` then runs the main demo (examples/demo.py).
"""

from __future__ import annotations

import argparse
import hashlib
import html
import importlib.util
import inspect
import re
import runpy
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent
SRC = ROOT / "fmu_src"
SLAVES = SRC / "slaves"
SHIM = SRC / "fmi2shim" / "fmi2_python.c"
REQUIREMENTS = "numpy>=1.24\nscipy>=1.10\n"

sys.path.insert(0, str(SRC))


def compile_shim(out_dir: Path) -> Path:
    """Compile the FMI C layer into a shared library (Python symbols resolved at load)."""
    import fmpy

    fmi_headers = Path(fmpy.__file__).parent / "c-code"  # the standard's fmi2Functions.h
    so = out_dir / "fmi2_python.so"
    cmd = ["gcc", "-shared", "-fPIC", "-O2", "-Wall", "-Wno-unused-parameter",
           f"-I{sysconfig.get_paths()['include']}", f"-I{fmi_headers}", str(SHIM), "-o", str(so)]
    try:
        subprocess.run(cmd, check=True, capture_output=True, text=True)
    except FileNotFoundError:
        sys.exit("build_fmu.py: gcc not found; it is needed to compile the FMI C layer")
    except subprocess.CalledProcessError as e:
        sys.exit(f"build_fmu.py: compiling {SHIM.name} failed:\n{e.stderr}")
    return so


def slave_class(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    cls = getattr(mod, path.stem)
    cls.module_doc = mod.__doc__ or ""
    return cls


def documentation(cls, instance) -> str:
    """documentation/index.html: equations, variables, methods, limits, host requirements."""
    from georotor.methods import METHODS, stability_theta

    rows = []
    for v in instance.fmi_vars:
        start = "" if v.initial == "calculated" else html.escape(str(v.start))
        rows.append(f"<tr><td><code>{html.escape(v.name)}</code></td><td>{v.causality}</td>"
                    f"<td>{v.type}</td><td>{html.escape(v.unit or '')}</td><td>{start}</td>"
                    f"<td>{html.escape(v.description)}</td></tr>")
    mrows = []
    for name, m in sorted(METHODS.items()):
        th = stability_theta(name)
        limit = ("none (unconditionally stable)" if th == float("inf")
                 else f"h &omega;<sub>max</sub> &lt; {th:.6g}")
        mrows.append(f"<tr><td><code>{name}</code></td><td>{m.order}</td>"
                     f"<td>{'yes' if m.geometric else 'no'}</td>"
                     f"<td>{'explicit' if m.explicit else 'implicit/exact flow'}</td>"
                     f"<td>{limit}</td><td>{html.escape(m.description)}</td></tr>")
    # methods a slave offers beyond the registry (FERotor: modal-strang = reduction + method)
    for name, text in getattr(cls, "extra_methods", {}).items():
        mrows.append(f"<tr><td><code>{name}</code></td><td colspan=\"5\">"
                     f"{html.escape(text)}</td></tr>")
    methods = "" if "method" not in instance.by_name else f"""<h2>Methods (parameter
<code>method</code>)</h2>
<p>Geometric methods keep the modified (backward-error) vector field in the paper's Lie
sub-algebra: the numerical solution is the exact solution of a nearby rotor, so resonance and
energy behave right. Explicit methods refuse an <code>h</code> at or beyond their stability
limit (fmi2Error naming the largest stable h).</p>
<table><tr><th>name</th><th>order</th><th>geometric</th><th>kind</th><th>stability limit</th>
<th>source</th></tr>
{''.join(mrows)}</table>"""
    doc = html.escape(inspect.cleandoc(cls.module_doc))
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{cls.__name__}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}
td,th{{border:1px solid #ccc;padding:2px 6px;vertical-align:top}}
table{{border-collapse:collapse}}</style>
</head><body>
<h1>{cls.__name__}</h1>
<p>{html.escape(cls.description_text)}</p>
<h2>Model</h2><pre>{doc}</pre>
<h2>Variables</h2>
<table><tr><th>name</th><th>causality</th><th>type</th><th>unit</th><th>start</th>
<th>description</th></tr>
{''.join(rows)}</table>
{methods}
<h2>Host requirements</h2>
<ul><li>FMI 2.0 co-simulation, linux64 binary only (no Model Exchange, no FMI 3).</li>
<li>The model runs in the host's Python (CPython 3.10 or newer) and needs the packages in
<code>resources/requirements.txt</code> (numpy, scipy). Instantiation fails with a log message
naming what is missing.</li>
<li>A Python host (fmpy, libcosimpy) needs nothing more. A non-Python host must have libpython
loaded, e.g. <code>LD_PRELOAD=libpython3.11.so</code>; the FMU then starts the interpreter.</li>
<li>Instances in one process are independent but share the interpreter lock: run parallel
simulations in separate processes.</li>
<li>FMU states (fmi2GetFMUstate, fmi2SerializeFMUstate) are plain JSON; a foreign or corrupt
blob is refused with fmi2Error.</li></ul>
</body></html>
"""


def bundle_name() -> str:
    """georotor_<first 10 hex of the sha256 of the package's sources>: one name per version."""
    digest = hashlib.sha256()
    for f in sorted((SRC / "georotor").rglob("*.py")):
        digest.update(f.relative_to(SRC).as_posix().encode() + b"\0" + f.read_bytes())
    return f"georotor_{digest.hexdigest()[:10]}"


def rename_imports(source: str, alias: str) -> str:
    """``from georotor.x import y`` -> ``from <alias>.x import y`` (and ``import georotor``)."""
    source = re.sub(r"^(\s*)from georotor(?=[.\s])", rf"\1from {alias}", source, flags=re.M)
    return re.sub(r"^(\s*)import georotor\b", rf"\1import {alias} as georotor", source,
                  flags=re.M)


def build_one(script: Path, out: Path, shim: Path, tmp: Path) -> Path:
    from pythonfmu.builder import FmuBuilder

    cls = slave_class(script)
    name = cls.__name__
    instance = cls(instance_name="doc", resources=str(SLAVES))
    docdir = tmp / f"{name}_doc"
    docdir.mkdir()
    (docdir / "index.html").write_text(documentation(cls, instance), encoding="utf-8")
    raw = tmp / f"{name}_raw"
    raw.mkdir()
    # The FMU carries its own copy of the package under a name of its own (georotor_<hash of
    # the sources>), so that inside a Python host it never mixes with (or is shadowed by) a
    # different georotor the host has imported. The package imports itself relatively; only
    # the slave script's absolute imports are renamed.
    alias = bundle_name()
    stage = tmp / f"{name}_stage"
    pkg = stage / alias
    shutil.copytree(SRC / "georotor", pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    staged_script = stage / script.name
    staged_script.write_text(rename_imports(script.read_text(encoding="utf-8"), alias),
                             encoding="utf-8")
    built = FmuBuilder.build_FMU(staged_script, dest=raw, project_files=[pkg],
                                 documentation_folder=docdir)
    target = out / f"{name}.fmu"
    ref_dir = ROOT / "models" / name
    extras = sorted(p for p in ref_dir.glob(f"{name}_*") if p.is_file()) if ref_dir.is_dir() else []
    with zipfile.ZipFile(built) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename.startswith("binaries/"):
                continue  # pythonfmu's binaries are replaced by ours
            zout.writestr(item, zin.read(item.filename))
        zout.write(shim, f"binaries/linux64/{name}.so")
        zout.writestr("resources/slaveclass.txt", name + "\n")
        zout.writestr("resources/requirements.txt", REQUIREMENTS)
        for p in extras:
            zout.write(p, f"extra/{p.name}")
        # data a slave needs at run time (class attribute resource_files: paths relative to the
        # repository), kept at the same relative path under resources/
        for rel in getattr(cls, "resource_files", ()):
            zout.write(ROOT / rel, f"resources/{rel}")
    return target


def build_all(out: Path) -> list[Path]:
    from fmpy.validation import validate_fmu

    out.mkdir(parents=True, exist_ok=True)
    scripts = sorted(p for p in SLAVES.glob("*.py") if p.stem[0].isupper())
    built = []
    with tempfile.TemporaryDirectory(prefix="georotor_build_") as td:
        tmp = Path(td)
        shim = compile_shim(tmp)
        for script in scripts:
            fmu = build_one(script, out, shim, tmp)
            problems = validate_fmu(str(fmu))
            if problems:
                sys.exit(f"build_fmu.py: {fmu.name} does not validate:\n" + "\n".join(problems))
            print(f"built {fmu.relative_to(ROOT) if fmu.is_relative_to(ROOT) else fmu} "
                  f"({fmu.stat().st_size // 1024} KiB, validate_fmu: ok)")
            built.append(fmu)
    # The system structure of the paper's rig (forcing -> rotor) for SSP-reading simulators
    make_ssp = runpy.run_path(str(ROOT / "models" / "RotorRig" / "make_ssp.py"))
    ssp = make_ssp["build"](out)
    print(f"built {ssp.relative_to(ROOT) if ssp.is_relative_to(ROOT) else ssp} (SSP 1.0)")
    return built


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "models", help="where the FMUs go")
    ap.add_argument("--demo", action="store_true", help="then run the main demo")
    args = ap.parse_args(argv)
    build_all(args.out.resolve())
    if args.demo:
        sys.argv = ["examples/demo.py", "--fmu-dir", str(args.out.resolve())]
        runpy.run_path(str(ROOT / "examples" / "demo.py"), run_name="__main__")


if __name__ == "__main__":
    main()
