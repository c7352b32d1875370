/* block_core.c -- the part of fltrack's compiled FMUs that does not depend on the FMI version
 * (block_core.h): the generated functions called with the block's tables, the core's
 * parameter checks and run-time checks with the core's messages, the step, the derivatives,
 * the Jacobian, the FMU state.  fmi2_block.c and fmi3_block.c are the FMI 2.0 and 3.0 layers
 * on it.  Needs libc and libm only. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "block_core.h"
#include "blk_names.h"  /* blk_init, ... are this block's prefixed functions (fltrack_plant_blk_init) */
#include "blk_gen.h"

/* ------------------------------------------------------------------ logging */
void core_log(Core *c, int status, const char *fmt, ...)
{
    char buf[2 * MSG_LEN];
    va_list ap;
    if (!c->log) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->log(c, status, buf);
}

const char *core_category(int status)
{
    static const char *const names[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                        "logStatusError", "logStatusFatal"};
    return status >= 0 && status <= 4 ? names[status] : "logAll";
}

/* Python's repr(float): the shortest digits that round-trip, fixed notation for
 * 1e-4 <= |v| < 1e16, else d.ddde+XX; 'nan', 'inf', '-inf' */
void core_repr(double v, char *out, size_t n)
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
static void gather(const Core *c, const int *vrs, int n, double *out)
{
    int k;
    for (k = 0; k < n; k++) out[k] = c->s.v[vrs[k]];
}

/* arg[0..3] = (p, x, u, t) of the current point, p and u gathered into the caller's arrays */
static void at_point(const Core *c, double *p, double *u, const double **arg)
{
    gather(c, PAR_VR, N_PAR, p);
    gather(c, IN_VR, N_IN, u);
    arg[0] = p; arg[1] = c->s.x; arg[2] = u; arg[3] = &c->s.time;
}

/* The work sizes of the generated functions, summed (an upper bound of the largest): a
 * function that calls another (a traced call, TRACED_CALLS) uses arg and res beyond its own
 * inputs and outputs, and w, for the call's arguments and results. */
#if HAS_EXACT_STEP
#define EXACT_SZ(k) (blk_step_mode_SZ_##k + blk_exact_prep_SZ_##k + blk_exact_step_SZ_##k)
#else
#define EXACT_SZ(k) 0
#endif
#define ALL_SZ(k) (blk_init_SZ_##k + blk_checks_SZ_##k + blk_substep_SZ_##k \
                   + blk_derivatives_SZ_##k + blk_outputs_SZ_##k + blk_jvp_SZ_##k + EXACT_SZ(k))

/* f(arg, res) with n_in inputs and n_out outputs (the generated function's own counts) */
static void call_n(int (*f)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int),
                   casadi_int n_in, casadi_int n_out, const double **arg, double **res)
{
    const casadi_real *a[ALL_SZ(ARG) + 1];
    casadi_real *r[ALL_SZ(RES) + 1];
    casadi_int iw[ALL_SZ(IW) + 1];
    casadi_real w[ALL_SZ(W) + 1];
    casadi_int k;
    for (k = 0; k < n_in; k++) a[k] = arg[k];
    for (k = 0; k < n_out; k++) r[k] = res[k];
    f(a, r, iw, w, 0);
}
#define call(f, arg, res) call_n(f, f##_n_in(), f##_n_out(), arg, res)

/* The guards of a traced function (values g, in call order): 0 if all pass, else 1 and
 * the core's message.  ref0: for GUARD_SAME_SIGN, the reference value at the start of the
 * step (NULL: g's own), t0 the step's start time (the sign check's message names both).
 * A GUARD_SAME_SIGN failure whose end value (the second) kept its reference's sign is a
 * stage overshoot (geometry.stage_overshoot): 2, with the message text_b, which stands if
 * the caller cannot halve the substep again. */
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
                    int overshoot = (v[1] > 0.0) == sign;
                    snprintf(msg, len, overshoot ? q->text_b : q->text_a,
                             ref0 ? ref0[i] : v[0], v[1], t0);
                    return overshoot ? 2 : 1;
                }
        }
    }
    return 0;
}

static void fail(Core *c, int how, const char *msg)
{
    if (!c->s.failed) {
        c->s.failed = how;
        snprintf(c->s.failure, MSG_LEN, "%s: %s", MODEL_NAME, msg);
    }
    CORE_ERR(c, "%s: %s", MODEL_NAME, msg);
}

/* the outputs from the state and the current inputs: 0, or 1 if a guard failed (logged) */
static int eval_outputs(Core *c)
{
    double p[N_PAR], u[N_IN], y[N_OUT], g[N_OUTPUTS_G];
    const double *arg[4];
    double *res[2];
    char msg[MSG_LEN / 2];
    int k;
    at_point(c, p, u, arg);
    res[0] = y; res[1] = g;
    call(blk_outputs, arg, res);
    if (check_guards(OUTPUTS_GUARDS, N_OUTPUTS_GUARDS, g, NULL, c->s.time, msg, sizeof msg)) {
        fail(c, FAIL_DISCARD, msg);
        return 1;
    }
    for (k = 0; k < N_OUT; k++)
        if (!isfinite(y[k])) {
            CORE_ERR(c, "%s: output '%s' is not finite at t = %.6g s; keeping the last finite values",
                      MODEL_NAME, VAR_NAMES[OUT_VR[k]], c->s.time);
            return 0;
        }
    for (k = 0; k < N_OUT; k++) c->s.v[OUT_VR[k]] = y[k];
    c->s.outputs_stale = 0;
    return 0;
}

/* The core's parameter checks, in the core's order, with its messages (0: all pass). */
static int check_parameters(Core *c, char *msg, size_t n)
{
    /* + 12: room for the widest check kind's values past its offset (CHECK_HURWITZ: 12),
     * so that gcc's bounds analysis of the kinds a small block does not use holds */
    double p[N_PAR], cv[N_CHECK_VALUES + 12];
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
                    core_repr(v, num, sizeof num);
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
                core_repr(v, num, sizeof num);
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
                core_repr(v, num, sizeof num);
                core_repr(floor, num2, sizeof num2);
                snprintf(text, sizeof text, ch->text, num, num2);
                snprintf(msg, n, "parameter '%s': %s", ch->name, text);
                return 1;
            }
        } else if (ch->kind == CHECK_CONDITION) {  /* (failed): a condition on p */
            if (cv[ch->offset] != 0.0) {
                double v = p[ch->par];
                if (!ch->show) num[0] = 0;
                else if (VAR_INTEGER[PAR_VR[ch->par]]) snprintf(num, sizeof num, "%d", (int)v);
                else core_repr(v, num, sizeof num);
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
int core_ensure_parameters(Core *c)
{
    if (c->s.params_dirty) {
        char msg[MSG_LEN / 2];
        c->s.params_dirty = 0;
        if (check_parameters(c, msg, sizeof msg)) {
            c->s.params_ok = 0;
            snprintf(c->s.param_error, MSG_LEN, "%s: %s", MODEL_NAME, msg);
            CORE_ERR(c, "%s", c->s.param_error);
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


/* ------------------------------------------------------------------ life cycle, get / set */
void core_reset(Core *c)
{
    int k;
    memset(&c->s, 0, sizeof c->s);
    for (k = 0; k < N_VARS; k++) c->s.v[k] = VAR_START[k];
    c->s.params_dirty = 1;
    c->s.outputs_stale = 1;
    c->s.phase = PH_INSTANTIATED;
}

int core_refresh_outputs(Core *c)
{
    /* outputs with direct feedthrough: computed from the inputs set last, as the Python FMU */
    if (c->s.params_dirty && !core_ensure_parameters(c))
        return 0;  /* the start values (the Python FMU also answers with them) */
    return c->s.outputs_stale ? eval_outputs(c) : 0;
}

static int fixed_parameter(Core *c, const char *fname, unsigned r)
{
    if (c->s.phase != PH_INSTANTIATED && c->s.phase != PH_INIT) {
        CORE_ERR(c, "%s: %s: parameter '%s' is fixed and cannot be changed after initialization",
                 MODEL_NAME, fname, VAR_NAMES[r]);
        return 1;
    }
    return 0;
}

int core_set_real(Core *c, const char *fname, unsigned r, double value)
{
    if (r >= N_VARS) {
        CORE_ERR(c, "%s: %s: value reference %u is not a parameter or input", MODEL_NAME, fname, r);
        return CORE_ERROR;
    }
    if (VAR_CAUSALITY[r] == CAUS_OUTPUT) {
        CORE_ERR(c, "%s: %s: '%s' is an output and cannot be set", MODEL_NAME, fname, VAR_NAMES[r]);
        return CORE_ERROR;
    }
    if (VAR_BOOLEAN[r] || VAR_INTEGER[r]) {
        CORE_ERR(c, "%s: %s: '%s' is %s", MODEL_NAME, fname, VAR_NAMES[r],
                 VAR_BOOLEAN[r] ? "a Boolean" : "an Integer");
        return CORE_ERROR;
    }
    if (VAR_CAUSALITY[r] == CAUS_PARAMETER) {
        if (fixed_parameter(c, fname, r)) return CORE_ERROR;
        c->s.v[r] = value;
        c->s.params_dirty = 1;
    } else {
        if (!isfinite(value)) {
            char num[64];
            core_repr(value, num, sizeof num);
            CORE_ERR(c, "%s: input '%s' = %s is not finite (at t = %.6g s)", MODEL_NAME,
                     VAR_NAMES[r], num, c->s.time);
            return CORE_ERROR;  /* refused: the input keeps its last value */
        }
        c->s.v[r] = value;
    }
    c->s.outputs_stale = 1;
    return CORE_OK;
}

int core_set_discrete(Core *c, const char *fname, unsigned r, double value)
{
    if (VAR_CAUSALITY[r] == CAUS_OUTPUT) {
        CORE_ERR(c, "%s: %s: '%s' is an output and cannot be set", MODEL_NAME, fname, VAR_NAMES[r]);
        return CORE_ERROR;
    }
    if (VAR_CAUSALITY[r] == CAUS_PARAMETER) {
        if (fixed_parameter(c, fname, r)) return CORE_ERROR;
        c->s.params_dirty = 1;
    }
    c->s.v[r] = value;
    c->s.outputs_stale = 1;
    return CORE_OK;
}

/* ------------------------------------------------------------------ step, derivatives */
/* One traced substep of x (in place) from tk over dt, halved where its guards report a
 * stage overshoot, at most STAGE_HALVINGS times, as the core's step does in Python
 * (controller/quadrotor/core.py): 0, or 1 and the core's message.  ref0 (set by the first call,
 * *first then 0) and t0: the step's start, which the messages name. */
static int substep_halving(const double *p, const double *u, double tk, double dt, double *x,
                           int depth, double *ref0, int *first, double t0, char *msg, size_t len)
{
    double g[N_SUBSTEP_G], x1[N_X], xin[N_X];
    const double *arg[6];
    double *res[2];
    int i, r;
    memcpy(xin, x, sizeof xin);
    arg[0] = p; arg[1] = xin; arg[2] = u; arg[3] = &tk; arg[4] = &dt; arg[5] = &t0;
    res[0] = x1; res[1] = g;
    call(blk_substep, arg, res);
    if (*first) {
        for (i = 0; i < N_SUBSTEP_GUARDS; i++) ref0[i] = g[SUBSTEP_GUARDS[i].offset];
        *first = 0;
    }
    r = check_guards(SUBSTEP_GUARDS, N_SUBSTEP_GUARDS, g, ref0, t0, msg, len);
    if (r == 2 && depth < STAGE_HALVINGS) {
        double half = 0.5 * dt;
        if (substep_halving(p, u, tk, half, x, depth + 1, ref0, first, t0, msg, len)) return 1;
        return substep_halving(p, u, tk + half, half, x, depth + 1, ref0, first, t0, msg, len);
    }
    if (r) return 1;
    memcpy(x, x1, sizeof x1);
    return 0;
}

int core_do_step(Core *c, double t, double h)
{
    double p[N_PAR], u[N_IN], x1[N_X], sum = 0.0, dt;
    double ref0[N_SUBSTEP_GUARDS + 1];
    char msg[MSG_LEN / 2];
    int n, k, first = 1;
    if (c->s.phase != PH_RUN || !c->s.params_ok) {
        CORE_ERR(c, "%s: cannot step: %s", MODEL_NAME,
                 c->s.param_error[0] ? c->s.param_error : "doStep called before exitInitializationMode");
        return CORE_ERROR;
    }
    if (c->s.failed) {
        CORE_ERR(c, "%s: cannot step: %s", MODEL_NAME, c->s.failure);
        return c->s.failed == FAIL_DISCARD ? CORE_DISCARD : CORE_ERROR;
    }
    if (!(h > 0.0 && isfinite(h))) {
        char num[64];
        core_repr(h, num, sizeof num);
        CORE_ERR(c, "%s: communication step size must be > 0 s, got %s at t = %.6g s",
                 MODEL_NAME, num, t);
        return CORE_ERROR;
    }
    if (fabs(t - c->s.time) > 1e-9 * fmax(1.0, fabs(t))) {
        char a[64], b[64];
        core_repr(t, a, sizeof a);
        core_repr(c->s.time, b, sizeof b);
        CORE_ERR(c, "%s: doStep at t = %s s but the FMU is at t = %s s", MODEL_NAME, a, b);
        return CORE_ERROR;
    }
    gather(c, PAR_VR, N_PAR, p);
    gather(c, IN_VR, N_IN, u);
#if HAS_EXACT_STEP
    if (c->s.exact_mode) {  /* the core's exact step: one call over the whole step */
        const double *arg[6];
        double *res[2];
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
            CORE_ERR(c, "%s: " EXACT_RANGE_TEXT, MODEL_NAME, t, h);
            return CORE_ERROR;
        }
        arg[0] = p; arg[1] = c->s.x; arg[2] = u; arg[3] = &t; arg[4] = &h; arg[5] = c->s.exact_c;
        res[0] = x1; res[1] = NULL;
        call(blk_exact_step, arg, res);
        goto stepped;
    }
#endif
    /* the core's step: n = max(1, ceil(h/max_substep - 1e-9)) equal substeps (one without
     * a max_substep parameter: the core's step is its substep over h) */
#if SUBSTEP_PAR >= 0
    n = (int)ceil(h / p[SUBSTEP_PAR] - 1e-9);
    if (n < 1) n = 1;
#else
    n = 1;
#endif
    dt = h / n;
    memcpy(x1, c->s.x, sizeof x1);
    for (k = 0; k < n; k++) {
        /* the core's run-time checks (geometry.guard) of each substep, in the core's order */
        if (substep_halving(p, u, t + k * dt, dt, x1, 0, ref0, &first, t, msg, sizeof msg)) {
            fail(c, FAIL_DISCARD, msg);  /* the state stays at t, as the Python FMU's */
            return CORE_DISCARD;
        }
    }
#if HAS_EXACT_STEP
stepped:
#endif
    for (k = 0; k < N_X; k++) sum += x1[k];
    if (sum - sum != 0.0) {
        snprintf(msg, sizeof msg, NONFINITE_TEXT, t, h);
        fail(c, FAIL_ERROR, msg);
        return CORE_ERROR;
    }
    memcpy(c->s.x, x1, sizeof x1);
    c->s.time = t + h;
    return eval_outputs(c) ? CORE_DISCARD : CORE_OK;
}

static int count_states(Core *c, const char *fname, const char *what, size_t nx)
{
    if (nx != N_X) {
        CORE_ERR(c, "%s: %s: %lu %s, the FMU has %d", MODEL_NAME, fname, (unsigned long)nx, what, N_X);
        return 0;
    }
    return 1;
}

int core_derivatives(Core *c, const char *fname, double *dx, size_t nx)
{
    double p[N_PAR], u[N_IN], g[N_DERIVATIVES_G];
    const double *arg[4];
    double *res[2];
    char msg[MSG_LEN / 2];
    if (!count_states(c, fname, "derivatives asked for", nx) || !core_ensure_parameters(c))
        return CORE_ERROR;
    at_point(c, p, u, arg);
    res[0] = dx; res[1] = g;
    call(blk_derivatives, arg, res);
    if (check_guards(DERIVATIVES_GUARDS, N_DERIVATIVES_GUARDS, g, NULL, c->s.time, msg, sizeof msg)) {
        CORE_ERR(c, "%s: %s", MODEL_NAME, msg);  /* Model Exchange: the integrator stops */
        return CORE_ERROR;
    }
    return CORE_OK;
}

int core_set_states(Core *c, const char *fname, const double *x, size_t nx)
{
    if (!count_states(c, fname, "states given", nx) || !core_ensure_parameters(c)) return CORE_ERROR;
    memcpy(c->s.x, x, sizeof(double) * N_X);
    c->s.outputs_stale = 1;
    return CORE_OK;
}

int core_get_states(Core *c, const char *fname, double *x, size_t nx)
{
    if (!count_states(c, fname, "states asked for", nx) || !core_ensure_parameters(c)) return CORE_ERROR;
    memcpy(x, c->s.x, sizeof(double) * N_X);
    return CORE_OK;
}

/* ------------------------------------------------------------------ Jacobian */
int core_output_index(unsigned vr)
{
    int k;
    for (k = 0; k < N_OUT; k++) if ((unsigned)OUT_VR[k] == vr) return k;
    return -1;
}

int core_input_index(unsigned vr)
{
    int k;
    for (k = 0; k < N_IN; k++) if ((unsigned)IN_VR[k] == vr) return k;
    return -1;
}

/* The directional derivatives of (dx, y) with respect to (x, u): forward, out = J seed
 * (rows of d(dx, y), cols of d(x, u)), one call of blk_jvp = J v; adjoint, out = seed^T J,
 * one call per column (J e_col). */
int core_sensitivities(Core *c, const int *rows, size_t nrows, const int *cols, size_t ncols,
                       const double *seed, double *out, int adjoint)
{
    double p[N_PAR], u[N_IN], v[JAC_COLS], Jv[JAC_ROWS];
    const double *arg[5];
    double *res[1];
    size_t i, k;
    if (!core_ensure_parameters(c)) return 0;
    at_point(c, p, u, arg);
    arg[4] = v;
    res[0] = Jv;
    memset(v, 0, sizeof v);
    if (!adjoint) {
        for (k = 0; k < ncols; k++) v[cols[k]] += seed[k];
        call(blk_jvp, arg, res);
        for (i = 0; i < nrows; i++) out[i] = Jv[rows[i]];
    } else {
        for (k = 0; k < ncols; k++) {
            double sum = 0.0;
            v[cols[k]] = 1.0;
            call(blk_jvp, arg, res);
            v[cols[k]] = 0.0;
            for (i = 0; i < nrows; i++) sum += seed[i] * Jv[rows[i]];
            out[k] = sum;
        }
    }
    return 1;
}

/* ------------------------------------------------------------------ FMU state */
State *core_state_save(Core *c, const char *fname, void *existing)
{
    State *s = existing ? (State *)existing : (State *)malloc(sizeof(State));
    if (!s) { CORE_ERR(c, "%s: %s: out of memory", MODEL_NAME, fname); return NULL; }
    memcpy(s, &c->s, sizeof(State));
    return s;
}

int core_state_serialize(Core *c, const char *fname, const char *magic, const void *state,
                         unsigned char *buf, size_t size)
{
    if (!state || size < CORE_SERIAL_SIZE) {
        CORE_ERR(c, "%s: %s: buffer of %lu bytes, %lu needed", MODEL_NAME, fname,
                 (unsigned long)size, (unsigned long)CORE_SERIAL_SIZE);
        return CORE_ERROR;
    }
    memcpy(buf, magic, 8);
    memcpy(buf + 8, state, sizeof(State));
    return CORE_OK;
}

State *core_state_deserialize(Core *c, const char *fname, const char *magic,
                              const unsigned char *buf, size_t size, void *existing)
{
    State *s;
    if (size != CORE_SERIAL_SIZE || memcmp(buf, magic, 8) != 0) {
        CORE_ERR(c, "%s: %s: not a state of this FMU (%lu bytes)", MODEL_NAME, fname,
                 (unsigned long)size);
        return NULL;
    }
    s = existing ? (State *)existing : (State *)malloc(sizeof(State));
    if (!s) { CORE_ERR(c, "%s: %s: out of memory", MODEL_NAME, fname); return NULL; }
    memcpy(s, buf + 8, sizeof(State));
    return s;
}
