/* fmi2_block.c -- the one FMI 2.0 layer (Model Exchange and Co-Simulation) of fltrack's
 * compiled FMUs, for every block.  Generated per block by fltrack.build.compiled:
 *   block.h    the interface table (value reference = row of the table), the check table,
 *              the guard tables (the run-time checks of the traced functions)
 *   blk_gen.c  the block's core traced with CasADi: blk_init(p) -> x0, blk_checks(p) -> c,
 *              blk_substep(p, x, u, t, h, t0) -> (x1, g), blk_derivatives(p, x, u, t) -> (dx, g),
 *              blk_outputs(p, x, u, t) -> (y, g), blk_jacobian(p, x, u, t) -> d(dx, y)/d(x, u)
 *              (g: the values the guards of the function test, in the order of the calls);
 *              with HAS_EXACT_STEP also blk_step_mode, blk_exact_prep, blk_exact_step
 *              (block.h's header comment gives the table format and the signatures)
 * Value references: 0 .. N_VARS-1 the interface table, then the N_X states, then their
 * N_X derivatives (Model Exchange).  Needs libc and libm only. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "block.h"
#include "blk_gen.h"

#define VR_X N_VARS
#define VR_DX (N_VARS + N_X)
#define N_VR (N_VARS + 2 * N_X)
#define MSG_LEN 1024

enum { PH_INSTANTIATED, PH_INIT, PH_RUN, PH_TERMINATED, PH_ERROR };
enum { CAUS_PARAMETER, CAUS_INPUT, CAUS_OUTPUT };
/* how a failed instance answers fmi2DoStep: fmi2Error (a non-finite state), fmi2Discard (a
 * model error of a guard, as the Python FMU: its doStep returns fmi2Discard) */
enum { FAIL_NONE, FAIL_ERROR, FAIL_DISCARD };

/* everything an FMU state holds (copied bit for bit by get/set/serialize) */
typedef struct {
    double v[N_VARS];  /* parameters, inputs, outputs by value reference */
    double x[N_X];
    double time, start_time;
    int phase;
    int params_dirty;  /* the parameters changed since x was computed from them */
    int params_ok;
    int outputs_stale;
    int failed;        /* a step failed: the instance cannot go on (FAIL_ERROR, FAIL_DISCARD) */
    int exact_mode;    /* HAS_EXACT_STEP: the step is one blk_exact_step (blk_step_mode(p)) */
    int exact_ready;   /* exact_c holds blk_exact_prep(p, exact_h) */
    int exact_ok;
    double exact_h;
    double exact_c[N_EXACT_C];
    char param_error[MSG_LEN];
    char failure[MSG_LEN];
} State;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[256];
    int logging;
    fmi2Type type;
    State s;
} Instance;

static const char SERIAL_MAGIC[8] = {'f', 'l', 't', 'r', 'k', 'C', '2', '1'};

/* ------------------------------------------------------------------ logging */
static void logmsg(Instance *c, fmi2Status status, const char *category, const char *fmt, ...)
{
    char buf[2 * MSG_LEN];
    va_list ap;
    if (!c->cb.logger) return;
    if (!c->logging && status == fmi2OK) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", buf);
}

#define LOG_ERROR(c, ...) logmsg((c), fmi2Error, "logStatusError", __VA_ARGS__)

/* Python's repr(float): the shortest digits that round-trip, fixed notation for
 * 1e-4 <= |v| < 1e16, else d.ddde+XX; 'nan', 'inf', '-inf' */
static void py_repr(double v, char *out, size_t n)
{
    char buf[64];
    int p, e;
    const char *ep;
    if (isnan(v)) { snprintf(out, n, "nan"); return; }
    if (isinf(v)) { snprintf(out, n, v > 0 ? "inf" : "-inf"); return; }
    for (p = 1; p <= 17; p++) {
        snprintf(buf, sizeof buf, "%.*e", p - 1, v);
        if (strtod(buf, NULL) == v) break;
    }
    if (p > 17) p = 17;
    ep = strchr(buf, 'e');
    e = ep ? atoi(ep + 1) : 0;
    if (e >= -4 && e < 16) {
        int decimals = p - 1 - e;
        snprintf(buf, sizeof buf, "%.*f", decimals > 0 ? decimals : 0, v);
        if (!strchr(buf, '.')) strcat(buf, ".0");
    }
    snprintf(out, n, "%s", buf);
}

/* ------------------------------------------------------------------ the generated functions */
static void gather(const Instance *c, const int *vrs, int n, double *out)
{
    int k;
    for (k = 0; k < n; k++) out[k] = c->s.v[vrs[k]];
}

static void call(int (*f)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int),
                 const double **arg, double **res)
{
    /* the largest work sizes of the five functions (SX functions: no integer work) */
#if HAS_EXACT_STEP
#define EXACT_SZ_W (blk_step_mode_SZ_W + blk_exact_prep_SZ_W + blk_exact_step_SZ_W)
#else
#define EXACT_SZ_W 0
#endif
    casadi_real w[blk_init_SZ_W + blk_checks_SZ_W + blk_substep_SZ_W + blk_derivatives_SZ_W
                  + blk_outputs_SZ_W + blk_jacobian_SZ_W + EXACT_SZ_W + 1];
    f(arg, res, NULL, w, 0);
}

/* The guards of a traced function (values g, in call order): 0 if all pass, else 1 and
 * the core's message.  ref0: for GUARD_SAME_SIGN, the reference value at the start of the
 * step (NULL: g's own), t0 the step's start time (the sign check's message names both). */
static int check_guards(const Guard *gs, int n, const double *g, const double *ref0, double t0,
                        char *msg, size_t len)
{
    int i, k;
    for (i = 0; i < n; i++) {
        const Guard *q = &gs[i];
        const double *v = g + q->offset;
        if (q->kind == GUARD_ABS_FLOOR) {  /* (v, floor, t): fails unless |v| >= floor */
            if (!(fabs(v[0]) >= v[1])) {
                if (isnan(v[0])) snprintf(msg, len, q->text_a, v[2]);
                else snprintf(msg, len, q->text_b, fabs(v[0]), v[1], v[2]);
                return 1;
            }
        } else if (q->kind == GUARD_SAME_SIGN) {  /* (ref, end, ...): the signs of ref's */
            int sign = v[0] > 0.0;
            for (k = 1; k < q->n; k++)
                if ((v[k] > 0.0) != sign) {
                    snprintf(msg, len, q->text_a, ref0 ? ref0[i] : v[0], v[1], t0);
                    return 1;
                }
        }
    }
    return 0;
}

static void fail(Instance *c, int how, const char *msg)
{
    if (!c->s.failed) {
        c->s.failed = how;
        snprintf(c->s.failure, MSG_LEN, "%s: %s", MODEL_NAME, msg);
    }
    LOG_ERROR(c, "%s: %s", MODEL_NAME, msg);
}

/* the outputs from the state and the current inputs: 0, or 1 if a guard failed (logged) */
static int eval_outputs(Instance *c)
{
    double p[N_PAR], u[N_IN], y[N_OUT], g[N_OUTPUTS_G];
    const double *arg[4];
    double *res[2];
    char msg[MSG_LEN / 2];
    int k;
    gather(c, PAR_VR, N_PAR, p);
    gather(c, IN_VR, N_IN, u);
    arg[0] = p; arg[1] = c->s.x; arg[2] = u; arg[3] = &c->s.time;
    res[0] = y; res[1] = g;
    call(blk_outputs, arg, res);
    if (check_guards(OUTPUTS_GUARDS, N_OUTPUTS_GUARDS, g, NULL, c->s.time, msg, sizeof msg)) {
        fail(c, FAIL_DISCARD, msg);
        return 1;
    }
    for (k = 0; k < N_OUT; k++)
        if (!isfinite(y[k])) {
            LOG_ERROR(c, "%s: output '%s' is not finite at t = %.6g s; keeping the last finite values",
                      MODEL_NAME, VAR_NAMES[OUT_VR[k]], c->s.time);
            return 0;
        }
    for (k = 0; k < N_OUT; k++) c->s.v[OUT_VR[k]] = y[k];
    c->s.outputs_stale = 0;
    return 0;
}

/* The core's parameter checks, in the core's order, with its messages (0: all pass). */
static int check_parameters(Instance *c, char *msg, size_t n)
{
    double p[N_PAR], cv[N_CHECK_VALUES + 1];
    const double *arg[1];
    double *res[1];
    char num[64];
    int i, k;
    gather(c, PAR_VR, N_PAR, p);
    arg[0] = p; res[0] = cv;
    call(blk_checks, arg, res);  /* the traced quantities the checks test */
    for (i = 0; i < N_CHECKS; i++) {
        const Check *ch = &CHECKS[i];
        if (ch->when_par >= 0 && (p[ch->when_par] != 0.0) != ch->when_value)
            continue;  /* made only under the other value of a Boolean parameter */
        if (ch->kind == CHECK_FINITE) {
            for (k = 0; k < ch->n_names; k++) {
                double v = p[ch->names[k]];
                if (!isfinite(v)) {
                    py_repr(v, num, sizeof num);
                    snprintf(msg, n, "parameter '%s': value %s is not finite",
                             VAR_NAMES[PAR_VR[ch->names[k]]], num);
                    return 1;
                }
            }
            continue;
        }
        if (ch->kind == CHECK_POSITIVE) {
            double v = cv[ch->offset];
            if (!(v > 0.0)) {
                py_repr(v, num, sizeof num);
                snprintf(msg, n, "parameter '%s': %s%s", ch->name, ch->text, num);
                return 1;
            }
        } else if (ch->kind == CHECK_INERTIA) {
            const double *S = cv + ch->offset + 1;
            if (!(cv[ch->offset] != 0.0)) {
                snprintf(msg, n, "parameter '%s': %s [%g %g %g; %g %g %g; %g %g %g] is not positive definite",
                         ch->name, ch->text, S[0], S[1], S[2], S[3], S[4], S[5], S[6], S[7], S[8]);
                return 1;
            }
        } else if (ch->kind == CHECK_ROTATION) {
            double err = cv[ch->offset], det = cv[ch->offset + 1];
            if (err > ch->tol) {
                snprintf(msg, n, "parameter '%s': %sit is not orthonormal (max |R^T R - I| = %.3g > %g)",
                         ch->name, ch->text, err, ch->tol);
                return 1;
            }
            if (det < 0.0) {
                snprintf(msg, n, "parameter '%s': %sit is a reflection (det R = -1), not a rotation",
                         ch->name, ch->text);
                return 1;
            }
        } else if (ch->kind == CHECK_ABS_AT_LEAST) {  /* (v, floor): |v| >= floor */
            double v = cv[ch->offset], floor = cv[ch->offset + 1];
            if (fabs(v) < floor) {
                char num2[64], text[MSG_LEN / 4];
                py_repr(v, num, sizeof num);
                py_repr(floor, num2, sizeof num2);
                snprintf(text, sizeof text, ch->text, num, num2);
                snprintf(msg, n, "parameter '%s': %s", ch->name, text);
                return 1;
            }
        } else if (ch->kind == CHECK_CONDITION) {  /* (failed): a condition on p */
            if (cv[ch->offset] != 0.0) {
                double v = p[ch->par];
                if (!ch->show) num[0] = 0;
                else if (VAR_INTEGER[PAR_VR[ch->par]]) snprintf(num, sizeof num, "%d", (int)v);
                else py_repr(v, num, sizeof num);
                snprintf(msg, n, "parameter '%s': %s%s%s", ch->name, ch->text, num,
                         ch->show ? ch->after : "");
                return 1;
            }
        } else if (ch->kind == CHECK_HURWITZ) {
            /* (count, Routh first column (6), a4 .. a0): Hurwitz if all 6 were formed, > 0 */
            const double *v = cv + ch->offset;
            int count = (int)v[0], bad = count < 6;
            char col[MSG_LEN / 8], text[MSG_LEN / 4];
            size_t used = 0;
            col[0] = 0;
            for (k = 0; k < count; k++) {
                if (v[1 + k] <= 0.0) bad = 1;
                used += (size_t)snprintf(col + used, sizeof col - used, "%s%.6g", k ? ", " : "",
                                         v[1 + k]);
                if (used >= sizeof col) used = sizeof col - 1;
            }
            if (bad) {
                snprintf(text, sizeof text, ch->text, v[7], v[8], v[9], v[10], v[11], col);
                snprintf(msg, n, "parameter '%s': %s", ch->name, text);
                return 1;
            }
        }
    }
    return 0;
}

/* (Re)compute the initial state from the parameters when they changed; 0 if unusable. */
static int ensure_parameters(Instance *c)
{
    if (c->s.params_dirty) {
        char msg[MSG_LEN / 2];
        c->s.params_dirty = 0;
        if (check_parameters(c, msg, sizeof msg)) {
            c->s.params_ok = 0;
            snprintf(c->s.param_error, MSG_LEN, "%s: %s", MODEL_NAME, msg);
            LOG_ERROR(c, "%s", c->s.param_error);
            return 0;
        } else {
            double p[N_PAR];
            const double *arg[1];
            double *res[1];
            gather(c, PAR_VR, N_PAR, p);
            arg[0] = p; res[0] = c->s.x;
            call(blk_init, arg, res);
#if HAS_EXACT_STEP
            {
                double mode = 0.0;
                res[0] = &mode;
                call(blk_step_mode, arg, res);
                c->s.exact_mode = mode != 0.0;
                c->s.exact_ready = 0;
            }
#endif
            c->s.params_ok = 1;
            c->s.param_error[0] = 0;
            c->s.time = c->s.start_time;
            c->s.outputs_stale = 1;
        }
    }
    return c->s.params_ok;
}

/* ------------------------------------------------------------------ life cycle */
static void reset_state(Instance *c)
{
    int k;
    memset(&c->s, 0, sizeof c->s);
    for (k = 0; k < N_VARS; k++) c->s.v[k] = VAR_START[k];
    c->s.params_dirty = 1;
    c->s.outputs_stale = 1;
    c->s.phase = PH_INSTANTIATED;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Instance *c;
    (void)fmuGUID; (void)fmuResourceLocation; (void)visible;
    if (!functions) return NULL;
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *functions;
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : MODEL_NAME);
    c->logging = loggingOn ? 1 : 0;
    c->type = fmuType;
    reset_state(c);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) { free(comp); }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *c = (Instance *)comp;
    (void)nCategories; (void)categories;
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime)
{
    Instance *c = (Instance *)comp;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    c->s.start_time = c->s.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    c->s.phase = PH_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!ensure_parameters(c)) {
        c->s.phase = PH_ERROR;
        return fmi2Error;
    }
    c->s.phase = PH_RUN;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    ((Instance *)comp)->s.phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    reset_state((Instance *)comp);
    return fmi2OK;
}

/* ------------------------------------------------------------------ get / set */
static int bad_vr(Instance *c, const char *fname, fmi2ValueReference vr)
{
    LOG_ERROR(c, "%s: %s: value reference %u is not a variable of this FMU", MODEL_NAME, fname,
              (unsigned)vr);
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    int need_dx = 0;
    double dx[N_X];
    int guard_failed = 0;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VR || (vr[i] < N_VARS && (VAR_BOOLEAN[vr[i]] || VAR_INTEGER[vr[i]]))) {
            bad_vr(c, "fmi2GetReal", vr[i]);
            return fmi2Error;
        }
        if (vr[i] >= VR_DX) need_dx = 1;
    }
    /* outputs with direct feedthrough: computed from the inputs set last, as the Python FMU */
    if (c->s.params_dirty && !ensure_parameters(c)) {
        /* the start values (the Python FMU also answers with them) */
    } else if (c->s.outputs_stale) guard_failed = eval_outputs(c);
    if (need_dx) {
        if (fmi2GetDerivatives(comp, dx, N_X) != fmi2OK) return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        fmi2ValueReference r = vr[i];
        if (r < N_VARS) value[i] = c->s.v[r];
        else if (r < VR_DX) value[i] = c->s.x[r - VR_X];
        else value[i] = dx[r - VR_DX];
    }
    return guard_failed ? fmi2Error : fmi2OK;  /* the last outputs, the core's message logged */
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    fmi2Status status = fmi2OK;
    for (i = 0; i < nvr; i++) {
        fmi2ValueReference r = vr[i];
        if (r >= N_VARS) {
            LOG_ERROR(c, "%s: fmi2SetReal: value reference %u is not a parameter or input",
                      MODEL_NAME, (unsigned)r);
            status = fmi2Error;
            continue;
        }
        if (VAR_CAUSALITY[r] == CAUS_OUTPUT) {
            LOG_ERROR(c, "%s: fmi2SetReal: '%s' is an output and cannot be set", MODEL_NAME,
                      VAR_NAMES[r]);
            status = fmi2Error;
            continue;
        }
        if (VAR_BOOLEAN[r] || VAR_INTEGER[r]) {
            LOG_ERROR(c, "%s: fmi2SetReal: '%s' is %s", MODEL_NAME, VAR_NAMES[r],
                      VAR_BOOLEAN[r] ? "a Boolean" : "an Integer");
            status = fmi2Error;
            continue;
        }
        if (VAR_CAUSALITY[r] == CAUS_PARAMETER) {
            if (c->s.phase != PH_INSTANTIATED && c->s.phase != PH_INIT) {
                LOG_ERROR(c, "%s: fmi2SetReal: parameter '%s' is fixed and cannot be changed "
                          "after initialization", MODEL_NAME, VAR_NAMES[r]);
                status = fmi2Error;
                continue;
            }
            c->s.v[r] = value[i];
            c->s.params_dirty = 1;
        } else {
            if (!isfinite(value[i])) {
                char num[64];
                py_repr(value[i], num, sizeof num);
                LOG_ERROR(c, "%s: input '%s' = %s is not finite (at t = %.6g s)", MODEL_NAME,
                          VAR_NAMES[r], num, c->s.time);
                status = fmi2Error;  /* refused: the input keeps its last value */
                continue;
            }
            c->s.v[r] = value[i];
        }
        c->s.outputs_stale = 1;
    }
    return status;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARS || !VAR_INTEGER[vr[i]]) { bad_vr(c, "fmi2GetInteger", vr[i]); return fmi2Error; }
        value[i] = (fmi2Integer)c->s.v[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARS || !VAR_BOOLEAN[vr[i]]) { bad_vr(c, "fmi2GetBoolean", vr[i]); return fmi2Error; }
        value[i] = c->s.v[vr[i]] != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    (void)value;
    if (nvr) { bad_vr((Instance *)comp, "fmi2GetString", vr[0]); return fmi2Error; }
    return fmi2OK;
}

/* Booleans and Integers are parameters (stored as doubles, inputs of the traced code; fixed
 * after initialization) */
static fmi2Status set_discrete(Instance *c, const char *fname, const int *is_type,
                               const fmi2ValueReference vr[], size_t nvr, const double *value)
{
    size_t i;
    fmi2Status status = fmi2OK;
    for (i = 0; i < nvr; i++) {
        fmi2ValueReference r = vr[i];
        if (r >= N_VARS || !is_type[r] || VAR_CAUSALITY[r] != CAUS_PARAMETER) {
            bad_vr(c, fname, r);
            status = fmi2Error;
            continue;
        }
        if (c->s.phase != PH_INSTANTIATED && c->s.phase != PH_INIT) {
            LOG_ERROR(c, "%s: %s: parameter '%s' is fixed and cannot be changed "
                      "after initialization", MODEL_NAME, fname, VAR_NAMES[r]);
            status = fmi2Error;
            continue;
        }
        c->s.v[r] = value[i];
        c->s.params_dirty = 1;
        c->s.outputs_stale = 1;
    }
    return status;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    Instance *c = (Instance *)comp;
    double v[N_VARS];
    size_t i;
    fmi2Status status = fmi2OK;
    for (; nvr > 0; vr += i, value += i, nvr -= i) {  /* in chunks of N_VARS */
        for (i = 0; i < nvr && i < N_VARS; i++) v[i] = (double)value[i];
        if (set_discrete(c, "fmi2SetInteger", VAR_INTEGER, vr, i, v) != fmi2OK) status = fmi2Error;
    }
    return status;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    Instance *c = (Instance *)comp;
    double v[N_VARS];
    size_t i;
    fmi2Status status = fmi2OK;
    for (; nvr > 0; vr += i, value += i, nvr -= i) {  /* in chunks of N_VARS */
        for (i = 0; i < nvr && i < N_VARS; i++) v[i] = value[i] ? 1.0 : 0.0;
        if (set_discrete(c, "fmi2SetBoolean", VAR_BOOLEAN, vr, i, v) != fmi2OK) status = fmi2Error;
    }
    return status;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    (void)value;
    if (nvr) { bad_vr((Instance *)comp, "fmi2SetString", vr[0]); return fmi2Error; }
    return fmi2OK;
}

/* ------------------------------------------------------------------ FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)comp;
    State *s = *FMUstate ? (State *)*FMUstate : (State *)malloc(sizeof(State));
    if (!s) { LOG_ERROR(c, "%s: fmi2GetFMUstate: out of memory", MODEL_NAME); return fmi2Error; }
    memcpy(s, &c->s, sizeof(State));
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    Instance *c = (Instance *)comp;
    if (!FMUstate) { LOG_ERROR(c, "%s: fmi2SetFMUstate: no state", MODEL_NAME); return fmi2Error; }
    memcpy(&c->s, FMUstate, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    (void)comp;
    if (FMUstate && *FMUstate) { free(*FMUstate); *FMUstate = NULL; }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size)
{
    (void)comp; (void)FMUstate;
    *size = sizeof SERIAL_MAGIC + sizeof(State);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size)
{
    Instance *c = (Instance *)comp;
    if (!FMUstate || size < sizeof SERIAL_MAGIC + sizeof(State)) {
        LOG_ERROR(c, "%s: fmi2SerializeFMUstate: buffer of %lu bytes, %lu needed", MODEL_NAME,
                  (unsigned long)size, (unsigned long)(sizeof SERIAL_MAGIC + sizeof(State)));
        return fmi2Error;
    }
    memcpy(serializedState, SERIAL_MAGIC, sizeof SERIAL_MAGIC);
    memcpy(serializedState + sizeof SERIAL_MAGIC, FMUstate, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)comp;
    State *s;
    if (size != sizeof SERIAL_MAGIC + sizeof(State)
        || memcmp(serializedState, SERIAL_MAGIC, sizeof SERIAL_MAGIC) != 0) {
        LOG_ERROR(c, "%s: fmi2DeSerializeFMUstate: not a state of this FMU (%lu bytes)",
                  MODEL_NAME, (unsigned long)size);
        return fmi2Error;
    }
    s = *FMUstate ? (State *)*FMUstate : (State *)malloc(sizeof(State));
    if (!s) return fmi2Error;
    memcpy(s, serializedState + sizeof SERIAL_MAGIC, sizeof(State));
    *FMUstate = s;
    return fmi2OK;
}

/* d(unknown)/d(known) . dvKnown from the traced Jacobian d(dx, y)/d(x, u): unknowns are
 * derivatives or outputs, knowns states or inputs (at the current time, states, inputs) */
static int jac_row(fmi2ValueReference vr)
{
    int k;
    if (vr >= VR_DX && vr < N_VR) return (int)(vr - VR_DX);
    for (k = 0; k < N_OUT; k++) if ((fmi2ValueReference)OUT_VR[k] == vr) return N_X + k;
    return -1;
}

static int jac_col(fmi2ValueReference vr)
{
    int k;
    if (vr >= VR_X && vr < VR_DX) return (int)(vr - VR_X);
    for (k = 0; k < N_IN; k++) if ((fmi2ValueReference)IN_VR[k] == vr) return N_X + k;
    return -1;
}

#define JAC_ROWS (N_X + N_OUT)
#define JAC_COLS (N_X + N_IN)

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    Instance *c = (Instance *)comp;
    static const char *fname = "fmi2GetDirectionalDerivative";
    double p[N_PAR], u[N_IN], J[JAC_ROWS * JAC_COLS];
    const double *arg[4];
    double *res[1];
    size_t i, k;
    for (i = 0; i < nUnknown; i++)
        if (jac_row(vUnknown_ref[i]) < 0) {
            LOG_ERROR(c, "%s: %s: value reference %u is not a derivative or an output", MODEL_NAME,
                      fname, (unsigned)vUnknown_ref[i]);
            return fmi2Error;
        }
    for (k = 0; k < nKnown; k++)
        if (jac_col(vKnown_ref[k]) < 0) {
            LOG_ERROR(c, "%s: %s: value reference %u is not a state or an input", MODEL_NAME,
                      fname, (unsigned)vKnown_ref[k]);
            return fmi2Error;
        }
    if (!ensure_parameters(c)) return fmi2Error;
    gather(c, PAR_VR, N_PAR, p);
    gather(c, IN_VR, N_IN, u);
    arg[0] = p; arg[1] = c->s.x; arg[2] = u; arg[3] = &c->s.time;
    res[0] = J;
    call(blk_jacobian, arg, res);
    for (i = 0; i < nUnknown; i++) {
        int r = jac_row(vUnknown_ref[i]);
        double sum = 0.0;
        for (k = 0; k < nKnown; k++) sum += J[jac_col(vKnown_ref[k]) * JAC_ROWS + r] * dvKnown[k];
        dvUnknown[i] = sum;
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------ Model Exchange */
fmi2Status fmi2EnterEventMode(fmi2Component comp) { (void)comp; return fmi2OK; }

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info)
{
    (void)comp;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) { (void)comp; return fmi2OK; }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    (void)comp; (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time)
{
    Instance *c = (Instance *)comp;
    c->s.time = time;
    c->s.outputs_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)comp;
    if (nx != N_X) {
        LOG_ERROR(c, "%s: fmi2SetContinuousStates: %lu states given, the FMU has %d", MODEL_NAME,
                  (unsigned long)nx, N_X);
        return fmi2Error;
    }
    if (!ensure_parameters(c)) return fmi2Error;
    memcpy(c->s.x, x, sizeof(double) * N_X);
    c->s.outputs_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)comp;
    if (nx != N_X || !ensure_parameters(c)) {
        if (nx != N_X) LOG_ERROR(c, "%s: fmi2GetContinuousStates: %lu states asked for, the FMU has %d",
                                 MODEL_NAME, (unsigned long)nx, N_X);
        return fmi2Error;
    }
    memcpy(x, c->s.x, sizeof(double) * N_X);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx)
{
    Instance *c = (Instance *)comp;
    double p[N_PAR], u[N_IN], g[N_DERIVATIVES_G];
    const double *arg[4];
    double *res[2];
    char msg[MSG_LEN / 2];
    if (nx != N_X) {
        LOG_ERROR(c, "%s: fmi2GetDerivatives: %lu derivatives asked for, the FMU has %d",
                  MODEL_NAME, (unsigned long)nx, N_X);
        return fmi2Error;
    }
    if (!ensure_parameters(c)) return fmi2Error;
    gather(c, PAR_VR, N_PAR, p);
    gather(c, IN_VR, N_IN, u);
    arg[0] = p; arg[1] = c->s.x; arg[2] = u; arg[3] = &c->s.time;
    res[0] = derivatives; res[1] = g;
    call(blk_derivatives, arg, res);
    if (check_guards(DERIVATIVES_GUARDS, N_DERIVATIVES_GUARDS, g, NULL, c->s.time, msg, sizeof msg)) {
        LOG_ERROR(c, "%s: %s", MODEL_NAME, msg);  /* Model Exchange: the integrator stops */
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni)
{
    (void)comp; (void)eventIndicators;
    return ni == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[], size_t nx)
{
    size_t k;
    (void)comp;
    for (k = 0; k < nx; k++) x_nominal[k] = 1.0;
    return fmi2OK;
}

/* ------------------------------------------------------------------ Co-Simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    LOG_ERROR((Instance *)comp, "%s: fmi2SetRealInputDerivatives: inputs are not interpolated",
              MODEL_NAME);
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    LOG_ERROR((Instance *)comp, "%s: fmi2GetRealOutputDerivatives: not provided", MODEL_NAME);
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *c = (Instance *)comp;
    double t = currentCommunicationPoint, h = communicationStepSize;
    double p[N_PAR], u[N_IN], x1[N_X], sum = 0.0, dt, tk;
    double g[N_SUBSTEP_G], ref0[N_SUBSTEP_GUARDS + 1];
    const double *arg[6];
    double *res[2];
    char msg[MSG_LEN / 2];
    int n, k, i;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c->s.phase != PH_RUN || !c->s.params_ok) {
        LOG_ERROR(c, "%s: cannot step: %s", MODEL_NAME,
                  c->s.param_error[0] ? c->s.param_error : "doStep called before exitInitializationMode");
        return fmi2Error;
    }
    if (c->s.failed) {
        LOG_ERROR(c, "%s: cannot step: %s", MODEL_NAME, c->s.failure);
        return c->s.failed == FAIL_DISCARD ? fmi2Discard : fmi2Error;
    }
    if (!(h > 0.0 && isfinite(h))) {
        char num[64];
        py_repr(h, num, sizeof num);
        LOG_ERROR(c, "%s: communication step size must be > 0 s, got %s at t = %.6g s",
                  MODEL_NAME, num, t);
        return fmi2Error;
    }
    if (fabs(t - c->s.time) > 1e-9 * fmax(1.0, fabs(t))) {
        char a[64], b[64];
        py_repr(t, a, sizeof a);
        py_repr(c->s.time, b, sizeof b);
        LOG_ERROR(c, "%s: doStep at t = %s s but the FMU is at t = %s s", MODEL_NAME, a, b);
        return fmi2Error;
    }
    gather(c, PAR_VR, N_PAR, p);
    gather(c, IN_VR, N_IN, u);
#if HAS_EXACT_STEP
    if (c->s.exact_mode) {  /* the core's exact step: one call over the whole step */
        if (!c->s.exact_ready || c->s.exact_h != h) {  /* c(p, h), kept per step size */
            double ok = 0.0;
            arg[0] = p; arg[1] = &h;
            res[0] = c->s.exact_c; res[1] = &ok;
            call(blk_exact_prep, arg, res);
            c->s.exact_h = h;
            c->s.exact_ok = ok != 0.0;
            c->s.exact_ready = 1;
        }
        if (!c->s.exact_ok) {
            LOG_ERROR(c, "%s: " EXACT_RANGE_TEXT, MODEL_NAME, t, h);
            return fmi2Error;
        }
        arg[0] = p; arg[1] = c->s.x; arg[2] = u; arg[3] = &t; arg[4] = &h; arg[5] = c->s.exact_c;
        res[0] = x1; res[1] = NULL;
        call(blk_exact_step, arg, res);
        goto stepped;
    }
#endif
    /* the core's step: n = max(1, ceil(h/max_substep - 1e-9)) equal substeps */
    n = (int)ceil(h / p[SUBSTEP_PAR] - 1e-9);
    if (n < 1) n = 1;
    dt = h / n;
    memcpy(x1, c->s.x, sizeof x1);
    arg[0] = p; arg[1] = x1; arg[2] = u; arg[3] = &tk; arg[4] = &dt; arg[5] = &t;
    res[0] = x1; res[1] = g;
    for (k = 0; k < n; k++) {
        double xin[N_X];
        memcpy(xin, x1, sizeof xin);
        arg[1] = xin;
        tk = t + k * dt;
        call(blk_substep, arg, res);
        /* the core's run-time checks (geometry.guard) of this substep, in the core's order */
        if (k == 0)
            for (i = 0; i < N_SUBSTEP_GUARDS; i++) ref0[i] = g[SUBSTEP_GUARDS[i].offset];
        if (check_guards(SUBSTEP_GUARDS, N_SUBSTEP_GUARDS, g, ref0, t, msg, sizeof msg)) {
            fail(c, FAIL_DISCARD, msg);  /* the state stays at t, as the Python FMU's */
            return fmi2Discard;
        }
    }
#if HAS_EXACT_STEP
stepped:
#endif
    for (k = 0; k < N_X; k++) sum += x1[k];
    if (sum - sum != 0.0) {
        char msg[MSG_LEN / 2];
        snprintf(msg, sizeof msg, NONFINITE_TEXT, t, h);
        fail(c, FAIL_ERROR, msg);
        return fmi2Error;
    }
    memcpy(c->s.x, x1, sizeof x1);
    c->s.time = t + h;
    return eval_outputs(c) ? fmi2Discard : fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) { (void)comp; return fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    (void)comp; (void)s; *value = fmi2OK; return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *c = (Instance *)comp;
    if (s == fmi2LastSuccessfulTime) { *value = c->s.time; return fmi2OK; }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)comp; (void)s; (void)value; return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *c = (Instance *)comp;
    if (s == fmi2Terminated) { *value = c->s.failed == FAIL_DISCARD ? fmi2True : fmi2False; return fmi2OK; }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    (void)comp; (void)s; (void)value; return fmi2Discard;
}
