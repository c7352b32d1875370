/*
 * fmi2_batch.c - the plain C host (fmi2_host.c) as a library: many runs of one plan in one
 * process, each with its own parameters, its headline figures computed while it steps.
 *
 * Built as a shared library (fltrack/toolchains/native.py: gcc -shared with fmi3_shim.c) and
 * called through ctypes by a sweep's worker (fltrack/studies/sweep/native.py).  It includes
 * fmi2_host.c whole, so the plan reader, the loading, the exchange and the stepping are that
 * file's own code (one loop, not two), with three changes made here by the preprocessor:
 *
 *   - main is renamed (fmi2_host_main: unused);
 *   - exit() longjmps back to the call that is running (batch_open / batch_run), which
 *     returns the exit status (1: an FMI error, 2: a plan or library error) - the host's
 *     check() has freed the instances and closed the libraries by then, and the next run
 *     loads them again;
 *   - stderr is this library's message stream: the host's messages and the FMUs' log of
 *     the last call, read with batch_message().
 *
 * A run (batch_run) makes the calls of the host's main in the same order: load (only
 * the first time, or after an error), fmi2Instantiate, fmi2SetupExperiment and the run's
 * parameters, enter initialization, exchange, exit initialization, exchange; then the steps;
 * fmi2Terminate, fmi2FreeInstance.  Its rows are those of fltrack's master
 * (fltrack/master/cosim.py): at START, every EVERY steps and at the stop time; each row is
 * fed to the figures below, optionally written to a CSV (the host's write_row: the bytes of
 * the master's results.csv) and then checked for divergence as fltrack.master.rows.Divergence
 * does: every fetched output v against max(1, |v at START|) / DBL_EPSILON (a NaN fails too);
 * the run stops at the first row that fails (status BATCH_DIVERGED, the row counted).
 *
 * The figures are those of fltrack.studies.results.vehicle_series / vehicle_figures over the
 * rows, with numpy's arithmetic: ||y|| = sqrt(((d1*d1 + d2*d2) + d3*d3)) of d = o - target
 * (np.linalg.norm along a row of 2 or 3 sums left to right: checked in the test), maxima that
 * are NaN if any value is NaN (ndarray.max), the window: rows with
 * t >= (t_end - last) - 1e-9 (fltrack.studies.metrics TAIL_EPS).  Compiled with
 * -ffp-contract=off: no fused multiply-add.
 */
#define _POSIX_C_SOURCE 200809L

#include <ctype.h>
#include <dlfcn.h>
#include <errno.h>
#include <float.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static jmp_buf batch_jump;
static int batch_armed;
static int batch_code;           /* the exit status longjmp carries back */
static FILE *batch_err;          /* the message stream of the call running */
static char *batch_text;         /* its text once closed */
static size_t batch_len;

static void batch_exit(int code) __attribute__((noreturn));
static void batch_exit(int code)
{
    if (batch_armed) {
        batch_code = code ? code : 2;
        longjmp(batch_jump, 1);
    }
    (exit)(code);
}

static FILE *batch_stream(void) { return batch_err ? batch_err : (stderr); }

#define main fmi2_host_main
#define exit(code) batch_exit(code)
#undef stderr
#define stderr batch_stream()
#include "fmi2_host.c"
#undef stderr
#undef exit
#undef main

#define BATCH_OK 0
#define BATCH_FMI_ERROR 1
#define BATCH_SETUP_ERROR 2
#define BATCH_DIVERGED 3

/* what the figures read: positions among the plan's record lines (-1: not recorded) */
typedef struct {
    int dim;                       /* elements of o (2 or 3), 0: no o_world recorded */
    int o[3], target[3], ref[3];   /* target[0] / ref[0] < 0: not recorded */
    int thrust;                    /* the thrust's record, or -1 */
    int ntorque, torque[3];        /* the torque's records */
    double last;                   /* the window [s] */
} BatchFigures;

/* the figures of a run (NaN where not computed) */
typedef struct {
    double t_end, rows, steps;
    double max_y_last, max_track_last, peak_thrust, peak_torque;
    double t_stop_row;             /* the time of the row that diverged, else NaN */
} BatchResult;

static double *row_t, *row_y, *row_e;
static size_t row_cap;
static double *start_vals;         /* the fetched outputs at START (divergence limits) */
static size_t nfetched;

static void begin_messages(void)
{
    free(batch_text);
    batch_text = NULL;
    batch_len = 0;
    batch_err = open_memstream(&batch_text, &batch_len);
}

static void end_messages(void)
{
    if (batch_err) fclose(batch_err);
    batch_err = NULL;
}

/* The messages of the last call (the host's and the FMUs' log): valid until the next call. */
const char *batch_message(void) { return batch_text ? batch_text : ""; }

/* Read the plan (its param lines are ignored: each run brings its own) and load the FMUs.
 * Returns 0, or the host's exit status (message: batch_message). */
int batch_open(const char *plan)
{
    size_t i;
    begin_messages();
    batch_armed = 1;
    if (setjmp(batch_jump)) {
        batch_armed = 0;
        cleanup();   /* the FMUs loaded before the one that failed */
        end_messages();
        return batch_code;
    }
    read_plan(plan);
    for (i = 0; i < nfmus; i++) load(&fmus[i]);
    nfetched = 0;
    for (i = 0; i < nfmus; i++) nfetched += fmus[i].nout;
    start_vals = xrealloc(start_vals, nfetched * sizeof *start_vals);
    batch_armed = 0;
    end_messages();
    return 0;
}

/* The experiment of the next runs (as the plan's experiment line: EVERY steps per row). */
int batch_experiment(double start, double stop, double step, long every)
{
    if (!(step > 0.0) || !(stop > start) || every < 1 || !isfinite(stop - start)) return EXIT_SETUP;
    t_start = start;
    t_stop = stop;
    t_step = step;
    out_every = every;
    return 0;
}

/* The number of fetched outputs (all components, plan order, each component's fetch order). */
long batch_fetched_count(void) { return (long)nfetched; }

/* Copy the fetched outputs now (the last row's) into out[batch_fetched_count()]. */
void batch_fetched(double *out)
{
    size_t i, k, n = 0;
    for (i = 0; i < nfmus; i++)
        for (k = 0; k < fmus[i].nout; k++) out[n++] = fmus[i].out_val[k];
}

/* The fetched outputs at START of the last run (the divergence check's scale). */
void batch_start_values(double *out) { memcpy(out, start_vals, nfetched * sizeof *out); }

static double nanmax(double a, double b) { return (isnan(a) || isnan(b)) ? NAN : (a > b ? a : b); }

static double rec(int r) { return fmus[records[r].fmu].out_val[records[r].pos]; }

static double norm_of(const int *a, const int *b, int dim)
{
    double s = 0.0, d;
    int k;
    for (k = 0; k < dim; k++) {
        d = rec(a[k]) - rec(b[k]);
        s = k ? s + d * d : d * d;
    }
    return sqrt(s);
}

typedef struct { double thrust, torque; long n; } Peaks;

static void take_row(const BatchFigures *fg, double t, Peaks *pk)
{
    size_t n = (size_t)pk->n;
    int k;
    if (n == row_cap) {
        row_cap = row_cap ? 2 * row_cap : 1024;
        row_t = xrealloc(row_t, row_cap * sizeof *row_t);
        row_y = xrealloc(row_y, row_cap * sizeof *row_y);
        row_e = xrealloc(row_e, row_cap * sizeof *row_e);
    }
    row_t[n] = t;
    row_y[n] = (fg->dim && fg->target[0] >= 0) ? norm_of(fg->o, fg->target, fg->dim) : NAN;
    row_e[n] = (fg->dim && fg->ref[0] >= 0) ? norm_of(fg->o, fg->ref, fg->dim) : NAN;
    if (fg->thrust >= 0) {
        double a = fabs(rec(fg->thrust));
        pk->thrust = n ? nanmax(pk->thrust, a) : a;
    }
    if (fg->ntorque > 0) {
        double m = fabs(rec(fg->torque[0]));
        for (k = 1; k < fg->ntorque; k++) m = nanmax(m, fabs(rec(fg->torque[k])));
        pk->torque = n ? nanmax(pk->torque, m) : m;
    }
    pk->n++;
}

static double tail_max(const double *v, long n, double t_end, double last)
{
    double lo = t_end - last - 1e-9, m = NAN;
    long i, first = 1;
    for (i = 0; i < n; i++)
        if (row_t[i] >= lo) {
            m = first ? v[i] : nanmax(m, v[i]);
            first = 0;
        }
    return m;
}

static int diverged_now(void)
{
    size_t i, k, n = 0;
    for (i = 0; i < nfmus; i++)
        for (k = 0; k < fmus[i].nout; k++, n++) {
            double s = fabs(start_vals[n]);
            double lim = (s > 1.0 ? s : 1.0) / DBL_EPSILON;
            if (!(fabs(fmus[i].out_val[k]) <= lim)) return 1;
        }
    return 0;
}

static void set_run_params(size_t np, const int *p_fmu, const char *p_type,
                           const unsigned *p_vr, const double *p_val)
{
    size_t i;
    for (i = 0; i < nfmus; i++) fmus[i].nparams = 0;
    for (i = 0; i < np; i++) {
        Fmu *f;
        Param *q;
        if (p_fmu[i] < 0 || (size_t)p_fmu[i] >= nfmus) die_setup("parameter %zu: no component %d", i, p_fmu[i]);
        f = &fmus[p_fmu[i]];
        f->params = xrealloc(f->params, (f->nparams + 1) * sizeof *f->params);
        q = &f->params[f->nparams++];
        memset(q, 0, sizeof *q);
        q->type = p_type[i];
        q->vr = p_vr[i];
        q->real = p_val[i];
        q->integer = (int)p_val[i];
    }
}

/* One run: parameters (np of them: component index in plan order, 'r'/'i'/'b', value
 * reference, value), the figures' layout, optionally a CSV (csv_path NULL: no rows
 * written).  Fills *res; returns BATCH_OK, BATCH_DIVERGED (the row at res->t_stop_row
 * failed the divergence check: batch_fetched gives its values), or the host's exit status
 * for an error (BATCH_FMI_ERROR, BATCH_SETUP_ERROR: batch_message says what). */
int batch_run(size_t np, const int *p_fmu, const char *p_type, const unsigned *p_vr,
              const double *p_val, const BatchFigures *fg, const char *csv_path,
              BatchResult *res)
{
    static FILE *out;
    static volatile int code;
    static Peaks pk;
    static long k, n_steps, steps;
    static double t;
    size_t i;
    double n;

    out = NULL;
    code = BATCH_OK;
    memset(&pk, 0, sizeof pk);
    k = steps = 0;
    t = t_start;
    res->t_end = res->rows = res->steps = NAN;
    res->max_y_last = res->max_track_last = res->peak_thrust = res->peak_torque = NAN;
    res->t_stop_row = NAN;
    begin_messages();
    batch_armed = 1;
    if (setjmp(batch_jump)) {
        code = batch_code;
        cleanup();   /* whatever is still instantiated or loaded: the next run loads again */
        goto done;
    }

    n = (t_stop - t_start) / t_step;
    n_steps = (long)(n + 0.5);
    if ((n > (double)n_steps ? n - (double)n_steps : (double)n_steps - n) > 1e-6 * (n > 1.0 ? n : 1.0)
        || n_steps < 1)
        die_setup("%s: stop - start = %.17g s is not a multiple of the step %.17g s", plan_path,
                  t_stop - t_start, t_step);
    set_run_params(np, p_fmu, p_type, p_vr, p_val);
    if (csv_path && !(out = fopen(csv_path, "w")))
        die_setup("cannot write %s: %s", csv_path, strerror(errno));
    if (out) put_header(out);

    for (i = 0; i < nfmus; i++) {
        Fmu *f = &fmus[i];
        f->logged_errors = f->seen_errors = 0;
        f->fatal = 0;
        if (!f->lib) load(f);
    }
    instantiate_and_initialize(t_start, t_stop);

    batch_fetched(start_vals);
    take_row(fg, t_start, &pk);
    if (out) write_row(out, t_start);
    if (diverged_now()) {
        code = BATCH_DIVERGED;
        res->t_stop_row = t_start;
    }
    for (k = 1; k <= n_steps && code == BATCH_OK; k++) {
        step_all(t, t_step);
        t = t_start + (double)k * t_step;
        steps = k;
        if (k % out_every == 0 || k == n_steps) {
            take_row(fg, t, &pk);
            if (out) write_row(out, t);
            if (diverged_now()) {
                code = BATCH_DIVERGED;
                res->t_stop_row = t;
            }
        }
    }
    for (i = 0; i < nfmus; i++)
        check(&fmus[i], fmus[i].terminate(fmus[i].c), "fmi2Terminate", "", t, 1);
    for (i = 0; i < nfmus; i++) {
        fmus[i].free_instance(fmus[i].c);
        fmus[i].c = NULL;
    }

done:
    batch_armed = 0;
    if (out) fclose(out);
    if (pk.n) {
        res->t_end = row_t[pk.n - 1];
        res->rows = (double)pk.n;
        if (fg->dim && fg->target[0] >= 0)
            res->max_y_last = tail_max(row_y, pk.n, res->t_end, fg->last);
        if (fg->dim && fg->ref[0] >= 0)
            res->max_track_last = tail_max(row_e, pk.n, res->t_end, fg->last);
        if (fg->thrust >= 0) res->peak_thrust = pk.thrust;
        if (fg->ntorque > 0) res->peak_torque = pk.torque;
    }
    res->steps = (double)steps;
    end_messages();
    return code;
}

/* Free the instances and close the libraries (the process keeps nothing loaded). */
void batch_close(void)
{
    cleanup();
}
