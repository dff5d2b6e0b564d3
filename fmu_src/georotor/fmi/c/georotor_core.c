/*
 * georotor_core.c: the shared C part of a georotor FMU's FMI layer (see georotor_core.h), for
 * FMI 2.0 (with fmi2_python.c) and FMI 3.0 (with fmi3_python.c) alike. Built with the FMU's
 * entry layer into resources/georotor_layer.so, loaded by the FMU's loader (fmi2_loader.c or
 * fmi3_loader.c) once a CPython is in the process; its Python symbols bind to that interpreter
 * (the loader put it in the global scope, or the host is Python). CPython limited API 3.10
 * (stable ABI): the same binary works in any CPython >= 3.10.
 *
 * Why not pythonfmu's own binary: it turns every Python exception into a fatal error and frees
 * the Python instance (the next call dereferences it and crashes the host), its setters can
 * only return OK, and doStep can only return OK or Discard. Here every Python method of the FMI
 * layer returns a status (0..4); an exception that still escapes is logged and returned as an
 * error, and the instance stays usable. The call sequence itself is enforced on the Python
 * side (georotor/fmi/sequence.py), in one place for every model and both FMI versions.
 *
 * Besides:
 *  - instance and FMU-state pointers are tagged (magic number) and kept in a registry of live
 *    pointers; a pointer is looked up before it is ever dereferenced: double free, a call
 *    after free, a foreign or garbage FMU state give an error and a message (to the
 *    instance's logger where the instance is valid, to stderr where it is not);
 *  - every entry point checks that the interpreter is alive (Py_IsInitialized and not
 *    finalizing) before it touches Python: after the host's Python has shut down (C++ static
 *    destructors, atexit) calls return an error, freeing an instance frees the C side only;
 *  - log messages are taken off the slave's queue before they are delivered, with the GIL
 *    released, and a logger that calls back into the FMU gets each message exactly once
 *    (nested calls leave theirs in the queue; the outer delivery loop sends them);
 *  - KeyboardInterrupt inside the slave (Ctrl-C in a Python host) gives an error and is
 *    handed back to the host's interpreter with PyErr_SetInterrupt;
 *  - gets of Real/Integer/Boolean (Float64/Int32/Boolean) values are served from value
 *    buffers the slave keeps current (no GIL, no Python: Slave._fmi_buffers, Slave._publish),
 *    and a set of plain inputs is stored there directly: a co-simulation step enters Python
 *    once, in doStep;
 *  - the FMU's Python package (resources/georotor_<hash>/, named after its content) is loaded
 *    through its own import spec, never through sys.path: the host's sys.path and modules stay
 *    as they were, and two FMUs (or two builds of one) never share modules.
 */
#include "georotor_core.h"

#include <dlfcn.h>

GeorotorHostInfo gr_host;
PyObject *gr_kind_str[4]; /* "Real", "Integer", "Boolean", "String" */

/* ---- registry of live pointers ---------------------------------------------------- */
enum { K_FREE = 0, K_COMP = 1, K_STATE = 2, K_TOMB = 3 };
typedef struct { void *p; int kind; } Slot;
static Slot *slots = NULL;
static size_t cap = 0, used = 0;
static pthread_mutex_t reg_lock = PTHREAD_MUTEX_INITIALIZER;
/* recently freed instances, to name them in a message */
static struct { void *p; char name[64]; } freed_ring[64];
static unsigned freed_next = 0;

static size_t hash_ptr(void *p) { uintptr_t x = (uintptr_t)p; x ^= x >> 33; x *= 0xff51afd7ed558ccdULL; x ^= x >> 33; return (size_t)x; }

static Slot *find_slot(void *p)
{
    if (cap == 0) return NULL;
    for (size_t i = hash_ptr(p) & (cap - 1), k = 0; k < cap; i = (i + 1) & (cap - 1), k++) {
        if (slots[i].kind == K_FREE) return NULL;
        if (slots[i].p == p && slots[i].kind != K_TOMB) return &slots[i];
    }
    return NULL;
}

static int reg_add_locked(void *p, int kind)
{
    if ((used + 1) * 2 > cap) {
        /* Rebuilt without its tombstones (freed pointers), at a size from the live pointers
         * alone: 4 slots each, at least 64. Doubling instead grew the table without bound
         * when freed pointers never came back (a master's states at ever new addresses), and
         * fmi2FreeInstance scans it. Load at most 1/4 after, 1/2 before the next rebuild: at
         * least cap/4 additions between rebuilds, O(1) each on average. */
        size_t live = 0;
        for (size_t i = 0; i < cap; i++) live += slots[i].kind == K_COMP || slots[i].kind == K_STATE;
        size_t ncap = 64;
        while (ncap < 4 * (live + 1)) ncap *= 2;
        Slot *ns = (Slot *)calloc(ncap, sizeof(Slot));
        if (!ns) return -1;
        for (size_t i = 0; i < cap; i++)
            if (slots[i].kind == K_COMP || slots[i].kind == K_STATE) {
                size_t j = hash_ptr(slots[i].p) & (ncap - 1);
                while (ns[j].kind != K_FREE) j = (j + 1) & (ncap - 1);
                ns[j] = slots[i];
            }
        free(slots);
        slots = ns;
        cap = ncap;
        used = 0;
        for (size_t i = 0; i < cap; i++) used += slots[i].kind != K_FREE;
    }
    size_t j = hash_ptr(p) & (cap - 1);
    while (slots[j].kind == K_COMP || slots[j].kind == K_STATE) j = (j + 1) & (cap - 1);
    if (slots[j].kind == K_FREE) used++;
    slots[j].p = p;
    slots[j].kind = kind;
    return 0;
}

static int reg_add(void *p, int kind)
{
    pthread_mutex_lock(&reg_lock);
    int r = reg_add_locked(p, kind);
    pthread_mutex_unlock(&reg_lock);
    return r;
}

static void reg_remove(void *p)
{
    pthread_mutex_lock(&reg_lock);
    Slot *s = find_slot(p);
    if (s) s->kind = K_TOMB;
    pthread_mutex_unlock(&reg_lock);
}

static int reg_is(void *p, int kind)
{
    pthread_mutex_lock(&reg_lock);
    Slot *s = find_slot(p);
    int r = s && s->kind == kind;
    pthread_mutex_unlock(&reg_lock);
    return r;
}

/* A live instance of this FMU, or NULL and a message on stderr (the pointer cannot be
 * trusted, so neither can its logger). */
static Component *checked_(void *comp, const char *where, const GrNames *nm)
{
    if (comp == NULL) {
        fprintf(stderr, "georotor FMU: %s: the instance is NULL (%s)\n", where, nm->error);
        return NULL;
    }
    if (reg_is(comp, K_COMP)) {
        Component *c = (Component *)comp;
        if (c->magic == COMP_MAGIC && !c->free_pending) return c;
    }
    const char *was = NULL;
    pthread_mutex_lock(&reg_lock);
    for (unsigned i = 0; i < 64; i++)
        if (freed_ring[i].p == comp) was = freed_ring[i].name;
    pthread_mutex_unlock(&reg_lock);
    if (was)
        fprintf(stderr, "georotor FMU: %s: instance %p ('%s') was already freed with "
                "%s (%s; nothing done)\n", where, comp, was, nm->free_instance, nm->error);
    else
        fprintf(stderr, "georotor FMU: %s: %p is not a live instance of this FMU (freed, or "
                "never returned by its %s) (%s; nothing done)\n", where, comp, nm->instantiate,
                nm->error);
    return NULL;
}

Component *gr_checked(void *comp, const char *where, const GrNames *nm)
{
    return checked_(comp, where, nm);
}

/* ---- is Python usable? ------------------------------------------------------------ */
typedef int (*fn_int_void)(void);
static fn_int_void is_finalizing = NULL; /* _Py_IsFinalizing / Py_IsFinalizing, when exported */
static int python_gone = 0;

int gr_py_alive(void)
{
    if (python_gone) return 0;
    if (!Py_IsInitialized() || (is_finalizing && is_finalizing())) {
        python_gone = 1; /* our objects belonged to that interpreter: never touch them again */
        return 0;
    }
    return 1;
}

void gr_dead_note(const char *where, const GrNames *nm)
{
    static int said = 0;
    if (!said) {
        said = 1;
        fprintf(stderr, "georotor FMU: %s called after the Python interpreter shut down: "
                "nothing done (%s); later such calls are not reported\n", where, nm->error);
    }
}

void gr_layer_init(const GeorotorHostInfo *info)
{
    gr_host = *info;
    is_finalizing = (fn_int_void)dlsym(RTLD_DEFAULT, "Py_IsFinalizing");
    if (!is_finalizing) is_finalizing = (fn_int_void)dlsym(RTLD_DEFAULT, "_Py_IsFinalizing");
}

/* ---- logging ------------------------------------------------------------------------ */
void gr_log(const Component *c, int status, const char *category, const char *msg)
{
    if (c->emit != NULL) c->emit(c, status, category, msg);
}
static int category_on(const Component *c, const char *cat)
{
    if (!c->logging_on) return 0;
    if (c->ncats == 0) return 1;
    for (int i = 0; i < c->ncats; i++)
        if (strcmp(c->cats[i], cat) == 0 || strcmp(c->cats[i], "logAll") == 0) return 1;
    return 0;
}

typedef struct { int status; char *cat, *msg; } Msg;

static char *dup_utf8(PyObject *s, const char *fallback)
{
    const char *u = (s && PyUnicode_Check(s)) ? PyUnicode_AsUTF8AndSize(s, NULL) : NULL;
    if (!u) { PyErr_Clear(); u = fallback; }
    size_t n = strlen(u);
    char *d = (char *)malloc(n + 1);
    if (d) memcpy(d, u, n + 1);
    return d;
}

/* Deliver the slave's queued messages: (status, category, msg) tuples (georotor.fmi.Message)
 * or objects with those attributes. Taken off the queue and copied first, delivered with the
 * GIL released; a nested call (the logger calling back into this instance) leaves its
 * messages queued for the loop below. Called with the GIL held. */
void gr_drain_log(Component *c)
{
    if (c->log_queue == NULL || c->delivering) return;
    c->delivering = 1;
    for (;;) {
        Py_ssize_t n = PyList_Size(c->log_queue);
        if (n <= 0) { PyErr_Clear(); break; }
        PyObject *batch = PyList_GetSlice(c->log_queue, 0, n);
        if (!batch || PyList_SetSlice(c->log_queue, 0, n, NULL) != 0) { Py_XDECREF(batch); PyErr_Clear(); break; }
        Msg *m = (Msg *)calloc((size_t)n, sizeof(Msg));
        Py_ssize_t k = 0;
        for (Py_ssize_t i = 0; m && i < n; i++) {
            PyObject *e = PyList_GetItem(batch, i); /* borrowed */
            PyObject *st, *cat, *msg;
            if (PyTuple_Check(e) && PyTuple_Size(e) == 3) {
                st = PyTuple_GetItem(e, 0); cat = PyTuple_GetItem(e, 1); msg = PyTuple_GetItem(e, 2);
                Py_XINCREF(st); Py_XINCREF(cat); Py_XINCREF(msg);
            } else {
                st = PyObject_GetAttrString(e, "status");
                cat = PyObject_GetAttrString(e, "category");
                msg = PyObject_GetAttrString(e, "msg");
            }
            long status = st ? PyLong_AsLong(st) : 0;
            if (PyErr_Occurred()) { PyErr_Clear(); status = 0; }
            if (status < 0 || status > c->nm->max_status) status = GR_ERROR;
            const char *cs = (cat && PyUnicode_Check(cat)) ? PyUnicode_AsUTF8AndSize(cat, NULL) : NULL;
            if (!cs) { PyErr_Clear(); cs = "logAll"; }
            if (status > GR_OK || category_on(c, cs)) {
                m[k].status = (int)status;
                m[k].cat = dup_utf8(cat, "logAll");
                m[k].msg = dup_utf8(msg, "(unprintable message)");
                k++;
            }
            Py_XDECREF(st); Py_XDECREF(cat); Py_XDECREF(msg);
        }
        Py_DECREF(batch);
        if (k > 0 && c->emit) {
            PyThreadState *ts = PyEval_SaveThread();
            for (Py_ssize_t i = 0; i < k; i++)
                gr_log(c, m[i].status, m[i].cat ? m[i].cat : "logAll",
                          m[i].msg ? m[i].msg : "");
            PyEval_RestoreThread(ts);
        }
        for (Py_ssize_t i = 0; m && i < k; i++) { free(m[i].cat); free(m[i].msg); }
        free(m);
    }
    c->delivering = 0;
}

/* An exception escaped the Python layer: log it and answer an error (never fatal). */
int gr_py_error(Component *c, const char *where)
{
    if (PyErr_ExceptionMatches(PyExc_KeyboardInterrupt)) {
        PyErr_Clear();
        gr_drain_log(c);
        char buf[512];
        snprintf(buf, sizeof buf, "%s: interrupted (KeyboardInterrupt)%s; the instance's state "
                 "is undefined until %s or %s", where,
                 gr_host.started_interpreter ? "" : ": the interrupt is handed back to the host",
                 c->nm->reset, c->nm->free_instance);
        gr_log(c, GR_ERROR, "logStatusError", buf);
        if (!gr_host.started_interpreter) PyErr_SetInterrupt(); /* the host's Python raises it */
        return GR_ERROR;
    }
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    const char *text = "unknown Python error";
    PyObject *repr = value ? PyObject_Repr(value) : (type ? PyObject_Repr(type) : NULL);
    if (repr) {
        const char *s = PyUnicode_AsUTF8AndSize(repr, NULL);
        if (s) text = s;
    }
    PyErr_Clear();
    char buf[2048];
    snprintf(buf, sizeof buf, "%s: %s", where, text);
    gr_drain_log(c);
    gr_log(c, GR_ERROR, "logStatusError", buf);
    Py_XDECREF(repr); Py_XDECREF(type); Py_XDECREF(value); Py_XDECREF(tb);
    return GR_ERROR;
}

/* Convert a Python status result (an int) to a status. Steals the reference. */
int gr_status_of(Component *c, PyObject *r, const char *where)
{
    if (r == NULL) return gr_py_error(c, where);
    long s = PyLong_AsLong(r);
    Py_DECREF(r);
    if (PyErr_Occurred()) return gr_py_error(c, where);
    gr_drain_log(c);
    return (s < 0 || s > c->nm->max_status) ? GR_ERROR : (int)s;
}


/* Inputs stored directly by a set of Real/... (fast path) into slave.values, in C, before any
 * Python code of the slave runs. */
void gr_pull_inputs(Component *c)
{
    c->ctl[CTL_INPUTS_DIRTY] = 0;
    PyObject *values = PyObject_GetAttr(c->slave, c->values_name);
    if (values == NULL || !PyDict_Check(values)) { Py_XDECREF(values); PyErr_Clear(); return; }
    for (size_t i = 0; i < c->n_in; i++) {
        uint32_t vr = c->in_vr[i];
        PyObject *x = c->in_kind[i] == 'R' ? PyFloat_FromDouble(c->reals[vr])
                    : c->in_kind[i] == 'B' ? PyBool_FromLong(c->ints[vr]) : PyLong_FromLong(c->ints[vr]);
        if (x) { PyDict_SetItem(values, c->in_key[i], x); Py_DECREF(x); }
    }
    Py_DECREF(values);
    PyErr_Clear();
}

/* After an OK doStep: the slave's new outputs into the buffer (still F_FRESH), the lazy ones
 * not fresh any more. */
void gr_publish_step(Component *c)
{
    PyObject *values = PyObject_GetAttr(c->slave, c->values_name);
    if (values == NULL || !PyDict_Check(values)) {
        Py_XDECREF(values);
        PyErr_Clear();
        for (size_t i = 0; i < c->nvars; i++) c->flags[i] &= (uint8_t)~F_FRESH; /* ask Python */
        return;
    }
    for (size_t i = 0; i < c->n_out; i++) {
        PyObject *x = PyDict_GetItem(values, c->out_key[i]); /* borrowed */
        double d = x ? PyFloat_AsDouble(x) : -1.0;
        if (x == NULL || (d == -1.0 && PyErr_Occurred())) {
            PyErr_Clear();
            c->flags[c->out_vr[i]] &= (uint8_t)~F_FRESH;
        } else {
            c->reals[c->out_vr[i]] = d;
        }
    }
    for (size_t i = 0; i < c->n_lazy; i++) c->flags[c->lazy_vr[i]] &= (uint8_t)~F_FRESH;
    Py_DECREF(values);
}

/* every entry point: a checked instance, a live interpreter, the GIL */
/* ---- importing the slave: its own import spec, sys.path untouched --------------------- */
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

/* ---- buffers ------------------------------------------------------------------------ */
static void *array_address(PyObject *arr, size_t want_items, size_t itemsize)
{
    PyObject *is = PyObject_GetAttrString(arr, "itemsize");
    long isz = is ? PyLong_AsLong(is) : -1;
    Py_XDECREF(is);
    PyObject *info = PyObject_CallMethod(arr, "buffer_info", NULL); /* array.array: (addr, n) */
    void *p = NULL;
    if (info && PyTuple_Check(info) && PyTuple_Size(info) == 2 && isz == (long)itemsize) {
        p = PyLong_AsVoidPtr(PyTuple_GetItem(info, 0));
        long n = PyLong_AsLong(PyTuple_GetItem(info, 1));
        if (n < (long)want_items) p = NULL;
    }
    Py_XDECREF(info);
    if (PyErr_Occurred()) return NULL;
    if (!p) PyErr_SetString(PyExc_TypeError, "_fmi_buffers: arrays of the wrong type or size");
    return p;
}

/* slave._fmi_buffers() -> (kinds: bytes, reals: array('d'), ints: array('i'), flags:
 * array('B'), ctl: array('B')). A memoryview of each is kept: while it lives the array cannot be
 * resized (BufferError), so the addresses stay valid; the arrays stay alive as long as we hold
 * them. */
static int bind_buffers(Component *c)
{
    PyObject *r = PyObject_CallMethod(c->slave, "_fmi_buffers", NULL);
    if (!r) return -1;
    if (!PyTuple_Check(r) || PyTuple_Size(r) != 8 || !PyBytes_Check(PyTuple_GetItem(r, 0))) {
        Py_DECREF(r);
        PyErr_SetString(PyExc_TypeError, "_fmi_buffers must return (bytes, 4 arrays, 3 tuples)");
        return -1;
    }
    /* (vr, name) of the outputs copied after a step; vrs of the lazy outputs; (vr, name, kind)
     * of the inputs a set may store directly */
    PyObject *outs = PyTuple_GetItem(r, 5), *lazy = PyTuple_GetItem(r, 6), *ins = PyTuple_GetItem(r, 7);
    if (!PyTuple_Check(outs) || !PyTuple_Check(lazy) || !PyTuple_Check(ins)) {
        Py_DECREF(r);
        PyErr_SetString(PyExc_TypeError, "_fmi_buffers: items 5..7 must be tuples");
        return -1;
    }
    c->n_out = (size_t)PyTuple_Size(outs);
    c->n_lazy = (size_t)PyTuple_Size(lazy);
    c->n_in = (size_t)PyTuple_Size(ins);
    c->out_vr = (uint32_t *)calloc(c->n_out + 1, sizeof(uint32_t));
    c->out_key = (PyObject **)calloc(c->n_out + 1, sizeof(PyObject *));
    c->lazy_vr = (uint32_t *)calloc(c->n_lazy + 1, sizeof(uint32_t));
    c->in_vr = (uint32_t *)calloc(c->n_in + 1, sizeof(uint32_t));
    c->in_key = (PyObject **)calloc(c->n_in + 1, sizeof(PyObject *));
    c->in_kind = (char *)calloc(c->n_in + 1, 1);
    for (size_t i = 0; i < c->n_out; i++) {
        PyObject *e = PyTuple_GetItem(outs, (Py_ssize_t)i);
        c->out_vr[i] = (uint32_t)PyLong_AsUnsignedLong(PyTuple_GetItem(e, 0));
        c->out_key[i] = PyTuple_GetItem(e, 1);
        Py_XINCREF(c->out_key[i]);
    }
    for (size_t i = 0; i < c->n_lazy; i++)
        c->lazy_vr[i] = (uint32_t)PyLong_AsUnsignedLong(PyTuple_GetItem(lazy, (Py_ssize_t)i));
    for (size_t i = 0; i < c->n_in; i++) {
        PyObject *e = PyTuple_GetItem(ins, (Py_ssize_t)i);
        c->in_key[i] = PyTuple_GetItem(e, 0);
        Py_XINCREF(c->in_key[i]);
        c->in_vr[i] = (uint32_t)PyLong_AsUnsignedLong(PyTuple_GetItem(e, 1));
        const char *k = PyUnicode_AsUTF8AndSize(PyTuple_GetItem(e, 2), NULL);
        c->in_kind[i] = k ? k[0] : 'R';
    }
    c->values_name = PyUnicode_InternFromString("values");
    c->time_name = PyUnicode_InternFromString("time");
    if (PyErr_Occurred()) { Py_DECREF(r); return -1; }
    c->kinds_obj = PyTuple_GetItem(r, 0);
    Py_INCREF(c->kinds_obj);
    c->nvars = (size_t)PyBytes_Size(c->kinds_obj);
    c->kinds = PyBytes_AsString(c->kinds_obj);
    size_t sizes[4] = {sizeof(double), sizeof(int32_t), 1, 1};
    size_t counts[4] = {c->nvars, c->nvars, c->nvars, 4};
    void *ptrs[4] = {0};
    for (int i = 0; i < 4; i++) {
        c->bufs[i] = PyTuple_GetItem(r, i + 1);
        Py_INCREF(c->bufs[i]);
        c->views[i] = PyMemoryView_FromObject(c->bufs[i]);
        if (!c->views[i]) { Py_DECREF(r); return -1; }
        ptrs[i] = array_address(c->bufs[i], counts[i], sizes[i]);
        if (!ptrs[i]) { Py_DECREF(r); return -1; }
    }
    Py_DECREF(r);
    for (size_t i = 0; i < c->n_out; i++)
        if (c->out_vr[i] >= c->nvars) { PyErr_SetString(PyExc_ValueError, "_fmi_buffers: vr"); return -1; }
    for (size_t i = 0; i < c->n_lazy; i++)
        if (c->lazy_vr[i] >= c->nvars) { PyErr_SetString(PyExc_ValueError, "_fmi_buffers: vr"); return -1; }
    for (size_t i = 0; i < c->n_in; i++)
        if (c->in_vr[i] >= c->nvars) { PyErr_SetString(PyExc_ValueError, "_fmi_buffers: vr"); return -1; }
    c->reals = (double *)ptrs[0];
    c->ints = (int32_t *)ptrs[1];
    c->flags = (uint8_t *)ptrs[2];
    c->ctl = (uint8_t *)ptrs[3];
    return 0;
}

/* slave._fmi_arrays() -> ((vr, elements: array('d'), fresh: array('B')), ...) (FMI 3.0's array
 * outputs; none for FMI 2.0), pinned as bind_buffers pins its arrays */
static int bind_arrays(Component *c)
{
    PyObject *r = PyObject_CallMethod(c->slave, "_fmi_arrays", NULL);
    if (!r) return -1;
    if (!PyTuple_Check(r)) {
        Py_DECREF(r);
        PyErr_SetString(PyExc_TypeError, "_fmi_arrays must return a tuple");
        return -1;
    }
    size_t n = (size_t)PyTuple_Size(r);
    c->arr_vr = (uint32_t *)calloc(n + 1, sizeof(uint32_t));
    c->arr_ptr = (double **)calloc(n + 1, sizeof(double *));
    c->arr_len = (size_t *)calloc(n + 1, sizeof(size_t));
    c->arr_fresh = (uint8_t **)calloc(n + 1, sizeof(uint8_t *));
    c->arr_pins = (PyObject **)calloc(4 * n + 1, sizeof(PyObject *));
    if (!c->arr_vr || !c->arr_ptr || !c->arr_len || !c->arr_fresh || !c->arr_pins) {
        Py_DECREF(r);
        PyErr_NoMemory();
        return -1;
    }
    for (size_t i = 0; i < n; i++) {
        PyObject *e = PyTuple_GetItem(r, (Py_ssize_t)i);
        if (!PyTuple_Check(e) || PyTuple_Size(e) != 3) {
            Py_DECREF(r);
            PyErr_SetString(PyExc_TypeError, "_fmi_arrays: (vr, elements, fresh) each");
            return -1;
        }
        PyObject *elements = PyTuple_GetItem(e, 1), *fresh = PyTuple_GetItem(e, 2);
        PyObject *len = PyObject_CallMethod(elements, "__len__", NULL);
        size_t k = len ? (size_t)PyLong_AsSsize_t(len) : 0;
        Py_XDECREF(len);
        c->arr_pins[4 * i] = elements; Py_INCREF(elements);
        c->arr_pins[4 * i + 1] = fresh; Py_INCREF(fresh);
        c->arr_pins[4 * i + 2] = PyMemoryView_FromObject(elements);
        c->arr_pins[4 * i + 3] = PyMemoryView_FromObject(fresh);
        c->n_arr = i + 1; /* (what is pinned is released, whatever fails next) */
        c->arr_vr[i] = (uint32_t)PyLong_AsUnsignedLong(PyTuple_GetItem(e, 0));
        c->arr_len[i] = k;
        c->arr_ptr[i] = (double *)array_address(elements, k, sizeof(double));
        c->arr_fresh[i] = c->arr_ptr[i] ? (uint8_t *)array_address(fresh, 1, 1) : NULL;
        if (PyErr_Occurred() || !c->arr_pins[4 * i + 2] || !c->arr_pins[4 * i + 3]
            || !c->arr_ptr[i] || !c->arr_fresh[i]) {
            Py_DECREF(r);
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "_fmi_arrays: buffers");
            return -1;
        }
    }
    Py_DECREF(r);
    return 0;
}

static void release_arrays(Component *c)
{
    for (size_t i = 0; c->arr_pins && i < c->n_arr; i++) {
        for (int j = 2; j < 4; j++) {
            if (c->arr_pins[4 * i + j]) {
                PyObject *r = PyObject_CallMethod(c->arr_pins[4 * i + j], "release", NULL);
                if (!r) PyErr_Clear();
                Py_XDECREF(r);
            }
        }
        for (int j = 0; j < 4; j++) Py_CLEAR(c->arr_pins[4 * i + j]);
    }
    free(c->arr_vr); free(c->arr_ptr); free(c->arr_len); free(c->arr_fresh); free(c->arr_pins);
    c->arr_vr = NULL; c->arr_ptr = NULL; c->arr_len = NULL; c->arr_fresh = NULL;
    c->arr_pins = NULL; c->n_arr = 0;
}

static void release_buffers(Component *c)
{
    release_arrays(c);
    for (int i = 0; i < 4; i++) {
        if (c->views[i]) {
            PyObject *r = PyObject_CallMethod(c->views[i], "release", NULL);
            if (!r) PyErr_Clear();
            Py_XDECREF(r);
        }
        Py_CLEAR(c->views[i]);
        Py_CLEAR(c->bufs[i]);
    }
    Py_CLEAR(c->kinds_obj);
    for (size_t i = 0; c->out_key && i < c->n_out; i++) Py_XDECREF(c->out_key[i]);
    for (size_t i = 0; c->in_key && i < c->n_in; i++) Py_XDECREF(c->in_key[i]);
    free(c->out_vr); free(c->out_key); free(c->lazy_vr); free(c->in_vr); free(c->in_key); free(c->in_kind);
    c->out_vr = c->lazy_vr = c->in_vr = NULL; c->out_key = c->in_key = NULL; c->in_kind = NULL;
    c->n_out = c->n_lazy = c->n_in = 0;
    Py_CLEAR(c->values_name);
    Py_CLEAR(c->time_name);
    c->reals = NULL; c->ints = NULL; c->flags = NULL; c->ctl = NULL; c->kinds = NULL; c->nvars = 0;
}

/* ---- life of an instance ------------------------------------------------------------ */
Component *gr_instantiate(const GrNames *nm, const char *instanceName, const char *guid,
                          const char *res, int visible, int loggingOn, gr_emit_fn *emit,
                          void *log_env, void (*log_fn)(void))
{
    /* the loader checked: the type, resources, the GUID, a live interpreter */
    if (!gr_py_alive()) return NULL;
    Component *c = (Component *)calloc(1, sizeof(Component));
    if (!c) return NULL;
    c->nm = nm;
    c->emit = log_fn ? emit : NULL;
    c->log_env = log_env;
    c->log_fn = log_fn;
    const char *name = instanceName ? instanceName : "";
    c->name = (char *)malloc(strlen(name) + 1);
    if (!c->name) { free(c); return NULL; }
    strcpy(c->name, name);
    char *module = res ? read_first_line(res, "slavemodule.txt") : NULL;
    char *klass = res ? read_first_line(res, "slaveclass.txt") : NULL;
    if (!res || !module || !klass) {
        if (res && (!module || !klass)) {
            char buf[200];
            snprintf(buf, sizeof buf, "%s: resources/slavemodule.txt or slaveclass.txt not found",
                     nm->instantiate);
            gr_log(c, GR_ERROR, "logStatusError", buf);
        }
        free(module); free(klass); free(c->name); free(c);
        return NULL;
    }
    c->logging_on = loggingOn ? 1 : 0;

    PyGILState_STATE gil = PyGILState_Ensure();
    if (gr_kind_str[0] == NULL) {
        const char *k[4] = {"Real", "Integer", "Boolean", "String"};
        for (int i = 0; i < 4; i++) gr_kind_str[i] = PyUnicode_InternFromString(k[i]);
    }
    if (c->logging_on) {
        PyObject *sys = PyImport_ImportModule("sys");
        PyObject *ver = sys ? PyObject_GetAttrString(sys, "version") : NULL;
        PyObject *exe = sys ? PyObject_GetAttrString(sys, "executable") : NULL;
        PyObject *pre = sys ? PyObject_GetAttrString(sys, "prefix") : NULL;
        const char *v = ver ? PyUnicode_AsUTF8AndSize(ver, NULL) : "?";
        const char *e = exe ? PyUnicode_AsUTF8AndSize(exe, NULL) : "?";
        const char *p = pre ? PyUnicode_AsUTF8AndSize(pre, NULL) : "?";
        PyErr_Clear();
        char buf[2400];
        snprintf(buf, sizeof buf, "%s: Python %.80s (sys.executable %s, sys.prefix "
                 "%s) from %s%s", nm->instantiate, v ? v : "?", e ? e : "?", p ? p : "?",
                 gr_host.python_source, gr_host.started_interpreter ? ", started by this FMU" : "");
        gr_log(c, GR_OK, "logAll", buf);
        Py_XDECREF(sys); Py_XDECREF(ver); Py_XDECREF(exe); Py_XDECREF(pre);
    }
    PyObject *load = loader_fn(); /* borrowed (kept for the process's life) */
    PyObject *cls = load ? PyObject_CallFunction(load, "sss", res, module, klass) : NULL;
    if (cls) {
        PyObject *args = PyTuple_New(0);
        PyObject *kw = Py_BuildValue("{s:s,s:s,s:O,s:s}", "instance_name", c->name, "resources",
                                     res, "visible", visible ? Py_True : Py_False, "guid",
                                     guid ? guid : "");
        c->slave = (args && kw) ? PyObject_Call(cls, args, kw) : NULL;
        Py_XDECREF(args); Py_XDECREF(kw);
        Py_DECREF(cls);
    }
    const char *fail = NULL;
    char failbuf[1800], what[200];
    if (c->slave == NULL) {
        snprintf(failbuf, sizeof failbuf, "%s (the FMU needs Python with the "
                 "packages in resources/requirements.txt; this process runs %s)",
                 nm->instantiate, gr_host.python_source);
        fail = failbuf;
    } else {
        c->do_step = PyObject_GetAttrString(c->slave, "_fmi_do_step");
        c->get = PyObject_GetAttrString(c->slave, "_fmi_get");
        c->set = PyObject_GetAttrString(c->slave, "_fmi_set");
        c->log_queue = PyObject_GetAttrString(c->slave, "log_queue");
        /* the slave's messages name this version's calls (Slave._fmi_use_version) */
        PyObject *uv = nm->version == 2 ? (Py_INCREF(Py_None), Py_None)
                                        : PyObject_CallMethod(c->slave, "_fmi_use_version", "(i)",
                                                              nm->version);
        if (!c->do_step || !c->get || !c->set || !c->log_queue || !PyList_Check(c->log_queue)
            || !uv) {
            snprintf(what, sizeof what, "%s (the slave lacks the georotor FMI interface)",
                     nm->instantiate);
            fail = what;
        } else if (bind_buffers(c) != 0 || (nm->version == 3 && bind_arrays(c) != 0)) {
            snprintf(what, sizeof what, "%s (the slave's value buffers)", nm->instantiate);
            fail = what;
        }
        Py_XDECREF(uv);
    }
    if (fail) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "bad slave");
        gr_py_error(c, fail);
        release_buffers(c);
        Py_XDECREF(c->do_step); Py_XDECREF(c->get); Py_XDECREF(c->set);
        Py_XDECREF(c->log_queue); Py_XDECREF(c->slave);
        PyGILState_Release(gil);
        free(c->name); free(c); free(module); free(klass);
        return NULL;
    }
    gr_drain_log(c);
    PyGILState_Release(gil);
    c->magic = COMP_MAGIC;
    reg_add(c, K_COMP);
    free(module); free(klass);
    return c;
}

static void free_states_of(Component *c, int with_python);

void gr_really_free(Component *c)
{
    /* called with the GIL held and Python alive */
    free_states_of(c, 1);
    PyObject *r = PyObject_CallMethod(c->slave, "_fmi_free", NULL);
    if (r == NULL) PyErr_Clear();
    Py_XDECREF(r);
    release_buffers(c);
    Py_XDECREF(c->log_queue); Py_XDECREF(c->do_step); Py_XDECREF(c->get); Py_XDECREF(c->set);
    Py_XDECREF(c->slave); Py_XDECREF(c->strings);
    c->magic = DEAD_MAGIC;
    for (int i = 0; i < c->ncats; i++) free(c->cats[i]);
    free(c->cats);
    free(c->name);
    free(c);
}

void gr_free_instance(void *comp, const GrNames *nm)
{
    Component *c = gr_checked(comp, nm->free_instance, nm);
    if (c == NULL) return;
    /* unregister first: from now on every call with this pointer is refused */
    reg_remove(c);
    pthread_mutex_lock(&reg_lock);
    freed_ring[freed_next % 64].p = c;
    gr_strlcpy(freed_ring[freed_next % 64].name, c->name, 64);
    freed_next++;
    pthread_mutex_unlock(&reg_lock);
    if (!gr_py_alive()) {
        /* the interpreter is gone: its objects with it. Free our C memory only. */
        free_states_of(c, 0);
        c->magic = DEAD_MAGIC;
        free(c->name);
        free(c);
        return;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    if (c->depth > 0) c->free_pending = 1; /* freed from inside its own logger: later */
    else gr_really_free(c);
    PyGILState_Release(gil);
}

int gr_set_debug_logging(Component *c, int loggingOn, size_t nCategories,
                         const char *const categories[])
{
    c->logging_on = loggingOn ? 1 : 0;
    for (int i = 0; i < c->ncats; i++) free(c->cats[i]);
    free(c->cats);
    c->cats = NULL;
    c->ncats = 0;
    if (nCategories > 0 && categories != NULL) {
        c->cats = (char **)calloc(nCategories, sizeof(char *));
        for (size_t i = 0; c->cats && i < nCategories; i++)
            if (categories[i]) {
                c->cats[c->ncats] = (char *)malloc(strlen(categories[i]) + 1);
                strcpy(c->cats[c->ncats++], categories[i]);
            }
    }
    return GR_OK;
}

/* slave.<pyname>() -> status */
int gr_call0(Component *c, const char *pyname, const char *where)
{
    return gr_status_of(c, PyObject_CallMethod(c->slave, pyname, NULL), where);
}

/* ---- getters and setters -------------------------------------------------------------- */
PyObject *gr_vr_list(const uint32_t vr[], size_t nvr)
{
    PyObject *l = PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; l && i < nvr; i++) PyList_SetItem(l, (Py_ssize_t)i, PyLong_FromUnsignedLong(vr[i]));
    return l;
}

/* the slow path: slave._fmi_get(kind, vrs) -> (status, values) */
PyObject *gr_call_get(Component *c, int kind, const uint32_t vr[], size_t nvr, int *st)
{
    return gr_call_get_n(c, kind, vr, nvr, nvr, st, NULL);
}

/* the same with ``nvalues`` values expected (FMI 3.0: arrays count their elements); another
 * count is refused with a message naming ``where`` (NULL: refused without one) */
PyObject *gr_call_get_n(Component *c, int kind, const uint32_t vr[], size_t nvr,
                        size_t nvalues, int *st, const char *where)
{
    PyObject *vrs = gr_vr_list(vr, nvr);
    PyObject *r = vrs ? PyObject_CallFunctionObjArgs(c->get, gr_kind_str[kind], vrs, NULL) : NULL;
    Py_XDECREF(vrs);
    if (r == NULL) { *st = gr_py_error(c, c->nm->get); return NULL; }
    PyObject *s = PyTuple_Check(r) ? PyTuple_GetItem(r, 0) : NULL;
    PyObject *vals = PyTuple_Check(r) ? PyTuple_GetItem(r, 1) : NULL;
    if (s == NULL || vals == NULL || !PyList_Check(vals)) {
        Py_DECREF(r);
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "_fmi_get: bad result");
        *st = gr_py_error(c, c->nm->get);
        return NULL;
    }
    long sv = PyLong_AsLong(s);
    *st = (sv < 0 || sv > 4) ? GR_ERROR : (int)sv;
    gr_drain_log(c);
    if (*st > GR_WARNING || PyList_Size(vals) != (Py_ssize_t)nvalues) {
        if (*st <= GR_WARNING) {
            *st = GR_ERROR;
            if (where) {
                char buf[300];
                snprintf(buf, sizeof buf, "%s: nValues is %zu, but the %zu variables referenced "
                         "have %zd values", where, nvalues, nvr, PyList_Size(vals));
                gr_log(c, GR_ERROR, "logStatusError", buf);
            }
        }
        Py_DECREF(r);
        return NULL;
    }
    Py_INCREF(vals);
    Py_DECREF(r);
    return vals;
}

int gr_py_as_boolean(PyObject *v) { return PyObject_IsTrue(v) > 0; }

/* strings: the UTF-8 buffers live as long as the str objects (kept until the next get) */
int gr_get_strings(Component *c, const uint32_t vr[], size_t nvr, const char *value[],
                   const char *where)
{
    int st = GR_ERROR;
    PyObject *vals = gr_call_get(c, 3, vr, nvr, &st);
    if (vals) {
        Py_XDECREF(c->strings);
        c->strings = vals;
        for (size_t i = 0; i < nvr; i++) {
            PyObject *s = PyList_GetItem(vals, (Py_ssize_t)i);
            const char *u = PyUnicode_Check(s) ? PyUnicode_AsUTF8AndSize(s, NULL) : NULL;
            if (u == NULL) {
                if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "not a str");
                st = gr_py_error(c, where);
                break;
            }
            value[i] = u;
        }
    }
    return st;
}

int gr_call_set(Component *c, int kind, const uint32_t vr[], size_t nvr, PyObject *vals)
{
    if (vals == NULL) return gr_py_error(c, c->nm->set);
    PyObject *vrs = gr_vr_list(vr, nvr);
    PyObject *r = vrs ? PyObject_CallFunctionObjArgs(c->set, gr_kind_str[kind], vrs, vals, NULL) : NULL;
    Py_XDECREF(vrs);
    Py_DECREF(vals);
    return gr_status_of(c, r, c->nm->set);
}

int gr_set_strings(Component *c, const uint32_t vr[], size_t nvr, const char *const value[])
{
    PyObject *vals = PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; vals && i < nvr; i++) {
        PyObject *s = value[i] ? PyUnicode_DecodeUTF8(value[i], (Py_ssize_t)strlen(value[i]), "replace")
                               : (Py_INCREF(Py_None), Py_None);
        PyList_SetItem(vals, (Py_ssize_t)i, s);
    }
    return gr_call_set(c, 3, vr, nvr, vals);
}

/* ---- FMU state: tagged, registered, owned by an instance ------------------------------- */
static int state_ok(Component *c, void *s, const char *where)
{
    if (s == NULL) {
        char buf[256];
        snprintf(buf, sizeof buf, "%s: the FMU state is NULL", where);
        gr_log(c, GR_ERROR, "logStatusError", buf);
        return 0;
    }
    if (!reg_is(s, K_STATE) || ((State *)s)->magic != STATE_MAGIC) {
        char buf[400];
        snprintf(buf, sizeof buf, "%s: %p is not an FMU state of this FMU (never made by its "
                 "%s/%s, or already freed)", where, s, c->nm->get_state, c->nm->deserialize);
        gr_log(c, GR_ERROR, "logStatusError", buf);
        return 0;
    }
    return 1;
}

static void free_state(State *s, int with_python)
{
    reg_remove(s);
    s->magic = DEAD_MAGIC;
    if (with_python) Py_XDECREF(s->obj);
    free(s);
}

static void free_states_of(Component *c, int with_python)
{
    /* states die with their instance (the master must not use them after freeing it) */
    for (;;) {
        State *victim = NULL;
        pthread_mutex_lock(&reg_lock);
        for (size_t i = 0; i < cap && !victim; i++)
            if (slots[i].kind == K_STATE && ((State *)slots[i].p)->owner == c) victim = (State *)slots[i].p;
        pthread_mutex_unlock(&reg_lock);
        if (!victim) break;
        free_state(victim, with_python);
    }
}

/* *state: NULL (make a new one) or a state of this instance to overwrite */
static int store_state(Component *c, void **state, PyObject *obj, const char *where)
{
    if (*state != NULL) {
        if (!state_ok(c, *state, where)) { Py_DECREF(obj); return GR_ERROR; }
        State *s = (State *)*state;
        Py_XDECREF(s->obj);
        s->obj = obj;
        s->owner = c;
        return GR_OK;
    }
    State *s = (State *)calloc(1, sizeof(State));
    if (!s) { Py_DECREF(obj); return GR_ERROR; }
    s->magic = STATE_MAGIC;
    s->owner = c;
    s->obj = obj;
    reg_add(s, K_STATE);
    *state = s;
    return GR_OK;
}

/* "<call> (*<FMUstate> must be NULL or a state to overwrite)" */
static const char *overwrite_hint(Component *c, const char *where, char *buf, size_t n)
{
    snprintf(buf, n, "%s (*%s must be NULL or a state to overwrite)", where, c->nm->state_word);
    return buf;
}

int gr_get_state(Component *c, void **state)
{
    const char *where = c->nm->get_state;
    char hint[200], buf[200];
    if (state == NULL) {
        snprintf(buf, sizeof buf, "%s: %s pointer is NULL", where, c->nm->state_word);
        gr_log(c, GR_ERROR, "logStatusError", buf);
        return GR_ERROR;
    }
    if (*state != NULL && !state_ok(c, *state, overwrite_hint(c, where, hint, sizeof hint)))
        return GR_ERROR; /* refused before any Python work */
    PyObject *r = PyObject_CallMethod(c->slave, "_fmi_get_state", NULL);
    if (r == NULL) return gr_py_error(c, where);
    gr_drain_log(c);
    return store_state(c, state, r, where);
}

int gr_set_state(Component *c, void *state)
{
    const char *where = c->nm->set_state;
    if (!state_ok(c, state, where)) return GR_ERROR;
    return gr_status_of(c, PyObject_CallMethod(c->slave, "_fmi_set_state", "(O)",
                                               ((State *)state)->obj), where);
}

int gr_free_state(Component *c, void **state)
{
    if (state == NULL || *state == NULL) return GR_OK; /* nothing to free */
    if (!state_ok(c, *state, c->nm->free_state)) return GR_ERROR;
    free_state((State *)*state, 1);
    *state = NULL;
    return GR_OK;
}

static PyObject *serialize(Component *c, void *state)
{
    return PyObject_CallMethod(c->slave, "_fmi_serialize", "(O)", ((State *)state)->obj);
}

int gr_state_size(Component *c, void *state, size_t *size)
{
    const char *where = c->nm->state_size;
    char buf[200];
    if (size == NULL) {
        snprintf(buf, sizeof buf, "%s: size is NULL", where);
        gr_log(c, GR_ERROR, "logStatusError", buf);
        return GR_ERROR;
    }
    if (!state_ok(c, state, where)) return GR_ERROR;
    PyObject *b = serialize(c, state);
    if (b == NULL || !PyBytes_Check(b)) {
        if (b && !PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "not bytes");
        Py_XDECREF(b);
        return gr_py_error(c, where);
    }
    *size = (size_t)PyBytes_Size(b);
    Py_DECREF(b);
    return GR_OK;
}

int gr_serialize(Component *c, void *state, char *bytes, size_t size)
{
    const char *where = c->nm->serialize;
    char msg[200];
    if (bytes == NULL) {
        snprintf(msg, sizeof msg, "%s: bytes is NULL", where);
        gr_log(c, GR_ERROR, "logStatusError", msg);
        return GR_ERROR;
    }
    if (!state_ok(c, state, where)) return GR_ERROR;
    int st = GR_ERROR;
    PyObject *b = serialize(c, state);
    char *buf = NULL;
    Py_ssize_t n = 0;
    if (b == NULL || PyBytes_AsStringAndSize(b, &buf, &n) != 0) {
        st = gr_py_error(c, where);
    } else if ((size_t)n > size) {
        snprintf(msg, sizeof msg, "%s: buffer too small", where);
        gr_log(c, GR_ERROR, "logStatusError", msg);
    } else {
        memcpy(bytes, buf, (size_t)n);
        st = GR_OK;
    }
    Py_XDECREF(b);
    return st;
}

int gr_deserialize(Component *c, const char *bytes, size_t size, void **state)
{
    const char *where = c->nm->deserialize;
    char hint[200], msg[200];
    if (state == NULL || (bytes == NULL && size > 0)) {
        snprintf(msg, sizeof msg, "%s: NULL argument", where);
        gr_log(c, GR_ERROR, "logStatusError", msg);
        return GR_ERROR;
    }
    if (*state != NULL && !state_ok(c, *state, overwrite_hint(c, where, hint, sizeof hint)))
        return GR_ERROR;
    PyObject *b = PyBytes_FromStringAndSize(bytes, (Py_ssize_t)size);
    PyObject *r = b ? PyObject_CallMethod(c->slave, "_fmi_deserialize", "(O)", b) : NULL;
    Py_XDECREF(b);
    if (r == NULL) return gr_py_error(c, where);
    if (r == Py_None) { /* the Python layer refused the blob (and logged why) */
        Py_DECREF(r);
        gr_drain_log(c);
        return GR_ERROR;
    }
    gr_drain_log(c);
    return store_state(c, state, r, where);
}

/* ---- stepping ------------------------------------------------------------------------ */
int gr_do_step(Component *c, double t, double H, int no_set_prior, const char *where)
{
    PyObject *tt = PyFloat_FromDouble(t);
    PyObject *HH = PyFloat_FromDouble(H);
    PyObject *nsp = no_set_prior ? Py_True : Py_False;
    PyObject *r = (tt && HH) ? PyObject_CallFunctionObjArgs(c->do_step, tt, HH, nsp, NULL) : NULL;
    Py_XDECREF(tt); Py_XDECREF(HH);
    if (r != NULL && PyLong_Check(r)) { /* the hot path: no log unless queued */
        long s = PyLong_AsLong(r);
        Py_DECREF(r);
        if (s == GR_OK || s == GR_WARNING) gr_publish_step(c);
        if (PyList_Size(c->log_queue) > 0) gr_drain_log(c);
        return (s < 0 || s > c->nm->max_status) ? GR_ERROR : (int)s;
    }
    return gr_status_of(c, r, where);
}
