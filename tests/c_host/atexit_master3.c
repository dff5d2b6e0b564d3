/* atexit_master3.c: atexit_master.c for FMI 3.0 (tests/test_fmu_hosts3.py): a C master loaded
 * into a Python process with ctypes opens an FMI 3.0 FMU and leaves it open; a C atexit handler
 * (it runs after Python's Py_FinalizeEx, like C++ static destructors) then calls fmi3DoStep,
 * fmi3Terminate and fmi3FreeInstance. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"

static fmi3DoStepTYPE *doStep;
static fmi3TerminateTYPE *terminate_;
static fmi3FreeInstanceTYPE *freeInstance;
static fmi3Instance comp;

static void logger(fmi3InstanceEnvironment e, fmi3Status s, fmi3String c, fmi3String m)
{
    printf("C logger %d: %s\n", (int)s, m);
}

static fmi3Status step(double t)
{
    fmi3Boolean ev, term, early;
    double last;
    return doStep(comp, t, 0.1, fmi3False, &ev, &term, &early, &last);
}

static void at_exit(void)
{
    printf("atexit (after Py_FinalizeEx): doStep -> "); fflush(stdout);
    printf("%d\n", (int)step(0.1)); fflush(stdout);
    printf("atexit: terminate -> "); fflush(stdout);
    printf("%d\n", (int)terminate_(comp)); fflush(stdout);
    printf("atexit: freeInstance ... "); fflush(stdout);
    freeInstance(comp);
    printf("returned\n"); fflush(stdout);
}

int open_and_leave(const char *binary, const char *resources, const char *token)
{
    void *lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen: %s\n", dlerror()); return 1; }
    fmi3InstantiateCoSimulationTYPE *inst =
        (fmi3InstantiateCoSimulationTYPE *)dlsym(lib, "fmi3InstantiateCoSimulation");
    fmi3EnterInitializationModeTYPE *enter =
        (fmi3EnterInitializationModeTYPE *)dlsym(lib, "fmi3EnterInitializationMode");
    fmi3ExitInitializationModeTYPE *exit_ =
        (fmi3ExitInitializationModeTYPE *)dlsym(lib, "fmi3ExitInitializationMode");
    doStep = (fmi3DoStepTYPE *)dlsym(lib, "fmi3DoStep");
    terminate_ = (fmi3TerminateTYPE *)dlsym(lib, "fmi3Terminate");
    freeInstance = (fmi3FreeInstanceTYPE *)dlsym(lib, "fmi3FreeInstance");
    comp = inst("leftopen", token, resources, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0,
                NULL, logger, NULL);
    if (!comp) { printf("instantiate failed\n"); return 1; }
    enter(comp, fmi3False, 0, 0, fmi3False, 0);
    exit_(comp);
    printf("doStep in Python's lifetime -> %d\n", (int)step(0.0));
    atexit(at_exit);
    return 0;
}
