/* A minimal non-Python FMI 2.0 co-simulation master, for tests/test_fmu_c_host.py: loads an
 * FMU's binary with dlopen (Python comes from LD_PRELOAD), steps it and prints what it reads.
 * usage: fmi2_host BINARY RESOURCE_URI GUID N_STEPS H VR_OUT VR_BAD */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    va_start(ap, message);
    printf("LOG %d %s: ", (int)status, category ? category : "");
    vprintf(message, ap);
    printf("\n");
    va_end(ap);
}

#define GET(T, name) T *name = (T *)dlsym(lib, #name); if (!name) { printf("no %s\n", #name); return 2; }

int main(int argc, char **argv)
{
    if (argc != 8) { printf("usage\n"); return 2; }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen: %s\n", dlerror()); return 2; }
    GET(fmi2InstantiateTYPE, fmi2Instantiate)
    GET(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    GET(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    GET(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    GET(fmi2DoStepTYPE, fmi2DoStep)
    GET(fmi2GetRealTYPE, fmi2GetReal)
    GET(fmi2SetRealTYPE, fmi2SetReal)
    GET(fmi2TerminateTYPE, fmi2Terminate)
    GET(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[3], argv[2], &cb,
                                      fmi2False, fmi2False);
    if (!c) { printf("instantiate failed\n"); return 1; }
    int n = atoi(argv[4]);
    double H = atof(argv[5]);
    fmi2ValueReference out = (fmi2ValueReference)atoi(argv[6]);
    fmi2ValueReference bad = (fmi2ValueReference)atoi(argv[7]);
    double minus_one = -1.0;
    printf("setReal bad -> %d\n", (int)fmi2SetReal(c, &bad, 1, &minus_one));
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return 1;
    if (fmi2EnterInitializationMode(c) != fmi2OK) return 1;
    if (fmi2ExitInitializationMode(c) != fmi2OK) return 1;
    printf("doStep H=0 -> %d\n", (int)fmi2DoStep(c, 0.0, 0.0, fmi2True));
    for (int k = 0; k < n; k++) {
        if (fmi2DoStep(c, k * H, H, fmi2True) != fmi2OK) { printf("doStep failed\n"); return 1; }
        double y;
        fmi2GetReal(c, &out, 1, &y);
        printf("OUT %.17g\n", y);
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    printf("DONE\n");
    return 0;
}
