"""SSP 1.0 files of systems of georotor FMUs (host side, never in an FMU).

A system is described once, as data (:mod:`georotor.build.systems`: its components with their
FMU and parameters, its connections, the experiment); from it and the built FMUs' model
descriptions (connector types, units) :func:`ssd_text` writes SystemStructure.ssd and
:func:`build` zips it with the FMUs as resources/<Model>.fmu and, in a source tree, the
system's cross-check reference (models/<System>/<System>_ref.*) as extra/ into the .ssp. The
.ssp embeds built FMUs, so it is a build artifact like them (not committed); each system's .ssd
is committed as models/<System>/SystemStructure.ssd, so the structure is reviewable and a test
checks that it matches what this module writes.

One SSD for every master (docs/hosts.md): libcosim, fmpy.ssp, ecos and OMSimulator.

* Every component's inline ParameterSet carries the same name, the system's: ecos applies
  parameter sets by name, one name per run (``--parameterSet RotorRig``).
* The system carries OMSimulator's annotation (its fixed-step master and step): without it
  OMSimulator's SSP importer refuses the system ("[NewSystem] internal error").
* A String parameter equal to the FMU's start value gets no binding: OMSimulator's importer
  does not know String bindings (its command line logs an error per binding and goes on, its
  Python API fails), and fmpy.ssp does not apply them. A String that differs from the start
  value is bound (libcosim and ecos apply it).
* The step is in the Open Simulation Platform annotation libcosim reads
  (``osp:FixedStepAlgorithm baseStepSize``); a component's ``step_size_hints`` entry becomes
  its osp:StepSizeHint (libcosim's decimation).
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ..fmi.variables import UNITS  # SI base-unit exponents (SSP 1.0 ssc:BaseUnit)
from .fmu import reference_dir

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
# OMSimulator's fixed-step master: its tolerances are those of its own solvers (unused by a
# fixed-step co-simulation of FMUs with internal integrators); 1e-4 is its default.
OMS_TOLERANCE = 1e-4


def literal(value: object) -> str:
    """A parameter value as the SSD writes it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _ssv_type(value: object) -> str:
    return {bool: "Boolean", int: "Integer", float: "Real", str: "String"}[type(value)]


SET_NAME = "RotorRig"  # a system without a name: its parameter sets' name (ecos)


def bound(params: dict, starts: dict[str, str | None]) -> dict:
    """The parameters that get a binding: all but Strings equal to the FMU's start value."""
    return {p: v for p, v in params.items() if not (isinstance(v, str) and v == starts.get(p))}


def _hint(rig: dict, name: str) -> str:
    """libcosim's per-component step (a multiple of the base step: its decimation factor)."""
    hint = rig.get("step_size_hints", {}).get(name)
    if hint is None:
        return ""
    return f"""
        <ssd:Annotations>
          <ssc:Annotation type="com.opensimulationplatform">
            <osp:StepSizeHint value="{hint!r}"/>
          </ssc:Annotation>
        </ssd:Annotations>"""


def ssd_text(fmu_dir: Path, rig: dict) -> str:
    """SystemStructure.ssd for the rig; connectors from the FMUs' model descriptions."""
    from fmpy import read_model_description

    a = quoteattr
    used_units: set[str] = set()
    comps = []
    wired = {dst for _, dst in rig["connections"]}
    for name, (model, params) in rig["components"].items():
        md = read_model_description(str(fmu_dir / f"{model}.fmu"))
        params = bound(params, {v.name: v.start for v in md.modelVariables})
        conns = []
        for v in md.modelVariables:
            # every output (masters record them all) and the inputs that are connected:
            # fmpy.ssp fails on a listed input without a connection (fmpy 0.3.32, ssd.py)
            if v.causality == "output" or (v.causality == "input"
                                           and f"{name}.{v.name}" in wired):
                pass
            else:
                continue
            unit = f" unit={a(v.unit)}" if v.unit else ""
            if v.unit:
                used_units.add(v.unit)
            conns.append(f'          <ssd:Connector name={a(v.name)} kind="{v.causality}">'
                         f"<ssc:{v.type}{unit}/></ssd:Connector>")
        pars = "\n".join(
            f'                  <ssv:Parameter name={a(p)}><ssv:{_ssv_type(val)} '
            f"value={a(literal(val))}/></ssv:Parameter>" for p, val in params.items())
        kind = "application/x-fmu-sharedlibrary"
        comps.append(f"""      <ssd:Component name={a(name)} type="{kind}" \
source="resources/{model}.fmu">
        <ssd:Connectors>
{chr(10).join(conns)}
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name={a(rig.get("name", SET_NAME))}>
                <ssv:Parameters>
{pars}
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>{_hint(rig, name)}
      </ssd:Component>""")
    links = []
    for src, dst in rig["connections"]:
        (se, sc), (de, dc) = src.split(".", 1), dst.split(".", 1)
        links.append(f"      <ssd:Connection startElement={a(se)} startConnector={a(sc)} "
                     f"endElement={a(de)} endConnector={a(dc)}/>")
    units = []
    for u in sorted(used_units):
        exps = " ".join(f'{k}="{e}"' for k, e in UNITS[u].items())
        units.append(f"    <ssc:Unit name={a(u)}><ssc:BaseUnit {exps}/></ssc:Unit>")
    ns = " ".join(f'xmlns:{p}="{uri}"' for p, uri in NS.items())
    name = rig.get("name", SET_NAME)
    tool = "georotor build-fmu"
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- Generated by {tool} (georotor.build.ssp) from the built FMUs; do not edit. -->
<ssd:SystemStructureDescription {ns} version="1.0" name={a(name)} \
generationTool="{tool}">
  <ssd:System name={a(name)} description="{rig['description']}">
    <ssd:Elements>
{chr(10).join(comps)}
    </ssd:Elements>
    <ssd:Connections>
{chr(10).join(links)}
    </ssd:Connections>
    <ssd:Annotations>
      <ssc:Annotation type="org.openmodelica">
        <oms:Annotations>
          <oms:SimulationInformation>
            <oms:FixedStepMaster description="oms-ma" stepSize="{rig['step']!r}" \
absoluteTolerance="{OMS_TOLERANCE!r}" relativeTolerance="{OMS_TOLERANCE!r}"/>
          </oms:SimulationInformation>
        </oms:Annotations>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:System>
  <ssd:Units>
{chr(10).join(units)}
  </ssd:Units>
  <ssd:DefaultExperiment startTime="{rig['start']!r}" stopTime="{rig['stop']!r}">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{rig['step']!r}"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""


def build(fmu_dir: Path, out: Path | None = None, system: dict | None = None) -> Path:
    """Write the system's .ssp (default: <name>.ssp next to the FMUs); returns its path."""
    fmu_dir = Path(fmu_dir)
    if system is None:
        raise TypeError("build() needs the system (georotor.build.systems)")
    name = system.get("name", SET_NAME)
    out = fmu_dir / f"{name}.ssp" if out is None else Path(out)
    text = ssd_text(fmu_dir, system)
    models = sorted({model for model, _ in system["components"].values()})
    refs = reference_dir(name)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", text)
        for model in models:
            z.write(fmu_dir / f"{model}.fmu", f"resources/{model}.fmu")
        for ref in sorted(refs.glob(f"{name}_ref.*")) if refs is not None else ():
            z.write(ref, f"extra/{ref.name}")  # the cross-check reference, as in an FMU
    return out


def main(argv: list[str] | None = None) -> None:
    """``python -m georotor.build.ssp SYSTEM [--fmu-dir DIR] [--out FILE] [--write-ssd]``:
    write a system's .ssp from built FMUs; ``--write-ssd`` refreshes the committed copy of its
    SSD, models/<SYSTEM>/SystemStructure.ssd of the source tree."""

    from ..cli import _Parser  # the command lines' contract: a usage error is one line, exit 2
    from .fmu import TREE
    from .systems import SYSTEMS, system

    names = [s["name"] for s in SYSTEMS]
    ap = _Parser(prog="python -m georotor.build.ssp",
                                 description="Write a system's .ssp from built FMUs")
    ap.add_argument("system", choices=names)
    ap.add_argument("--fmu-dir", type=Path, default=TREE / "models" if TREE else Path("."),
                    help="where the built FMUs are (georotor build-fmu)")
    ap.add_argument("--out", type=Path, default=None, help="the .ssp file, or a folder for "
                    "<SYSTEM>.ssp in it; default: FMU-DIR/<SYSTEM>.ssp")
    ap.add_argument("--write-ssd", action="store_true", help="also refresh the committed "
                    "copy models/<SYSTEM>/SystemStructure.ssd (in a source tree)")
    args = ap.parse_args(argv)
    sysm = system(args.system)
    missing = [m for m, _ in sysm["components"].values()
               if not (args.fmu_dir / f"{m}.fmu").is_file()]
    if missing:
        ap.error(f"--fmu-dir: build the FMUs first (georotor build-fmu): missing "
                 f"{', '.join(missing)} in {args.fmu_dir}")
    out = args.out
    if out is not None and out.is_dir():
        out = out / f"{args.system}.ssp"
    if out is not None and not out.parent.is_dir():
        ap.error(f"--out: the folder {out.parent} does not exist")
    out = build(args.fmu_dir, out, sysm)
    print(f"wrote {out}")
    if args.write_ssd:
        copy = reference_dir(args.system)
        if copy is None:
            ap.error("--write-ssd needs a source tree (models/<SYSTEM>/)")
        (copy / "SystemStructure.ssd").write_text(ssd_text(args.fmu_dir, sysm),
                                                  encoding="utf-8")
        print(f"wrote {copy / 'SystemStructure.ssd'}")


if __name__ == "__main__":
    main()
