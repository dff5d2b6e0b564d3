/*
 * georotor_common.h: what the FMU's loaders (fmi2_loader.c, fmi3_loader.c -> binaries/<platform>/
 * <Model>.so, no Python symbols) and its FMI layers (georotor_core.c with fmi2_python.c or
 * fmi3_python.c -> resources/georotor_layer.so, CPython limited API) share, whatever the FMI
 * version:
 *
 *  - the resources/georotor_python.cfg reader (key=value lines; "path" may repeat),
 *  - the URI -> path conversion of fmuResourceLocation (FMI 2),
 *  - what the loader tells the layer (GeorotorHostInfo).
 *
 * The layers' function tables: georotor_fmi2.h, georotor_fmi3.h. Header-only (static
 * functions): each binary carries its own copy, nothing is exported.
 */
#ifndef GEOROTOR_COMMON_H
#define GEOROTOR_COMMON_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define GEOROTOR_CFG_FILE "georotor_python.cfg"
#define GEOROTOR_FACTS_FILE "georotor_python_facts.py"
#define GEOROTOR_LAYER_ABI 1
/* the longest value and the most sys.path entries the cfg may hold: build_fmu.py refuses a
 * Python beyond them (a typical venv has 5 to 10 entries of under 200 characters) */
#define GEOROTOR_MAX_PATHS 256
#define GEOROTOR_MAX_VALUE 1024

/* ---- resources/georotor_python.cfg ---------------------------------------------------- */
typedef struct {
    /* the FMU */
    char guid[128], model[128], layer[512];
    /* the interpreter that built it (or the one GEOROTOR_PYTHON names) */
    char version[32], executable[GEOROTOR_MAX_VALUE], prefix[GEOROTOR_MAX_VALUE],
        exec_prefix[GEOROTOR_MAX_VALUE], base_prefix[GEOROTOR_MAX_VALUE],
        base_exec_prefix[GEOROTOR_MAX_VALUE], libpython[GEOROTOR_MAX_VALUE];
    int npaths;
    char paths[GEOROTOR_MAX_PATHS][GEOROTOR_MAX_VALUE];
} GeorotorCfg;

static void gr_strlcpy(char *dst, const char *src, size_t n)
{
    if (n == 0) return;
    size_t k = strlen(src);
    if (k >= n) k = n - 1;
    memcpy(dst, src, k);
    dst[k] = 0;
}

/* Parse key=value lines (from a file or a string). Unknown keys are ignored. */
static void gr_cfg_line(GeorotorCfg *cfg, char *line)
{
    line[strcspn(line, "\r\n")] = 0;
    if (line[0] == '#' || line[0] == 0) return;
    char *eq = strchr(line, '=');
    if (!eq) return;
    *eq = 0;
    const char *k = line, *v = eq + 1;
#define KEY(name) else if (strcmp(k, #name) == 0) gr_strlcpy(cfg->name, v, sizeof cfg->name);
    if (0) {}
    KEY(guid) KEY(model) KEY(layer) KEY(version)
    KEY(executable) KEY(prefix) KEY(exec_prefix) KEY(base_prefix) KEY(base_exec_prefix)
    KEY(libpython)
    else if (strcmp(k, "path") == 0 && cfg->npaths < GEOROTOR_MAX_PATHS)
        gr_strlcpy(cfg->paths[cfg->npaths++], v, sizeof cfg->paths[0]);
#undef KEY
}

__attribute__((unused)) static int gr_cfg_read_file(GeorotorCfg *cfg, const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) return -1;
    char line[2048];
    while (fgets(line, sizeof line, f)) gr_cfg_line(cfg, line);
    fclose(f);
    return 0;
}

__attribute__((unused)) static void gr_cfg_read_text(GeorotorCfg *cfg, char *text)
{
    char *save = NULL;
    for (char *l = strtok_r(text, "\n", &save); l; l = strtok_r(NULL, "\n", &save))
        gr_cfg_line(cfg, l);
}

/* fmuResourceLocation (file:///a/b%20c/, file:/a/b, file://localhost/a/b) -> /a/b c */
__attribute__((unused)) static char *gr_uri_to_path(const char *uri)
{
    const char *p = uri;
    if (strncmp(p, "file://localhost/", 17) == 0) p += 16;
    else if (strncmp(p, "file:///", 8) == 0) p += 7;
    else if (strncmp(p, "file:/", 6) == 0) p += 5;
    char *out = (char *)malloc(strlen(p) + 1);
    if (!out) return NULL;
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

/* ---- what the loader tells the layer ---------------------------------------------- */
typedef struct {
    int abi;                 /* GEOROTOR_LAYER_ABI */
    int started_interpreter; /* 1: the loader started Python (a non-Python host) */
    char python_source[1400]; /* how it was found (for the log; copied: the loader may be
                                 unloaded while the layer stays) */
} GeorotorHostInfo;

#endif
