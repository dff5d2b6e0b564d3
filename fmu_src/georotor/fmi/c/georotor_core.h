/*
 * georotor_core.h: the shared C part of a georotor FMU's FMI layer (georotor_core.c), over which
 * the thin entry layers of each FMI version sit (fmi2_python.c: fmi2Functions, fmi3_python.c:
 * fmi3Functions), as the Reference-FMUs split theirs: the Python embedding (importing the slave,
 * calling it, its exceptions), the registry of live pointers, logging, the value buffers, FMU
 * states and the enforcement of the interpreter's lifetime are here once; an entry layer only
 * converts its version's arguments and names. A layer binary is the core plus one entry layer
 * (resources/georotor_layer.so of an FMI 2.0 or an FMI 3.0 FMU).
 *
 * Statuses are ints: fmi2Status and fmi3Status agree on OK..Fatal (0..4; FMI 2.0 section
 * 2.1.3, FMI 3.0 section 2.2.3).
 */
#ifndef GEOROTOR_CORE_H
#define GEOROTOR_CORE_H

#define Py_LIMITED_API 0x030A0000
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <pthread.h>
#include <stdint.h>

#include "georotor_common.h"

#define GR_OK 0
#define GR_WARNING 1
#define GR_DISCARD 2
#define GR_ERROR 3
#define GR_FATAL 4

#define COMP_MAGIC 0x47524f54434f4d50ULL  /* "GROTCOMP" */
#define STATE_MAGIC 0x47524f5453544154ULL /* "GROTSTAT" */
#define DEAD_MAGIC 0xdeadbeefdeadbeefULL

/* per-variable flags the slave keeps in its flags buffer */
#define F_FRESH 1 /* the buffer holds the current value and a get is legal now */
#define F_DIRECT_SET 2 /* a set may be stored in the buffer (finite Real / any Int/Bool) */
/* control bytes */
#define CTL_INPUTS_DIRTY 0 /* the C layer stored a set: the slave must pull before using values */
#define CTL_EARLY_RETURN_ALLOWED 1 /* FMI 3.0: the master allows early return (set here) */
#define CTL_RETURNED_EARLY 2 /* the slave's last step ended before its end (slave.time) */

/* How a version names what the core says (its messages name the host's calls). */
typedef struct {
    int version;              /* 2 or 3 */
    int max_status;           /* the largest status the version has (fmi2Pending 5, fmi3Fatal 4) */
    const char *error;        /* "fmi2Error" */
    const char *instantiate, *free_instance, *reset;
    const char *get, *set, *get_null; /* "fmi2Get", "fmi2Set", "fmi2Get: vr or value is NULL" */
    const char *get_state, *set_state, *free_state, *state_size, *serialize, *deserialize;
    const char *state_word;   /* "FMUstate" (FMI 2.0) / "FMUState" (FMI 3.0) */
} GrNames;

struct Component;
/* the version's logger call: one message, already formatted */
typedef void gr_emit_fn(const struct Component *c, int status, const char *category, const char *msg);

typedef struct Component {
    uint64_t magic;
    PyObject *slave, *log_queue, *do_step, *get, *set, *strings;
    PyObject *bufs[4], *views[4]; /* reals, ints, flags, ctl arrays and memoryviews (pins) */
    double *reals;
    int32_t *ints;
    uint8_t *flags, *ctl;
    const char *kinds; /* per value reference: 'R', 'I', 'B', 'S' (owned by kinds_obj) */
    PyObject *kinds_obj;
    PyObject *values_name; /* "values": slave.values, the dict of current values */
    PyObject *time_name;   /* "time": slave.time, the FMU's time */
    size_t n_out, n_lazy, n_in;
    uint32_t *out_vr, *lazy_vr, *in_vr; /* copied after each OK doStep / stale after it / direct inputs */
    PyObject **out_key, **in_key;
    char *in_kind;
    size_t nvars;
    /* FMI 3.0 array outputs (Slave._fmi_arrays): vr, elements, length, freshness byte; the
     * arrays and a memoryview of each are held (pins) */
    size_t n_arr;
    uint32_t *arr_vr;
    double **arr_ptr;
    size_t *arr_len;
    uint8_t **arr_fresh;
    PyObject **arr_pins;
    const GrNames *nm;
    gr_emit_fn *emit;  /* NULL: no logger */
    void *log_env;     /* the host's componentEnvironment / instanceEnvironment */
    void (*log_fn)(void); /* the host's logger, called through emit */
    char *name;
    int logging_on;
    int ncats;
    char **cats;
    int delivering, depth, free_pending;
} Component;

typedef struct {
    uint64_t magic;
    Component *owner;
    PyObject *obj;
} State;

extern GeorotorHostInfo gr_host;
extern PyObject *gr_kind_str[4]; /* "Real", "Integer", "Boolean", "String" */

/* the entry layer's start (the loader's info) */
void gr_layer_init(const GeorotorHostInfo *info);

/* pointers and the interpreter */
Component *gr_checked(void *comp, const char *where, const GrNames *nm);
int gr_py_alive(void);
void gr_dead_note(const char *where, const GrNames *nm);

/* logging and Python's answers */
void gr_log(const Component *c, int status, const char *category, const char *msg);
void gr_drain_log(Component *c);
int gr_py_error(Component *c, const char *where);
int gr_status_of(Component *c, PyObject *r, const char *where);

/* values */
void gr_pull_inputs(Component *c);
void gr_publish_step(Component *c);
PyObject *gr_vr_list(const uint32_t vr[], size_t nvr);
PyObject *gr_call_get(Component *c, int kind, const uint32_t vr[], size_t nvr, int *st);
PyObject *gr_call_get_n(Component *c, int kind, const uint32_t vr[], size_t nvr,
                        size_t nvalues, int *st, const char *where);
int gr_call_set(Component *c, int kind, const uint32_t vr[], size_t nvr, PyObject *vals);
int gr_py_as_boolean(PyObject *v);
int gr_get_strings(Component *c, const uint32_t vr[], size_t nvr, const char *value[],
                   const char *where);
int gr_set_strings(Component *c, const uint32_t vr[], size_t nvr, const char *const value[]);

/* life of an instance: res is the resources folder (a path) */
Component *gr_instantiate(const GrNames *nm, const char *instanceName, const char *guid,
                          const char *res, int visible, int loggingOn, gr_emit_fn *emit,
                          void *log_env, void (*log_fn)(void));
void gr_really_free(Component *c);
void gr_free_instance(void *comp, const GrNames *nm);
int gr_set_debug_logging(Component *c, int loggingOn, size_t n, const char *const categories[]);
int gr_call0(Component *c, const char *pyname, const char *where);
int gr_do_step(Component *c, double t, double H, int no_set_prior, const char *where);

/* FMU states */
int gr_get_state(Component *c, void **state);
int gr_set_state(Component *c, void *state);
int gr_free_state(Component *c, void **state);
int gr_state_size(Component *c, void *state, size_t *size);
int gr_serialize(Component *c, void *state, char *bytes, size_t size);
int gr_deserialize(Component *c, const char *bytes, size_t size, void **state);

/* every entry point: a checked instance, a live interpreter, the GIL */
#define GR_ENTER(N, where)                                                                 \
    Component *c = gr_checked(comp, where, N);                                             \
    if (c == NULL) return GR_ERROR;                                                        \
    if (!gr_py_alive()) { gr_dead_note(where, N); return GR_ERROR; }                       \
    PyGILState_STATE gil_ = PyGILState_Ensure();                                           \
    int st_ = GR_ERROR;                                                                    \
    c->depth++;                                                                            \
    if (c->ctl && c->ctl[CTL_INPUTS_DIRTY]) gr_pull_inputs(c);
#define GR_LEAVE                                                                           \
    if (--c->depth == 0 && c->free_pending) gr_really_free(c);                             \
    PyGILState_Release(gil_);                                                              \
    return st_;

/* The fast path of a get: every vr of the right kind and fresh in the buffer; no Python, no
 * GIL. The buffers are written only by the slave inside calls of this same instance, which the
 * master does not overlap with this one (FMI: one instance, one thread at a time). */
#define GR_FAST_GET(N, KCHAR, SRC, CONV)                                                    \
    Component *fc = gr_checked(comp, where, N);                                            \
    if (fc == NULL) return GR_ERROR;                                                       \
    if (nvr > 0 && (vr == NULL || value == NULL)) {                                        \
        if (!gr_py_alive()) return GR_ERROR;                                               \
        PyGILState_STATE g = PyGILState_Ensure();                                          \
        gr_log(fc, GR_ERROR, "logStatusError", (N)->get_null);                             \
        PyGILState_Release(g);                                                             \
        return GR_ERROR;                                                                   \
    }                                                                                      \
    if (fc->flags && gr_py_alive()) {                                                      \
        size_t i = 0;                                                                      \
        for (; i < nvr; i++) {                                                             \
            uint32_t v = vr[i];                                                            \
            if (v >= fc->nvars || fc->kinds[v] != KCHAR || !(fc->flags[v] & F_FRESH)) break; \
            value[i] = CONV(fc->SRC[v]);                                                   \
        }                                                                                  \
        if (i == nvr) return GR_OK;                                                        \
    }

/* The fast path of a set: every vr directly settable now (the slave says so per variable),
 * every Real finite; all or nothing. The slave pulls the values before it next uses them. */
#define GR_FAST_SET(N, KCHAR, DST, OK_VALUE)                                                \
    Component *fc = gr_checked(comp, where, N);                                            \
    if (fc == NULL) return GR_ERROR;                                                       \
    if (nvr > 0 && vr != NULL && value != NULL && fc->flags && gr_py_alive()) {            \
        size_t i = 0;                                                                      \
        for (; i < nvr; i++) {                                                             \
            uint32_t v = vr[i];                                                            \
            if (v >= fc->nvars || fc->kinds[v] != KCHAR || !(fc->flags[v] & F_DIRECT_SET)  \
                || !(OK_VALUE(value[i])))                                                  \
                break;                                                                     \
        }                                                                                  \
        if (i == nvr) {                                                                    \
            for (i = 0; i < nvr; i++) fc->DST[vr[i]] = value[i];                           \
            fc->ctl[CTL_INPUTS_DIRTY] = 1;                                                 \
            return GR_OK;                                                                  \
        }                                                                                  \
    }

#endif
