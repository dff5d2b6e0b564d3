/*
 * fmi3_loader.c: binaries/x86_64-linux/<Model>.so of a georotor FMI 3.0 FMU: the FMI 3.0 twin of
 * fmi2_loader.c (which tells what a loader does and why), with the same search for a Python
 * (georotor_loader.h). No Python symbols, no DT_NEEDED on libpython: any host can dlopen it. At
 * the first fmi3InstantiateCoSimulation it checks the instantiation token (before any Python),
 * makes sure a suitable CPython runs in the process, dlopens the FMI layer
 * (resources/georotor_layer.so: georotor_core.c with fmi3_python.c) and forwards every call to
 * it through one function table (georotor_fmi3.h). Model exchange and scheduled execution are
 * refused here, with a message.
 */
#define _GNU_SOURCE
#include "georotor_loader.h"
#include "georotor_fmi3.h"

static const GeorotorLayer3 *L = NULL; /* the layer's table, once loaded */

typedef struct { fmi3InstanceEnvironment env; fmi3LogMessageCallback log; } Logger;

static void say(const void *ctx, const char *name, int error, const char *msg)
{
    const Logger *l = (const Logger *)ctx;
    if (l && l->log) l->log(l->env, error ? fmi3Error : fmi3OK, error ? "logStatusError" : "logAll", msg);
    else fprintf(stderr, "%s: %s\n", name, msg);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    const char *name = instanceName ? instanceName : "";
    Logger lg = {instanceEnvironment, logMessage};
    if (resourcePath == NULL || resourcePath[0] == 0) {
        say(&lg, name, 1, "fmi3InstantiateCoSimulation: resourcePath is missing");
        return NULL;
    }
    size_t n = strlen(resourcePath);
    char *res = (char *)malloc(n + 1);
    if (!res) return NULL;
    memcpy(res, resourcePath, n + 1);
    while (n > 1 && res[n - 1] == '/') res[--n] = 0; /* FMI 3.0: resourcePath ends with '/' */
    const GeorotorLayer3 *layer = (const GeorotorLayer3 *)gr_load_layer(
        "fmi3InstantiateCoSimulation", name, res, resourcePath, instantiationToken,
        "georotor_fmi3_layer_v1", say, &lg, "resourcePath", "instantiationToken");
    fmi3Instance comp = NULL;
    if (layer) {
        L = layer;
        comp = L->InstantiateCoSimulation(instanceName, instantiationToken, resourcePath, visible,
                                          loggingOn, eventModeUsed, earlyReturnAllowed,
                                          requiredIntermediateVariables,
                                          nRequiredIntermediateVariables, instanceEnvironment,
                                          logMessage, intermediateUpdate);
    }
    free(res);
    return comp;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    Logger lg = {instanceEnvironment, logMessage};
    say(&lg, instanceName ? instanceName : "", 1,
        "fmi3InstantiateModelExchange: this FMU supports co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    Logger lg = {instanceEnvironment, logMessage};
    say(&lg, instanceName ? instanceName : "", 1,
        "fmi3InstantiateScheduledExecution: this FMU supports co-simulation only");
    return NULL;
}

/* ---- everything else: forwarded (no layer yet means no instance: any pointer is foreign) -- */
const char *fmi3GetVersion(void) { return fmi3Version; }

#define NOLAYER(where)                                                                        \
    fprintf(stderr, "georotor FMU: %s called before any fmi3InstantiateCoSimulation "          \
            "succeeded (the instance pointer cannot be valid)\n", where)

void fmi3FreeInstance(fmi3Instance c)
{
    if (L) L->FreeInstance(c);
    else if (c) NOLAYER("fmi3FreeInstance");
}

#define FWD(f, params, args)                                                                  \
    fmi3Status fmi3##f params                                                                 \
    {                                                                                         \
        if (L) return L->f args;                                                              \
        NOLAYER("fmi3" #f);                                                                   \
        return fmi3Error;                                                                     \
    }
#define FWD4(f, params, args, why) FWD(f, params, args)

GEOROTOR_FMI3_SUPPORTED_SIGNATURES(FWD)
GEOROTOR_FMI3_NO_VARIABLES(FWD4)
GEOROTOR_FMI3_UNSUPPORTED(FWD4)
