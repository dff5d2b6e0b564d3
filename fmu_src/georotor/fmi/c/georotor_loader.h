/*
 * georotor_loader.h: what the FMU's loaders (fmi2_loader.c: FMI 2.0, fmi3_loader.c: FMI 3.0)
 * share: making sure a suitable CPython runs in the process, then loading the FMU's FMI layer
 * (resources/georotor_layer.so) and taking its function table. The order in which a Python is
 * sought, and why, is told in fmi2_loader.c. Header-only (static functions and state): each
 * loader binary carries its own copy, nothing is exported.
 */
#ifndef GEOROTOR_LOADER_H
#define GEOROTOR_LOADER_H

#define _GNU_SOURCE
#define PY_SSIZE_T_CLEAN
#include <Python.h> /* types only: nothing from libpython is linked */

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <link.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "georotor_common.h"

extern char **environ;

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static const void *layer_table = NULL; /* set once, at the first successful instantiation */
static void *layer_handle = NULL;
static int started_interpreter = 0;
static char python_source[1400] = "";

/* ---- diagnostics --------------------------------------------------------------------- */
typedef struct {
    char text[12000];
    size_t n;
} Tried;

static void tried(Tried *t, const char *fmt, ...)
{
    if (t->n >= sizeof t->text - 2) return;
    va_list ap;
    va_start(ap, fmt);
    int k = vsnprintf(t->text + t->n, sizeof t->text - t->n, fmt, ap);
    va_end(ap);
    if (k > 0) t->n += (size_t)k < sizeof t->text - t->n ? (size_t)k : sizeof t->text - t->n - 1;
    if (t->n < sizeof t->text - 1) { t->text[t->n++] = '\n'; t->text[t->n] = 0; }
}

/* ---- facts about a Python ------------------------------------------------------------ */
/* Run `python -I resources/georotor_python_facts.py` (the script build_fmu.py ran to record
 * the build Python) with an empty environment; parse its output into cfg. */
static int ask_python(const char *python, const char *facts, GeorotorCfg *cfg, Tried *t,
                      int use_env)
{
    if (access(python, X_OK) != 0) {
        tried(t, "  %s: not an executable file (%s)", python, strerror(errno));
        return -1;
    }
    int fd[2];
    if (pipe(fd) != 0) { tried(t, "  pipe: %s", strerror(errno)); return -1; }
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
    posix_spawn_file_actions_addclose(&fa, fd[0]);
    char *argv_env[] = {(char *)python, (char *)facts, NULL};
    char *argv_iso[] = {(char *)python, "-I", (char *)facts, NULL};
    char *empty_env[] = {NULL};
    pid_t pid;
    int rc = posix_spawn(&pid, python, &fa, NULL, use_env ? argv_env : argv_iso,
                         use_env ? environ : empty_env);
    posix_spawn_file_actions_destroy(&fa);
    close(fd[1]);
    if (rc != 0) { close(fd[0]); tried(t, "  %s: cannot run it (%s)", python, strerror(rc)); return -1; }
    char *out = (char *)calloc(1, 1 << 16);
    size_t n = 0;
    ssize_t k;
    while (out && n < (1 << 16) - 1 && (k = read(fd[0], out + n, (1 << 16) - 1 - n)) > 0) n += (size_t)k;
    close(fd[0]);
    int status = 0;
    waitpid(pid, &status, 0);
    if (!out || !WIFEXITED(status) || WEXITSTATUS(status) != 0 || n == 0) {
        tried(t, "  %s -I %s: failed (exit status %d)", python, facts,
              WIFEXITED(status) ? WEXITSTATUS(status) : -1);
        free(out);
        return -1;
    }
    cfg->npaths = 0;
    gr_cfg_read_text(cfg, out);
    free(out);
    return 0;
}

/* ---- what is in the process already -------------------------------------------------- */
typedef struct { char names[8][1024]; int n; } Loaded;

static int collect_libpython(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    Loaded *l = (Loaded *)data;
    const char *name = info->dlpi_name;
    const char *base = name ? strrchr(name, '/') : NULL;
    base = base ? base + 1 : name;
    /* libpython3.X.so*, but not libpython3.so (the stable-ABI forwarder) */
    if (base && strncmp(base, "libpython3.", 11) == 0 && strncmp(base, "libpython3.so", 13) != 0
        && l->n < 8)
        gr_strlcpy(l->names[l->n++], name, sizeof l->names[0]);
    return 0;
}

static int same_file(const char *a, const char *b)
{
    struct stat sa, sb;
    if (!a || !b || stat(a, &sa) != 0 || stat(b, &sb) != 0) return 0;
    return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

static int version_matches(const char *running, const char *wanted_mm)
{
    /* "3.11.7 (main, ...)" against "3.11" */
    size_t k = strlen(wanted_mm);
    return strncmp(running, wanted_mm, k) == 0 && (running[k] == '.' || running[k] == ' ' ||
                                                   running[k] == 0 || running[k] == '+');
}

/* ---- starting an interpreter --------------------------------------------------------- */
typedef int (*fn_int_void)(void);
typedef const char *(*fn_cstr_void)(void);
typedef void (*fn_cfg)(PyConfig *);
typedef PyStatus (*fn_setbytes)(PyConfig *, wchar_t **, const char *);
typedef PyStatus (*fn_append)(PyWideStringList *, const wchar_t *);
typedef wchar_t *(*fn_decode)(const char *, size_t *);
typedef void (*fn_rawfree)(void *);
typedef PyStatus (*fn_init)(const PyConfig *);
typedef int (*fn_status_exc)(PyStatus);
typedef PyThreadState *(*fn_save)(void);
typedef void (*fn_precfg)(PyPreConfig *);
typedef PyStatus (*fn_preinit)(const PyPreConfig *);

#define MM_STR_(a, b) #a "." #b
#define MM_STR(a, b) MM_STR_(a, b)
static const char HEADERS_MM[] = MM_STR(PY_MAJOR_VERSION, PY_MINOR_VERSION);

static int start_python(void *h, const GeorotorCfg *cfg, Tried *t, int use_env)
{
#define SYM(type, var, name) type var = (type)dlsym(h, name); \
    if (!var) { tried(t, "  %s lacks %s", cfg->libpython, name); return -1; }
    SYM(fn_cstr_void, get_version, "Py_GetVersion")
    const char *ver = get_version();
    if (!version_matches(ver, HEADERS_MM)) {
        tried(t, "  %s is Python %.20s; this FMU's loader starts Python %s only "
              "(it was built with %s)", cfg->libpython, ver, HEADERS_MM, HEADERS_MM);
        return -1;
    }
    SYM(fn_cfg, init_isolated, "PyConfig_InitIsolatedConfig")
    SYM(fn_cfg, clear, "PyConfig_Clear")
    SYM(fn_setbytes, set_bytes, "PyConfig_SetBytesString")
    SYM(fn_append, append, "PyWideStringList_Append")
    SYM(fn_decode, decode, "Py_DecodeLocale")
    SYM(fn_rawfree, raw_free, "PyMem_RawFree")
    SYM(fn_init, init_from_config, "Py_InitializeFromConfig")
    SYM(fn_status_exc, is_exc, "PyStatus_Exception")
    SYM(fn_save, save_thread, "PyEval_SaveThread")
    SYM(fn_precfg, pre_init_isolated, "PyPreConfig_InitIsolatedConfig")
    SYM(fn_preinit, pre_initialize, "Py_PreInitialize")
#undef SYM
    /* UTF-8 mode: paths are UTF-8 bytes whatever the host's locale (under env -i it is C,
     * whose ASCII would refuse an FMU unpacked below a non-ASCII folder); first, so that the
     * paths below are decoded that way too */
    PyPreConfig pre;
    pre_init_isolated(&pre);
    pre.utf8_mode = 1;
    PyStatus ps = pre_initialize(&pre);
    if (is_exc(ps)) {
        tried(t, "  Py_PreInitialize failed: %s", ps.err_msg ? ps.err_msg : "(no message)");
        return -1;
    }
    PyConfig config;
    init_isolated(&config); /* isolated=1, use_environment=0, no user site, no signal handlers */
    config.use_environment = use_env;
    config.site_import = 1;         /* .pth files of the recorded site-packages still apply */
    config.write_bytecode = 0;      /* resources/ may be read-only */
    config.module_search_paths_set = 1;
    PyStatus st = set_bytes(&config, &config.program_name, cfg->executable);
#define SET(field, value) if (!is_exc(st) && (value)[0]) st = set_bytes(&config, &config.field, value);
    SET(executable, cfg->executable)
    SET(home, cfg->base_prefix)
    SET(prefix, cfg->prefix)
    SET(exec_prefix, cfg->exec_prefix)
    SET(base_prefix, cfg->base_prefix)
    SET(base_exec_prefix, cfg->base_exec_prefix)
#undef SET
    for (int i = 0; i < cfg->npaths && !is_exc(st); i++) {
        wchar_t *w = decode(cfg->paths[i], NULL);
        if (!w) { tried(t, "  cannot decode path %s", cfg->paths[i]); clear(&config); return -1; }
        st = append(&config.module_search_paths, w);
        raw_free(w);
    }
    if (!is_exc(st)) st = init_from_config(&config);
    clear(&config);
    if (is_exc(st)) {
        tried(t, "  Py_InitializeFromConfig failed: %s%s%s", st.func ? st.func : "",
              st.func ? ": " : "", st.err_msg ? st.err_msg : "(no message)");
        return -1;
    }
    save_thread(); /* release the GIL: every FMI call takes it with PyGILState_Ensure */
    started_interpreter = 1;
    return 0;
}

/* Make sure a usable Python runs in this process. 0: yes. ``want``: the recorded facts on
 * entry (scratch: GEOROTOR_PYTHON's facts replace them). */
static int ensure_python_with(GeorotorCfg *want, const char *res, Tried *t)
{
    /* 1. a Python already initialized and visible (a Python host, or a second FMU) */
    fn_int_void is_init = (fn_int_void)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (is_init && is_init()) {
        Dl_info di;
        const char *owner = dladdr((void *)is_init, &di) && di.dli_fname ? di.dli_fname : "?";
        fn_cstr_void gv = (fn_cstr_void)dlsym(RTLD_DEFAULT, "Py_GetVersion");
        snprintf(python_source, sizeof python_source, "the running Python %.12s of the host (%s)",
                 gv ? gv() : "?", owner);
        return 0;
    }
    /* which interpreter we would start */
    const char *override = getenv("GEOROTOR_PYTHON");
    const char *ue = getenv("GEOROTOR_PYTHON_USE_ENVIRONMENT");
    int use_env = ue && ue[0] == '1';
    if (override && override[0]) {
        tried(t, "GEOROTOR_PYTHON=%s:", override);
        char facts[4200];
        snprintf(facts, sizeof facts, "%s/" GEOROTOR_FACTS_FILE, res);
        if (ask_python(override, facts, want, t, use_env) != 0) return -1;
        snprintf(python_source, sizeof python_source, "GEOROTOR_PYTHON=%s (Python %s)", override,
                 want->version);
    } else {
        tried(t, "the Python recorded at build time in resources/" GEOROTOR_CFG_FILE
              " (%s, Python %s):", want->executable, want->version);
        snprintf(python_source, sizeof python_source, "the build Python %s (Python %s)",
                 want->executable, want->version);
    }
    if (!want->libpython[0]) {
        tried(t, "  this Python has no shared libpython (a static build cannot be embedded)");
        return -1;
    }
    /* 2. a libpython loaded but not started (LD_PRELOAD, or a plugin that dlopened one) */
    Loaded loaded = {.n = 0};
    dl_iterate_phdr(collect_libpython, &loaded);
    if (is_init) { /* visible but not initialized */
        Dl_info di;
        if (dladdr((void *)is_init, &di) && di.dli_fname && !same_file(di.dli_fname, want->libpython)) {
            tried(t, "  refused: the process already has another CPython loaded (%s, not started);"
                  " two libpythons in one process cannot work. Remove it (LD_PRELOAD?) or point "
                  "GEOROTOR_PYTHON at the Python it belongs to", di.dli_fname);
            return -1;
        }
    }
    for (int i = 0; i < loaded.n; i++) {
        if (!same_file(loaded.names[i], want->libpython)) {
            tried(t, "  refused: the process already has another libpython loaded (%s); "
                  "this FMU needs %s; two libpythons in one process cannot work",
                  loaded.names[i], want->libpython);
            return -1;
        }
    }
    /* 3. load it into the global scope and start it (under a lock on the libpython file, so two
     *    FMUs instantiated at once from two threads cannot both start one) */
    void *h = dlopen(want->libpython, RTLD_NOW | RTLD_GLOBAL);
    if (!h) {
        tried(t, "  dlopen(%s): %s", want->libpython, dlerror());
        return -1;
    }
    int lfd = open(want->libpython, O_RDONLY | O_CLOEXEC);
    if (lfd >= 0) flock(lfd, LOCK_EX);
    fn_int_void is_init2 = (fn_int_void)dlsym(h, "Py_IsInitialized");
    int rc = 0;
    if (!is_init2) {
        tried(t, "  %s has no Py_IsInitialized", want->libpython);
        rc = -1;
    } else if (!is_init2()) {
        rc = start_python(h, want, t, use_env);
    }
    if (lfd >= 0) { flock(lfd, LOCK_UN); close(lfd); }
    return rc; /* h stays open for the life of the process */
}

/* The same with a copy of the recorded facts on the heap (a cfg is a few hundred KiB: too much
 * for the stack of a master's worker thread). */
static int ensure_python(const GeorotorCfg *recorded, const char *res, Tried *t)
{
    GeorotorCfg *want = (GeorotorCfg *)malloc(sizeof *want);
    if (!want) { tried(t, "  out of memory"); return -1; }
    *want = *recorded;
    int rc = ensure_python_with(want, res, t);
    free(want);
    return rc;
}

/* ---- fmi2Instantiate --------------------------------------------------------------- */
static void fix_hint(Tried *t, const GeorotorCfg *cfg)
{
    tried(t, "How to fix: run the host with the Python that built this FMU installed at %s, or "
          "set GEOROTOR_PYTHON=/path/to/bin/python (CPython %s with the packages in "
          "resources/requirements.txt, e.g. a venv: python -m venv V && V/bin/pip install -r "
          "resources/requirements.txt).",
          cfg->executable[0] ? cfg->executable : "(not recorded)", cfg->version);
}


/* How a loader reports (to the host's logger, or stderr where it has none). */
typedef void gr_say_fn(const void *ctx, const char *name, int error, const char *msg);

/* The layer's table for this FMU (its resources folder ``res``, the GUID or instantiation
 * token the master read in modelDescription.xml; ``location``: the folder as the host named it),
 * loaded at the first call: the GUID checked
 * before any Python, a Python made sure of, the layer dlopened and its ``entry`` asked for
 * its table. NULL after a message through ``say`` naming ``where`` (the host's call) and the
 * version's words for the resources folder and the token. */
static const void *gr_load_layer(const char *where, const char *name, const char *res,
                                 const char *location, const char *token,
                                 const char *entry_name, gr_say_fn *say, const void *ctx,
                                 const char *location_word, const char *token_word)
{
    GeorotorCfg *cfg = (GeorotorCfg *)calloc(1, sizeof *cfg);
    Tried *t = (Tried *)calloc(1, sizeof *t);
    char path[4200];
    const void *table = NULL;
    if (!cfg || !t) goto done;
    snprintf(path, sizeof path, "%s/%s", res, GEOROTOR_CFG_FILE);
    if (gr_cfg_read_file(cfg, path) != 0) {
        snprintf(t->text, sizeof t->text, "%s: cannot read %s (%s): is "
                 "%s (%s) this FMU's resources folder?", where, path,
                 strerror(errno), location_word, location);
        say(ctx, name, 1, t->text);
        goto done;
    }
    if (token == NULL || strcmp(token, cfg->guid) != 0) {
        snprintf(t->text, sizeof t->text, "%s: wrong %s %s: this FMU (%s) has "
                 "%s %s; the master read another FMU's modelDescription.xml, or the "
                 "resources belong to another build", where, token_word,
                 token ? token : "(NULL)", cfg->model, token_word, cfg->guid);
        say(ctx, name, 1, t->text);
        goto done;
    }
    pthread_mutex_lock(&lock);
    if (layer_table == NULL) {
        if (ensure_python(cfg, res, t) != 0) {
            pthread_mutex_unlock(&lock);
            fix_hint(t, cfg);
            char *msg = (char *)malloc(sizeof t->text + 200);
            if (msg) {
                snprintf(msg, sizeof t->text + 200, "%s: no usable Python for "
                         "this FMU. Tried:\n%s", where, t->text);
                say(ctx, name, 1, msg);
                free(msg);
            }
            goto done;
        }
        snprintf(path, sizeof path, "%s/%s", res, cfg->layer[0] ? cfg->layer : "georotor_layer.so");
        layer_handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        typedef const void *entry_fn(const GeorotorHostInfo *info);
        entry_fn *entry = layer_handle ? (entry_fn *)dlsym(layer_handle, entry_name) : NULL;
        static GeorotorHostInfo info;
        info.abi = GEOROTOR_LAYER_ABI;
        info.started_interpreter = started_interpreter;
        gr_strlcpy(info.python_source, python_source, sizeof info.python_source);
        const void *layer = entry ? entry(&info) : NULL;
        /* every table starts with its ABI number */
        if (!layer || *(const int *)layer != GEOROTOR_LAYER_ABI) {
            snprintf(t->text, sizeof t->text, "%s: cannot load the FMI layer %s: %s",
                     where, path, layer_handle ? "wrong or missing entry point" : dlerror());
            pthread_mutex_unlock(&lock);
            say(ctx, name, 1, t->text);
            goto done;
        }
        layer_table = layer;
    }
    table = layer_table;
    pthread_mutex_unlock(&lock);
done:
    free(cfg); free(t);
    return table;
}

#endif
