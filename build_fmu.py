"""Build every georotor FMU: ``python build_fmu.py [--out DIR] [--demo]``.

For each slave module ``fmu_src/georotor/fmi/slaves/<Model>.py`` (class ``<Model>``, a
:class:`georotor.fmi.Slave`):

1. the FMU's runtime is staged: what runs inside the FMU and nothing else (the package's
   ``__init__``, ``errors``, ``core``, ``rotor`` with its FE models, ``fmi`` and the model's own
   slave module; never the host tools: ``host``, ``sweeps``, ``paper``, ``cli``);
2. it is named after its content, ``georotor_<hash>`` (the hash of every staged file and of
   the C layer's source), so two different FMUs, or two builds of one FMU that differ in
   anything, never share Python modules in one process; the GUID is derived from the same hash
   (the same sources give the same GUID);
3. georotor's FMI C layer (``fmu_src/georotor/fmi/c/fmi2_python.c``) is compiled against this
   Python's headers (linux64), and modelDescription.xml comes from the slave's declarations;
4. the FMU is zipped: modelDescription.xml, binaries/linux64/<Model>.so, resources/ (the runtime,
   slavemodule.txt, slaveclass.txt, requirements.txt), documentation/index.html and, where
   ``models/<Model>/`` has cross-check reference results, a copy of them under extra/;
5. ``fmpy.validation.validate_fmu`` must return [] for the result.

``--demo`` then runs the main demo (examples/demo.py).
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import html
import importlib
import inspect
import runpy
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.etree.ElementTree import ElementTree, indent

ROOT = Path(__file__).resolve().parent
SRC = ROOT / "fmu_src"
PKG = SRC / "georotor"
SLAVES = PKG / "fmi" / "slaves"
SHIM = PKG / "fmi" / "c" / "fmi2_python.c"
REQUIREMENTS = "numpy>=1.24\nscipy>=1.10\n"
# What an FMU carries, relative to the package (the model's slave module is added per FMU).
# (globs: a folder's files recursively; fmi/*.py: the shared FMI layer without the other
# slaves and without the C sources, which are compiled, not carried)
RUNTIME = ("__init__.py", "errors.py", "core", "rotor", "fmi/*.py", "fmi/slaves/__init__.py")
_KEEP = ("*.py", "*.npz")  # source and package data; no caches, no C sources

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


def models() -> list[str]:
    """The model names: the slave modules whose name is CamelCase."""
    return sorted(p.stem for p in SLAVES.glob("*.py") if p.stem[0].isupper())


def slave_class(model: str) -> type:
    mod = importlib.import_module(f"georotor.fmi.slaves.{model}")
    return getattr(mod, model)


def documentation(cls: type, instance) -> str:
    """documentation/index.html: equations, variables, methods, limits, host requirements."""
    from georotor.core.methods import METHODS, stability_theta

    rows = []
    for v in instance.fmi_vars:
        start = "" if v.initial == "calculated" else html.escape(str(v.start))
        accepted = html.escape(v.range.text()) if v.range is not None else ""
        rows.append(f"<tr><td><code>{html.escape(v.name)}</code></td><td>{v.causality}</td>"
                    f"<td>{v.type}</td><td>{html.escape(v.unit or '')}</td><td>{start}</td>"
                    f"<td>{accepted}</td><td>{html.escape(v.description)}</td></tr>")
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
    doc = html.escape(inspect.cleandoc(sys.modules[cls.__module__].__doc__ or ""))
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
<th>accepted</th><th>description</th></tr>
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


def stage_runtime(model: str, stage: Path) -> tuple[str, Path]:
    """Copy the FMU's runtime into stage/<alias>/ (alias = georotor_<hash of its content and of
    the C layer>); returns (alias, that folder)."""
    tmp = stage / "georotor"
    for rel in RUNTIME + (f"fmi/slaves/{model}.py",):
        files = []
        for src in sorted(PKG.glob(rel)):
            files += [src] if src.is_file() else [
                f for f in sorted(src.rglob("*")) if f.is_file() and "__pycache__" not in f.parts
                and any(f.match(k) for k in _KEEP)]
        for f in files:
            dst = tmp / f.relative_to(PKG)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dst)
    digest = hashlib.sha256()
    for f in sorted(p for p in tmp.rglob("*") if p.is_file()):
        digest.update(f.relative_to(tmp).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    digest.update(SHIM.read_bytes() + REQUIREMENTS.encode())
    alias = f"georotor_{digest.hexdigest()[:12]}"
    final = stage / alias
    tmp.rename(final)
    return alias, final


def guid_of(alias: str, model: str) -> str:
    """A GUID from the runtime's content hash (the same sources give the same GUID)."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"georotor:{model}:{alias}"))


def build_one(model: str, out: Path, shim: Path, tmp: Path) -> Path:
    cls = slave_class(model)
    instance = cls(instance_name="build")
    stage = tmp / f"{model}_stage"
    stage.mkdir()
    alias, runtime = stage_runtime(model, stage)
    guid = guid_of(alias, model)
    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    xml = instance.to_xml(guid, now.replace("+00:00", "Z"))
    indent(xml)
    md = tmp / f"{model}_modelDescription.xml"
    ElementTree(xml).write(md, encoding="UTF-8", xml_declaration=True)
    target = out / f"{model}.fmu"
    ref_dir = ROOT / "models" / model
    extras = sorted(p for p in ref_dir.glob(f"{model}_*") if p.is_file())
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(md, "modelDescription.xml")
        z.write(shim, f"binaries/linux64/{model}.so")
        for f in sorted(p for p in runtime.rglob("*") if p.is_file()):
            z.write(f, f"resources/{alias}/{f.relative_to(runtime).as_posix()}")
        z.writestr("resources/slavemodule.txt", f"{alias}.fmi.slaves.{model}\n")
        z.writestr("resources/slaveclass.txt", model + "\n")
        z.writestr("resources/requirements.txt", REQUIREMENTS)
        z.writestr("documentation/index.html", documentation(cls, instance))
        for p in extras:
            z.write(p, f"extra/{p.name}")
    return target


def build_all(out: Path) -> list[Path]:
    from fmpy.validation import validate_fmu

    out.mkdir(parents=True, exist_ok=True)
    built = []
    with tempfile.TemporaryDirectory(prefix="georotor_build_") as td:
        tmp = Path(td)
        shim = compile_shim(tmp)
        for model in models():
            fmu = build_one(model, out, shim, tmp)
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
