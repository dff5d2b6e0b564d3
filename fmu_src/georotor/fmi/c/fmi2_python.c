/*
 * fmi2_python.c: the FMI 2.0 co-simulation entry layer of a georotor FMU: fmi2Functions over the
 * shared core (georotor_core.c: the Python embedding, the registry, logging, the value buffers,
 * FMU states), built with it into resources/georotor_layer.so of an FMI 2.0 FMU and reached
 * through the loader (fmi2_loader.c, binaries/linux64/<Model>.so) by one function table. Only
 * FMI 2.0's signatures, types and names are here; what a call does is the core's (and the
 * Python slave's, georotor.fmi.Slave).
 */
#include "georotor_core.h"
#include "georotor_fmi2.h"

#define EXPORT __attribute__((visibility("default")))

static const GrNames N = {
    2, fmi2Pending, "fmi2Error", "fmi2Instantiate", "fmi2FreeInstance", "fmi2Reset",
    "fmi2Get", "fmi2Set", "fmi2Get: vr or value is NULL",
    "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate", "FMUstate",
};

#define ENTER(where) GR_ENTER(&N, where)
#define LEAVE GR_LEAVE

static void emit(const Component *c, int status, const char *category, const char *msg)
{
    ((fmi2CallbackLogger)c->log_fn)((fmi2ComponentEnvironment)c->log_env, c->name,
                                    (fmi2Status)status, category, "%s", msg);
}

static fmi2Component Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                 fmi2String fmuResourceLocation,
                                 const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                 fmi2Boolean loggingOn)
{
    /* the loader checked: functions, type, resources, GUID, a live interpreter */
    if (!gr_py_alive()) return NULL;
    char *res = gr_uri_to_path(fmuResourceLocation);
    Component *c = res ? gr_instantiate(&N, instanceName, fmuGUID, res, visible, loggingOn, emit,
                                        functions->componentEnvironment,
                                        (void (*)(void))functions->logger)
                       : NULL;
    free(res);
    return (fmi2Component)c;
}

static void FreeInstance(fmi2Component comp) { gr_free_instance(comp, &N); }

static fmi2Status SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                                  const fmi2String categories[])
{
    ENTER("fmi2SetDebugLogging")
    st_ = gr_set_debug_logging(c, loggingOn, nCategories, categories);
    LEAVE
}

static fmi2Status SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                                  fmi2Real tolerance, fmi2Real startTime,
                                  fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER("fmi2SetupExperiment")
    st_ = gr_status_of(c, PyObject_CallMethod(c->slave, "_fmi_setup_experiment", "(idd id)",
                                              (int)toleranceDefined, tolerance, startTime,
                                              (int)stopTimeDefined, stopTime),
                       "fmi2SetupExperiment");
    LEAVE
}

#define SIMPLE(fname, pyname)                                                              \
    static fmi2Status fname(fmi2Component comp)                                            \
    {                                                                                      \
        ENTER("fmi2" #fname)                                                               \
        st_ = gr_call0(c, pyname, "fmi2" #fname);                                          \
        LEAVE                                                                              \
    }

SIMPLE(EnterInitializationMode, "_fmi_enter_initialization_mode")
SIMPLE(ExitInitializationMode, "_fmi_exit_initialization_mode")
SIMPLE(Terminate, "_fmi_terminate")
SIMPLE(Reset, "_fmi_reset")

/* ---- getters and setters -------------------------------------------------------------- */
#define AS_IS(x) (x)
#define AS_BOOL(x) ((x) ? fmi2True : fmi2False)

/* fmi2GetReal/Integer/Boolean: the fast path, else slave._fmi_get converted by conv */
#define GETTER(fname, ctype, kind, KCHAR, SRC, FAST_CONV, conv)                             \
    static fmi2Status fname(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,  \
                            ctype value[])                                                 \
    {                                                                                      \
        const char *where = "fmi2" #fname;                                                 \
        GR_FAST_GET(&N, KCHAR, SRC, FAST_CONV)                                             \
        ENTER("fmi2" #fname)                                                               \
        PyObject *vals = gr_call_get(c, kind, vr, nvr, &st_);                              \
        if (vals) {                                                                        \
            for (size_t i = 0; i < nvr; i++)                                               \
                value[i] = (ctype)conv(PyList_GetItem(vals, (Py_ssize_t)i));               \
            if (PyErr_Occurred()) st_ = gr_py_error(c, "fmi2" #fname);                     \
            Py_DECREF(vals);                                                               \
        }                                                                                  \
        LEAVE                                                                              \
    }

static fmi2Boolean py_as_boolean(PyObject *v) { return gr_py_as_boolean(v) ? fmi2True : fmi2False; }

GETTER(GetReal, fmi2Real, 0, 'R', reals, AS_IS, PyFloat_AsDouble)
GETTER(GetInteger, fmi2Integer, 1, 'I', ints, AS_IS, PyLong_AsLong)
GETTER(GetBoolean, fmi2Boolean, 2, 'B', ints, AS_BOOL, py_as_boolean)

static fmi2Status GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    ENTER("fmi2GetString")
    if (nvr > 0 && (vr == NULL || value == NULL))
        gr_log(c, GR_ERROR, "logStatusError", "fmi2GetString: vr or value is NULL");
    else
        st_ = gr_get_strings(c, vr, nvr, value, "fmi2GetString");
    LEAVE
}

#define FINITE(x) isfinite(x)
#define ANY(x) 1
#define IS_BOOL(x) ((x) == fmi2True || (x) == fmi2False)

/* fmi2SetReal/Integer/Boolean: the fast path, else the values as Python objects made by conv */
#define SETTER(fname, ctype, kind, KCHAR, DST, OK_VALUE, conv)                              \
    static fmi2Status fname(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,  \
                            const ctype value[])                                           \
    {                                                                                      \
        const char *where = "fmi2" #fname;                                                 \
        GR_FAST_SET(&N, KCHAR, DST, OK_VALUE)                                              \
        ENTER("fmi2" #fname)                                                               \
        if (nvr > 0 && (vr == NULL || value == NULL)) {                                    \
            gr_log(c, GR_ERROR, "logStatusError", "fmi2" #fname ": vr or value is NULL");  \
        } else {                                                                           \
            PyObject *vals = PyList_New((Py_ssize_t)nvr);                                  \
            for (size_t i = 0; vals && i < nvr; i++)                                       \
                PyList_SetItem(vals, (Py_ssize_t)i, conv(value[i]));                       \
            st_ = gr_call_set(c, kind, vr, nvr, vals);                                     \
        }                                                                                  \
        LEAVE                                                                              \
    }

SETTER(SetReal, fmi2Real, 0, 'R', reals, FINITE, PyFloat_FromDouble)
SETTER(SetInteger, fmi2Integer, 1, 'I', ints, ANY, PyLong_FromLong)
SETTER(SetBoolean, fmi2Boolean, 2, 'B', ints, IS_BOOL, PyBool_FromLong)

static fmi2Status SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    ENTER("fmi2SetString")
    if (nvr > 0 && (vr == NULL || value == NULL))
        gr_log(c, GR_ERROR, "logStatusError", "fmi2SetString: vr or value is NULL");
    else
        st_ = gr_set_strings(c, vr, nvr, value);
    LEAVE
}

/* ---- FMU state ----------------------------------------------------------------------- */
static fmi2Status GetFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    ENTER("fmi2GetFMUstate")
    st_ = gr_get_state(c, state);
    LEAVE
}

static fmi2Status SetFMUstate(fmi2Component comp, fmi2FMUstate state)
{
    ENTER("fmi2SetFMUstate")
    st_ = gr_set_state(c, state);
    LEAVE
}

static fmi2Status FreeFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    ENTER("fmi2FreeFMUstate")
    st_ = gr_free_state(c, state);
    LEAVE
}

static fmi2Status SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size)
{
    ENTER("fmi2SerializedFMUstateSize")
    st_ = gr_state_size(c, state, size);
    LEAVE
}

static fmi2Status SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    ENTER("fmi2SerializeFMUstate")
    st_ = gr_serialize(c, state, bytes, size);
    LEAVE
}

static fmi2Status DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                      fmi2FMUstate *state)
{
    ENTER("fmi2DeSerializeFMUstate")
    st_ = gr_deserialize(c, serializedState, size, state);
    LEAVE
}

/* ---- not supported (not advertised in modelDescription.xml) --------------------------- */
#define UNSUPPORTED(where, msg)                                                            \
    {                                                                                      \
        ENTER(where)                                                                       \
        gr_log(c, GR_ERROR, "logStatusError", msg);                                        \
        LEAVE                                                                              \
    }

static fmi2Status GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference a[], size_t b,
                                           const fmi2ValueReference d[], size_t e, const fmi2Real f[],
                                           fmi2Real g[])
UNSUPPORTED("fmi2GetDirectionalDerivative", "fmi2GetDirectionalDerivative is not supported (providesDirectionalDerivative=false)")

static fmi2Status SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference a[], size_t b,
                                          const fmi2Integer d[], const fmi2Real e[])
UNSUPPORTED("fmi2SetRealInputDerivatives", "fmi2SetRealInputDerivatives is not supported (canInterpolateInputs=false)")

static fmi2Status GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference a[], size_t b,
                                           const fmi2Integer d[], fmi2Real e[])
UNSUPPORTED("fmi2GetRealOutputDerivatives", "fmi2GetRealOutputDerivatives is not supported (maxOutputDerivativeOrder=0)")

static fmi2Status CancelStep(fmi2Component comp)
UNSUPPORTED("fmi2CancelStep", "fmi2CancelStep: doStep is synchronous, there is nothing to cancel")

/* ---- stepping ------------------------------------------------------------------------ */
static fmi2Status DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                         fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    ENTER("fmi2DoStep")
    st_ = gr_do_step(c, currentCommunicationPoint, communicationStepSize,
                     noSetFMUStatePriorToCurrentPoint, "fmi2DoStep");
    LEAVE
}

static fmi2Status status_query(Component *c, int kind, int which, PyObject **out)
{
    PyObject *r = PyObject_CallMethod(c->slave, "_fmi_status", "(Oi)", gr_kind_str[kind], which);
    if (r == NULL) return gr_py_error(c, "fmi2GetStatus");
    PyObject *s = PyTuple_Check(r) ? PyTuple_GetItem(r, 0) : NULL;
    long sv = s ? PyLong_AsLong(s) : 3;
    if (PyErr_Occurred()) { Py_DECREF(r); return gr_py_error(c, "fmi2GetStatus"); }
    *out = PyTuple_GetItem(r, 1);
    Py_XINCREF(*out);
    Py_DECREF(r);
    gr_drain_log(c);
    return (sv < 0 || sv > 4) ? fmi2Error : (fmi2Status)sv;
}

/* kind index for status queries: 0 Real, 1 Integer, 2 Boolean, 3 String; "Status" -> 4 */
static fmi2Status GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    ENTER("fmi2GetStatus")
    PyObject *v = NULL;
    PyObject *r = value ? PyObject_CallMethod(c->slave, "_fmi_status", "(si)", "Status", (int)s) : NULL;
    if (!value) gr_log(c, GR_ERROR, "logStatusError", "fmi2GetStatus: value is NULL");
    else if (!r) st_ = gr_py_error(c, "fmi2GetStatus");
    else {
        PyObject *so = PyTuple_Check(r) ? PyTuple_GetItem(r, 0) : NULL;
        long sv = so ? PyLong_AsLong(so) : 3;
        v = PyTuple_Check(r) ? PyTuple_GetItem(r, 1) : NULL;
        if (PyErr_Occurred()) st_ = gr_py_error(c, "fmi2GetStatus");
        else {
            st_ = (sv < 0 || sv > 4) ? fmi2Error : (fmi2Status)sv;
            if (st_ <= fmi2Warning && v) *value = (fmi2Status)PyLong_AsLong(v);
            gr_drain_log(c);
        }
        Py_DECREF(r);
    }
    LEAVE
}

/* fmi2GetReal/Integer/BooleanStatus: the slave's answer, converted by conv */
#define STATUS_GETTER(fname, ctype, kind, conv)                                             \
    static fmi2Status fname(fmi2Component comp, const fmi2StatusKind s, ctype *value)       \
    {                                                                                      \
        ENTER("fmi2" #fname)                                                               \
        PyObject *v = NULL;                                                                \
        if (value) {                                                                       \
            st_ = status_query(c, kind, (int)s, &v);                                       \
            if (st_ <= fmi2Warning && v) *value = (ctype)conv(v);                          \
        }                                                                                  \
        Py_XDECREF(v);                                                                     \
        LEAVE                                                                              \
    }

STATUS_GETTER(GetRealStatus, fmi2Real, 0, PyFloat_AsDouble)
STATUS_GETTER(GetIntegerStatus, fmi2Integer, 1, PyLong_AsLong)
STATUS_GETTER(GetBooleanStatus, fmi2Boolean, 2, py_as_boolean)

static fmi2Status GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    ENTER("fmi2GetStringStatus")
    (void)s; (void)value;
    gr_log(c, fmi2Discard, "logStatusDiscard", "fmi2GetStringStatus: no string status (doStep is synchronous)");
    st_ = fmi2Discard;
    LEAVE
}

/* ---- the one exported symbol ----------------------------------------------------------- */
static const GeorotorLayer table = {
    GEOROTOR_LAYER_ABI,
#define GR_INIT(f) f,
    GEOROTOR_FMI2_FUNCTIONS(GR_INIT)
#undef GR_INIT
};

EXPORT const GeorotorLayer *georotor_fmi2_layer_v1(const GeorotorHostInfo *info)
{
    if (info == NULL || info->abi != GEOROTOR_LAYER_ABI) return NULL;
    gr_layer_init(info);
    return &table;
}
