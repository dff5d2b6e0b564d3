/*
 * fmi2_loader.c: binaries/linux64/<Model>.so of a georotor FMU.
 *
 * This binary has NO Python symbols and no DT_NEEDED on libpython (build_fmu.py checks both),
 * so any host can dlopen it (RTLD_LOCAL or not). At the first fmi2Instantiate it checks the
 * GUID (before any Python), makes sure a suitable CPython runs in the process, then dlopens
 * the real FMI layer (resources/georotor_layer.so, built from fmi2_python.c with the CPython
 * limited API, whose Python symbols bind to that interpreter) and forwards every call to it
 * through one function table.
 *
 * Which Python, in this order:
 *   1. A Python already running in the process (fmpy, libcosimpy, ecospy in-process ...): used
 *      as it is, whatever its version (the layer uses the stable ABI); never a second one,
 *      never finalized.
 *   2. A libpython already loaded but not started (e.g. LD_PRELOAD): started if it is the same
 *      file as the one chosen below, refused (clear message) if it is a different one.
 *   3. Otherwise the interpreter recorded at build time in resources/georotor_python.cfg, or
 *      the one GEOROTOR_PYTHON=/path/to/python names (asked for its facts with
 *      `python -I resources/georotor_python_facts.py`): its libpython is dlopened
 *      RTLD_NOW | RTLD_GLOBAL (extension modules such as numpy's need its symbols in the global
 *      scope) and started with an isolated PyConfig: home, program_name, executable, prefixes
 *      and module_search_paths set explicitly; PATH and PYTHON* are not read
 *      (GEOROTOR_PYTHON_USE_ENVIRONMENT=1 lets PYTHON* in); no signal handlers (the host keeps
 *      its Ctrl-C). It is never finalized: other instances may still use it, and finalizing
 *      from a library destructor races with the host's own exit.
 * When nothing works, fmi2Instantiate returns NULL and logs every attempt and how to fix it.
 *
 * The loader is compiled against the build Python's full headers only for the PyConfig and
 * PyStatus types; every Python function it calls is looked up with dlsym, and PyConfig is used
 * only after Py_GetVersion() showed the same major.minor as those headers.
 */
#define _GNU_SOURCE
#include "georotor_loader.h"
#include "georotor_fmi2.h"

static const GeorotorLayer *L = NULL; /* the layer's table, once loaded */

static void say(const fmi2CallbackFunctions *cb, const char *name, fmi2Status st,
                const char *msg)
{
    if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, st,
                                     st >= fmi2Error ? "logStatusError" : "logAll", "%s", msg);
    else fprintf(stderr, "%s: %s\n", name, msg);
}


static void say_cb(const void *ctx, const char *name, int error, const char *msg)
{
    say((const fmi2CallbackFunctions *)ctx, name, error ? fmi2Error : fmi2OK, msg);
}

/* ---- fmi2Instantiate --------------------------------------------------------------- */
fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    const char *name = instanceName ? instanceName : "";
    if (functions == NULL) return NULL;
    if (fmuType != fmi2CoSimulation) {
        say(functions, name, fmi2Error, "fmi2Instantiate: this FMU supports co-simulation only");
        return NULL;
    }
    if (fmuResourceLocation == NULL || fmuResourceLocation[0] == 0) {
        say(functions, name, fmi2Error, "fmi2Instantiate: fmuResourceLocation is missing");
        return NULL;
    }
    char *res = gr_uri_to_path(fmuResourceLocation);
    if (!res) return NULL;
    const GeorotorLayer *layer = (const GeorotorLayer *)gr_load_layer(
        "fmi2Instantiate", name, res, fmuResourceLocation, fmuGUID, "georotor_fmi2_layer_v1",
        say_cb, functions, "fmuResourceLocation", "GUID");
    fmi2Component comp = NULL;
    if (layer) {
        L = layer;
        comp = L->Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions,
                              visible, loggingOn);
    }
    free(res);
    return comp;
}

/* ---- everything else: forwarded (no layer yet means no instance: any pointer is foreign) -- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

#define NOLAYER(where)                                                                        \
    fprintf(stderr, "georotor FMU: %s called before any fmi2Instantiate succeeded (the "      \
            "instance pointer cannot be valid)\n", where)

void fmi2FreeInstance(fmi2Component c)
{
    if (L) L->FreeInstance(c);
    else if (c) NOLAYER("fmi2FreeInstance");
}

#define FWD(f, params, args)                                                                  \
    fmi2Status fmi2##f params                                                                 \
    {                                                                                         \
        if (L) return L->f args;                                                              \
        NOLAYER("fmi2" #f);                                                                   \
        return fmi2Error;                                                                     \
    }

typedef const fmi2ValueReference *VRS;
FWD(SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]), (c, on, n, cat))
FWD(SetupExperiment, (fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real d, fmi2Boolean e, fmi2Real f), (c, a, b, d, e, f))
FWD(EnterInitializationMode, (fmi2Component c), (c))
FWD(ExitInitializationMode, (fmi2Component c), (c))
FWD(Terminate, (fmi2Component c), (c))
FWD(Reset, (fmi2Component c), (c))
FWD(GetReal, (fmi2Component c, VRS vr, size_t n, fmi2Real v[]), (c, vr, n, v))
FWD(GetInteger, (fmi2Component c, VRS vr, size_t n, fmi2Integer v[]), (c, vr, n, v))
FWD(GetBoolean, (fmi2Component c, VRS vr, size_t n, fmi2Boolean v[]), (c, vr, n, v))
FWD(GetString, (fmi2Component c, VRS vr, size_t n, fmi2String v[]), (c, vr, n, v))
FWD(SetReal, (fmi2Component c, VRS vr, size_t n, const fmi2Real v[]), (c, vr, n, v))
FWD(SetInteger, (fmi2Component c, VRS vr, size_t n, const fmi2Integer v[]), (c, vr, n, v))
FWD(SetBoolean, (fmi2Component c, VRS vr, size_t n, const fmi2Boolean v[]), (c, vr, n, v))
FWD(SetString, (fmi2Component c, VRS vr, size_t n, const fmi2String v[]), (c, vr, n, v))
FWD(GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FWD(SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
FWD(FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FWD(SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *n), (c, s, n))
FWD(SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n), (c, s, b, n))
FWD(DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s), (c, b, n, s))
FWD(GetDirectionalDerivative, (fmi2Component c, VRS a, size_t b, VRS d, size_t e, const fmi2Real f[], fmi2Real g[]), (c, a, b, d, e, f, g))
FWD(SetRealInputDerivatives, (fmi2Component c, VRS a, size_t b, const fmi2Integer d[], const fmi2Real e[]), (c, a, b, d, e))
FWD(GetRealOutputDerivatives, (fmi2Component c, VRS a, size_t b, const fmi2Integer d[], fmi2Real e[]), (c, a, b, d, e))
FWD(DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nsp), (c, t, h, nsp))
FWD(CancelStep, (fmi2Component c), (c))
FWD(GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *v), (c, s, v))
FWD(GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real *v), (c, s, v))
FWD(GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *v), (c, s, v))
FWD(GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v), (c, s, v))
FWD(GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *v), (c, s, v))

