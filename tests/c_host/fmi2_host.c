/*
 * fmi2_host.c: a plain C FMI 2.0 co-simulation master for tests/test_fmu_c_host.py.
 * Loads FMU binaries as real masters do (dlopen RTLD_NOW | RTLD_LOCAL), reads what it needs
 * from each extracted FMU's modelDescription.xml itself, so it runs under `env -i` with no
 * Python anywhere in its environment (the FMU starts the Python that built it).
 *
 *   fmi2_host basic    DIR [N H]          bad set, H = 0, N steps printing q1, terminate, free
 *   fmi2_host guid     DIR                wrong GUID: instantiation must be refused
 *   fmi2_host pointers DIR                double free, calls after free, foreign/garbage states
 *   fmi2_host reenter  DIR                a logger that calls back into the FMU
 *   fmi2_host exitopen DIR [atexit]       exit with the instance open (or freed from atexit)
 *   fmi2_host rig      FORCING ROTOR T D  the drive-coupled rig, H = 1/D: t_k = k / D (k H rounded
 *                                         once, as georotor.core.grid), steps t_k+1 - t_k;
 *                                         prints q1, q2 at every communication point
 *   fmi2_host all      DIR1 DIR2 ...      every FMU instantiated and stepped in one process
 *   fmi2_host threads  FORCING ROTOR N    two instances stepped from two threads at once
 *   fmi2_host parallel DIR1 DIR2 N       two FMUs instantiated at once from two threads of a
 *                                         fresh process, then N steps each
 *   fmi2_host preload  LIBPYTHON DIR      another libpython loaded first (must be refused)
 *   fmi2_host speed    DIR N              doStep + getReal per call, no Python master at all
 *   fmi2_host getspeed DIR N VAR          after one step: one getReal of VAR, per call
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

/* ---- a loaded FMU ------------------------------------------------------------------------ */
typedef struct {
    char dir[2048], uri[2100], guid[128], id[128];
    char *md;
    void *lib;
#define F(name) fmi2##name##TYPE *name;
    F(Instantiate) F(FreeInstance) F(SetupExperiment) F(EnterInitializationMode)
    F(ExitInitializationMode) F(DoStep) F(GetReal) F(SetReal) F(SetString) F(SetBoolean)
    F(Terminate) F(GetFMUstate) F(SetFMUstate) F(FreeFMUstate) F(Reset)
#undef F
} Fmu;

static int verbose_log = 1;
static int logged = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    logged++;
    if (!verbose_log) return;
    va_list ap;
    va_start(ap, message);
    printf("LOG %d [%s] %s: ", (int)status, name ? name : "", category ? category : "");
    vprintf(message, ap);
    printf("\n");
    fflush(stdout);
    va_end(ap);
}

static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};

static char *slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *s = (char *)malloc((size_t)n + 1);
    if (fread(s, 1, (size_t)n, f) != (size_t)n) { free(s); fclose(f); return NULL; }
    s[n] = 0;
    fclose(f);
    return s;
}

static int attr(const char *from, const char *key, char *out, size_t n)
{
    char pat[128];
    snprintf(pat, sizeof pat, "%s=\"", key);
    const char *p = strstr(from, pat);
    if (!p) return -1;
    p += strlen(pat);
    const char *e = strchr(p, '"');
    size_t k = (size_t)(e - p) < n - 1 ? (size_t)(e - p) : n - 1;
    memcpy(out, p, k);
    out[k] = 0;
    return 0;
}

static fmi2ValueReference vr_of(const Fmu *f, const char *var)
{
    char pat[256], buf[32];
    snprintf(pat, sizeof pat, "name=\"%s\"", var);
    const char *p = strstr(f->md, pat);
    if (!p || attr(p, "valueReference", buf, sizeof buf) != 0) {
        printf("no variable %s in %s\n", var, f->dir);
        exit(2);
    }
    return (fmi2ValueReference)strtoul(buf, NULL, 10);
}

static void load(Fmu *f, const char *dir)
{
    memset(f, 0, sizeof *f);
    snprintf(f->dir, sizeof f->dir, "%s", dir);
    char path[2300];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    f->md = slurp(path);
    if (!f->md) { printf("cannot read %s\n", path); exit(2); }
    attr(f->md, "guid", f->guid, sizeof f->guid);
    attr(f->md, "modelIdentifier", f->id, sizeof f->id);
    snprintf(f->uri, sizeof f->uri, "file://%s/resources", dir);
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, f->id);
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) { printf("dlopen: %s\n", dlerror()); exit(2); }
#define F(name) f->name = (fmi2##name##TYPE *)dlsym(f->lib, "fmi2" #name); \
    if (!f->name) { printf("no fmi2%s\n", #name); exit(2); }
    F(Instantiate) F(FreeInstance) F(SetupExperiment) F(EnterInitializationMode)
    F(ExitInitializationMode) F(DoStep) F(GetReal) F(SetReal) F(SetString) F(SetBoolean)
    F(Terminate) F(GetFMUstate) F(SetFMUstate) F(FreeFMUstate) F(Reset)
#undef F
}

static fmi2Component start(Fmu *f, const char *name)
{
    fmi2Component c = f->Instantiate(name, fmi2CoSimulation, f->guid, f->uri, &cb, fmi2False,
                                     getenv("HOST_LOGGING") ? fmi2True : fmi2False);
    if (!c) { printf("instantiate %s failed\n", name); exit(1); }
    return c;
}

static void init(Fmu *f, fmi2Component c)
{
    if (f->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        f->EnterInitializationMode(c) != fmi2OK || f->ExitInitializationMode(c) != fmi2OK) {
        printf("initialization failed\n");
        exit(1);
    }
}

/* ---- modes ---------------------------------------------------------------------------- */
static int mode_basic(int argc, char **argv)
{
    Fmu f;
    load(&f, argv[2]);
    int n = argc > 3 ? atoi(argv[3]) : 5;
    double H = argc > 4 ? atof(argv[4]) : 0.1;
    fmi2Component c = start(&f, "host");
    fmi2ValueReference out = vr_of(&f, "q1"), bad = vr_of(&f, "m");
    double minus_one = -1.0;
    printf("setReal m=-1 -> %d\n", (int)f.SetReal(c, &bad, 1, &minus_one));
    init(&f, c);
    printf("doStep H=0 -> %d\n", (int)f.DoStep(c, 0.0, 0.0, fmi2True));
    for (int k = 0; k < n; k++) {
        if (f.DoStep(c, k * H, H, fmi2True) != fmi2OK) { printf("doStep failed\n"); return 1; }
        double y;
        f.GetReal(c, &out, 1, &y);
        printf("OUT %.17g\n", y);
    }
    printf("terminate -> %d\n", (int)f.Terminate(c));
    f.FreeInstance(c);
    printf("DONE\n");
    return 0;
}

static int mode_guid(int argc, char **argv)
{
    Fmu f;
    load(&f, argv[2]);
    fmi2Component c = f.Instantiate("wrongguid", fmi2CoSimulation, "{00000000-0000-0000-0000-000000000000}",
                                    f.uri, &cb, fmi2False, fmi2False);
    printf("instantiate with a wrong GUID -> %s\n", c ? "an instance (WRONG)" : "NULL");
    return c ? 1 : 0;
}

static int mode_pointers(int argc, char **argv)
{
    Fmu f;
    load(&f, argv[2]);
    fmi2ValueReference q1 = vr_of(&f, "q1");
    fmi2Component c = start(&f, "ptr");
    init(&f, c);
    double y = 0;
    fmi2FMUstate s = NULL;
    printf("getFMUstate new -> %d\n", (int)f.GetFMUstate(c, &s));
    printf("doStep -> %d\n", (int)f.DoStep(c, 0.0, 0.5, fmi2False));
    f.GetReal(c, &q1, 1, &y);
    printf("q1 after step %.17g\n", y);
    printf("getFMUstate reuse -> %d\n", (int)f.GetFMUstate(c, &s));
    printf("setFMUstate own -> %d\n", (int)f.SetFMUstate(c, s));
    int foreign_storage[64] = {0};
    printf("setFMUstate foreign -> %d\n", (int)f.SetFMUstate(c, (fmi2FMUstate)foreign_storage));
    fmi2FMUstate garbage = (fmi2FMUstate)(void *)0x1234;
    printf("getFMUstate garbage *state -> %d\n", (int)f.GetFMUstate(c, &garbage));
    printf("setFMUstate garbage -> %d\n", (int)f.SetFMUstate(c, garbage));
    printf("freeFMUstate foreign -> %d\n", (int)f.FreeFMUstate(c, &garbage));
    fmi2Status fs = f.FreeFMUstate(c, &s);
    printf("freeFMUstate own -> %d (state now %s)\n", (int)fs, s ? "set" : "NULL");
    fmi2FMUstate again = NULL;
    f.GetFMUstate(c, &again);
    fmi2FMUstate stale = again;
    f.FreeFMUstate(c, &again);
    printf("setFMUstate freed state -> %d\n", (int)f.SetFMUstate(c, stale));
    printf("doStep foreign instance -> %d\n", (int)f.DoStep((fmi2Component)foreign_storage, 0.5, 0.5, fmi2False));
    printf("getReal NULL instance -> %d\n", (int)f.GetReal(NULL, &q1, 1, &y));
    f.FreeInstance(c);
    printf("freed once\n");
    f.FreeInstance(c);
    printf("freed twice: no crash\n");
    printf("doStep after free -> %d\n", (int)f.DoStep(c, 0.5, 0.5, fmi2False));
    printf("getReal after free -> %d\n", (int)f.GetReal(c, &q1, 1, &y));
    printf("terminate after free -> %d\n", (int)f.Terminate(c));
    printf("DONE\n");
    return 0;
}

/* reenter: the logger calls fmi2GetReal (legal) and a bad fmi2SetReal (logs again) */
static Fmu *re_fmu;
static fmi2Component re_comp;
static int re_depth = 0, re_max_depth = 0, re_msgs = 0;
static void re_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                      fmi2String category, fmi2String message, ...)
{
    re_depth++;
    if (re_depth > re_max_depth) re_max_depth = re_depth;
    re_msgs++;
    va_list ap;
    va_start(ap, message);
    printf("LOG depth %d status %d: ", re_depth, (int)status);
    vprintf(message, ap);
    printf("\n");
    va_end(ap);
    if (re_comp && re_msgs < 10) {
        fmi2ValueReference q1 = vr_of(re_fmu, "q1"), energy = vr_of(re_fmu, "energy"),
                           m = vr_of(re_fmu, "m");
        double y = 0, bad = -2.0;
        fmi2Status a = re_fmu->GetReal(re_comp, &q1, 1, &y);
        fmi2Status b = re_fmu->GetReal(re_comp, &energy, 1, &y); /* lazy: enters Python */
        fmi2Status d = re_fmu->SetReal(re_comp, &m, 1, &bad);    /* logs an error itself */
        printf("  inside the logger: getReal q1 -> %d, getReal energy -> %d, setReal m=-2 -> %d\n",
               (int)a, (int)b, (int)d);
    }
    re_depth--;
}

static int mode_reenter(int argc, char **argv)
{
    Fmu f;
    load(&f, argv[2]);
    re_fmu = &f;
    fmi2CallbackFunctions rcb = {re_logger, calloc, free, NULL, NULL};
    fmi2Component c = f.Instantiate("re", fmi2CoSimulation, f.guid, f.uri, &rcb, fmi2False, fmi2False);
    if (!c) return 1;
    init(&f, c);
    f.DoStep(c, 0.0, 0.1, fmi2False);
    re_comp = c;
    fmi2ValueReference m = vr_of(&f, "m");
    double bad = -1.0;
    fmi2Status st = f.SetReal(c, &m, 1, &bad);
    printf("outer setReal m=-1 -> %d; messages %d, max logger depth %d\n", (int)st, re_msgs,
           re_max_depth);
    re_comp = NULL;
    f.Terminate(c);
    f.FreeInstance(c);
    printf("DONE\n");
    return 0;
}

static Fmu ex_fmu;
static fmi2Component ex_comp;
static void at_exit_free(void)
{
    printf("atexit: terminate -> %d\n", (int)ex_fmu.Terminate(ex_comp));
    ex_fmu.FreeInstance(ex_comp);
    printf("atexit: freed\n");
    fflush(stdout);
}

static int mode_exitopen(int argc, char **argv)
{
    load(&ex_fmu, argv[2]);
    ex_comp = start(&ex_fmu, "open");
    init(&ex_fmu, ex_comp);
    ex_fmu.DoStep(ex_comp, 0.0, 0.1, fmi2False);
    if (argc > 3 && strcmp(argv[3], "atexit") == 0) atexit(at_exit_free);
    printf("exiting with the instance open\n");
    fflush(stdout);
    exit(0);
}

static int mode_rig(int argc, char **argv)
{
    Fmu fo, ro;
    load(&fo, argv[2]);
    load(&ro, argv[3]);
    double T = atof(argv[4]), D = atof(argv[5]);
    fmi2Component cf = start(&fo, "forcing"), cr = start(&ro, "rotor");
    /* the rig's parameters (models/RotorRig/make_ssp.py) */
    const char *fnames[] = {"epsilon", "Omega", "alpha", "phi0"};
    double fvals[] = {0.1, 1.02, 0.0, 0.0};
    for (int i = 0; i < 4; i++) { fmi2ValueReference v = vr_of(&fo, fnames[i]); fo.SetReal(cf, &v, 1, &fvals[i]); }
    const char *rnames[] = {"m", "k", "c", "epsilon", "h"};
    double rvals[] = {1.0, 1.0, 0.0, 0.1, 0.001};
    for (int i = 0; i < 5; i++) { fmi2ValueReference v = vr_of(&ro, rnames[i]); ro.SetReal(cr, &v, 1, &rvals[i]); }
    fmi2ValueReference drive = vr_of(&ro, "drive"), method = vr_of(&ro, "method");
    fmi2Boolean yes = fmi2True;
    fmi2String es = "exp-strang";
    ro.SetBoolean(cr, &drive, 1, &yes);
    ro.SetString(cr, &method, 1, &es);
    init(&fo, cf);
    init(&ro, cr);
    fmi2ValueReference src[3] = {vr_of(&fo, "phi"), vr_of(&fo, "phi_dot"), vr_of(&fo, "phi_ddot")};
    fmi2ValueReference dst[3] = {vr_of(&ro, "phi"), vr_of(&ro, "phi_dot"), vr_of(&ro, "phi_ddot")};
    fmi2ValueReference out[2] = {vr_of(&ro, "q1"), vr_of(&ro, "q2")};
    long n = (long)(T * D + 0.5);
    double u[3], y[2];
    ro.GetReal(cr, out, 2, y);
    printf("ROW %.6f %.17g %.17g\n", 0.0, y[0], y[1]);
    for (long k = 0; k < n; k++) {
        double t = k / D, H = (k + 1) / D - t;
        fo.GetReal(cf, src, 3, u); /* Jacobi: inputs from the previous communication point */
        ro.SetReal(cr, dst, 3, u);
        if (fo.DoStep(cf, t, H, fmi2True) != fmi2OK || ro.DoStep(cr, t, H, fmi2True) != fmi2OK) {
            printf("doStep failed at %g\n", t);
            return 1;
        }
        ro.GetReal(cr, out, 2, y);
        printf("ROW %.17g %.17g %.17g\n", (k + 1) / D, y[0], y[1]);
    }
    fo.Terminate(cf); ro.Terminate(cr);
    fo.FreeInstance(cf); ro.FreeInstance(cr);
    printf("DONE\n");
    return 0;
}

static int mode_all(int argc, char **argv)
{
    int n = argc - 2;
    Fmu *f = (Fmu *)calloc((size_t)n, sizeof(Fmu));
    fmi2Component *c = (fmi2Component *)calloc((size_t)n, sizeof(fmi2Component));
    for (int i = 0; i < n; i++) {
        load(&f[i], argv[i + 2]);
        c[i] = start(&f[i], f[i].id);
        init(&f[i], c[i]);
    }
    for (int k = 0; k < 10; k++)
        for (int i = 0; i < n; i++)
            if (f[i].DoStep(c[i], k * 0.01, 0.01, fmi2True) != fmi2OK) {
                printf("%s: doStep failed\n", f[i].id);
                return 1;
            }
    for (int i = 0; i < n; i++) {
        f[i].Terminate(c[i]);
        f[i].FreeInstance(c[i]);
        printf("%s: 10 steps ok\n", f[i].id);
    }
    printf("DONE\n");
    return 0;
}

typedef struct { Fmu *f; fmi2Component c; long n; double last; int rc; } Job;
static void *run_job(void *p)
{
    Job *j = (Job *)p;
    fmi2ValueReference vr = 0;
    for (long k = 0; k < j->n; k++) {
        if (j->f->DoStep(j->c, k * 0.01, 0.01, fmi2True) != fmi2OK) { j->rc = 1; return NULL; }
        j->f->GetReal(j->c, &vr, 1, &j->last);
    }
    return NULL;
}

static int mode_threads(int argc, char **argv)
{
    Fmu a, b;
    load(&a, argv[2]);
    load(&b, argv[3]);
    long n = atol(argv[4]);
    Job ja = {&a, start(&a, "a"), n, 0, 0}, jb = {&b, start(&b, "b"), n, 0, 0};
    init(&a, ja.c);
    init(&b, jb.c);
    pthread_t ta, tb;
    pthread_create(&ta, NULL, run_job, &ja);
    pthread_create(&tb, NULL, run_job, &jb);
    pthread_join(ta, NULL);
    pthread_join(tb, NULL);
    printf("threads: %s %ld steps rc %d, %s %ld steps rc %d\n", a.id, n, ja.rc, b.id, n, jb.rc);
    a.FreeInstance(ja.c);
    b.FreeInstance(jb.c);
    printf("DONE\n");
    return ja.rc || jb.rc;
}

/* parallel: two FMUs instantiated at the same moment from two threads of a process without
 * Python (both find no interpreter; one starts it, the other waits and uses it) */
static pthread_barrier_t barrier;
static void *run_fresh(void *p)
{
    Job *j = (Job *)p;
    pthread_barrier_wait(&barrier);
    j->c = j->f->Instantiate(j->f->id, fmi2CoSimulation, j->f->guid, j->f->uri, &cb, fmi2False,
                             fmi2False);
    if (!j->c) { j->rc = 2; return NULL; }
    if (j->f->SetupExperiment(j->c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        j->f->EnterInitializationMode(j->c) != fmi2OK ||
        j->f->ExitInitializationMode(j->c) != fmi2OK) { j->rc = 3; return NULL; }
    run_job(j);
    j->f->FreeInstance(j->c);
    return NULL;
}

static int mode_parallel(int argc, char **argv)
{
    Fmu a, b;
    load(&a, argv[2]);
    load(&b, argv[3]);
    long n = atol(argv[4]);
    Job ja = {&a, NULL, n, 0, 0}, jb = {&b, NULL, n, 0, 0};
    pthread_barrier_init(&barrier, NULL, 2);
    pthread_t ta, tb;
    pthread_create(&ta, NULL, run_fresh, &ja);
    pthread_create(&tb, NULL, run_fresh, &jb);
    pthread_join(ta, NULL);
    pthread_join(tb, NULL);
    printf("parallel: %s rc %d, %s rc %d\n", a.id, ja.rc, b.id, jb.rc);
    printf("DONE\n");
    return ja.rc || jb.rc;
}

static int mode_preload(int argc, char **argv)
{
    int global = getenv("PRELOAD_GLOBAL") != NULL;
    void *other = dlopen(argv[2], RTLD_NOW | (global ? RTLD_GLOBAL : RTLD_LOCAL));
    printf("loaded %s (%s): %s\n", argv[2], global ? "RTLD_GLOBAL" : "RTLD_LOCAL", other ? "ok" : dlerror());
    Fmu f;
    load(&f, argv[3]);
    fmi2Component c = f.Instantiate("after-other-python", fmi2CoSimulation, f.guid, f.uri, &cb,
                                    fmi2False, fmi2False);
    printf("instantiate -> %s\n", c ? "an instance" : "NULL");
    if (c) f.FreeInstance(c);
    return 0;
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int mode_speed(int argc, char **argv)
{
    Fmu f;
    load(&f, argv[2]);
    long n = atol(argv[3]);
    fmi2Component c = start(&f, "speed");
    init(&f, c);
    fmi2ValueReference q1 = vr_of(&f, "q1");
    double y, best_step = 1e9, best_get = 1e9, t = 0;
    for (int rep = 0; rep < 7; rep++) {
        double t0 = now();
        for (long k = 0; k < n; k++, t += 0.01) f.DoStep(c, t, 0.01, fmi2True);
        double t1 = now();
        for (long k = 0; k < n; k++) f.GetReal(c, &q1, 1, &y);
        double t2 = now();
        if ((t1 - t0) / n < best_step) best_step = (t1 - t0) / n;
        if ((t2 - t1) / n < best_get) best_get = (t2 - t1) / n;
    }
    printf("C master, %s: doStep %.3f us, getReal(1) %.4f us (min of 7 x %ld)\n", f.id,
           best_step * 1e6, best_get * 1e6, n);
    f.FreeInstance(c);
    return 0;
}

static int mode_getspeed(int argc, char **argv)
{
    Fmu f;
    load(&f, argv[2]);
    long n = atol(argv[3]);
    fmi2ValueReference vr = vr_of(&f, argv[4]);
    fmi2Component c = start(&f, "getspeed");
    init(&f, c);
    f.DoStep(c, 0.0, 0.001, fmi2True);
    double y, best = 1e9;
    for (int rep = 0; rep < 7; rep++) {
        double t0 = now();
        for (long k = 0; k < n; k++)
            if (f.GetReal(c, &vr, 1, &y) != fmi2OK) { printf("get failed\n"); return 1; }
        double t1 = now();
        if ((t1 - t0) / n < best) best = (t1 - t0) / n;
    }
    printf("C master, %s: getReal(%s) %.4f us (min of 7 x %ld)\n", f.id, argv[4], best * 1e6, n);
    f.FreeInstance(c);
    return 0;
}

int main(int argc, char **argv)
{
    setvbuf(stdout, NULL, _IOLBF, 0);
    if (argc < 3) { printf("usage: see the header of fmi2_host.c\n"); return 2; }
    const char *m = argv[1];
    if (!strcmp(m, "basic")) return mode_basic(argc, argv);
    if (!strcmp(m, "guid")) return mode_guid(argc, argv);
    if (!strcmp(m, "pointers")) return mode_pointers(argc, argv);
    if (!strcmp(m, "reenter")) return mode_reenter(argc, argv);
    if (!strcmp(m, "exitopen")) return mode_exitopen(argc, argv);
    if (!strcmp(m, "rig")) return mode_rig(argc, argv);
    if (!strcmp(m, "all")) return mode_all(argc, argv);
    if (!strcmp(m, "threads")) return mode_threads(argc, argv);
    if (!strcmp(m, "parallel")) return mode_parallel(argc, argv);
    if (!strcmp(m, "preload")) return mode_preload(argc, argv);
    if (!strcmp(m, "speed")) return mode_speed(argc, argv);
    if (!strcmp(m, "getspeed")) return mode_getspeed(argc, argv);
    printf("unknown mode %s\n", m);
    return 2;
}
