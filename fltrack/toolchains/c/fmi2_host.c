/*
 * fmi2_host.c - a minimal FMI 2.0 Co-Simulation master in plain C99 (FMI 3.0 Co-Simulation
 * FMUs too, through fmi3_shim.c: the plan line "fmu3" below).
 *
 * It loads the FMUs named in a plan file (already unzipped), sets their parameters, runs
 * the initial exchange and steps the closed loop with a fixed communication step in
 * Gauss-Seidel order, writing a CSV like fltrack's Python master (fltrack/master/cosim.py):
 * "time" first, then one column "component.variable" per recorded output, every float
 * written as Python's repr() writes it.
 *
 *   usage: fmi2_host [-p LIBPYTHON] PLAN [CSV]
 *
 *   -p LIBPYTHON  dlopen this library with RTLD_NOW | RTLD_GLOBAL before loading any FMU.
 *                 FMUs whose binary embeds Python without linking libpython (pythonfmu's)
 *                 need libpython's symbols in the global scope; this does it in-process,
 *                 as an alternative to LD_PRELOAD=LIBPYTHON.
 *   CSV           output file; "-" or omitted: standard output.  FMU log messages and the
 *                 host's own messages go to standard error.
 *
 * Exit status: 0 on success; 1 if an FMI function returned fmi2Error/fmi2Discard/fmi2Fatal
 * (or the instance logged a message with status >= fmi2Error, or fmi2Instantiate returned
 * NULL); 2 for usage, plan, file or library errors.  Every failure message names the
 * component and the FMI function (and the time while stepping).
 *
 * Plan file: one directive per line, fields separated by blanks; '#' starts a comment line;
 * blank lines are ignored.  FMUs are referred to by name and must be declared (fmu) before
 * they are named in other lines.
 *
 *   experiment START STOP STEP [EVERY]
 *       Fixed communication step STEP from START to STOP (STOP - START must be a multiple
 *       of STEP); a CSV row at START and after every EVERY steps (default 1).
 *   fmu NAME MODEL_IDENTIFIER GUID FEEDTHROUGH DIR
 *       An instance NAME of the unzipped FMU in DIR (the rest of the line, may contain
 *       blanks): binary DIR/binaries/PLATFORM/MODEL_IDENTIFIER.EXT, resources DIR/resources
 *       (PLATFORM and EXT: linux64 .so; win64 .dll built for Windows; aarch64-linux .so
 *       built for 64-bit ARM Linux, see "Platforms" below).
 *       FEEDTHROUGH is 1 if the outputs depend directly on the inputs driven by links (its
 *       inputs are then set before its outputs are read in the initial exchange), else 0.
 *       The order of the fmu (and fmu3) lines is the stepping (Gauss-Seidel) order.
 *   fmu3 NAME MODEL_IDENTIFIER TOKEN FEEDTHROUGH DIR
 *       The same for an FMI 3.0 Co-Simulation FMU: binary
 *       DIR/binaries/PLATFORM3/MODEL_IDENTIFIER.EXT (x86_64-linux, x86_64-windows,
 *       aarch64-linux), instantiation token TOKEN, resource
 *       path DIR/resources/.  It is called through the FMI 2 names below (fmi3_shim.c,
 *       compiled with this file, maps each call; messages give the FMI 3 names).
 *   param NAME real|integer|boolean VR VALUE
 *       Set before initialization, in file order (boolean VALUE: true/false/1/0).
 *   link DST DST_VR SRC SRC_VR
 *       Input DST_VR of DST is driven by Real output SRC_VR of SRC.  All inputs of one
 *       component are set with a single fmi2SetReal (in file order) before its fmi2DoStep.
 *   record NAME VR LABEL
 *       A CSV column "NAME.LABEL" with Real VR of NAME (LABEL: the variable name).
 *
 * Algorithm (the same calls, in the same order, as fltrack.master.CoSimulation with
 * Gauss-Seidel): instantiate all (loggingOn = true); per FMU fmi2SetupExperiment(start,
 * stop) and its parameters; fmi2EnterInitializationMode for all; exchange; exit
 * initialization for all; exchange; row at START.  The exchange: in order, set the inputs of
 * FEEDTHROUGH components and get every component's outputs; then set the inputs of the other
 * components.  Each step, in order: set inputs from the latest outputs, fmi2DoStep(t, h), get
 * outputs; t = START + k * STEP.  Then fmi2Terminate and fmi2FreeInstance for all, dlclose.
 * Per component the outputs fetched each step (one fmi2GetReal) are the link sources and
 * the recorded variables, in the order they first appear in the plan.
 *
 * Platforms: the same source builds with gcc on Linux (x86_64 or aarch64: cc ... -ldl) and
 * with mingw-w64 for Windows (x86_64-w64-mingw32-gcc ... -o fmi2_host.exe); only the
 * loading differs (the shim below: dlopen/dlsym, or LoadLibrary/GetProcAddress under
 * _WIN32).  On Windows DIR is a Windows path (C:\fmus\plant or, under wine, Z:\tmp\...)
 * and the resource location is file:///C:/fmus/plant/resources.
 */
#if defined(_WIN32) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1   /* mingw's C99 printf/strtod, not msvcrt's: same digits */
#endif
#define _POSIX_C_SOURCE 200809L

#include <ctype.h>
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

/* FMI 3.0 Co-Simulation FMUs behind the FMI 2 calls: fmi3_shim.c */
void *fmi3_shim_load(void *(*sym)(void *ctx, const char *name), void *ctx);
fmi2Component fmi3_shim_instantiate(void *api, fmi2String name, fmi2String token,
                                    const char *dir, const fmi2CallbackFunctions *cb,
                                    fmi2Boolean logging_on);
const char *fmi3_shim_name(const char *fmi2_name);
fmi2FreeInstanceTYPE fmi3_shim_free_instance;
fmi2SetupExperimentTYPE fmi3_shim_setup_experiment;
fmi2EnterInitializationModeTYPE fmi3_shim_enter_init;
fmi2ExitInitializationModeTYPE fmi3_shim_exit_init;
fmi2TerminateTYPE fmi3_shim_terminate;
fmi2SetRealTYPE fmi3_shim_set_real;
fmi2SetIntegerTYPE fmi3_shim_set_integer;
fmi2SetBooleanTYPE fmi3_shim_set_boolean;
fmi2GetRealTYPE fmi3_shim_get_real;
fmi2DoStepTYPE fmi3_shim_do_step;

/* ------------------------------------------------------------------ platform shim */
#ifdef _WIN32
#include <fcntl.h>
#include <io.h>
#include <windows.h>
#define PLATFORM_DIR "win64"
#define PLATFORM_DIR3 "x86_64-windows"
#define LIB_EXT ".dll"
#define PATH_SEP '\\'
#define RTLD_NOW 0
#define RTLD_LOCAL 0
#define RTLD_GLOBAL 0
#define LOAD_HINT " (the DLL, or a DLL it needs, is missing or not built for 64-bit Windows)"
static char lib_message[1024];
static const char *lib_path = "";
static void *dlopen(const char *path, int mode)
{
    (void)mode;   /* its dependencies are looked up in the library's own folder first */
    lib_path = path;
    return (void *)LoadLibraryExA(path, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
}
static void *dlsym(void *lib, const char *name)
{
    FARPROC p = GetProcAddress((HMODULE)lib, name);
    void *q;
    memcpy(&q, &p, sizeof q);
    return q;
}
static int dlclose(void *lib) { return FreeLibrary((HMODULE)lib) ? 0 : -1; }
static const char *dlerror(void)
{
    DWORD code = GetLastError();
    int n = snprintf(lib_message, sizeof lib_message / 2, "LoadLibrary(%s): Windows error %lu: ",
                     lib_path, (unsigned long)code);
    if (n < 0) n = 0;
    if ((size_t)n >= sizeof lib_message / 2) n = (int)(sizeof lib_message / 2) - 1;
    if (!FormatMessageA(FORMAT_MESSAGE_FROM_SYSTEM | FORMAT_MESSAGE_IGNORE_INSERTS, NULL, code,
                        0, lib_message + n, (DWORD)(sizeof lib_message - (size_t)n), NULL))
        lib_message[n] = '\0';
    lib_message[strcspn(lib_message, "\r\n")] = '\0';
    return lib_message;
}
static ssize_t getline(char **buf, size_t *cap, FILE *fp)
{
    size_t n = 0;
    int ch;
    while ((ch = fgetc(fp)) != EOF) {
        if (n + 2 > *cap) {
            char *q = realloc(*buf, *cap = n + 128);
            if (!q) return -1;
            *buf = q;
        }
        (*buf)[n++] = (char)ch;
        if (ch == '\n') break;
    }
    if (n == 0) return -1;
    (*buf)[n] = '\0';
    return (ssize_t)n;
}
#ifndef strtok_r
#define strtok_r strtok_s
#endif
#define clock_gettime host_clock   /* mingw's own is in winpthread, another DLL */
#ifndef CLOCK_MONOTONIC
#define CLOCK_MONOTONIC 1
#endif
static int clock_gettime(int clock, struct timespec *ts)
{
    LARGE_INTEGER f, c;
    (void)clock;
    QueryPerformanceFrequency(&f);
    QueryPerformanceCounter(&c);
    ts->tv_sec = (time_t)(c.QuadPart / f.QuadPart);
    ts->tv_nsec = (long)((c.QuadPart % f.QuadPart) * 1000000000LL / f.QuadPart);
    return 0;
}
#else
#include <dlfcn.h>
#if defined(__aarch64__)
#define PLATFORM_DIR "aarch64-linux"   /* FMI 2 names no ARM folder: fltrack/build/platforms.py */
#define PLATFORM_DIR3 "aarch64-linux"
#else
#define PLATFORM_DIR "linux64"
#define PLATFORM_DIR3 "x86_64-linux"
#endif
#define LIB_EXT ".so"
#define PATH_SEP '/'
#define LOAD_HINT " (an FMU that embeds Python needs libpython loaded globally first: " \
    "LD_PRELOAD=/path/to/libpython3.X.so.1.0 or -p /path/to/libpython3.X.so.1.0)"
#endif

#define EXIT_FMI 1
#define EXIT_SETUP 2

typedef struct {
    int type; /* 'r', 'i', 'b' */
    fmi2ValueReference vr;
    double real;
    int integer;
} Param;

typedef struct {
    size_t src;   /* index of the source FMU */
    size_t pos;   /* position in the source's fetched outputs */
} Source;

typedef struct {
    char *name, *ident, *guid, *dir;
    int feedthrough;
    const char *platform; /* binaries/ folder: PLATFORM_DIR (FMI 2) or PLATFORM_DIR3 (FMI 3) */
    int fmi3;             /* an fmu3 line: an FMI 3.0 FMU */
    void *api3;           /* an FMI 3 FMU's functions (fmi3_shim_load), else NULL */
    void *lib;
    fmi2Component c;
    int fatal;            /* an fmi2Fatal was returned: call nothing more on it */
    int logged_errors;    /* messages logged with status >= fmi2Error */
    int seen_errors;      /* ... already reported */

    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2TerminateTYPE *terminate;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;

    Param *params; size_t nparams;
    fmi2ValueReference *in_vr; double *in_val; Source *in_src; size_t nin;
    fmi2ValueReference *out_vr; double *out_val; size_t nout;
} Fmu;

typedef struct {
    size_t fmu, pos;
    char *label;
} Record;

static Fmu *fmus;
static size_t nfmus;
static Record *records;
static size_t nrecords;
static double t_start, t_stop, t_step;
static long out_every = 1;
static int have_experiment;
static const char *plan_path;

static const char *status_name(fmi2Status s)
{
    static const char *names[] = {"ok", "warning", "discard", "error", "fatal", "pending"};
    return (s >= 0 && s <= 5) ? names[s] : "unknown";
}

/* ------------------------------------------------------------------ memory and messages */
static void die_setup(const char *fmt, ...)
{
    va_list ap;
    fprintf(stderr, "fmi2_host: ");
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    exit(EXIT_SETUP);
}

static void *xrealloc(void *p, size_t n)
{
    void *q = realloc(p, n ? n : 1);
    if (!q) die_setup("out of memory");
    return q;
}

static char *xstrdup(const char *s)
{
    char *d = xrealloc(NULL, strlen(s) + 1);
    strcpy(d, s);
    return d;
}

/* The FMI logger: message is a printf format (fltrack's FMUs escape '%' as "%%"). */
static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    size_t i;
    (void)env;
    fprintf(stderr, "[%s] %s%s%s: ", instance ? instance : "?", status_name(status),
            category && *category ? " " : "", category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message ? message : "", ap);
    va_end(ap);
    fputc('\n', stderr);
    if (status >= fmi2Error && instance) {
        for (i = 0; i < nfmus; i++)
            if (strcmp(fmus[i].name, instance) == 0) fmus[i].logged_errors++;
    }
}

static void cleanup(void);

/* Stop on an error status, or on an error the instance logged during the call. */
static void check(Fmu *f, fmi2Status st, const char *fname, const char *detail, double t,
                  int timed)
{
    char when[64] = "";
    if (st <= fmi2Warning && f->logged_errors == f->seen_errors) return;
    if (f->api3) fname = fmi3_shim_name(fname);
    if (timed) snprintf(when, sizeof when, " at t = %.17g s", t);
    if (st > fmi2Warning)
        fprintf(stderr, "fmi2_host: component '%s': %s%s returned %s%s\n", f->name, fname,
                detail, status_name(st), when);
    else
        fprintf(stderr, "fmi2_host: component '%s': %s%s logged an error%s (see the FMU log "
                "above)\n", f->name, fname, detail, when);
    f->seen_errors = f->logged_errors;
    if (st == fmi2Fatal) f->fatal = 1;
    cleanup();
    exit(EXIT_FMI);
}

/* ------------------------------------------------------------------ plan */
static size_t find_fmu(const char *name, long line)
{
    size_t i;
    for (i = 0; i < nfmus; i++)
        if (strcmp(fmus[i].name, name) == 0) return i;
    die_setup("%s:%ld: no fmu named '%s' declared before this line", plan_path, line, name);
    return 0;
}

static double parse_real(const char *s, const char *what, long line)
{
    char *end;
    double v;
    errno = 0;
    v = strtod(s, &end);
    if (end == s || *end || errno == ERANGE)
        die_setup("%s:%ld: %s: '%s' is not a number", plan_path, line, what, s);
    return v;
}

static long parse_int(const char *s, const char *what, long line)
{
    char *end;
    long v;
    errno = 0;
    v = strtol(s, &end, 10);
    if (end == s || *end || errno == ERANGE)
        die_setup("%s:%ld: %s: '%s' is not an integer", plan_path, line, what, s);
    return v;
}

static fmi2ValueReference parse_vr(const char *s, long line)
{
    long v = parse_int(s, "value reference", line);
    if (v < 0 || (unsigned long)v > 0xFFFFFFFFul)
        die_setup("%s:%ld: value reference %ld out of range", plan_path, line, v);
    return (fmi2ValueReference)v;
}

/* Position of vr in the FMU's fetched outputs, appending it if new. */
static size_t fetch_pos(Fmu *f, fmi2ValueReference vr)
{
    size_t i;
    for (i = 0; i < f->nout; i++)
        if (f->out_vr[i] == vr) return i;
    f->out_vr = xrealloc(f->out_vr, (f->nout + 1) * sizeof *f->out_vr);
    f->out_vr[f->nout] = vr;
    return f->nout++;
}

#define MAXTOK 8

static void read_plan(const char *path)
{
    FILE *fp = fopen(path, "r");
    char *buf = NULL, *tok[MAXTOK], *save, *p;
    size_t cap = 0, i;
    long line = 0;
    int n;
    plan_path = path;
    if (!fp) die_setup("cannot open plan %s: %s", path, strerror(errno));
    while (getline(&buf, &cap, fp) != -1) {
        line++;
        buf[strcspn(buf, "\r\n")] = '\0';
        for (p = buf; isspace((unsigned char)*p); p++) {}
        if (!*p || *p == '#') continue;
        /* tokens; the fmu line's 6th field is the rest of the line (a path) */
        n = 0;
        tok[n] = strtok_r(p, " \t", &save);
        while (tok[n] && n < MAXTOK - 1) {
            n++;
            if (n == 5 && (strcmp(tok[0], "fmu") == 0 || strcmp(tok[0], "fmu3") == 0)) {
                tok[n] = strtok_r(NULL, "", &save);
                if (tok[n]) {
                    while (isspace((unsigned char)*tok[n])) tok[n]++;
                    if (!*tok[n]) tok[n] = NULL;
                }
            } else {
                tok[n] = strtok_r(NULL, " \t", &save);
            }
        }
        if (strcmp(tok[0], "experiment") == 0) {
            if (n != 4 && n != 5) die_setup("%s:%ld: experiment START STOP STEP [EVERY]", path, line);
            t_start = parse_real(tok[1], "start", line);
            t_stop = parse_real(tok[2], "stop", line);
            t_step = parse_real(tok[3], "step", line);
            out_every = n == 5 ? parse_int(tok[4], "every", line) : 1;
            if (!(t_step > 0.0) || !(t_stop > t_start) || out_every < 1 || !isfinite(t_stop - t_start))
                die_setup("%s:%ld: need STEP > 0, STOP > START and EVERY >= 1", path, line);
            have_experiment = 1;
        } else if (strcmp(tok[0], "fmu") == 0 || strcmp(tok[0], "fmu3") == 0) {
            Fmu *f;
            if (n != 6) die_setup("%s:%ld: %s NAME MODEL_IDENTIFIER %s FEEDTHROUGH DIR", path, line,
                                  tok[0], tok[0][3] ? "TOKEN" : "GUID");
            for (i = 0; i < nfmus; i++)
                if (strcmp(fmus[i].name, tok[1]) == 0)
                    die_setup("%s:%ld: fmu '%s' declared twice", path, line, tok[1]);
            fmus = xrealloc(fmus, (nfmus + 1) * sizeof *fmus);
            f = &fmus[nfmus++];
            memset(f, 0, sizeof *f);
            f->name = xstrdup(tok[1]);
            f->ident = xstrdup(tok[2]);
            f->guid = xstrdup(tok[3]);
            f->feedthrough = (int)parse_int(tok[4], "feedthrough", line) != 0;
            f->dir = xstrdup(tok[5]);
            f->fmi3 = tok[0][3] != '\0';
            f->platform = f->fmi3 ? PLATFORM_DIR3 : PLATFORM_DIR;
        } else if (strcmp(tok[0], "param") == 0) {
            Fmu *f;
            Param *q;
            if (n != 5) die_setup("%s:%ld: param NAME real|integer|boolean VR VALUE", path, line);
            f = &fmus[find_fmu(tok[1], line)];
            f->params = xrealloc(f->params, (f->nparams + 1) * sizeof *f->params);
            q = &f->params[f->nparams++];
            memset(q, 0, sizeof *q);
            q->vr = parse_vr(tok[3], line);
            if (strcmp(tok[2], "real") == 0) {
                q->type = 'r';
                q->real = parse_real(tok[4], "value", line);
            } else if (strcmp(tok[2], "integer") == 0) {
                long v = parse_int(tok[4], "value", line);
                if (v < -2147483647L - 1 || v > 2147483647L)
                    die_setup("%s:%ld: integer %ld out of range", path, line, v);
                q->type = 'i';
                q->integer = (int)v;
            } else if (strcmp(tok[2], "boolean") == 0) {
                q->type = 'b';
                if (strcmp(tok[4], "true") == 0 || strcmp(tok[4], "1") == 0) q->integer = 1;
                else if (strcmp(tok[4], "false") == 0 || strcmp(tok[4], "0") == 0) q->integer = 0;
                else die_setup("%s:%ld: boolean value '%s' (use true or false)", path, line, tok[4]);
            } else {
                die_setup("%s:%ld: parameter type '%s' (use real, integer or boolean)", path, line, tok[2]);
            }
        } else if (strcmp(tok[0], "link") == 0) {
            Fmu *d;
            size_t s;
            if (n != 5) die_setup("%s:%ld: link DST DST_VR SRC SRC_VR", path, line);
            d = &fmus[find_fmu(tok[1], line)];
            s = find_fmu(tok[3], line);
            d->in_vr = xrealloc(d->in_vr, (d->nin + 1) * sizeof *d->in_vr);
            d->in_src = xrealloc(d->in_src, (d->nin + 1) * sizeof *d->in_src);
            d->in_vr[d->nin] = parse_vr(tok[2], line);
            d->in_src[d->nin].src = s;
            d->in_src[d->nin].pos = fetch_pos(&fmus[s], parse_vr(tok[4], line));
            d->nin++;
        } else if (strcmp(tok[0], "record") == 0) {
            Record *r;
            if (n != 4) die_setup("%s:%ld: record NAME VR LABEL", path, line);
            records = xrealloc(records, (nrecords + 1) * sizeof *records);
            r = &records[nrecords++];
            r->fmu = find_fmu(tok[1], line);
            r->pos = fetch_pos(&fmus[r->fmu], parse_vr(tok[2], line));
            r->label = xstrdup(tok[3]);
        } else {
            die_setup("%s:%ld: unknown directive '%s'", path, line, tok[0]);
        }
    }
    free(buf);
    fclose(fp);
    if (!have_experiment) die_setup("%s: no experiment line", path);
    if (!nfmus) die_setup("%s: no fmu line", path);
    for (i = 0; i < nfmus; i++) {
        Fmu *f = &fmus[i];
        f->in_val = xrealloc(NULL, f->nin * sizeof *f->in_val);
        f->out_val = xrealloc(NULL, f->nout * sizeof *f->out_val);
        memset(f->out_val, 0, (f->nout ? f->nout : 1) * sizeof *f->out_val);
    }
}

/* ------------------------------------------------------------------ loading */
static void *symbol(Fmu *f, const char *name)
{
    void *p = dlsym(f->lib, name);
    if (!p) die_setup("component '%s': %s/binaries/%s/%s" LIB_EXT " has no function %s",
                      f->name, f->dir, f->platform, f->ident, name);
    return p;
}

/* dlsym returns void*; C99 has no cast from it to a function pointer, POSIX guarantees it. */
#define LOAD(f, field, name) do { void *p_ = symbol(f, name); memcpy(&(f)->field, &p_, sizeof p_); } while (0)

static void *symbol3(void *f, const char *name) { return symbol(f, name); }

/* An FMI 3 FMU: its functions (fmi3_shim_load) behind the FMI 2 table (fmi3_shim.c). */
static void load3(Fmu *f)
{
    if (!(f->api3 = fmi3_shim_load(symbol3, f))) die_setup("out of memory");
    f->free_instance = fmi3_shim_free_instance;
    f->setup_experiment = fmi3_shim_setup_experiment;
    f->enter_init = fmi3_shim_enter_init;
    f->exit_init = fmi3_shim_exit_init;
    f->terminate = fmi3_shim_terminate;
    f->set_real = fmi3_shim_set_real;
    f->set_integer = fmi3_shim_set_integer;
    f->set_boolean = fmi3_shim_set_boolean;
    f->get_real = fmi3_shim_get_real;
    f->do_step = fmi3_shim_do_step;
}

static void load(Fmu *f)
{
    size_t len = strlen(f->dir) + strlen(f->ident) + 48;
    char *path = xrealloc(NULL, len), *s;
    snprintf(path, len, "%s/binaries/%s/%s" LIB_EXT, f->dir, f->platform, f->ident);
    for (s = path; *s; s++)
        if (*s == '/') *s = PATH_SEP;
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib)
        die_setup("component '%s': dlopen failed: %s%s", f->name, dlerror(), LOAD_HINT);
    free(path);
    if (f->fmi3) {
        load3(f);
        return;
    }
    LOAD(f, instantiate, "fmi2Instantiate");
    LOAD(f, free_instance, "fmi2FreeInstance");
    LOAD(f, setup_experiment, "fmi2SetupExperiment");
    LOAD(f, enter_init, "fmi2EnterInitializationMode");
    LOAD(f, exit_init, "fmi2ExitInitializationMode");
    LOAD(f, terminate, "fmi2Terminate");
    LOAD(f, set_real, "fmi2SetReal");
    LOAD(f, set_integer, "fmi2SetInteger");
    LOAD(f, set_boolean, "fmi2SetBoolean");
    LOAD(f, get_real, "fmi2GetReal");
    LOAD(f, do_step, "fmi2DoStep");
}

/* file URI of DIR/resources (pythonfmu's binary strips "file://" and decodes only %20);
 * a Windows DIR C:\x gives file:///C:/x/resources */
static char *resource_uri(const char *dir)
{
    size_t n = 0;
    const char *s;
    char *uri, *d;
    for (s = dir; *s; s++) n += *s == ' ' ? 3 : 1;
    uri = xrealloc(NULL, n + 32);
    strcpy(uri, dir[0] && dir[1] == ':' ? "file:///" : "file://");
    d = uri + strlen(uri);
    for (s = dir; *s; s++) {
        if (*s == ' ') { memcpy(d, "%20", 3); d += 3; }
        else *d++ = *s == '\\' ? '/' : *s;
    }
    strcpy(d, "/resources");
    return uri;
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void cleanup(void)
{
    size_t i;
    fflush(stdout);
    for (i = 0; i < nfmus; i++) {
        /* an instance that returned fmi2Fatal gets no further call, fmi2FreeInstance
         * included; its pointer is dropped all the same (its library is closed below) */
        if (fmus[i].c && !fmus[i].fatal) fmus[i].free_instance(fmus[i].c);
        fmus[i].c = NULL;
    }
    for (i = 0; i < nfmus; i++)
        if (fmus[i].lib) {
            dlclose(fmus[i].lib);
            fmus[i].lib = NULL;
        }
    for (i = 0; i < nfmus; i++) {
        free(fmus[i].api3);
        fmus[i].api3 = NULL;
    }
}

/* ------------------------------------------------------------------ stepping */
static void set_inputs(Fmu *f, double t, int timed)
{
    size_t k;
    if (!f->nin) return;
    for (k = 0; k < f->nin; k++) f->in_val[k] = fmus[f->in_src[k].src].out_val[f->in_src[k].pos];
    check(f, f->set_real(f->c, f->in_vr, f->nin, f->in_val), "fmi2SetReal", "", t, timed);
}

static void get_outputs(Fmu *f, double t, int timed)
{
    if (!f->nout) return;
    check(f, f->get_real(f->c, f->out_vr, f->nout, f->out_val), "fmi2GetReal", "", t, timed);
}

static void exchange(double t, int timed)
{
    size_t i;
    for (i = 0; i < nfmus; i++) {
        if (fmus[i].feedthrough) set_inputs(&fmus[i], t, timed);
        get_outputs(&fmus[i], t, timed);
    }
    for (i = 0; i < nfmus; i++)
        if (!fmus[i].feedthrough) set_inputs(&fmus[i], t, timed);
}

/* ------------------------------------------------------------------ CSV */
/* x correctly rounded to p <= 17 significant digits, written as "%.{p-1}e" writes it (the
 * digits, then "e" and the exponent), made from d17[0..16], x's 17 digits as "%.16e" wrote
 * them, exponent e17.  Rounding d17 rounds x the same way unless the dropped digits of d17
 * are exactly 5000...: x and d17 lie on the same side of every p-digit midpoint (the
 * midpoint has at most 17 digits, so rounding to 17 cannot cross it), and only at the
 * midpoint itself can they differ; there printf rounds x itself (ties of x to even). */
static void rounded(double x, const char *d17, int e17, int p, char *out, size_t size)
{
    char d[18];
    int k, e = e17, tie;
    memcpy(d, d17, 17);
    if (p < 17) {
        tie = d17[p] == '5';
        for (k = p + 1; tie && k < 17; k++) tie = d17[k] == '0';
        if (tie) {
            snprintf(out, size, "%.*e", p - 1, x);
            return;
        }
        if (d17[p] >= '5') {                  /* above the midpoint: up, carrying */
            for (k = p - 1; k >= 0 && d[k] == '9'; k--) d[k] = '0';
            if (k >= 0) d[k]++;
            else { d[0] = '1'; e++; }        /* 99...9 -> 10...0 */
        }
    }
    d[p] = '\0';
    snprintf(out, size, "%c%s%se%+03d", d[0], p > 1 ? "." : "", d + 1, e);
}

/* strtod(s) for s as rounded() writes it (digits, "e", exponent): the digits as an integer
 * m and s = m * 10^k; when m <= 2^53 and |k| <= 22 both m and 10^|k| are doubles exactly, and
 * one IEEE multiplication or division rounds their exact product or quotient correctly,
 * as strtod does (Clinger's fast path; needs double arithmetic in double precision,
 * FLT_EVAL_METHOD 0, as on x86-64).  Otherwise strtod. */
static double read_back(const char *s)
{
#if defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD == 0
    static const double pow10[] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10,
                                   1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19,
                                   1e20, 1e21, 1e22};
    uint64_t m = 0;
    int nd = 0, k;
    const char *c;
    for (c = s; *c != 'e'; c++)
        if (isdigit((unsigned char)*c)) { m = 10 * m + (uint64_t)(*c - '0'); nd++; }
    k = atoi(c + 1) - (nd - 1);
    if (m <= (UINT64_C(1) << 53) && k >= -22 && k <= 22)
        return k >= 0 ? (double)m * pow10[k] : (double)m / pow10[-k];
#endif
    return strtod(s, NULL);
}

/* The shortest decimal digits of |x| (x finite) that read back as x: digits[0..*nd-1]
 * (no trailing zeros) and decimal exponent *e, |x| = d0.d1d2... * 10^e.  One printf of 17
 * digits; the shorter roundings are made from them (rounded) and read back (read_back). */
static void shortest_digits(double x, char *digits, int *nd, int *e)
{
    char tmp[40], d17[18];
    const char *s;
    int lo = 1, hi = 17, p, n = 0, e17;
    uint64_t bits;
    if (x < 0) x = -x;
    snprintf(tmp, sizeof tmp, "%.16e", x);
    for (s = tmp; *s != 'e'; s++)
        if (isdigit((unsigned char)*s)) d17[n++] = *s;
    e17 = atoi(s + 1);
    n = 0;
#define READS_BACK(q) (rounded(x, d17, e17, (q), tmp, sizeof tmp), read_back(tmp) == x)
    /* correctly rounded p digits read back for every p >= the shortest.  A computed value
     * mostly needs 16 or 17 digits: try 16 and 15 first, then bisect the rest */
    if (!READS_BACK(16)) lo = 17;
    else if (!READS_BACK(15)) lo = hi = 16;
    else hi = 15;
    while (lo < hi) {
        p = (lo + hi) / 2;
        if (READS_BACK(p)) hi = p;
        else lo = p + 1;
    }
#undef READS_BACK
    rounded(x, d17, e17, lo, tmp, sizeof tmp);
    memcpy(&bits, &x, sizeof bits);
    if (lo > 1 && (bits & 0xFFFFFFFFFFFFFull) == 0) {
        /* a power of two: the interval of values reading back as x is asymmetric, and a
         * neighbour of the rounded (lo - 1)-digit decimal may read back although it does not */
        unsigned long long m;
        int ex, d;
        char cand[40];
        snprintf(cand, sizeof cand, "%.*e", lo - 2, x);
        m = 0;                                     /* cand = m * 10^ex, m integer */
        for (s = cand; *s != 'e'; s++)
            if (isdigit((unsigned char)*s)) m = 10 * m + (unsigned)(*s - '0');
        ex = atoi(s + 1) - (lo - 2);
        for (d = -1; d <= 1; d += 2) {
            snprintf(cand, sizeof cand, "%llue%d", m + (unsigned long long)(long long)d, ex);
            if (strtod(cand, NULL) == x) {
                char num[24];
                int len = snprintf(num, sizeof num, "%llu", m + (unsigned long long)(long long)d);
                snprintf(tmp, sizeof tmp, "%c.%se%d", num[0], num + 1, ex + len - 1);
                break;
            }
        }
    }
    for (s = tmp; *s && *s != 'e'; s++)
        if (isdigit((unsigned char)*s)) digits[n++] = *s;
    *e = atoi(s + 1);
    while (n > 1 && digits[n - 1] == '0') n--;
    *nd = n;
}

/* x as Python's repr(float) writes it: the shortest digits that read back as x, fixed
 * notation for decimal exponents -4 <= e < 16 (with ".0" for integers), else d.ddde+XX. */
static void format_real(char *out, size_t size, double x)
{
    char digits[24];
    int nd, e, k;
    size_t o = 0;
    if (isnan(x)) { snprintf(out, size, "nan"); return; }
    if (isinf(x)) { snprintf(out, size, x < 0 ? "-inf" : "inf"); return; }
    shortest_digits(x, digits, &nd, &e);
    if (signbit(x)) out[o++] = '-';
#define PUT(c) do { if (o + 1 < size) out[o++] = (c); } while (0)
    if (e >= -4 && e < 16) {
        if (e >= 0) {
            for (k = 0; k <= e; k++) PUT(k < nd ? digits[k] : '0');
            PUT('.');
            if (nd > e + 1) for (k = e + 1; k < nd; k++) PUT(digits[k]);
            else PUT('0');
        } else {
            PUT('0'); PUT('.');
            for (k = 0; k < -e - 1; k++) PUT('0');
            for (k = 0; k < nd; k++) PUT(digits[k]);
        }
        out[o] = '\0';
    } else {
        PUT(digits[0]);
        if (nd > 1) { PUT('.'); for (k = 1; k < nd; k++) PUT(digits[k]); }
        out[o] = '\0';
        snprintf(out + o, size - o, "e%+03d", e);
    }
#undef PUT
}

/* a CSV field as Python's csv module (QUOTE_MINIMAL) writes it */
static void csv_field(FILE *fp, const char *s)
{
    if (strpbrk(s, ",\"\r\n")) {
        fputc('"', fp);
        for (; *s; s++) {
            if (*s == '"') fputc('"', fp);
            fputc(*s, fp);
        }
        fputc('"', fp);
    } else {
        fputs(s, fp);
    }
}

static void write_row(FILE *fp, double t)
{
    char buf[48];
    size_t r;
    format_real(buf, sizeof buf, t);
    fputs(buf, fp);
    for (r = 0; r < nrecords; r++) {
        format_real(buf, sizeof buf, fmus[records[r].fmu].out_val[records[r].pos]);
        fputc(',', fp);
        fputs(buf, fp);
    }
    fputs("\r\n", fp); /* csv.writer's default line terminator */
}

/* The CSV header: time, then <component>.<label> of each record line, \r\n-terminated. */
static void put_header(FILE *out)
{
    size_t r;
    csv_field(out, "time");
    for (r = 0; r < nrecords; r++) {
        size_t len = strlen(fmus[records[r].fmu].name) + strlen(records[r].label) + 2;
        char *col = xrealloc(NULL, len);
        snprintf(col, len, "%s.%s", fmus[records[r].fmu].name, records[r].label);
        fputc(',', out);
        csv_field(out, col);
        free(col);
    }
    fputs("\r\n", out);
}

/* Instantiate every FMU for co-simulation, set up the experiment [t_start, t_stop], set the
 * parameters, then enter and exit initialization mode with an exchange after each: what the
 * host's main and the batch runner's run (fmi2_batch.c) do before the first row.  A NULL
 * instance is fatal: cleanup, then exit(EXIT_FMI) (the batch runner's exit is its longjmp). */
static void instantiate_and_initialize(double t_start, double t_stop)
{
    size_t i, r;

    for (i = 0; i < nfmus; i++) {
        Fmu *f = &fmus[i];
        char *uri = resource_uri(f->dir);
        if (f->api3)
            f->c = fmi3_shim_instantiate(f->api3, f->name, f->guid, f->dir, &callbacks, fmi2True);
        else
            f->c = f->instantiate(f->name, fmi2CoSimulation, f->guid, uri, &callbacks, fmi2False,
                                  fmi2True);
        free(uri);
        if (!f->c) {
            fprintf(stderr, "fmi2_host: component '%s': %s returned NULL\n", f->name,
                    f->api3 ? fmi3_shim_name("fmi2Instantiate") : "fmi2Instantiate");
            cleanup();
            exit(EXIT_FMI);
        }
        check(f, fmi2OK, "fmi2Instantiate", "", 0.0, 0);
    }
    for (i = 0; i < nfmus; i++) {
        Fmu *f = &fmus[i];
        check(f, f->setup_experiment(f->c, fmi2False, 0.0, t_start, fmi2True, t_stop),
              "fmi2SetupExperiment", "", 0.0, 0);
        for (r = 0; r < f->nparams; r++) {
            Param *q = &f->params[r];
            char detail[48];
            fmi2Integer iv = q->integer;
            fmi2Boolean bv = q->integer ? fmi2True : fmi2False;
            snprintf(detail, sizeof detail, " (value reference %u)", (unsigned)q->vr);
            if (q->type == 'r')
                check(f, f->set_real(f->c, &q->vr, 1, &q->real), "fmi2SetReal", detail, 0.0, 0);
            else if (q->type == 'i')
                check(f, f->set_integer(f->c, &q->vr, 1, &iv), "fmi2SetInteger", detail, 0.0, 0);
            else
                check(f, f->set_boolean(f->c, &q->vr, 1, &bv), "fmi2SetBoolean", detail, 0.0, 0);
        }
    }
    for (i = 0; i < nfmus; i++)
        check(&fmus[i], fmus[i].enter_init(fmus[i].c), "fmi2EnterInitializationMode", "", 0.0, 0);
    exchange(t_start, 1);
    for (i = 0; i < nfmus; i++)
        check(&fmus[i], fmus[i].exit_init(fmus[i].c), "fmi2ExitInitializationMode", "", 0.0, 0);
    exchange(t_start, 1);
}

/* One communication step of every FMU from t by h: its inputs set (at t), fmi2DoStep, its
 * outputs read at t + h. */
static void step_all(double t, double h)
{
    size_t i;
    for (i = 0; i < nfmus; i++) {
        Fmu *f = &fmus[i];
        set_inputs(f, t, 1);
        check(f, f->do_step(f->c, t, h, fmi2True), "fmi2DoStep", "", t, 1);
        get_outputs(f, t + h, 1);
    }
}

/* ------------------------------------------------------------------ main */
int main(int argc, char **argv)
{
    const char *libpython = NULL, *csv_path = NULL;
    FILE *out = stdout;
    size_t i;
    int a = 1;
    long k, n_steps, rows = 0;
    double t, n;
    struct timespec w0, w1;

    if (a + 1 < argc && strcmp(argv[a], "-p") == 0) {
        libpython = argv[a + 1];
        a += 2;
    }
    if (argc - a < 1 || argc - a > 2 || argv[a][0] == '-') {
        fprintf(stderr, "usage: %s [-p LIBPYTHON] PLAN [CSV]\n", argv[0]);
        return EXIT_SETUP;
    }
    read_plan(argv[a]);
    if (argc - a == 2 && strcmp(argv[a + 1], "-") != 0) csv_path = argv[a + 1];

    n = (t_stop - t_start) / t_step;
    n_steps = (long)(n + 0.5); /* n > 0 */
    if ((n > (double)n_steps ? n - (double)n_steps : (double)n_steps - n) > 1e-6 * (n > 1.0 ? n : 1.0)
        || n_steps < 1)
        die_setup("%s: stop - start = %.17g s is not a multiple of the step %.17g s", plan_path,
                  t_stop - t_start, t_step);

    if (libpython && !dlopen(libpython, RTLD_NOW | RTLD_GLOBAL))
        die_setup("cannot load %s: %s", libpython, dlerror());
    /* never closed: pythonfmu's binary finalizes the interpreter it started at process exit
     * (dlclose does not unload it: its C++ STB_GNU_UNIQUE symbols make it NODELETE) */

#ifdef _WIN32
    _setmode(_fileno(stdout), _O_BINARY);   /* the rows end in \r\n as written, not \r\r\n */
#endif
    if (csv_path && !(out = fopen(csv_path, "wb")))
        die_setup("cannot write %s: %s", csv_path, strerror(errno));

    put_header(out);
    fflush(out);

    for (i = 0; i < nfmus; i++) load(&fmus[i]);
    instantiate_and_initialize(t_start, t_stop);

    write_row(out, t_start);
    rows++;

    clock_gettime(CLOCK_MONOTONIC, &w0);
    t = t_start;
    for (k = 1; k <= n_steps; k++) {
        step_all(t, t_step);
        t = t_start + (double)k * t_step;
        if (k % out_every == 0 || k == n_steps) {   /* the stop time always gets its row */
            write_row(out, t);
            rows++;
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &w1);

    for (i = 0; i < nfmus; i++)
        check(&fmus[i], fmus[i].terminate(fmus[i].c), "fmi2Terminate", "", t, 1);
    if (out != stdout && fclose(out) != 0) die_setup("cannot write %s", csv_path);
    cleanup();
    fprintf(stderr, "fmi2_host: %ld steps of %g s, %ld rows, %.3f s stepping\n", n_steps, t_step,
            rows, (double)(w1.tv_sec - w0.tv_sec) + 1e-9 * (double)(w1.tv_nsec - w0.tv_nsec));
    return 0;
}
