"""The cost of one co-simulation step of JeffcottRotor.fmu through fmpy, against a minimal
pythonfmu slave and a C FMU.

What a master pays per communication step is ``doStep`` plus ``getReal`` of the outputs it
reads. This measures that through fmpy's ``FMU2Slave`` (the same ctypes path for every FMU)
for

* **georotor**: ``JeffcottRotor.fmu`` (built fresh by ``build_fmu.py``), method ``verlet``,
  with h = H (1 internal substep) and h = H / 1000 (1000 internal substeps; the FMU applies
  the cached 1000-th power of the extended one-step matrix, so the cost does not grow);
* **minimal**: the slave a user would write with pythonfmu 0.7.0 and its stock binary, stepping
  the same Stormer-Verlet (kick-drift-kick with the unbalance force) in plain scalar Python,
  one loop iteration per substep (source embedded below, built into a temporary folder);
* **C FMU**: the same Stormer-Verlet as a plain C co-simulation FMU in the Reference-FMUs'
  style (source embedded below, compiled here with gcc): the floor of the per-call cost.

and two instruments that bound what the Python step could still give (see
``layer_free_step``): the same FMU with an empty Python step (the C layer's own cost) and with
a layer-free step of the same numerics (checked bit-identical to the real one).

FMI 3.0 (issue 21), in the same run: the FMI 3.0 build of ``JeffcottRotor.fmu`` through fmpy's
``FMU3Slave`` (doStep + getFloat64), beside a **minimal pythonfmu3** slave (pythonfmu3 0.3.4 and
its stock binary; the same scalar Stormer-Verlet) and the **C FMU** as an FMI 3.0 FMU (the same C
step; the functions it does not need answer fmi3Error, generated from fmpy's fmi3FunctionTypes.h).
Then the plain C hosts (tests/c_host/fmi2_host.c and fmi3_host.c, ``speed`` mode, no Python
master) time doStep of the FMI 2.0 and the FMI 3.0 build, interleaved, and (``getspeed``) one
fmi3GetFloat64 of FERotor_rotor_example_with_damping's q (its 136 nodal displacements) against
one scalar fmi2GetReal of the FMI 2.0 build. Goals: the FMI 3.0 JeffcottRotor at most 1.2 times
the minimal pythonfmu3 slave through fmpy; in the C host its doStep at most the FMI 2.0 doStep
+ 5 %; the get of q at most two scalar getReal calls.

All configurations are measured side by side in one run, in interleaved repetitions (the
machine is shared and noisy); each repetition times a batch of calls and the minimum over the
repetitions of the per-call mean is reported (the least disturbed estimate of the cost), for
doStep + getReal([q1]) and for each call alone. Goals: issue 3, at 1000 substeps at most 0.2
times the minimal slave (about 75 ns per substep or less); issue 14, at 1 substep at most 1.0
times the minimal slave and at most 2 times the C FMU.

    python benchmarks/fmu_overhead.py [--reps 15] [--fmu-dir DIR]
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

H = 0.01  # communication step [s]
GOAL_MINIMAL, GOAL_C, GOAL_1000 = 1.0, 2.0, 0.2
GOAL_MINIMAL3, GOAL_C_HOST3, GOAL_Q = 1.2, 1.05, 1.0  # issue 21
Q_FMU = "FERotor_rotor_example_with_damping"  # its q: 136 nodal displacements

# The minimal slave: pythonfmu's documented pattern, variables as attributes, plain floats.
MINIMAL_SOURCE = '''
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class MinimalRotor(Fmi2Slave):
    """Jeffcott rotor, Stormer-Verlet in scalar Python (one loop iteration per substep)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m, self.k, self.Omega, self.epsilon, self.h = 1.0, 1.0, 1.02, 0.1, 0.01
        self.q1 = self.q2 = self.p1 = self.p2 = 0.0
        for name in ("m", "k", "Omega", "epsilon", "h"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        for name in ("q1", "q2", "p1", "p2"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def do_step(self, t, H):
        n = max(1, math.ceil(H / self.h * (1.0 - 1e-12)))
        dt = H / n
        m, k, Om = self.m, self.k, self.Omega
        a = self.epsilon * Om * Om
        q1, q2, p1, p2 = self.q1, self.q2, self.p1, self.p2
        for _ in range(n):
            c, s = math.cos(Om * t), math.sin(Om * t)
            p1 += 0.5 * dt * (-k * q1 - a * c)
            p2 += 0.5 * dt * (-k * q2 + a * s)
            q1 += dt * p1 / m
            q2 += dt * p2 / m
            t += dt
            c, s = math.cos(Om * t), math.sin(Om * t)
            p1 += 0.5 * dt * (-k * q1 - a * c)
            p2 += 0.5 * dt * (-k * q2 + a * s)
        self.q1, self.q2, self.p1, self.p2 = q1, q2, p1, p2
        return True
'''


# The minimal slave with pythonfmu3 (FMI 3.0): the same class, its API's names.
MINIMAL3_SOURCE = MINIMAL_SOURCE.replace(
    "from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real",
    "from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64").replace(
    "class MinimalRotor(Fmi2Slave)", "class MinimalRotor3(Fmi3Slave)").replace(
    "Fmi2", "Fmi3").replace("Real(name", "Float64(name").replace(
    "        super().__init__(**kwargs)\n",
    "        super().__init__(**kwargs)\n        self.time = 0.0\n"
    "        self.register_variable(Float64('time', causality=Fmi3Causality.independent,\n"
    "                                       variability=Fmi3Variability.continuous))\n")


# The C FMU: the same model and method as the minimal slave; vr 0..4 m, k, Omega, epsilon, h
# (parameters), 5..8 q1, q2, p1, p2 (outputs).
C_SOURCE = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct { double v[9]; } Model;
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Component fmi2Instantiate(fmi2String n, fmi2Type t, fmi2String g, fmi2String r,
                              const fmi2CallbackFunctions *f, fmi2Boolean vis, fmi2Boolean lo)
{
    Model *m = calloc(1, sizeof(Model));
    double start[9] = {1.0, 1.0, 1.02, 0.1, 0.01, 0, 0, 0, 0};
    memcpy(m->v, start, sizeof start);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
#define OK(...) { return fmi2OK; }
#define NO(...) { return fmi2Error; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean l, size_t n, const fmi2String x[]) OK()
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real t0,
                               fmi2Boolean d, fmi2Real e) OK()
fmi2Status fmi2EnterInitializationMode(fmi2Component c) OK()
fmi2Status fmi2ExitInitializationMode(fmi2Component c) OK()
fmi2Status fmi2Terminate(fmi2Component c) OK()
fmi2Status fmi2Reset(fmi2Component c) OK()
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 8) return fmi2Error;
        v[i] = ((Model *)c)->v[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real v[])
{
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 8) return fmi2Error;
        ((Model *)c)->v[vr[i]] = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer v[]) NO()
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean v[]) NO()
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String v[]) NO()
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer v[]) NO()
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean v[]) NO()
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String v[]) NO()
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) NO()
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) NO()
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) NO()
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) NO()
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) NO()
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                   fmi2FMUstate *s) NO()
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[],
    size_t b, const fmi2ValueReference d[], size_t e, const fmi2Real f[], fmi2Real g[]) NO()
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference a[],
    size_t b, const fmi2Integer d[], const fmi2Real e[]) NO()
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference a[],
    size_t b, const fmi2Integer d[], fmi2Real e[]) NO()
fmi2Status fmi2CancelStep(fmi2Component c) NO()
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) NO()
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) NO()
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) NO()
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) NO()
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) NO()

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real H, fmi2Boolean nsp)
{
    double *v = ((Model *)comp)->v, m = v[0], k = v[1], Om = v[2], a = v[3] * Om * Om;
    int n = (int)ceil(H / v[4] * (1.0 - 1e-12));
    if (n < 1) n = 1;
    double dt = H / n, q1 = v[5], q2 = v[6], p1 = v[7], p2 = v[8];
    for (int i = 0; i < n; i++) {
        double c = cos(Om * t), s = sin(Om * t);
        p1 += 0.5 * dt * (-k * q1 - a * c);
        p2 += 0.5 * dt * (-k * q2 + a * s);
        q1 += dt * p1 / m;
        q2 += dt * p2 / m;
        t += dt;
        c = cos(Om * t);
        s = sin(Om * t);
        p1 += 0.5 * dt * (-k * q1 - a * c);
        p2 += 0.5 * dt * (-k * q2 + a * s);
    }
    v[5] = q1; v[6] = q2; v[7] = p1; v[8] = p2;
    return fmi2OK;
}
"""

C_MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="MinimalRotorC"
  guid="{5e1f0c4a-0000-4000-8000-000000000001}" generationTool="benchmarks/fmu_overhead.py"
  variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="MinimalRotorC" needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.01"/>
  <ModelVariables>
""" + "".join(
    f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="parameter" '
    f'variability="fixed"><Real start="{start}"/></ScalarVariable>\n'
    for vr, (name, start) in enumerate((("m", 1.0), ("k", 1.0), ("Omega", 1.02),
                                        ("epsilon", 0.1), ("h", 0.01)))) + "".join(
    f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="output" '
    f'variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>\n'
    for vr, name in enumerate(("q1", "q2", "p1", "p2"), start=5)) + """  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="6"/><Unknown index="7"/><Unknown index="8"/>
    <Unknown index="9"/></Outputs></ModelStructure>
</fmiModelDescription>
"""


def build_c(out: Path) -> Path:
    """MinimalRotorC.fmu: C_SOURCE compiled with gcc against the standard's headers."""
    import fmpy

    src = out / "MinimalRotorC.c"
    src.write_text(C_SOURCE, encoding="utf-8")
    so = out / "MinimalRotorC.so"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", f"-I{headers}", str(src), "-o", str(so),
                    "-lm"], check=True)
    fmu = out / "MinimalRotorC.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", C_MODEL_DESCRIPTION)
        z.write(so, "binaries/linux64/MinimalRotorC.so")
    return fmu


C3_SOURCE = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"

typedef struct { double v[10]; } Model; /* v[9]: time (the independent variable) */
const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Instance fmi3InstantiateCoSimulation(fmi3String n, fmi3String t, fmi3String r,
    fmi3Boolean vis, fmi3Boolean lo, fmi3Boolean ev, fmi3Boolean er,
    const fmi3ValueReference req[], size_t nreq, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback iu)
{
    Model *m = calloc(1, sizeof(Model));
    double start[10] = {1.0, 1.0, 1.02, 0.1, 0.01, 0, 0, 0, 0, 0};
    memcpy(m->v, start, sizeof start);
    return m;
}
fmi3Instance fmi3InstantiateModelExchange(fmi3String n, fmi3String t, fmi3String r,
    fmi3Boolean vis, fmi3Boolean lo, fmi3InstanceEnvironment env, fmi3LogMessageCallback log)
{ return NULL; }
fmi3Instance fmi3InstantiateScheduledExecution(fmi3String n, fmi3String t, fmi3String r,
    fmi3Boolean vis, fmi3Boolean lo, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
    fmi3ClockUpdateCallback cu, fmi3LockPreemptionCallback lp, fmi3UnlockPreemptionCallback up)
{ return NULL; }
void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean a, fmi3Float64 b,
    fmi3Float64 t0, fmi3Boolean d, fmi3Float64 e) { return fmi3OK; }
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                          fmi3Float64 v[], size_t nv)
{
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 9) return fmi3Error;
        v[i] = ((Model *)c)->v[vr[i]];
    }
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float64 v[], size_t nv)
{
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 8) return fmi3Error;
        ((Model *)c)->v[vr[i]] = v[i];
    }
    return fmi3OK;
}
fmi3Status fmi3DoStep(fmi3Instance comp, fmi3Float64 t, fmi3Float64 H, fmi3Boolean nsp,
                      fmi3Boolean *ev, fmi3Boolean *term, fmi3Boolean *early, fmi3Float64 *last)
{
    double *v = ((Model *)comp)->v, m = v[0], k = v[1], Om = v[2], a = v[3] * Om * Om;
    int n = (int)ceil(H / v[4] * (1.0 - 1e-12));
    if (n < 1) n = 1;
    double dt = H / n, q1 = v[5], q2 = v[6], p1 = v[7], p2 = v[8], t0 = t;
    for (int i = 0; i < n; i++) {
        double c = cos(Om * t), s = sin(Om * t);
        p1 += 0.5 * dt * (-k * q1 - a * c);
        p2 += 0.5 * dt * (-k * q2 + a * s);
        q1 += dt * p1 / m;
        q2 += dt * p2 / m;
        t += dt;
        c = cos(Om * t);
        s = sin(Om * t);
        p1 += 0.5 * dt * (-k * q1 - a * c);
        p2 += 0.5 * dt * (-k * q2 + a * s);
    }
    v[5] = q1; v[6] = q2; v[7] = p1; v[8] = p2; v[9] = t0 + H;
    *ev = *term = *early = fmi3False;
    *last = t0 + H;
    return fmi3OK;
}
"""

C3_MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="MinimalRotorC3"
  instantiationToken="{5e1f0c4a-0000-4000-8000-000000000003}"
  generationTool="benchmarks/fmu_overhead.py" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="MinimalRotorC3" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="9" causality="independent" variability="continuous"/>
    <Float64 name="m" valueReference="0" causality="parameter" variability="tunable" start="1"/>
    <Float64 name="k" valueReference="1" causality="parameter" variability="tunable" start="1"/>
    <Float64 name="Omega" valueReference="2" causality="parameter" variability="tunable"
      start="1.02"/>
    <Float64 name="epsilon" valueReference="3" causality="parameter" variability="tunable"
      start="0.1"/>
    <Float64 name="h" valueReference="4" causality="parameter" variability="tunable"
      start="0.01"/>
    <Float64 name="q1" valueReference="5" causality="output"/>
    <Float64 name="q2" valueReference="6" causality="output"/>
    <Float64 name="p1" valueReference="7" causality="output"/>
    <Float64 name="p2" valueReference="8" causality="output"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="5"/><Output valueReference="6"/>
    <Output valueReference="7"/><Output valueReference="8"/>
  </ModelStructure>
</fmiModelDescription>
"""


def fmi3_stubs(defined: str, headers: Path) -> str:
    """C definitions answering fmi3Error for every function of fmi3FunctionTypes.h that returns
    an fmi3Status and is not in ``defined`` (an FMI 3.0 binary exports them all; fmpy looks
    each up when it loads one)."""
    import re

    text = re.sub(r"/\*.*?\*/", "", (headers / "fmi3FunctionTypes.h").read_text(), flags=re.S)
    out = []
    for m in re.finditer(r"typedef\s+fmi3Status\s+fmi3(\w+)TYPE\s*\((.*?)\);", text, re.S):
        if f"fmi3{m.group(1)}(" not in defined:
            out.append(f"fmi3Status fmi3{m.group(1)}({' '.join(m.group(2).split())}) "
                       "{ return fmi3Error; }")
    return "\n".join(out) + "\n"


def build_c3(out: Path) -> Path:
    """MinimalRotorC3.fmu: the C FMU's step as an FMI 3.0 FMU."""
    import fmpy

    headers = Path(fmpy.__file__).parent / "c-code"
    src, so = out / "MinimalRotorC3.c", out / "MinimalRotorC3.so"
    src.write_text(C3_SOURCE + fmi3_stubs(C3_SOURCE, headers), encoding="utf-8")
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", f"-I{headers}", str(src), "-o", str(so),
                    "-lm"], check=True)
    fmu = out / "MinimalRotorC3.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", C3_MODEL_DESCRIPTION)
        z.write(so, "binaries/x86_64-linux/MinimalRotorC3.so")
    return fmu


def build_minimal3(out: Path) -> Path:
    """MinimalRotor3.fmu with pythonfmu3's stock binary (as a user builds it)."""
    from pythonfmu3.builder import FmuBuilder

    src = out / "MinimalRotor3.py"
    src.write_text(MINIMAL3_SOURCE, encoding="utf-8")
    return Path(FmuBuilder.build_FMU(src, dest=out))


def build_minimal(out: Path) -> Path:
    """MinimalRotor.fmu with pythonfmu's stock binary (as a user builds it)."""
    from pythonfmu.builder import FmuBuilder

    src = out / "MinimalRotor.py"
    src.write_text(MINIMAL_SOURCE, encoding="utf-8")
    return Path(FmuBuilder.build_FMU(src, dest=out, needsExecutionTool="false"))


# Two instruments bound what could be gained in the Python step (issue 14's part 2), measured in
# the same FMU binary: its slave class patched in this process (the FMU's package is imported
# in the host's interpreter, fmpy's own), after the real instances are made (their doStep is
# bound when they are instantiated, so they keep the real step):
#
# * "georotor, empty step": doStep returns fmi2OK at once: the C layer's own cost (the GIL,
#   the call into Python, the refresh of the buffers);
# * "georotor, layer-free": the same numerics as RotorModel.advance_valid on the held-force,
#   internal-unbalance path (the same exosystem state, pack, numpy product, certificate, undo
#   record and outputs) written out as one function on the core's attributes: no slave or core
#   layers, no checks beyond the time and the certificate. Not a design to ship (it knows every
#   private of the core); a bound on what removing every layer could give. Its outputs are
#   checked bit-identical to the real FMU's before it is timed.


def layer_free_step(real: Callable, step_complete: str, ok: int) -> Callable:
    """The flat doStep described above; anything off the hot path goes to ``real``."""
    cos, sin, hypot = math.cos, math.sin, math.hypot

    def do_step(self, t: float, H: float, nsp: int) -> int:
        core = self.core
        last = core._last_map
        Om = core.Omega
        if (self.mode != step_complete or t != self.time or not H > 0.0
                or H != last[0] or Om != last[1]):
            return real(self, t, H, nsp)
        v = self.values
        F = [v["F1"], v["F2"]]
        eps, ph, w2 = core.epsilon, Om * core.t, Om * Om
        f1, f2 = -eps * (w2 * cos(ph)), eps * (w2 * sin(ph))  # unbalance_force, phi'' = 0
        z = core._z
        core._pack(z, 0, *core._xl, *F, f1, f2, f2, -f1)  # drive_state(f1, f2)
        x = core._apply(last[2], z)
        xl = x.tolist()
        norm = hypot(*xl)
        if not norm <= core._x_cert:
            return real(self, t, H, nsp)
        core._undo = (core.x, core._xl, core.t, core._F_prev, core._t_prev, core.bounded,
                      core.norm)
        core.x, core._xl, core.bounded, core.norm = x, xl, True, norm
        core._F_prev, core._t_prev = F, core.t
        core.t += H
        v["q1"], v["q2"], v["p1"], v["p2"] = xl
        self._stale = self._all_lazy
        self.time = t + H
        return ok

    return do_step


def patched_slaves(runner: Runner) -> tuple[Any, Any]:
    """(the Slave base class, the fmi.slave module) of the package a georotor runner loaded."""
    unzip = Path(runner.unzip)
    module = (unzip / "resources" / "slavemodule.txt").read_text().split()[0]
    slave_mod = sys.modules[module.split(".")[0] + ".fmi.slave"]
    return slave_mod.Slave, slave_mod


def instrument_runners(ours: Path, real: Runner, steps: int = 200) -> dict[str, Runner]:
    """Runners of the two instruments (patching the class, then restoring it), the layer-free
    one checked bit-identical to ``real`` over ``steps`` steps of two fresh instances."""
    Slave, mod = patched_slaves(real)
    start = {"method": "verlet", "h": H}
    saved = Slave._fmi_do_step
    try:
        Slave._fmi_do_step = lambda self, t, h, nsp: mod.OK
        empty = Runner(ours, start, "bench_empty")
        Slave._fmi_do_step = layer_free_step(saved, mod.STEP_COMPLETE, mod.OK)
        flat = Runner(ours, start, "bench_flat")
        check = Runner(ours, start, "bench_flat_check")
    finally:
        Slave._fmi_do_step = saved
    ref = Runner(ours, start, "bench_ref")
    try:
        outs = [ref.vr[n] for n in ("q1", "q2", "p1", "p2")]
        for r in (ref, check):
            r.batch(steps, "step")
        a, b = ref.fmu.getReal(outs), check.fmu.getReal(outs)
        if a != b:
            sys.exit(f"fmu_overhead.py: the layer-free step is not the FMU's: {a} != {b}")
    finally:
        ref.close()
        check.close()
    return {"georotor, empty step": empty, "georotor, layer-free": flat}


class Runner:
    """One instance stepping with H; ``batch(n, what)`` times n calls of doStep + getReal([q1])
    ("both"), doStep alone ("step") or getReal([q1]) alone ("get")."""

    def __init__(self, fmu: Path, start: dict[str, float | str], tag: str) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        md = read_model_description(str(fmu))
        self.unzip = extract(str(fmu))
        self.vr = vr = {v.name: v.valueReference for v in md.modelVariables}
        fmi3 = md.fmiVersion.startswith("3")
        self.fmu = (FMU3Slave if fmi3 else FMU2Slave)(
            guid=md.guid, unzipDirectory=self.unzip,
            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=tag)
        self.fmu.instantiate()
        if fmi3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        for name, value in start.items():
            if isinstance(value, str):
                self.fmu.setString([vr[name]], [value])
            elif fmi3:
                self.fmu.setFloat64([vr[name]], [value])
            else:
                self.fmu.setReal([vr[name]], [value])
        self.fmu.exitInitializationMode()
        self.out = [vr["q1"]]
        self.t = 0.0
        self.get = self.fmu.getFloat64 if fmi3 else self.fmu.getReal

    def batch(self, n: int, what: str = "both") -> float:
        do_step, get_real, out = self.fmu.doStep, self.get, self.out
        t = self.t
        t0 = time.perf_counter()
        if what == "both":
            for _ in range(n):
                do_step(t, H)
                get_real(out)
                t += H
        elif what == "step":
            for _ in range(n):
                do_step(t, H)
                t += H
        else:
            for _ in range(n):
                get_real(out)
        wall = time.perf_counter() - t0
        self.t = t
        return wall / n

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.unzip, ignore_errors=True)


WHAT = ("both", "step", "get")


def measure(fmu_dir: Path, reps: int, baseline: Path | None = None
            ) -> dict[tuple[str, str], float]:
    """Seconds per call, min over interleaved repetitions, per (configuration, what)
    (``baseline``: a JeffcottRotor.fmu built from another tree, measured alongside)."""
    minimal = build_minimal(fmu_dir)
    c_fmu = build_c(fmu_dir)
    ours = fmu_dir / "JeffcottRotor.fmu"
    minimal3, c3 = build_minimal3(fmu_dir), build_c3(fmu_dir)
    ours3 = fmu_dir / "fmi3" / "JeffcottRotor.fmu"
    configs = {  # name: (fmu, start values, calls per batch)
        "C FMU, 1 substep": (c_fmu, {"h": H}, 2000),
        "minimal, 1 substep": (minimal, {"h": H}, 2000),
        "georotor, 1 substep": (ours, {"method": "verlet", "h": H}, 2000),
        "C FMU 3, 1 substep": (c3, {"h": H}, 2000),
        "minimal3, 1 substep": (minimal3, {"h": H}, 2000),
        "georotor 3, 1 substep": (ours3, {"method": "verlet", "h": H}, 2000),
        "georotor, 1000 substeps": (ours, {"method": "verlet", "h": H / 1000}, 2000),
        "minimal, 1000 substeps": (minimal, {"h": H / 1000}, 20),
    }
    if baseline is not None:  # (each FMU carries its own runtime: both load side by side)
        configs["baseline, 1 substep"] = (baseline, {"method": "verlet", "h": H}, 2000)
        configs["baseline, 1000 substeps"] = (baseline, {"method": "verlet", "h": H / 1000},
                                              2000)
    runners = {name: Runner(f, start, f"bench{i}")
               for i, (name, (f, start, _)) in enumerate(configs.items())}
    # the instruments, after the real instances (see layer_free_step)
    for name, r in instrument_runners(ours, runners["georotor, 1 substep"]).items():
        runners[name] = r
        configs[name] = (ours, {}, 2000)
    best = {(name, w): float("inf") for name in configs for w in WHAT}
    try:
        for r in runners.values():  # warm-up: caches, first-call costs
            r.batch(50)
        for _ in range(reps):
            for w in WHAT:
                for name, r in runners.items():
                    best[name, w] = min(best[name, w], r.batch(configs[name][2], w))
    finally:
        for r in runners.values():
            r.close()
    return best


def c_host_speed(fmu_dir: Path, reps: int, n: int = 20000
                 ) -> tuple[float, float, float, float]:
    """doStep per call of JeffcottRotor's FMI 2.0 and FMI 3.0 builds in the plain C hosts
    (tests/c_host, ``speed`` mode: the min of 7 batches of n each), and a get per call of
    Q_FMU's scalar probe_x (FMI 2.0) and array q (FMI 3.0) (``getspeed``), each run
    alternately ``reps`` / 3 times; the minimum of each (seconds): (doStep 2, doStep 3,
    getReal 2, getFloat64 of q)."""
    import fmpy

    headers = Path(fmpy.__file__).parent / "c-code"
    exe, where = {}, {}
    for v in (2, 3):
        exe[v] = fmu_dir / f"fmi{v}_host"
        subprocess.run(["gcc", "-O1", f"-I{headers}", str(ROOT / "tests" / "c_host" /
                                                            f"fmi{v}_host.c"),
                        "-o", str(exe[v]), "-ldl", "-lpthread"], check=True)
        for name in ("JeffcottRotor", Q_FMU):
            fmu = fmu_dir / ("fmi3" if v == 3 else "") / f"{name}.fmu"
            where[v, name] = fmu_dir / f"x{v}_{name}"
            fmpy.extract(str(fmu), unzipdir=str(where[v, name]))
    runs = {"step2": (2, "JeffcottRotor", ["speed"], "doStep "),
            "step3": (3, "JeffcottRotor", ["speed"], "doStep "),
            "get2": (2, Q_FMU, ["getspeed", "probe_x"], ") "),
            "getq": (3, Q_FMU, ["getspeed", "q"], ") ")}
    best = dict.fromkeys(runs, math.inf)
    for _ in range(max(1, reps // 3)):
        for key, (v, name, mode, tag) in runs.items():
            calls = n * 10 if mode[0] == "getspeed" else n  # (a get is far cheaper than a step)
            args = [str(exe[v]), mode[0], str(where[v, name]), str(calls), *mode[1:]]
            r = subprocess.run(args, check=True, capture_output=True, text=True)
            line = [ln for ln in r.stdout.splitlines() if ln.startswith("C master")][0]
            best[key] = min(best[key], float(line.rsplit(tag, 1)[1].split()[0]) * 1e-6)
    return best["step2"], best["step3"], best["get2"], best["getq"]


def in_process(reps: int, n: int = 20000) -> dict[str, float]:
    """Where a step's Python time goes, in this process (seconds per call, min over reps):
    the slave's _fmi_do_step, RotorModel.advance, its exosystem state, and its product with the
    step map (pack, numpy product, list) against a hand-unrolled scalar product of the same
    nested lists (what a scalar path would cost; it cannot reproduce BLAS's FMA rounding)."""
    import timeit

    from georotor.fmi.slaves.JeffcottRotor import JeffcottRotor

    slave = JeffcottRotor(instance_name="bench")
    slave._fmi_set("String", [slave.by_name["method"].vr], ["verlet"])
    slave._fmi_set("Real", [slave.by_name["h"].vr], [H])
    slave._fmi_enter_initialization_mode()
    slave._fmi_exit_initialization_mode()
    core = slave.core
    clock = [0.0]

    def do_step() -> None:
        t = clock[0]
        slave._fmi_do_step(t, H, True)
        clock[0] = t + H

    for _ in range(100):
        do_step()
    u, omega = core.exo_state([0.0, 0.0], 0.0, 0.0, 0.0)
    Phi = core.cache.get((H, omega))
    rows, z, xl = Phi.tolist(), core._z, core.xl
    m = len(rows[0])
    body = ", ".join(" + ".join(f"r{i}[{j}] * z{j}" for j in range(m)) for i in range(len(rows)))
    ns: dict = {}
    exec(f"def scalar({', '.join(f'r{i}' for i in range(len(rows)))}, "  # noqa: S102
         f"{', '.join(f'z{j}' for j in range(m))}):\n    return [{body}]\n", ns)
    scalar = ns["scalar"]

    def numpy_product() -> list[float]:
        core._pack(z, 0, *xl, *u)
        return core._apply(Phi, z).tolist()

    ns_min: dict = {}
    exec(MINIMAL_SOURCE, ns_min)  # noqa: S102 (the benchmark's own source, above)
    minimal = ns_min["MinimalRotor"](instance_name="bench", resources=tempfile.gettempdir())
    mclock = [0.0]

    def minimal_step() -> None:
        t = mclock[0]
        minimal.do_step(t, H)
        mclock[0] = t + H

    calls = {"Slave._fmi_do_step": do_step,
             "minimal slave's do_step": minimal_step,
             "RotorModel.advance": lambda: core.advance(H, (0.0, 0.0), 0.0, 0.0, 0.0),
             "RotorModel.exo_state": lambda: core.exo_state([0.0, 0.0], 0.0, 0.0, 0.0),
             "product, numpy (pack, dot, tolist)": numpy_product,
             "product, hand-unrolled scalar": lambda: scalar(*rows, *xl, *u)}
    return {name: min(timeit.repeat(f, number=n, repeat=reps)) / n for name, f in calls.items()}


def main(argv: list[str] | None = None) -> None:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--reps", type=int, default=15, help="interleaved repetitions")
    ap.add_argument("--fmu-dir", type=Path, default=None,
                    help="folder with a built JeffcottRotor.fmu (default: build one fresh)")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="a JeffcottRotor.fmu built from another tree, to compare with")
    args = ap.parse_args(argv)
    if shutil.which("gcc") is None:
        sys.exit("fmu_overhead.py: gcc is needed (the C FMU is compiled here)")
    with tempfile.TemporaryDirectory(prefix="georotor_bench_") as td:
        out = Path(td)
        if args.fmu_dir is None:
            import build_fmu

            build_fmu.build_all(out)
            build_fmu.build_all(out, fmi_version=3)
        else:
            (out / "fmi3").mkdir()
            for name in ("JeffcottRotor", Q_FMU):
                shutil.copy(args.fmu_dir / f"{name}.fmu", out)
                shutil.copy(args.fmu_dir / "fmi3" / f"{name}.fmu", out / "fmi3")
        best = measure(out, args.reps, args.baseline)
        c_host = c_host_speed(out, args.reps)
    print(f"\nper call through fmpy FMU2Slave (the '3' rows: FMU3Slave, getFloat64), H = {H} s, "
          f"verlet, min over {args.reps} interleaved repetitions (us)")
    print(f"{'configuration':26s} {'doStep+getReal':>15s} {'doStep':>9s} {'getReal':>9s}")
    names = sorted({n for n, _ in best}, key=list(dict.fromkeys(n for n, _ in best)).index)
    for name in names:
        print(f"{name:26s} {best[name, 'both'] * 1e6:15.2f} {best[name, 'step'] * 1e6:9.2f} "
              f"{best[name, 'get'] * 1e6:9.2f}")
    ours, minimal, c = (best[n, "both"] for n in ("georotor, 1 substep", "minimal, 1 substep",
                                                  "C FMU, 1 substep"))
    r_min, r_c = ours / minimal, ours / c
    r1000 = best["georotor, 1000 substeps", "both"] / best["minimal, 1000 substeps", "both"]
    per_sub = best["georotor, 1000 substeps", "both"] / 1000 * 1e9
    per_sub_min = best["minimal, 1000 substeps", "both"] / 1000 * 1e9
    print(f"\n1 substep, georotor / minimal: {r_min:6.3f}  (goal <= {GOAL_MINIMAL}: "
          f"{'met' if r_min <= GOAL_MINIMAL else 'NOT met'})")
    print(f"1 substep, georotor / C FMU:   {r_c:6.3f}  (goal <= {GOAL_C}: "
          f"{'met' if r_c <= GOAL_C else 'NOT met'})")
    print(f"1 substep, minimal / C FMU:    {minimal / c:6.3f}")
    print(f"1000 substeps, georotor / minimal: {r1000:6.3f}  (goal <= {GOAL_1000}: "
          f"{'met' if r1000 <= GOAL_1000 else 'NOT met'})")
    print(f"per substep at 1000:    georotor {per_sub:.1f} ns, minimal {per_sub_min:.1f} ns "
          f"(goal about 75 ns or less)")
    floor, flat = (best[n, "both"] for n in ("georotor, empty step", "georotor, layer-free"))
    print(f"bounds: the C layer with an empty Python step / C FMU: {floor / c:6.3f}; "
          f"layer-free step / minimal: {flat / minimal:6.3f}, / C FMU: {flat / c:6.3f}")
    ours3, minimal3, c3 = (best[n, "both"] for n in ("georotor 3, 1 substep",
                                                     "minimal3, 1 substep", "C FMU 3, 1 substep"))
    r3 = ours3 / minimal3
    print(f"FMI 3.0, 1 substep, georotor / minimal pythonfmu3: {r3:6.3f}  (goal <= "
          f"{GOAL_MINIMAL3}: {'met' if r3 <= GOAL_MINIMAL3 else 'NOT met'})")
    print(f"FMI 3.0, 1 substep, georotor / C FMU 3: {ours3 / c3:6.3f}; FMI 3.0 / FMI 2.0 "
          f"georotor through fmpy: {ours3 / ours:6.3f}")
    s2, s3, g2, gq = c_host
    print(f"plain C host, JeffcottRotor doStep: FMI 2.0 {s2 * 1e6:.3f} us, FMI 3.0 "
          f"{s3 * 1e6:.3f} us, ratio {s3 / s2:6.3f}  (goal <= {GOAL_C_HOST3}: "
          f"{'met' if s3 / s2 <= GOAL_C_HOST3 else 'NOT met'})")
    rq = gq / (2 * g2)
    print(f"plain C host, {Q_FMU}: fmi3GetFloat64(q, 136 values) {gq * 1e9:.1f} ns, "
          f"fmi2GetReal(probe_x) {g2 * 1e9:.1f} ns; q / two getReal: {rq:6.3f}  (goal <= "
          f"{GOAL_Q}: {'met' if rq <= GOAL_Q else 'NOT met'})")
    if args.baseline is not None:
        for n in ("1 substep", "1000 substeps"):
            ratio = best[f"georotor, {n}", "both"] / best[f"baseline, {n}", "both"]
            print(f"against the baseline, {n}: {ratio:.3f}")
    print("\nin-process, JeffcottRotor (verlet, h = H), where a step's Python time goes (us):")
    for name, sec in in_process(args.reps).items():
        print(f"  {name:36s} {sec * 1e6:6.2f}")


if __name__ == "__main__":
    main()
