"""Build georotor's FMUs from the installed package (``georotor build-fmu``; ``build_fmu.py`` in a
source tree calls the same): host side, never inside an FMU.

For each slave module ``georotor/fmi/slaves/<Model>.py`` (class ``<Model>``, a
:class:`georotor.fmi.Slave`), and for each variant with ports (:mod:`georotor.build.variants`):

1. the FMU's runtime is staged: what runs inside the FMU and nothing else (the package's
   ``__init__``, ``errors``, ``core``, ``rotor`` with its FE models, ``components``, ``fmi``
   and the model's own slave module; never the host tools: ``host``, ``sweeps``, ``paper``,
   ``build``, ``cli``); a variant adds its generated slave module (a subclass of FERotor's)
   and its model file;
2. it is named after its content, ``georotor_<hash>`` (the hash of every staged file and of
   the C layer's source), so two different FMUs, or two builds of one FMU that differ in
   anything, never share Python modules in one process; the GUID is derived from the same hash
   (the same sources give the same GUID);
3. georotor's FMI C code (``georotor/fmi/c/``) is compiled against this Python's headers
   (linux64): the loader ``fmi2_loader.c`` (binaries/linux64/<Model>.so, no Python symbol:
   checked) and the FMI layer, the shared core ``georotor_core.c`` with the FMI 2.0 entry layer
   ``fmi2_python.c`` (resources/georotor_layer.so, CPython limited API); for FMI 3.0
   (``fmi_version=3``) ``fmi3_loader.c`` (binaries/x86_64-linux/<Model>.so) and the same core
   with ``fmi3_python.c``; the build Python is recorded in resources/georotor_python.cfg (what
   ``python -I c/python_facts.py`` prints), so a host without Python starts that one;
   modelDescription.xml comes from the slave's declarations;
4. the FMU is zipped: modelDescription.xml, model.png, binaries/linux64/<Model>.so, resources/
   (the runtime, georotor_layer.so, georotor_python.cfg, georotor_python_facts.py,
   slavemodule.txt, slaveclass.txt, requirements.txt), sources/ (the C code and
   buildDescription.xml), documentation/ (index.html, the reference plot, the license) and,
   built in a source tree whose ``models/<Model>/`` has cross-check reference results, a copy
   of them under extra/ (an installed package carries no references: its FMUs have no extra/);
5. ``fmpy.validation.validate_fmu`` must return [] for the result.

:func:`build_all` builds every FMU and the systems' SSPs (:mod:`georotor.build.ssp`).
"""

from __future__ import annotations

import datetime
import hashlib
import html
import importlib
import inspect
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.etree.ElementTree import ElementTree, indent

from .variants import Variant

PKG = Path(__file__).resolve().parent.parent  # the georotor package, installed or in a tree
# The source tree this package lies in (its models/ holds the cross-check references), or None
# for an installed package.
TREE = PKG.parent.parent if (PKG.parent.parent / "pyproject.toml").is_file() and (
    PKG.parent.parent / "models").is_dir() else None
SLAVES = PKG / "fmi" / "slaves"
C_DIR = PKG / "fmi" / "c"
LOADER, LAYER, HEADER = C_DIR / "fmi2_loader.c", C_DIR / "fmi2_python.c", C_DIR / "georotor_fmi2.h"
LOADER3, LAYER3, HEADER3 = (C_DIR / "fmi3_loader.c", C_DIR / "fmi3_python.c",
                            C_DIR / "georotor_fmi3.h")
# the shared parts: the layer's core (both versions' entry layers sit on it), what loaders and
# layers share, and the loaders' search for a Python
CORE = (C_DIR / "georotor_core.c", C_DIR / "georotor_core.h", C_DIR / "georotor_common.h",
        C_DIR / "georotor_loader.h")
FACTS = C_DIR / "python_facts.py"
C_SOURCES = (LOADER, LAYER, HEADER) + CORE
C_SOURCES3 = (LOADER3, LAYER3, HEADER3) + CORE
# where an FMI version's FMU keeps its binary (FMI 2.0's platform name, FMI 3.0's platform
# tuple)
PLATFORM = {2: "linux64", 3: "x86_64-linux"}
REQUIREMENTS = "numpy>=1.24\nscipy>=1.10\n"
# What an FMU carries, relative to the package (the model's slave module is added per FMU).
# (globs: a folder's files recursively; fmi/*.py: the shared FMI layer without the other
# slaves and without the C sources, which are compiled, not carried)
RUNTIME = ("__init__.py", "errors.py", "core", "rotor", "components", "fmi/*.py",
           "fmi/slaves/__init__.py")
_KEEP = ("*.py", "*.npz")  # source and package data; no caches, no C sources



class BuildError(RuntimeError):
    """The build cannot go on (no compiler, a failed compile, an FMU that does not validate):
    the message says why."""


def _gcc(cmd: list[str]) -> None:
    try:
        r = subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError:
        raise BuildError("gcc not found; it is needed to compile the FMI C layer") from None
    if r.returncode != 0:
        raise BuildError(f"{' '.join(cmd)} failed:\n{r.stderr}")


def compile_c(out_dir: Path, fmi_version: int = 2) -> tuple[Path, Path]:
    """Compile the loader (no Python symbol may remain: any host can dlopen it) and the FMI
    layer (the shared core and the version's entry layer; limited API; its Python symbols bind
    to the interpreter the loader found) of FMI version ``fmi_version`` (2 or 3)."""
    import fmpy

    # the standard's fmi2Functions.h and fmi3Functions.h
    fmi_headers = Path(fmpy.__file__).parent / "c-code"
    inc = [f"-I{sysconfig.get_paths()['include']}", f"-I{fmi_headers}", f"-I{C_DIR}"]
    flags = ["gcc", "-shared", "-fPIC", "-O2", "-Wall", "-Wno-unused-parameter"]
    loader_c, layer_c = (LOADER, LAYER) if fmi_version == 2 else (LOADER3, LAYER3)
    out_dir = out_dir / f"fmi{fmi_version}"
    out_dir.mkdir(exist_ok=True)
    loader, layer = out_dir / "loader.so", out_dir / "georotor_layer.so"
    _gcc(flags + inc + [str(loader_c), "-o", str(loader), "-ldl", "-lpthread"])
    _gcc(flags + ["-fvisibility=hidden"] + inc + [str(CORE[0]), str(layer_c), "-o", str(layer),
                                                    "-ldl", "-lpthread", "-lm"])
    if shutil.which("nm") and shutil.which("readelf"):  # binutils: beside gcc as a rule
        undefined = subprocess.run(["nm", "-D", "--undefined-only", str(loader)],
                                   capture_output=True, text=True).stdout
        needed = subprocess.run(["readelf", "-d", str(loader)], capture_output=True,
                                text=True).stdout
        bad = [line for line in undefined.splitlines() if " Py" in line or " _Py" in line]
        if bad or "libpython" in needed:
            raise BuildError("the loader must not need Python symbols:\n" + "\n".join(bad))
    return loader, layer


def python_facts() -> str:
    """The build interpreter as the FMU will start it: ``python -I`` in an empty environment
    (no PYTHON* variables, no user site), so the recorded sys.path is the install's own."""
    r = subprocess.run([sys.executable, "-I", str(FACTS)], capture_output=True, text=True,
                       env={})
    if r.returncode != 0:
        raise BuildError(f"{FACTS.name} failed:\n{r.stderr}")
    lines = r.stdout.splitlines()
    # the loader's limits (c/georotor_fmi2.h: GEOROTOR_MAX_PATHS, GEOROTOR_MAX_VALUE)
    if sum(line.startswith("path=") for line in lines) > 256 or any(
            len(line.partition("=")[2]) >= 1024 for line in lines):
        raise BuildError("this Python's sys.path has more than 256 entries or a path of 1024 "
                         "characters or more, beyond what the FMU's loader records")
    if "\nlibpython=/" not in r.stdout:
        print("georotor build-fmu: warning: this Python has no shared libpython; the FMUs run "
              "in Python hosts only (a host without Python cannot start a static Python)",
              file=sys.stderr)
    return r.stdout


def all_models() -> list[str]:
    """The model names: the slave modules whose name is CamelCase."""
    return sorted(p.stem for p in SLAVES.glob("*.py") if p.stem[0].isupper())


def slave_class(model: str) -> type:
    mod = importlib.import_module(f"georotor.fmi.slaves.{model}")
    return getattr(mod, model)


def documentation(cls: type, instance, reference_plot: bool = False, fmi_version: int = 2
                  ) -> str:
    """documentation/index.html: equations, variables, methods, limits, host requirements,
    the reference plot (documentation/reference.png) and the license."""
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
        order = m.order if m.order != float("inf") else "exact (no truncation error)"
        mrows.append(f"<tr><td><code>{name}</code></td><td>{order}</td>"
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
    model = cls.__name__
    plot = "" if not reference_plot else f"""<h2>Reference results</h2>
<p>The cross-check reference (<code>extra/{model}_ref.csv</code>, computed independently of the
FMU: see <code>models/{model}/make_ref.py</code> in georotor's source tree):</p>
<p><img src="reference.png" alt="reference results of {model}"></p>"""
    page = f"""<!DOCTYPE html>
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
<li>A Python host (fmpy, libcosimpy) needs nothing more: the FMU runs in its interpreter. A host
without Python (a C or C++ master) needs no setting either: the FMU starts the Python that built
it (recorded in <code>resources/georotor_python.cfg</code>), isolated from the environment
(PATH and PYTHON* are not read). For a moved install set
<code>GEOROTOR_PYTHON=/path/to/bin/python</code> (CPython with the packages in
<code>resources/requirements.txt</code>); when no Python can be used, fmi2Instantiate returns
NULL and logs what it tried and how to fix it. One interpreter per process: a host that already
has another libpython loaded is refused with a message.</li>
<li>Instances in one process are independent but share the interpreter lock: run parallel
simulations in separate processes.</li>
<li>FMU states (fmi2GetFMUstate, fmi2SerializeFMUstate) are plain JSON; a foreign or corrupt
blob is refused with fmi2Error.</li></ul>
{plot}
<h2>License</h2>
<p>MIT (<a href="LICENSE.txt">LICENSE.txt</a>).</p>
</body></html>
"""
    if fmi_version == 3:
        from georotor.fmi.sequence import fmi3_text

        page = fmi3_text(page.replace(
            "FMI 2.0 co-simulation, linux64 binary only (no Model Exchange, no FMI 3).",
            "FMI 3.0 co-simulation, x86_64-linux binary only (no Model Exchange, no Scheduled "
            "Execution, no event mode, no early return; the same model is built as an FMI 2.0 "
            "FMU too)."))
    return page


def stage_runtime(model: str, stage: Path, pkg: Path = PKG, variant: Variant | None = None
                  ) -> tuple[str, Path]:
    """Copy the FMU's runtime from ``pkg`` into stage/<alias>/ (alias = georotor_<hash of its
    content and of the C code>); a variant's slave module and model file besides; returns
    (alias, that folder)."""
    tmp = stage / "georotor"
    own = (f"fmi/slaves/{variant.base}.py",) if variant is not None else (
        f"fmi/slaves/{model}.py",)
    for rel in RUNTIME + own:
        files = []
        for src in sorted(pkg.glob(rel)):
            files += [src] if src.is_file() else [
                f for f in sorted(src.rglob("*")) if f.is_file() and "__pycache__" not in f.parts
                and any(f.match(k) for k in _KEEP)]
        for f in files:
            dst = tmp / f.relative_to(pkg)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dst)
    if variant is not None:
        variant.stage(tmp)
    digest = hashlib.sha256()
    for f in sorted(p for p in tmp.rglob("*") if p.is_file()):
        digest.update(f.relative_to(tmp).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    # (both versions' C code: an FMI 2.0 and an FMI 3.0 FMU of the same sources share the
    # package, which is the same code)
    for f in C_SOURCES + C_SOURCES3[:3] + (FACTS,):
        digest.update(f.read_bytes() + b"\0")
    digest.update(REQUIREMENTS.encode())
    alias = f"georotor_{digest.hexdigest()[:12]}"
    final = stage / alias
    tmp.rename(final)
    return alias, final


def guid_of(alias: str, model: str, fmi_version: int = 2) -> str:
    """A GUID from the runtime's content hash (the same sources give the same GUID; the FMI 3.0
    build its own: the instantiation token of another FMU)."""
    tail = "" if fmi_version == 2 else f":fmi{fmi_version}"
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"georotor:{model}:{alias}{tail}"))


def python_cfg(guid: str, model: str, facts: str) -> str:
    """resources/georotor_python.cfg: what the loader checks (the GUID, before any Python) and
    the Python it starts in a host without one (fmi2_loader.c, georotor_fmi2.h)."""
    return ("# written by build_fmu.py: this FMU and the Python that built it\n"
            f"guid={guid}\nmodel={model}\nlayer=georotor_layer.so\n" + facts)


def build_description(model: str, fmi_version: int = 2) -> str:
    """sources/buildDescription.xml (the FMI 3.0 format, which FMPy and the Reference-FMUs
    read for FMI 2.0 sources too): the loader is the FMU's binary; the layer beside it."""
    v, platform = ("3.0", "x86_64-linux") if fmi_version == 3 else ("2.0", "linux64")
    n = 3 if fmi_version == 3 else 2
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{model}" platform="x86_64-linux" description="The \
binary binaries/{platform}/{model}.so is the loader; the FMI layer (georotor_core.c with \
fmi{n}_python.c) is built the same way (-fvisibility=hidden, CPython limited API) into \
resources/georotor_layer.so. Both need the FMI {v} headers and CPython's headers (3.10 or newer; \
the loader uses them for types only).">
    <SourceFileSet name="loader" language="C99">
      <SourceFile name="fmi{n}_loader.c"/>
      <IncludeDirectory name="."/>
    </SourceFileSet>
    <Library name="dl"/>
    <Library name="pthread"/>
  </BuildConfiguration>
</fmiBuildDescription>
"""


def license_text() -> str:
    """The project's license, in every FMU: the source tree's LICENSE, or the installed
    distribution's license file."""
    from importlib import metadata

    if TREE is not None and (TREE / "LICENSE").is_file():
        return (TREE / "LICENSE").read_text(encoding="utf-8")
    try:
        for f in metadata.distribution("georotor").files or ():
            if f.name == "LICENSE" and Path(str(f.locate())).is_file():
                return f.read_text(encoding="utf-8")
    except metadata.PackageNotFoundError:
        pass
    raise BuildError("no LICENSE found (neither in a source tree nor in the installed "
                     "distribution): every FMU carries the license")


def reference_dir(name: str) -> Path | None:
    """models/<name>/ of the source tree (its cross-check references), or None."""
    d = TREE / "models" / name if TREE is not None else None
    return d if d is not None and d.is_dir() else None


def icon_png(path: Path) -> None:
    """model.png: a disc on a shaft whirling about its bearing line (the FMUs' common icon)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(1.28, 1.28), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.add_patch(plt.Circle((0, 0), 0.8, fill=False, lw=2, ls=":", color="0.5"))
    ax.add_patch(plt.Circle((0.25, 0.15), 0.55, color="#3b6ea5"))
    ax.add_patch(plt.Circle((0.25, 0.15), 0.12, color="white"))
    ax.plot([0.25, 0.6], [0.15, 0.5], color="#d95f02", lw=3)
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)


def reference_plot(model: str, path: Path) -> bool:
    """documentation/reference.png: the model's cross-check reference (models/<Model>/), every
    column against time; False if the model has none."""
    d = reference_dir(model)
    ref = d / f"{model}_ref.csv" if d is not None else None
    if ref is None or not ref.is_file():
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from fmpy.util import read_csv

    data = read_csv(str(ref))
    names = [n for n in data.dtype.names if n != "time"]
    fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(7, 1.3 * len(names) + 0.6),
                             squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        ax.plot(data["time"], data[name], lw=0.8)
        ax.set_ylabel(name, rotation=0, ha="right")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"{model}: cross-check reference ({ref.name})")
    fig.tight_layout()
    fig.savefig(path, dpi=80, metadata={"Software": None})
    plt.close(fig)
    return True


def build_one(model: str, out: Path, binaries: tuple[Path, Path], facts: str, tmp: Path,
              pkg: Path = PKG, variant: Variant | None = None, fmi_version: int = 2) -> Path:
    """One FMU from the runtime in ``pkg`` (default: this package): the slave module
    ``model``, or a ``variant`` with ports; FMI 2.0, or FMI 3.0 with ``fmi_version`` 3 (and
    ``binaries`` compiled for it)."""
    loader, layer = binaries
    cls = variant.slave_class() if variant is not None else slave_class(model)
    instance = cls(instance_name="build")
    tmp = tmp / f"fmi{fmi_version}_{model}"
    tmp.mkdir()
    stage = tmp / f"{model}_stage"
    stage.mkdir()
    alias, runtime = stage_runtime(model, stage, pkg, variant)
    guid = guid_of(alias, model, fmi_version)
    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    xml = instance.to_xml(guid, now.replace("+00:00", "Z"), fmi_version)
    indent(xml)
    md = tmp / f"{model}_modelDescription.xml"
    ElementTree(xml).write(md, encoding="UTF-8", xml_declaration=True)
    icon, plot = tmp / f"{model}_model.png", tmp / f"{model}_reference.png"
    icon_png(icon)
    has_plot = reference_plot(model, plot)
    target = out / f"{model}.fmu"
    ref_dir = reference_dir(model)
    extras = sorted(p for p in ref_dir.glob(f"{model}_*") if p.is_file()) if ref_dir else []
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(md, "modelDescription.xml")
        z.write(icon, "model.png")
        z.write(loader, f"binaries/{PLATFORM[fmi_version]}/{model}.so")
        z.write(layer, "resources/georotor_layer.so")
        z.writestr("resources/georotor_python.cfg", python_cfg(f"{{{guid}}}", model, facts))
        z.write(FACTS, "resources/georotor_python_facts.py")
        for f in sorted(p for p in runtime.rglob("*") if p.is_file()):
            z.write(f, f"resources/{alias}/{f.relative_to(runtime).as_posix()}")
        z.writestr("resources/slavemodule.txt", f"{alias}.fmi.slaves.{model}\n")
        z.writestr("resources/slaveclass.txt", model + "\n")
        z.writestr("resources/requirements.txt", REQUIREMENTS)
        for f in C_SOURCES if fmi_version == 2 else C_SOURCES3:
            z.write(f, f"sources/{f.name}")
        z.writestr("sources/buildDescription.xml", build_description(model, fmi_version))
        z.writestr("documentation/index.html", documentation(cls, instance, has_plot,
                                                             fmi_version))
        z.writestr("documentation/LICENSE.txt", license_text())
        if has_plot:
            z.write(plot, "documentation/reference.png")
        for p in extras:
            z.write(p, f"extra/{p.name}")
    return target


def shown_path(p: Path) -> str:
    """A built file as the build reports it: relative to the working folder where it is in
    it."""
    try:
        return str(p.relative_to(Path.cwd()))
    except ValueError:
        return str(p)


def build(out: Path, models: list[str] | None = None, variants: tuple[Variant, ...] = (),
          quiet: bool = False, fmi_version: int = 2) -> list[Path]:
    """Build these slave models (default: every one) and variants into ``out`` as FMI
    ``fmi_version`` (2 or 3) FMUs, each checked by ``fmpy.validation.validate_fmu`` (for FMI
    3.0 against the FMI 3.0 schema)."""
    from fmpy.validation import validate_fmu

    if fmi_version not in PLATFORM:
        raise BuildError(f"FMI version {fmi_version!r}: only 2 and 3 are built")
    out.mkdir(parents=True, exist_ok=True)
    built = []
    with tempfile.TemporaryDirectory(prefix="georotor_build_") as td:
        tmp = Path(td)
        binaries = compile_c(tmp, fmi_version)
        facts = python_facts()
        jobs = [(m, None) for m in (all_models() if models is None else models)]
        jobs += [(v.name, v) for v in variants]
        for model, variant in jobs:
            fmu = build_one(model, out, binaries, facts, tmp, variant=variant,
                            fmi_version=fmi_version)
            problems = validate_fmu(str(fmu))
            if problems:
                raise BuildError(f"{fmu.name} does not validate:\n" + "\n".join(problems))
            if not quiet:
                print(f"built {shown_path(fmu)} ({fmu.stat().st_size // 1024} KiB, "
                      "validate_fmu: ok)")
            built.append(fmu)
    return built


FMI3_DIR = "fmi3"  # where the FMI 3.0 FMUs go, beside the FMI 2.0 ones: <out>/fmi3/<Model>.fmu


def build_all(out: Path, quiet: bool = False, fmi_version: int = 2) -> list[Path]:
    """Every FMU: the slave models, the variants the systems use, and the systems' SSPs
    (:data:`georotor.build.systems.SYSTEMS`); with ``fmi_version`` 3 the same FMUs as FMI 3.0
    into out/fmi3/ (same names and model identifiers) and no SSP: the systems' SSPs name the
    FMI 2.0 FMUs, which stay the default."""
    from . import ssp
    from .systems import SYSTEMS, variants

    if fmi_version == 3:
        return build(out / FMI3_DIR, variants=tuple(variants()), quiet=quiet, fmi_version=3)
    built = build(out, variants=tuple(variants()), quiet=quiet)
    for system in SYSTEMS:
        path = ssp.build(out, system=system)
        if not quiet:
            print(f"built {shown_path(path)} (SSP 1.0)")
        built.append(path)
    return built
