/* atexit_master.c: a C master loaded into a Python process with ctypes, as the C++ cores of
 * OMSimulator's and libcosim's Python packages are (tests/test_fmu_hosts.py). It opens an FMU
 * and leaves it open; a C atexit handler (it runs after Python's Py_FinalizeEx, like C++ static
 * destructors) then calls fmi2DoStep, fmi2Terminate and fmi2FreeInstance. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

static fmi2DoStepTYPE *doStep;
static fmi2TerminateTYPE *terminate_;
static fmi2FreeInstanceTYPE *freeInstance;
static fmi2Component comp;

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...)
{
    printf("C logger %d: %s\n", (int)s, m);
}
static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};

static void at_exit(void)
{
    printf("atexit (after Py_FinalizeEx): doStep -> "); fflush(stdout);
    printf("%d\n", (int)doStep(comp, 0.1, 0.1, fmi2False)); fflush(stdout);
    printf("atexit: terminate -> "); fflush(stdout);
    printf("%d\n", (int)terminate_(comp)); fflush(stdout);
    printf("atexit: freeInstance ... "); fflush(stdout);
    freeInstance(comp);
    printf("returned\n"); fflush(stdout);
}

int open_and_leave(const char *binary, const char *uri, const char *guid)
{
    void *lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen: %s\n", dlerror()); return 1; }
    fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)dlsym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_ = (fmi2ExitInitializationModeTYPE *)dlsym(lib, "fmi2ExitInitializationMode");
    doStep = (fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep");
    terminate_ = (fmi2TerminateTYPE *)dlsym(lib, "fmi2Terminate");
    freeInstance = (fmi2FreeInstanceTYPE *)dlsym(lib, "fmi2FreeInstance");
    comp = inst("leftopen", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
    if (!comp) { printf("instantiate failed\n"); return 1; }
    setup(comp, fmi2False, 0, 0, fmi2False, 0);
    enter(comp);
    exit_(comp);
    printf("doStep in Python's lifetime -> %d\n", (int)doStep(comp, 0.0, 0.1, fmi2False));
    atexit(at_exit);
    return 0;
}
