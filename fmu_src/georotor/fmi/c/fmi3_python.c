/*
 * fmi3_python.c: the FMI 3.0 co-simulation entry layer of a georotor FMU: fmi3Functions over the
 * shared core (georotor_core.c, the same as FMI 2.0's), built with it into
 * resources/georotor_layer.so of an FMI 3.0 FMU and reached through the loader (fmi3_loader.c,
 * binaries/x86_64-linux/<Model>.so) by one function table. Only FMI 3.0's signatures, types and
 * names are here; what a call does is the core's (and the Python slave's, georotor.fmi.Slave,
 * which names FMI 3.0's calls and states in its messages after Slave._fmi_use_version(3)).
 *
 * FMI 3.0 against FMI 2.0, as this FMU meets it:
 *  - fmi3EnterInitializationMode carries FMI 2.0's fmi2SetupExperiment: both are done, in that
 *    order (the Python slave's same two calls);
 *  - Float64/Int32/Boolean/String are FMI 2.0's Real/Integer/Boolean/String; fmi3Boolean is a
 *    C bool (fmi2Boolean an int): converted here. nValues counts array elements (FMI 3.0):
 *    the Float64 array outputs (Slave.array_output, FMI 3.0 only) are served by the slave,
 *    which flattens them; every other variable is a scalar, one value a reference;
 *  - fmi3DoStep's extra results: no event handling is ever needed, no request to terminate;
 *    earlyReturn is the slave's flag (a control byte: the step ended before its end, at an
 *    event the model announces, Slave.might_return_early), only where the master allowed it
 *    at instantiation (earlyReturnAllowed: the other control byte, which the slave reads);
 *    lastSuccessfulTime is the slave's time after the call (the end of the step, where it
 *    returned early, or the time it had if the step was refused);
 *  - no event mode, no clocks, no intermediate update (a step is one atomic map of the core):
 *    instantiation with eventModeUsed or required intermediate variables is refused with a
 *    message.
 */
#include "georotor_core.h"
#include "georotor_fmi3.h"

#define EXPORT __attribute__((visibility("default")))

static const GrNames N = {
    3, fmi3Fatal, "fmi3Error", "fmi3InstantiateCoSimulation", "fmi3FreeInstance", "fmi3Reset",
    "fmi3Get", "fmi3Set", "fmi3Get: valueReferences or values is NULL",
    "fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState", "fmi3DeserializeFMUState", "FMUState",
};

#define ENTER(where) GR_ENTER(&N, where)
#define LEAVE GR_LEAVE

static void emit(const Component *c, int status, const char *category, const char *msg)
{
    ((fmi3LogMessageCallback)c->log_fn)((fmi3InstanceEnvironment)c->log_env, (fmi3Status)status,
                                        category, msg);
}

static void say(fmi3InstanceEnvironment env, fmi3LogMessageCallback log, const char *msg)
{
    if (log) log(env, fmi3Error, "logStatusError", msg);
}

static fmi3Instance InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    /* the loader checked: resources, the instantiation token, a live interpreter */
    if (!gr_py_alive()) return NULL;
    if (eventModeUsed) {
        say(instanceEnvironment, logMessage, "fmi3InstantiateCoSimulation: eventModeUsed is "
            "true, but this FMU has no event mode (hasEventMode=false)");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        say(instanceEnvironment, logMessage, "fmi3InstantiateCoSimulation: requiredIntermediate"
            "Variables given, but no variable of this FMU has intermediateUpdate=true "
            "(providesIntermediateUpdate=false)");
        return NULL;
    }
    size_t n = strlen(resourcePath);
    char *res = (char *)malloc(n + 1);
    if (!res) return NULL;
    memcpy(res, resourcePath, n + 1);
    while (n > 1 && res[n - 1] == '/') res[--n] = 0; /* resourcePath ends with '/' */
    Component *c = gr_instantiate(&N, instanceName, instantiationToken, res, visible, loggingOn,
                                  emit, instanceEnvironment, (void (*)(void))logMessage);
    free(res);
    if (c != NULL && c->ctl != NULL) c->ctl[CTL_EARLY_RETURN_ALLOWED] = earlyReturnAllowed ? 1 : 0;
    return (fmi3Instance)c;
}

static void FreeInstance(fmi3Instance comp) { gr_free_instance(comp, &N); }

static fmi3Status SetDebugLogging(fmi3Instance comp, fmi3Boolean loggingOn, size_t nCategories,
                                  const fmi3String categories[])
{
    ENTER("fmi3SetDebugLogging")
    st_ = gr_set_debug_logging(c, loggingOn, nCategories, categories);
    LEAVE
}

static fmi3Status EnterInitializationMode(fmi3Instance comp, fmi3Boolean toleranceDefined,
                                          fmi3Float64 tolerance, fmi3Float64 startTime,
                                          fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    const char *where = "fmi3EnterInitializationMode";
    ENTER(where)
    /* the same legal states (sequence.py): the second call cannot be refused after the first
     * was accepted */
    st_ = gr_status_of(c, PyObject_CallMethod(c->slave, "_fmi_setup_experiment", "(idd id)",
                                              (int)toleranceDefined, tolerance, startTime,
                                              (int)stopTimeDefined, stopTime), where);
    if (st_ <= GR_WARNING) {
        int st2 = gr_call0(c, "_fmi_enter_initialization_mode", where);
        if (st2 > st_) st_ = st2;
    }
    LEAVE
}

#define SIMPLE(fname, pyname)                                                              \
    static fmi3Status fname(fmi3Instance comp)                                             \
    {                                                                                      \
        ENTER("fmi3" #fname)                                                               \
        st_ = gr_call0(c, pyname, "fmi3" #fname);                                          \
        LEAVE                                                                              \
    }

SIMPLE(ExitInitializationMode, "_fmi_exit_initialization_mode")
SIMPLE(Terminate, "_fmi_terminate")
SIMPLE(Reset, "_fmi_reset")

/* ---- getters and setters -------------------------------------------------------------- */
/* every variable is a scalar: one value per value reference */
#define SCALARS_ONLY(where)                                                                \
    if (nValues != nvr) {                                                                  \
        ENTER(where)                                                                       \
        char buf_[300];                                                                    \
        snprintf(buf_, sizeof buf_, "%s: nValues is %zu, but the %zu variables referenced "  \
                 "have %zu values (every variable of this FMU is a scalar)", where, nValues, \
                 nvr, nvr);                                                                \
        gr_log(c, GR_ERROR, "logStatusError", buf_);                                       \
        LEAVE                                                                              \
    }

#define AS_IS(x) (x)
#define AS_BOOL(x) ((x) != 0)

/* fmi3GetFloat64/Int32/Boolean: the fast path, else slave._fmi_get converted by conv */
#define GETTER(fname, ctype, kind, KCHAR, SRC, FAST_CONV, conv)                             \
    static fmi3Status fname(fmi3Instance comp, const fmi3ValueReference vr[], size_t nvr,   \
                            ctype value[], size_t nValues)                                 \
    {                                                                                      \
        const char *where = "fmi3" #fname;                                                 \
        SCALARS_ONLY(where)                                                                \
        GR_FAST_GET(&N, KCHAR, SRC, FAST_CONV)                                             \
        ENTER(where)                                                                       \
        PyObject *vals = gr_call_get(c, kind, vr, nvr, &st_);                              \
        if (vals) {                                                                        \
            for (size_t i = 0; i < nvr; i++)                                               \
                value[i] = (ctype)conv(PyList_GetItem(vals, (Py_ssize_t)i));               \
            if (PyErr_Occurred()) st_ = gr_py_error(c, where);                             \
            Py_DECREF(vals);                                                               \
        }                                                                                  \
        LEAVE                                                                              \
    }

/* The fast path of a get with array outputs: every vr a fresh scalar Real or a fresh array,
 * their values exactly nValues; no Python, no GIL (as GR_FAST_GET). 1: served. */
static int gr_fast_get_arrays(void *comp, const fmi3ValueReference vr[], size_t nvr,
                              fmi3Float64 value[], size_t nValues)
{
    Component *fc = gr_checked(comp, "fmi3GetFloat64", &N);
    if (fc == NULL || vr == NULL || value == NULL || !fc->flags || fc->n_arr == 0
        || !gr_py_alive())
        return 0;
    /* one pass, checking and copying: a refusal leaves values written in part, which the
     * slow path then writes whole (or, on an error, leaves undefined, as FMI 3.0 allows) */
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        uint32_t v = vr[i];
        if (v < fc->nvars) {
            if (fc->kinds[v] != 'R' || !(fc->flags[v] & F_FRESH) || k >= nValues) return 0;
            value[k++] = fc->reals[v];
            continue;
        }
        size_t a = 0;
        while (a < fc->n_arr && fc->arr_vr[a] != v) a++;
        if (a == fc->n_arr || !fc->arr_fresh[a][0] || fc->arr_len[a] > nValues - k) return 0;
        memcpy(value + k, fc->arr_ptr[a], fc->arr_len[a] * sizeof(double));
        k += fc->arr_len[a];
    }
    if (k != nValues) return 0;
    return 1;
}

/* fmi3GetFloat64: scalars (the fast path, else the slave) and the FMI 3.0 array outputs
 * (Slave.array_output; nValues counts their elements: the slave's answer, checked against it) */
static fmi3Status GetFloat64(fmi3Instance comp, const fmi3ValueReference vr[], size_t nvr,
                             fmi3Float64 value[], size_t nValues)
{
    const char *where = "fmi3GetFloat64";
    if (nValues == nvr) {
        GR_FAST_GET(&N, 'R', reals, AS_IS)
    } else if (gr_fast_get_arrays(comp, vr, nvr, value, nValues)) {
        return fmi3OK;
    }
    ENTER(where)
    if ((nvr > 0 || nValues > 0) && (vr == NULL || value == NULL)) {
        gr_log(c, GR_ERROR, "logStatusError", N.get_null);
    } else {
        PyObject *vals = gr_call_get_n(c, 0, vr, nvr, nValues, &st_, where);
        if (vals) {
            for (size_t i = 0; i < nValues; i++)
                value[i] = PyFloat_AsDouble(PyList_GetItem(vals, (Py_ssize_t)i));
            if (PyErr_Occurred()) st_ = gr_py_error(c, where);
            Py_DECREF(vals);
        }
    }
    LEAVE
}

GETTER(GetInt32, fmi3Int32, 1, 'I', ints, AS_IS, PyLong_AsLong)
GETTER(GetBoolean, fmi3Boolean, 2, 'B', ints, AS_BOOL, gr_py_as_boolean)

static fmi3Status GetString(fmi3Instance comp, const fmi3ValueReference vr[], size_t nvr,
                            fmi3String value[], size_t nValues)
{
    const char *where = "fmi3GetString";
    SCALARS_ONLY(where)
    ENTER(where)
    if (nvr > 0 && (vr == NULL || value == NULL))
        gr_log(c, GR_ERROR, "logStatusError", "fmi3GetString: valueReferences or values is NULL");
    else
        st_ = gr_get_strings(c, vr, nvr, value, where);
    LEAVE
}

#define FINITE(x) isfinite(x)
#define ANY(x) 1

/* fmi3SetFloat64/Int32/Boolean: the fast path, else the values as Python objects made by conv */
#define SETTER(fname, ctype, kind, KCHAR, DST, OK_VALUE, conv)                              \
    static fmi3Status fname(fmi3Instance comp, const fmi3ValueReference vr[], size_t nvr,   \
                            const ctype value[], size_t nValues)                           \
    {                                                                                      \
        const char *where = "fmi3" #fname;                                                 \
        SCALARS_ONLY(where)                                                                \
        GR_FAST_SET(&N, KCHAR, DST, OK_VALUE)                                              \
        ENTER(where)                                                                       \
        if (nvr > 0 && (vr == NULL || value == NULL)) {                                    \
            gr_log(c, GR_ERROR, "logStatusError",                                          \
                   "fmi3" #fname ": valueReferences or values is NULL");                   \
        } else {                                                                           \
            PyObject *vals = PyList_New((Py_ssize_t)nvr);                                  \
            for (size_t i = 0; vals && i < nvr; i++)                                       \
                PyList_SetItem(vals, (Py_ssize_t)i, conv(value[i]));                       \
            st_ = gr_call_set(c, kind, vr, nvr, vals);                                     \
        }                                                                                  \
        LEAVE                                                                              \
    }

/* fmi3SetFloat64: the fast path, else the slave (which refuses the array outputs and a count
 * of values that is not one a reference) */
static fmi3Status SetFloat64(fmi3Instance comp, const fmi3ValueReference vr[], size_t nvr,
                             const fmi3Float64 value[], size_t nValues)
{
    const char *where = "fmi3SetFloat64";
    if (nValues == nvr) {
        GR_FAST_SET(&N, 'R', reals, FINITE)
    }
    ENTER(where)
    if ((nvr > 0 || nValues > 0) && (vr == NULL || value == NULL)) {
        gr_log(c, GR_ERROR, "logStatusError", "fmi3SetFloat64: valueReferences or values is NULL");
    } else {
        PyObject *vals = PyList_New((Py_ssize_t)nValues);
        for (size_t i = 0; vals && i < nValues; i++)
            PyList_SetItem(vals, (Py_ssize_t)i, PyFloat_FromDouble(value[i]));
        st_ = gr_call_set(c, 0, vr, nvr, vals);
    }
    LEAVE
}

SETTER(SetInt32, fmi3Int32, 1, 'I', ints, ANY, PyLong_FromLong)
SETTER(SetBoolean, fmi3Boolean, 2, 'B', ints, ANY, PyBool_FromLong)

static fmi3Status SetString(fmi3Instance comp, const fmi3ValueReference vr[], size_t nvr,
                            const fmi3String value[], size_t nValues)
{
    const char *where = "fmi3SetString";
    SCALARS_ONLY(where)
    ENTER(where)
    if (nvr > 0 && (vr == NULL || value == NULL))
        gr_log(c, GR_ERROR, "logStatusError", "fmi3SetString: valueReferences or values is NULL");
    else
        st_ = gr_set_strings(c, vr, nvr, value);
    LEAVE
}

/* ---- FMU state ----------------------------------------------------------------------- */
static fmi3Status GetFMUState(fmi3Instance comp, fmi3FMUState *state)
{
    ENTER("fmi3GetFMUState")
    st_ = gr_get_state(c, state);
    LEAVE
}

static fmi3Status SetFMUState(fmi3Instance comp, fmi3FMUState state)
{
    ENTER("fmi3SetFMUState")
    st_ = gr_set_state(c, state);
    LEAVE
}

static fmi3Status FreeFMUState(fmi3Instance comp, fmi3FMUState *state)
{
    ENTER("fmi3FreeFMUState")
    st_ = gr_free_state(c, state);
    LEAVE
}

static fmi3Status SerializedFMUStateSize(fmi3Instance comp, fmi3FMUState state, size_t *size)
{
    ENTER("fmi3SerializedFMUStateSize")
    st_ = gr_state_size(c, state, size);
    LEAVE
}

static fmi3Status SerializeFMUState(fmi3Instance comp, fmi3FMUState state, fmi3Byte bytes[],
                                    size_t size)
{
    ENTER("fmi3SerializeFMUState")
    st_ = gr_serialize(c, state, (char *)bytes, size);
    LEAVE
}

static fmi3Status DeserializeFMUState(fmi3Instance comp, const fmi3Byte serializedState[],
                                      size_t size, fmi3FMUState *state)
{
    ENTER("fmi3DeserializeFMUState")
    st_ = gr_deserialize(c, (const char *)serializedState, size, state);
    LEAVE
}

/* ---- stepping ------------------------------------------------------------------------ */
static fmi3Status DoStep(fmi3Instance comp, fmi3Float64 currentCommunicationPoint,
                         fmi3Float64 communicationStepSize,
                         fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                         fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                         fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    ENTER("fmi3DoStep")
    st_ = gr_do_step(c, currentCommunicationPoint, communicationStepSize,
                     noSetFMUStatePriorToCurrentPoint, "fmi3DoStep");
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn)
        *earlyReturn = (st_ <= GR_WARNING && c->ctl != NULL && c->ctl[CTL_RETURNED_EARLY])
                           ? fmi3True : fmi3False;
    if (lastSuccessfulTime) {
        PyObject *t = PyObject_GetAttr(c->slave, c->time_name);
        double d = t ? PyFloat_AsDouble(t) : -1.0;
        Py_XDECREF(t);
        if (PyErr_Occurred()) {
            st_ = gr_py_error(c, "fmi3DoStep (lastSuccessfulTime)");
        } else {
            *lastSuccessfulTime = d;
        }
    }
    LEAVE
}

/* ---- types no variable has; what the FMU does not do ------------------------------------ */
#define NO_VARIABLES(f, params, args, type)                                                 \
    static fmi3Status f params                                                             \
    {                                                                                      \
        void *comp = instance;                                                             \
        ENTER("fmi3" #f)                                                                   \
        if (nValueReferences == 0) {                                                       \
            st_ = GR_OK;                                                                   \
        } else {                                                                           \
            char buf_[200];                                                                \
            snprintf(buf_, sizeof buf_, "fmi3" #f ": this FMU has no " type " variables "   \
                     "(valueReference %u)", (unsigned)valueReferences[0]);                 \
            gr_log(c, GR_ERROR, "logStatusError", buf_);                                   \
        }                                                                                  \
        LEAVE                                                                              \
    }

#define UNSUPPORTED(f, params, args, why)                                                   \
    static fmi3Status f params                                                             \
    {                                                                                      \
        void *comp = instance;                                                             \
        ENTER("fmi3" #f)                                                                   \
        gr_log(c, GR_ERROR, "logStatusError", "fmi3" #f " is not supported: " why);        \
        LEAVE                                                                              \
    }

GEOROTOR_FMI3_NO_VARIABLES(NO_VARIABLES)
GEOROTOR_FMI3_UNSUPPORTED(UNSUPPORTED)

/* ---- the one exported symbol ----------------------------------------------------------- */
static const GeorotorLayer3 table = {
    .abi = GEOROTOR_LAYER_ABI,
    .InstantiateCoSimulation = InstantiateCoSimulation,
    .FreeInstance = FreeInstance,
#define GR_INIT(f) .f = f,
#define GR_INIT4(f, params, args, why) .f = f,
    GEOROTOR_FMI3_SUPPORTED(GR_INIT)
    GEOROTOR_FMI3_NO_VARIABLES(GR_INIT4)
    GEOROTOR_FMI3_UNSUPPORTED(GR_INIT4)
#undef GR_INIT
#undef GR_INIT4
};

EXPORT const GeorotorLayer3 *georotor_fmi3_layer_v1(const GeorotorHostInfo *info)
{
    if (info == NULL || info->abi != GEOROTOR_LAYER_ABI) return NULL;
    gr_layer_init(info);
    return &table;
}
