/*
 * fmi3_host.c: a plain C FMI 3.0 co-simulation master for tests/test_fmu_c_host3.py, the FMI 3.0
 * twin of fmi2_host.c: it loads FMU binaries as real masters do (dlopen RTLD_NOW | RTLD_LOCAL),
 * reads what it needs from each extracted FMU's modelDescription.xml itself, so it runs under
 * `env -i` with no Python anywhere in its environment (the FMU starts the Python that built it).
 *
 *   fmi3_host basic    DIR [N H]      bad set, H = 0, N steps printing q1, terminate, free
 *   fmi3_host guid     DIR            wrong instantiation token: must be refused
 *   fmi3_host pointers DIR            double free, calls after free, foreign/garbage states
 *   fmi3_host exitopen DIR            exit with the instance open
 *   fmi3_host all      DIR1 DIR2 ...  every FMU instantiated and stepped in one process
 *   fmi3_host speed    DIR N          doStep + getFloat64 per call, no Python master at all
 *   fmi3_host getspeed DIR N VAR      after one step: one getFloat64 of VAR (all its elements,
 *                                     an array's Dimension start), per call
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi3Functions.h"

/* ---- a loaded FMU ------------------------------------------------------------------------ */
typedef struct {
    char dir[2048], res[2100], token[128], id[128];
    char *md;
    void *lib;
#define F(name) fmi3##name##TYPE *name;
    F(InstantiateCoSimulation) F(FreeInstance) F(EnterInitializationMode)
    F(ExitInitializationMode) F(DoStep) F(GetFloat64) F(SetFloat64) F(Terminate)
    F(GetFMUState) F(SetFMUState) F(FreeFMUState) F(Reset) F(GetVersion)
#undef F
} Fmu;

static int logged = 0;

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message)
{
    logged++;
    printf("LOG %d [%s] %s: %s\n", (int)status, env ? (const char *)env : "",
           category ? category : "", message ? message : "");
    fflush(stdout);
}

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

static fmi3ValueReference vr_of(const Fmu *f, const char *var)
{
    char pat[256], buf[32];
    snprintf(pat, sizeof pat, "name=\"%s\" valueReference=", var); /* a variable, not a unit */
    const char *p = strstr(f->md, pat);
    if (!p || attr(p, "valueReference", buf, sizeof buf) != 0) {
        printf("no variable %s in %s\n", var, f->dir);
        exit(2);
    }
    return (fmi3ValueReference)strtoul(buf, NULL, 10);
}

static void load(Fmu *f, const char *dir)
{
    memset(f, 0, sizeof *f);
    snprintf(f->dir, sizeof f->dir, "%s", dir);
    char path[2300];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    f->md = slurp(path);
    if (!f->md) { printf("cannot read %s\n", path); exit(2); }
    attr(f->md, "instantiationToken", f->token, sizeof f->token);
    attr(f->md, "modelIdentifier", f->id, sizeof f->id);
    snprintf(f->res, sizeof f->res, "%s/resources/", dir); /* FMI 3.0: a path, ending in / */
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", dir, f->id);
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) { printf("dlopen: %s\n", dlerror()); exit(2); }
#define F(name) f->name = (fmi3##name##TYPE *)dlsym(f->lib, "fmi3" #name); \
    if (!f->name) { printf("no fmi3%s\n", #name); exit(2); }
    F(InstantiateCoSimulation) F(FreeInstance) F(EnterInitializationMode)
    F(ExitInitializationMode) F(DoStep) F(GetFloat64) F(SetFloat64) F(Terminate)
    F(GetFMUState) F(SetFMUState) F(FreeFMUState) F(Reset) F(GetVersion)
#undef F
}

static fmi3Instance start(Fmu *f, const char *name)
{
    fmi3Instance c = f->InstantiateCoSimulation(
        name, f->token, f->res, fmi3False, getenv("HOST_LOGGING") ? fmi3True : fmi3False,
        fmi3False, fmi3False, NULL, 0, (fmi3InstanceEnvironment)name, logger, NULL);
    if (!c) { printf("instantiate %s failed\n", name); exit(1); }
    return c;
}

static void init(Fmu *f, fmi3Instance c)
{
    if (f->EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) != fmi3OK ||
        f->ExitInitializationMode(c) != fmi3OK) {
        printf("initialization failed\n");
        exit(1);
    }
}

static fmi3Status step(Fmu *f, fmi3Instance c, double t, double H, double *last)
{
    fmi3Boolean event = fmi3True, term = fmi3True, early = fmi3True;
    double l = -1.0;
    fmi3Status s = f->DoStep(c, t, H, fmi3True, &event, &term, &early, &l);
    if (s == fmi3OK && (event || term || early)) { printf("doStep flags set\n"); exit(1); }
    if (last) *last = l;
    return s;
}

/* ---- modes ---------------------------------------------------------------------------- */
static int mode_basic(int argc, char **argv)
{
    Fmu f;
    load(&f, argv[2]);
    printf("version %s\n", f.GetVersion());
    int n = argc > 3 ? atoi(argv[3]) : 5;
    double H = argc > 4 ? atof(argv[4]) : 0.1;
    fmi3Instance c = start(&f, "host");
    fmi3ValueReference out = vr_of(&f, "q1"), bad = vr_of(&f, "m");
    double minus_one = -1.0;
    printf("setFloat64 m=-1 -> %d\n", (int)f.SetFloat64(c, &bad, 1, &minus_one, 1));
    init(&f, c);
    printf("doStep H=0 -> %d\n", (int)step(&f, c, 0.0, 0.0, NULL));
    for (int k = 0; k < n; k++) {
        double last;
        if (step(&f, c, k * H, H, &last) != fmi3OK) { printf("doStep failed\n"); return 1; }
        if (last != k * H + H) { printf("lastSuccessfulTime %.17g\n", last); return 1; }
        double y;
        f.GetFloat64(c, &out, 1, &y, 1);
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
    fmi3Instance c = f.InstantiateCoSimulation(
        "wrongtoken", "{00000000-0000-0000-0000-000000000000}", f.res, fmi3False, fmi3False,
        fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
    printf("instantiate with a wrong token -> %s\n", c ? "an instance (WRONG)" : "NULL");
    return c ? 1 : 0;
}

static int mode_pointers(int argc, char **argv)
{
    Fmu f;
    load(&f, argv[2]);
    fmi3ValueReference q1 = vr_of(&f, "q1");
    fmi3Instance c = start(&f, "ptr");
    init(&f, c);
    double y = 0;
    fmi3FMUState s = NULL;
    printf("getFMUState new -> %d\n", (int)f.GetFMUState(c, &s));
    printf("doStep -> %d\n", (int)step(&f, c, 0.0, 0.5, NULL));
    f.GetFloat64(c, &q1, 1, &y, 1);
    printf("q1 after step %.17g\n", y);
    printf("setFMUState own -> %d\n", (int)f.SetFMUState(c, s));
    double back;
    f.GetFloat64(c, &q1, 1, &back, 1);
    printf("q1 restored %s\n", back != y ? "yes" : "NO");
    int foreign_storage[64] = {0};
    printf("setFMUState foreign -> %d\n", (int)f.SetFMUState(c, (fmi3FMUState)foreign_storage));
    fmi3FMUState garbage = (fmi3FMUState)(void *)0x1234;
    printf("getFMUState garbage *state -> %d\n", (int)f.GetFMUState(c, &garbage));
    printf("freeFMUState foreign -> %d\n", (int)f.FreeFMUState(c, &garbage));
    fmi3FMUState stale = s;
    printf("freeFMUState own -> %d\n", (int)f.FreeFMUState(c, &s));
    printf("setFMUState freed state -> %d\n", (int)f.SetFMUState(c, stale));
    printf("doStep foreign instance -> %d\n",
           (int)step(&f, (fmi3Instance)foreign_storage, 0.5, 0.5, NULL));
    printf("getFloat64 NULL instance -> %d\n", (int)f.GetFloat64(NULL, &q1, 1, &y, 1));
    f.FreeInstance(c);
    printf("freed once\n");
    f.FreeInstance(c);
    printf("freed twice: no crash\n");
    printf("doStep after free -> %d\n", (int)step(&f, c, 0.5, 0.5, NULL));
    printf("getFloat64 after free -> %d\n", (int)f.GetFloat64(c, &q1, 1, &y, 1));
    printf("DONE\n");
    return 0;
}

static int mode_exitopen(int argc, char **argv)
{
    static Fmu f;
    load(&f, argv[2]);
    fmi3Instance c = start(&f, "open");
    init(&f, c);
    step(&f, c, 0.0, 0.1, NULL);
    printf("exiting with the instance open\n");
    return 0;
}

static int mode_all(int argc, char **argv)
{
    int n = argc - 2;
    Fmu *f = (Fmu *)calloc((size_t)n, sizeof(Fmu));
    fmi3Instance *c = (fmi3Instance *)calloc((size_t)n, sizeof(fmi3Instance));
    for (int i = 0; i < n; i++) {
        load(&f[i], argv[i + 2]);
        c[i] = start(&f[i], f[i].id);
        init(&f[i], c[i]);
    }
    for (int k = 0; k < 10; k++)
        for (int i = 0; i < n; i++)
            if (step(&f[i], c[i], k * 0.01, 0.01, NULL) != fmi3OK) {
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
    fmi3Instance c = start(&f, "speed");
    init(&f, c);
    fmi3ValueReference q1 = vr_of(&f, "q1");
    double y, best_step = 1e9, best_get = 1e9, t = 0;
    for (int rep = 0; rep < 7; rep++) {
        double t0 = now();
        for (long k = 0; k < n; k++, t += 0.01) step(&f, c, t, 0.01, NULL);
        double t1 = now();
        for (long k = 0; k < n; k++) f.GetFloat64(c, &q1, 1, &y, 1);
        double t2 = now();
        if ((t1 - t0) / n < best_step) best_step = (t1 - t0) / n;
        if ((t2 - t1) / n < best_get) best_get = (t2 - t1) / n;
    }
    printf("C master, %s: doStep %.3f us, getFloat64(1) %.4f us (min of 7 x %ld)\n", f.id,
           best_step * 1e6, best_get * 1e6, n);
    f.FreeInstance(c);
    return 0;
}

static int mode_getspeed(int argc, char **argv)
{
    Fmu f;
    load(&f, argv[2]);
    long n = atol(argv[3]);
    fmi3ValueReference vr = vr_of(&f, argv[4]);
    /* the variable's element count: its Dimension start, else a scalar */
    char pat[256], buf[32];
    snprintf(pat, sizeof pat, "name=\"%s\" valueReference=", argv[4]);
    const char *p = strstr(f.md, pat), *end = p ? strstr(p, "/>") : NULL;
    const char *dim = p ? strstr(p, "<Dimension") : NULL;
    size_t count = 1;
    if (dim && end && dim < end && attr(dim, "start", buf, sizeof buf) == 0) /* not self-closed */
        count = (size_t)strtoul(buf, NULL, 10);
    fmi3Instance c = start(&f, "getspeed");
    init(&f, c);
    step(&f, c, 0.0, 0.001, NULL);
    double *y = (double *)calloc(count, sizeof(double)), best = 1e9;
    for (int rep = 0; rep < 7; rep++) {
        double t0 = now();
        for (long k = 0; k < n; k++)
            if (f.GetFloat64(c, &vr, 1, y, count) != fmi3OK) { printf("get failed\n"); return 1; }
        double t1 = now();
        if ((t1 - t0) / n < best) best = (t1 - t0) / n;
    }
    printf("C master, %s: getFloat64(%s, %zu values) %.4f us (min of 7 x %ld)\n", f.id, argv[4],
           count, best * 1e6, n);
    f.FreeInstance(c);
    return 0;
}

int main(int argc, char **argv)
{
    setvbuf(stdout, NULL, _IOLBF, 0);
    if (argc < 3) { printf("usage: see the header of fmi3_host.c\n"); return 2; }
    const char *m = argv[1];
    if (!strcmp(m, "basic")) return mode_basic(argc, argv);
    if (!strcmp(m, "guid")) return mode_guid(argc, argv);
    if (!strcmp(m, "pointers")) return mode_pointers(argc, argv);
    if (!strcmp(m, "exitopen")) return mode_exitopen(argc, argv);
    if (!strcmp(m, "all")) return mode_all(argc, argv);
    if (!strcmp(m, "speed")) return mode_speed(argc, argv);
    if (!strcmp(m, "getspeed")) return mode_getspeed(argc, argv);
    printf("unknown mode %s\n", m);
    return 2;
}
