/*
 * fmi2_python.c: the FMI 2.0 co-simulation C API of a georotor FMU, calling the slave's
 * Python object (georotor.fmi.Slave) for everything.
 *
 * Why not pythonfmu 0.7.0's own binary: it turns every Python exception into fmi2Fatal and
 * frees the Python instance (the next call dereferences it and crashes the host), its setters
 * can only return fmi2OK, and doStep can only return fmi2OK or fmi2Discard. Here every Python
 * method of the FMI layer returns an fmi2Status (0..4); an exception that still escapes is
 * logged and returned as fmi2Error, and the instance stays usable. The call sequence itself
 * is enforced on the Python side (georotor/fmi.py), in one place for every model.
 *
 * Built by build_fmu.py against the host Python's headers with the limited API (3.10+);
 * Python symbols are resolved from the loading process (a Python host, or LD_PRELOAD of
 * libpython for other hosts; the interpreter is started if it is not running).
 *
 * The FMU's Python package (resources/georotor_<hash>/, named after its content) is loaded
 * through its own import spec, never through sys.path: the host's sys.path and modules stay as
 * they were, and two FMUs (or two builds of one) never share modules.
 */
#define Py_LIMITED_API 0x030A0000
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    PyObject *slave;            /* the georotor.fmi.Slave instance */
    PyObject *log_queue;        /* slave.log_queue (the same list for the instance's life) */
    PyObject *strings;          /* keeps fmi2GetString results alive until the next call */
    PyObject *do_step, *get, *set; /* the slave's hot methods, bound once (no per-call lookup) */
    fmi2CallbackFunctions cb;
    char *name;
    int logging_on;
} Component;

static void log_plain(const Component *c, fmi2Status status, const char *category, const char *msg)
{
    if (c->cb.logger != NULL) {
        /* the message goes through "%s": no format string from Python ever reaches printf */
        c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", msg);
    }
}

/* Forward the slave's log queue (pythonfmu LogMsg objects: status, category, msg). */
static void drain_log(Component *c)
{
    if (c->slave == NULL) return;
    PyObject *queue = c->log_queue;
    if (queue == NULL) return;
    Py_ssize_t n = PyList_Size(queue);
    if (n <= 0) { PyErr_Clear(); return; } /* the common case: nothing to say */
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *m = PyList_GetItem(queue, i); /* borrowed */
        PyObject *st = PyObject_GetAttrString(m, "status");
        PyObject *cat = PyObject_GetAttrString(m, "category");
        PyObject *msg = PyObject_GetAttrString(m, "msg");
        long status = st ? PyLong_AsLong(st) : 0;
        if (PyErr_Occurred()) { PyErr_Clear(); status = 0; }
        const char *cs = (cat && PyUnicode_Check(cat)) ? PyUnicode_AsUTF8AndSize(cat, NULL) : "logAll";
        const char *ms = (msg && PyUnicode_Check(msg)) ? PyUnicode_AsUTF8AndSize(msg, NULL) : "";
        if (cs == NULL || ms == NULL) { PyErr_Clear(); cs = "logAll"; ms = "(unprintable message)"; }
        if (status > fmi2OK || c->logging_on) log_plain(c, (fmi2Status)status, cs, ms);
        Py_XDECREF(st); Py_XDECREF(cat); Py_XDECREF(msg);
    }
    PyList_SetSlice(queue, 0, n, NULL);
}

/* An exception escaped the Python layer: log it and answer fmi2Error (never fatal). */
static fmi2Status py_error(Component *c, const char *where)
{
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    const char *text = "unknown Python error";
    PyObject *repr = value ? PyObject_Repr(value) : NULL;
    if (repr) {
        const char *s = PyUnicode_AsUTF8AndSize(repr, NULL);
        if (s) text = s;
    }
    PyErr_Clear();
    char buf[2048];
    snprintf(buf, sizeof buf, "%s: %s", where, text);
    drain_log(c);
    log_plain(c, fmi2Error, "logStatusError", buf);
    Py_XDECREF(repr); Py_XDECREF(type); Py_XDECREF(value); Py_XDECREF(tb);
    return fmi2Error;
}

/* Convert a Python status result (an int) to fmi2Status. Steals the reference. */
static fmi2Status status_of(Component *c, PyObject *r, const char *where)
{
    if (r == NULL) return py_error(c, where);
    long s = PyLong_AsLong(r);
    Py_DECREF(r);
    if (PyErr_Occurred()) return py_error(c, where);
    drain_log(c);
    return (s < 0 || s > fmi2Pending) ? fmi2Error : (fmi2Status)s;
}

/* the type name of the hot getter/setter calls (created once, at the first instantiation) */
static PyObject *kind_real = NULL;

#define BEGIN PyGILState_STATE gil_ = PyGILState_Ensure(); Component *c = (Component *)comp; fmi2Status st_ = fmi2Error; (void)c;
#define END   PyGILState_Release(gil_); return st_;

/* ---------------------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

static void ensure_python(void)
{
    if (!Py_IsInitialized()) {
        Py_InitializeEx(0);
        PyEval_SaveThread(); /* release the GIL: every call takes it with PyGILState_Ensure */
    }
}

static char *uri_to_path(const char *uri)
{
    const char *p = uri;
    if (strncmp(p, "file://", 7) == 0) p += 7;
    if (strncmp(p, "localhost/", 10) == 0) p += 9;
    char *out = (char *)malloc(strlen(p) + 1);
    char *o = out;
    for (; *p; p++) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            *o++ = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            *o++ = *p;
        }
    }
    *o = 0;
    size_t n = strlen(out);
    while (n > 1 && out[n - 1] == '/') out[--n] = 0;
    return out;
}

static char *read_first_line(const char *dir, const char *file)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, file);
    FILE *f = fopen(path, "r");
    if (!f) return NULL;
    char line[512] = {0};
    if (!fgets(line, sizeof line, f)) line[0] = 0;
    fclose(f);
    line[strcspn(line, "\r\n")] = 0;
    char *out = (char *)malloc(strlen(line) + 1);
    strcpy(out, line);
    return out;
}

/* Python code that loads the slave class: resources/slavemodule.txt names
 * "<package>.fmi.slaves.<Model>", with the package in resources/<package>/. The package is
 * imported once per process under its content-derived name, through its own spec (not
 * sys.path), and every module of it is imported at once: a master may delete the extracted
 * folder of the first instance while later instances of the same build run. */
static const char LOADER[] =
    "def load(resources, module, cls):\n"
    "    import importlib, importlib.util, os, pkgutil, sys\n"
    "    pkg = module.split('.')[0]\n"
    "    if pkg not in sys.modules:\n"
    "        where = os.path.join(resources, pkg)\n"
    "        spec = importlib.util.spec_from_file_location(\n"
    "            pkg, os.path.join(where, '__init__.py'), submodule_search_locations=[where])\n"
    "        if spec is None:\n"
    "            raise ImportError(f'no Python package {pkg!r} in {resources!r}')\n"
    "        mod = importlib.util.module_from_spec(spec)\n"
    "        sys.modules[pkg] = mod\n"
    "        try:\n"
    "            spec.loader.exec_module(mod)\n"
    "            for info in pkgutil.walk_packages(mod.__path__, pkg + '.'):\n"
    "                importlib.import_module(info.name)\n"
    "        except BaseException:\n"
    "            for name in [n for n in sys.modules if n == pkg or n.startswith(pkg + '.')]:\n"
    "                del sys.modules[name]\n"
    "            raise\n"
    "    return getattr(importlib.import_module(module), cls)\n";

/* The loader function (created once per process). */
static PyObject *loader_fn(void)
{
    static PyObject *fn = NULL;
    if (fn != NULL) return fn;
    PyObject *code = Py_CompileString(LOADER, "<georotor FMU loader>", Py_file_input);
    if (code == NULL) return NULL;
    PyObject *globals = PyDict_New();
    if (globals != NULL && PyDict_SetItemString(globals, "__builtins__", PyEval_GetBuiltins()) == 0) {
        PyObject *r = PyEval_EvalCode(code, globals, globals);
        Py_XDECREF(r);
        if (r != NULL) {
            fn = PyDict_GetItemString(globals, "load"); /* borrowed */
            Py_XINCREF(fn);
        }
    }
    Py_DECREF(code);
    Py_XDECREF(globals);
    return fn;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    if (functions == NULL) return NULL;
    Component tmp = {0};
    tmp.cb = *functions;
    tmp.name = (char *)(instanceName ? instanceName : "");
    if (fmuType != fmi2CoSimulation) {
        log_plain(&tmp, fmi2Error, "logStatusError",
                  "fmi2Instantiate: this FMU supports co-simulation only (fmuType = fmi2CoSimulation)");
        return NULL;
    }
    if (fmuResourceLocation == NULL) {
        log_plain(&tmp, fmi2Error, "logStatusError", "fmi2Instantiate: fmuResourceLocation is missing");
        return NULL;
    }
    char *resources = uri_to_path(fmuResourceLocation);
    char *module = read_first_line(resources, "slavemodule.txt");
    char *klass = read_first_line(resources, "slaveclass.txt");
    if (!module || !klass) {
        log_plain(&tmp, fmi2Error, "logStatusError",
                  "fmi2Instantiate: resources/slavemodule.txt or slaveclass.txt not found");
        free(resources); free(module); free(klass);
        return NULL;
    }
    ensure_python();
    PyGILState_STATE gil = PyGILState_Ensure();
    Component *c = (Component *)calloc(1, sizeof(Component));
    c->cb = *functions;
    c->name = (char *)malloc(strlen(tmp.name) + 1);
    strcpy(c->name, tmp.name);
    c->logging_on = loggingOn ? 1 : 0;

    PyObject *load = loader_fn(); /* borrowed (kept for the process's life) */
    PyObject *mod = NULL; /* (the loader returns the class itself) */
    PyObject *cls = load ? PyObject_CallFunction(load, "sss", resources, module, klass) : NULL;
    if (cls != NULL) {
        PyObject *args = PyTuple_New(0);
        PyObject *kw = Py_BuildValue("{s:s,s:s,s:O,s:s}", "instance_name", c->name,
                                     "resources", resources, "visible",
                                     visible ? Py_True : Py_False, "guid",
                                     fmuGUID ? fmuGUID : "");
        c->slave = PyObject_Call(cls, args, kw);
        Py_XDECREF(args); Py_XDECREF(kw);
    }
    if (c->slave == NULL) {
        /* e.g. numpy missing in the host's Python: say so and refuse to instantiate */
        py_error(c, "fmi2Instantiate (the FMU needs Python with the packages in "
                    "resources/requirements.txt)");
        Py_XDECREF(cls); Py_XDECREF(mod);
        PyGILState_Release(gil);
        free(c->name); free(c); free(resources); free(module); free(klass);
        return NULL;
    }
    Py_XDECREF(cls); Py_XDECREF(mod);
    c->do_step = PyObject_GetAttrString(c->slave, "_fmi_do_step");
    c->get = PyObject_GetAttrString(c->slave, "_fmi_get");
    c->set = PyObject_GetAttrString(c->slave, "_fmi_set");
    if (c->do_step == NULL || c->get == NULL || c->set == NULL) {
        py_error(c, "fmi2Instantiate (the slave is not a georotor.fmi.Slave)");
        Py_XDECREF(c->do_step); Py_XDECREF(c->get); Py_XDECREF(c->set); Py_DECREF(c->slave);
        PyGILState_Release(gil);
        free(c->name); free(c); free(resources); free(module); free(klass);
        return NULL;
    }
    c->log_queue = PyObject_GetAttrString(c->slave, "log_queue");
    if (c->log_queue != NULL && !PyList_Check(c->log_queue)) { Py_DECREF(c->log_queue); c->log_queue = NULL; }
    if (c->log_queue == NULL) PyErr_Clear();
    if (kind_real == NULL) kind_real = PyUnicode_InternFromString("Real");
    drain_log(c);
    PyGILState_Release(gil);
    free(resources); free(module); free(klass);
    return (fmi2Component)c;
}

void fmi2FreeInstance(fmi2Component comp)
{
    if (comp == NULL) return;
    PyGILState_STATE gil = PyGILState_Ensure();
    Component *c = (Component *)comp;
    PyObject *r = PyObject_CallMethod(c->slave, "_fmi_free", NULL);
    if (r == NULL) PyErr_Clear();
    Py_XDECREF(r);
    Py_XDECREF(c->log_queue);
    Py_XDECREF(c->do_step); Py_XDECREF(c->get); Py_XDECREF(c->set);
    Py_XDECREF(c->slave);
    Py_XDECREF(c->strings);
    PyGILState_Release(gil);
    free(c->name);
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    if (comp == NULL) return fmi2Error;
    BEGIN
    (void)nCategories; (void)categories;
    c->logging_on = loggingOn ? 1 : 0;
    st_ = fmi2OK;
    END
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    if (comp == NULL) return fmi2Error;
    BEGIN
    st_ = status_of(c, PyObject_CallMethod(c->slave, "_fmi_setup_experiment", "(idd id)",
                                           (int)toleranceDefined, tolerance, startTime,
                                           (int)stopTimeDefined, stopTime),
                    "fmi2SetupExperiment");
    END
}

#define SIMPLE(fname, pyname)                                                              \
    fmi2Status fname(fmi2Component comp)                                                   \
    {                                                                                      \
        if (comp == NULL) return fmi2Error;                                                \
        BEGIN                                                                              \
        st_ = status_of(c, PyObject_CallMethod(c->slave, pyname, NULL), #fname);           \
        END                                                                                \
    }

SIMPLE(fmi2EnterInitializationMode, "_fmi_enter_initialization_mode")
SIMPLE(fmi2ExitInitializationMode, "_fmi_exit_initialization_mode")
SIMPLE(fmi2Terminate, "_fmi_terminate")
SIMPLE(fmi2Reset, "_fmi_reset")

/* --- getters and setters -------------------------------------------------------------- */
static PyObject *vr_list(const fmi2ValueReference vr[], size_t nvr)
{
    PyObject *l = PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; i < nvr; i++) PyList_SetItem(l, (Py_ssize_t)i, PyLong_FromUnsignedLong(vr[i]));
    return l;
}

/* Call getter pyname(kind, vrs) -> (status, values); fill via conv. */
static PyObject *call_get(Component *c, const char *kind, const fmi2ValueReference vr[],
                          size_t nvr, fmi2Status *st)
{
    if (nvr > 0 && vr == NULL) { *st = fmi2Error; log_plain(c, fmi2Error, "logStatusError", "vr is NULL"); return NULL; }
    PyObject *vrs = vr_list(vr, nvr);
    PyObject *k = strcmp(kind, "Real") == 0 ? (Py_INCREF(kind_real), kind_real) : PyUnicode_FromString(kind);
    PyObject *r = PyObject_CallFunctionObjArgs(c->get, k, vrs, NULL);
    Py_DECREF(k);
    Py_DECREF(vrs);
    if (r == NULL) { *st = py_error(c, "fmi2Get"); return NULL; }
    PyObject *s = PyTuple_GetItem(r, 0), *vals = PyTuple_GetItem(r, 1);
    if (s == NULL || vals == NULL || !PyList_Check(vals)) {
        Py_DECREF(r);
        *st = py_error(c, "fmi2Get (bad result)");
        return NULL;
    }
    long sv = PyLong_AsLong(s);
    *st = (sv < 0 || sv > 4) ? fmi2Error : (fmi2Status)sv;
    drain_log(c);
    if (*st > fmi2Warning || PyList_Size(vals) != (Py_ssize_t)nvr) {
        if (*st <= fmi2Warning) *st = fmi2Error;
        Py_DECREF(r);
        return NULL;
    }
    Py_INCREF(vals);
    Py_DECREF(r);
    return vals;
}

static fmi2Boolean as_boolean(PyObject *v) { return PyObject_IsTrue(v) > 0 ? fmi2True : fmi2False; }

/* fmi2GetReal/Integer/Boolean: each Python value converted by conv */
#define GETTER(fname, ctype, kind, conv)                                                   \
    fmi2Status fname(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,        \
                     ctype value[])                                                        \
    {                                                                                      \
        if (comp == NULL) return fmi2Error;                                                \
        BEGIN                                                                              \
        PyObject *vals = call_get(c, kind, vr, nvr, &st_);                                 \
        if (vals) {                                                                        \
            for (size_t i = 0; i < nvr; i++)                                               \
                value[i] = (ctype)conv(PyList_GetItem(vals, (Py_ssize_t)i));               \
            if (PyErr_Occurred()) st_ = py_error(c, #fname);                               \
            Py_DECREF(vals);                                                               \
        }                                                                                  \
        END                                                                                \
    }

GETTER(fmi2GetReal, fmi2Real, "Real", PyFloat_AsDouble)
GETTER(fmi2GetInteger, fmi2Integer, "Integer", PyLong_AsLong)
GETTER(fmi2GetBoolean, fmi2Boolean, "Boolean", as_boolean)

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    if (comp == NULL) return fmi2Error;
    BEGIN
    PyObject *vals = call_get(c, "String", vr, nvr, &st_);
    if (vals) {
        Py_XDECREF(c->strings);
        c->strings = vals; /* the UTF-8 buffers live as long as these str objects */
        for (size_t i = 0; i < nvr; i++) {
            PyObject *s = PyList_GetItem(vals, (Py_ssize_t)i);
            const char *u = PyUnicode_Check(s) ? PyUnicode_AsUTF8AndSize(s, NULL) : NULL;
            if (u == NULL) { st_ = py_error(c, "fmi2GetString"); break; }
            value[i] = u;
        }
    }
    END
}

static fmi2Status call_set(Component *c, const char *kind, const fmi2ValueReference vr[],
                           size_t nvr, PyObject *vals)
{
    if (vals == NULL) return py_error(c, "fmi2Set");
    PyObject *vrs = vr_list(vr, nvr);
    PyObject *k = strcmp(kind, "Real") == 0 ? (Py_INCREF(kind_real), kind_real) : PyUnicode_FromString(kind);
    PyObject *r = PyObject_CallFunctionObjArgs(c->set, k, vrs, vals, NULL);
    Py_DECREF(k);
    Py_DECREF(vrs);
    Py_DECREF(vals);
    return status_of(c, r, "fmi2Set");
}

/* fmi2SetReal/Integer/Boolean: the values as a list of Python objects made by conv */
#define SETTER(fname, ctype, kind, conv)                                                   \
    fmi2Status fname(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,        \
                     const ctype value[])                                                  \
    {                                                                                      \
        if (comp == NULL) return fmi2Error;                                                \
        BEGIN                                                                              \
        PyObject *vals = PyList_New((Py_ssize_t)nvr);                                      \
        for (size_t i = 0; i < nvr; i++)                                                   \
            PyList_SetItem(vals, (Py_ssize_t)i, conv(value[i]));                           \
        st_ = call_set(c, kind, vr, nvr, vals);                                            \
        END                                                                                \
    }

SETTER(fmi2SetReal, fmi2Real, "Real", PyFloat_FromDouble)
SETTER(fmi2SetInteger, fmi2Integer, "Integer", PyLong_FromLong)
SETTER(fmi2SetBoolean, fmi2Boolean, "Boolean", PyBool_FromLong)

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    if (comp == NULL) return fmi2Error;
    BEGIN
    PyObject *vals = PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; i < nvr; i++) {
        PyObject *s = value[i] ? PyUnicode_DecodeUTF8(value[i], (Py_ssize_t)strlen(value[i]), "replace")
                               : (Py_INCREF(Py_None), Py_None);
        PyList_SetItem(vals, (Py_ssize_t)i, s);
    }
    st_ = call_set(c, "String", vr, nvr, vals);
    END
}

/* --- FMU state ---------------------------------------------------------------------- */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    if (comp == NULL || state == NULL) return fmi2Error;
    BEGIN
    PyObject *r = PyObject_CallMethod(c->slave, "_fmi_get_state", NULL);
    if (r == NULL) {
        st_ = py_error(c, "fmi2GetFMUstate");
    } else {
        if (*state != NULL) Py_DECREF((PyObject *)*state); /* reuse: replace the old one */
        *state = (fmi2FMUstate)r;
        drain_log(c);
        st_ = fmi2OK;
    }
    END
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state)
{
    if (comp == NULL) return fmi2Error;
    BEGIN
    if (state == NULL) {
        log_plain(c, fmi2Error, "logStatusError", "fmi2SetFMUstate: state is NULL");
    } else {
        st_ = status_of(c, PyObject_CallMethod(c->slave, "_fmi_set_state", "(O)", (PyObject *)state),
                        "fmi2SetFMUstate");
    }
    END
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    if (comp == NULL) return fmi2Error;
    BEGIN
    if (state != NULL && *state != NULL) {
        Py_DECREF((PyObject *)*state);
        *state = NULL;
    }
    st_ = fmi2OK;
    END
}

static PyObject *serialize(Component *c, fmi2FMUstate state)
{
    return PyObject_CallMethod(c->slave, "_fmi_serialize", "(O)", (PyObject *)state);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size)
{
    if (comp == NULL || state == NULL || size == NULL) return fmi2Error;
    BEGIN
    PyObject *b = serialize(c, state);
    if (b == NULL || !PyBytes_Check(b)) {
        Py_XDECREF(b);
        st_ = py_error(c, "fmi2SerializedFMUstateSize");
    } else {
        *size = (size_t)PyBytes_Size(b);
        Py_DECREF(b);
        st_ = fmi2OK;
    }
    END
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    if (comp == NULL || state == NULL || bytes == NULL) return fmi2Error;
    BEGIN
    PyObject *b = serialize(c, state);
    char *buf = NULL;
    Py_ssize_t n = 0;
    if (b == NULL || PyBytes_AsStringAndSize(b, &buf, &n) != 0) {
        st_ = py_error(c, "fmi2SerializeFMUstate");
    } else if ((size_t)n > size) {
        log_plain(c, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: buffer too small");
    } else {
        memcpy(bytes, buf, (size_t)n);
        st_ = fmi2OK;
    }
    Py_XDECREF(b);
    END
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *state)
{
    if (comp == NULL || state == NULL || (serializedState == NULL && size > 0)) return fmi2Error;
    BEGIN
    PyObject *b = PyBytes_FromStringAndSize(serializedState, (Py_ssize_t)size);
    PyObject *r = b ? PyObject_CallMethod(c->slave, "_fmi_deserialize", "(O)", b) : NULL;
    Py_XDECREF(b);
    if (r == NULL) {
        st_ = py_error(c, "fmi2DeSerializeFMUstate");
    } else if (r == Py_None) {
        /* the Python layer refused the blob (and logged why) */
        Py_DECREF(r);
        drain_log(c);
    } else {
        if (*state != NULL) Py_DECREF((PyObject *)*state);
        *state = (fmi2FMUstate)r;
        drain_log(c);
        st_ = fmi2OK;
    }
    END
}

/* --- not supported (not advertised in modelDescription.xml) --------------------------- */
#define UNSUPPORTED(msg)                                                                   \
    {                                                                                      \
        if (comp == NULL) return fmi2Error;                                                \
        BEGIN                                                                              \
        log_plain(c, fmi2Error, "logStatusError", msg);                                    \
        END                                                                                \
    }

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference a[], size_t b,
                                        const fmi2ValueReference d[], size_t e, const fmi2Real f[],
                                        fmi2Real g[])
UNSUPPORTED("fmi2GetDirectionalDerivative is not supported (providesDirectionalDerivative=false)")

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference a[], size_t b,
                                       const fmi2Integer d[], const fmi2Real e[])
UNSUPPORTED("fmi2SetRealInputDerivatives is not supported (canInterpolateInputs=false; "
            "the slave extrapolates its inputs itself, e.g. the rotor's 'input_mode' parameter)")

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference a[], size_t b,
                                        const fmi2Integer d[], fmi2Real e[])
UNSUPPORTED("fmi2GetRealOutputDerivatives is not supported (maxOutputDerivativeOrder=0)")

fmi2Status fmi2CancelStep(fmi2Component comp)
UNSUPPORTED("fmi2CancelStep: doStep is synchronous, there is nothing to cancel")

/* --- stepping ------------------------------------------------------------------------ */
fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    if (comp == NULL) return fmi2Error;
    BEGIN
    PyObject *t = PyFloat_FromDouble(currentCommunicationPoint);
    PyObject *H = PyFloat_FromDouble(communicationStepSize);
    PyObject *nsp = PyBool_FromLong(noSetFMUStatePriorToCurrentPoint);
    st_ = status_of(c, PyObject_CallFunctionObjArgs(c->do_step, t, H, nsp, NULL),
                    "fmi2DoStep");
    Py_DECREF(t); Py_DECREF(H); Py_DECREF(nsp);
    END
}

static fmi2Status status_query(fmi2Component comp, const char *kind, int which, PyObject **out)
{
    Component *c = (Component *)comp;
    PyObject *r = PyObject_CallMethod(c->slave, "_fmi_status", "(si)", kind, which);
    if (r == NULL) return py_error(c, "fmi2GetStatus");
    PyObject *s = PyTuple_GetItem(r, 0);
    long sv = s ? PyLong_AsLong(s) : 3;
    if (PyErr_Occurred()) { Py_DECREF(r); return py_error(c, "fmi2GetStatus"); }
    *out = PyTuple_GetItem(r, 1);
    Py_XINCREF(*out);
    Py_DECREF(r);
    drain_log(c);
    return (sv < 0 || sv > 4) ? fmi2Error : (fmi2Status)sv;
}

/* fmi2GetStatus and fmi2GetReal/Integer/BooleanStatus: the slave's answer, converted */
#define STATUS_GETTER(fname, ctype, kind, conv)                                            \
    fmi2Status fname(fmi2Component comp, const fmi2StatusKind s, ctype *value)             \
    {                                                                                      \
        if (comp == NULL || value == NULL) return fmi2Error;                               \
        BEGIN                                                                              \
        PyObject *v = NULL;                                                                \
        st_ = status_query(comp, kind, (int)s, &v);                                        \
        if (st_ <= fmi2Warning && v) *value = (ctype)conv(v);                              \
        Py_XDECREF(v);                                                                     \
        END                                                                                \
    }

STATUS_GETTER(fmi2GetStatus, fmi2Status, "Status", PyLong_AsLong)
STATUS_GETTER(fmi2GetRealStatus, fmi2Real, "Real", PyFloat_AsDouble)
STATUS_GETTER(fmi2GetIntegerStatus, fmi2Integer, "Integer", PyLong_AsLong)
STATUS_GETTER(fmi2GetBooleanStatus, fmi2Boolean, "Boolean", as_boolean)

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    if (comp == NULL || value == NULL) return fmi2Error;
    BEGIN
    (void)s;
    log_plain(c, fmi2Discard, "logStatusDiscard", "fmi2GetStringStatus: no string status (doStep is synchronous)");
    st_ = fmi2Discard;
    END
}
