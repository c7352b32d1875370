/*
 * c_plant.c - the rigid-body vehicle of Maithripala & Berg (eqs. 2-5) as an FMI 2.0 FMU,
 * Model Exchange and Co-Simulation in one binary.  Plain C99, libm only; no Python.
 *
 * This is an independent implementation of the plant whose interface contract is
 * plant/quadrotor/interface.py (docs/interfaces.md): same variable names, units, causalities and
 * start values, but its own value references (see modelDescription.xml) and its own code.
 *
 * Model (frames: world W, body B; R maps body to world coordinates):
 *
 *   R'     = R hat(W)                          row i of R' = (row i of R) x W
 *   o'     = R V                               position, world frame
 *   V'     = V x W + (f/M) e3 + R^T (dchi - g e3)
 *   W'     = I^-1 ((I W) x W + tau) + dT
 *
 * with thrust f along body e3, body torque tau, disturbance acceleration dchi (world
 * frame), disturbance angular acceleration dT (body frame), gravity -g e3 (world frame).
 * I^-1 is applied through the Cholesky factor of I, which also decides whether I is
 * positive definite.
 *
 * Continuous state x (18): R row-major (9), o (3), V (3), W (3) - the Model Exchange state
 * vector in this order, also the local variables state.* (value references 1300-1317),
 * their derivatives der(state.*) 1400-1417.
 *
 * Co-Simulation: fmi2DoStep(t, h) integrates over [t, t + h] with the inputs held, in
 * n = ceil(h / max_substep) equal substeps of the classical 4th-order Runge-Kutta method
 * on all 18 states, each followed by the orthogonal projection of R onto SO(3) (its polar
 * factor, by Newton-Schulz iteration X <- X (3 I - X^T X) / 2, which converges
 * quadratically from the O(dt^5) defect an RK4 substep leaves).  A projection method keeps
 * the order of the underlying scheme (Hairer, Lubich & Wanner, Geometric Numerical
 * Integration, IV.4), so the step is 4th order and R stays orthonormal to rounding.
 *
 * Errors: every problem is reported through the logger callback (when logging is on, see
 * fmi2SetDebugLogging; category logStatusError) with the variable's name and value, and
 * the function returns fmi2Error; the instance then only accepts fmi2Get*, fmi2SetFMUstate,
 * fmi2Reset and fmi2FreeInstance.  Messages are passed to the logger as the argument of a
 * "%s" format, so a '%' in them is never taken for a conversion.
 *
 * All data live in the instance; several instances per process are independent.
 */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define MODEL_GUID "{5c0d3e1a-8f2b-4c6e-9a17-2b4d6f8e0c31}"

/* ------------------------------------------------------------------ value references */
#define VR_OUT 1000u /* 26 outputs   */
#define VR_IN  1100u /* 10 inputs    */
#define VR_PAR 1200u /* 32 Real parameters */
#define VR_X   1300u /* 18 states    */
#define VR_DX  1400u /* 18 state derivatives */
#define VR_LIMITS 1500u /* the one Boolean parameter, limits */

#define N_OUT 26
#define N_IN  10
#define N_PAR 32
#define NX    18

/* parameter slots, in value-reference order */
enum {
    P_M, P_G, P_I11, P_I22, P_I33, P_I12, P_I13, P_I23, P_MAXSUB,
    P_R0, P_O0 = P_R0 + 9, P_V0 = P_O0 + 3, P_W0 = P_V0 + 3,
    P_FMIN = P_W0 + 3, P_FMAX, P_TMAX /* actuator limits: thrust box, |torque_i| */
};
/* input slots */
enum { U_F, U_TAU, U_DCHI = U_TAU + 3, U_DT = U_DCHI + 3 };
/* state slots */
enum { X_R = 0, X_O = 9, X_V = 12, X_W = 15 };
/* output slots */
enum { Y_O = 0, Y_R = 3, Y_VW = 12, Y_VB = 15, Y_W = 18, Y_ORTHO = 21, Y_FA = 22, Y_TA = 23 };

static const char *const OUT_NAMES[N_OUT] = {
    "o_world[1]", "o_world[2]", "o_world[3]",
    "R[1,1]", "R[1,2]", "R[1,3]", "R[2,1]", "R[2,2]", "R[2,3]", "R[3,1]", "R[3,2]", "R[3,3]",
    "v_world[1]", "v_world[2]", "v_world[3]", "V_body[1]", "V_body[2]", "V_body[3]",
    "Omega_body[1]", "Omega_body[2]", "Omega_body[3]", "orthonormality_error",
    "thrust_applied", "torque_applied_body[1]", "torque_applied_body[2]",
    "torque_applied_body[3]"};
static const char *const IN_NAMES[N_IN] = {
    "thrust", "torque_body[1]", "torque_body[2]", "torque_body[3]",
    "dist_accel_world[1]", "dist_accel_world[2]", "dist_accel_world[3]",
    "dist_angaccel_body[1]", "dist_angaccel_body[2]", "dist_angaccel_body[3]"};
static const double IN_START[N_IN] = {1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
static const char *const PAR_NAMES[N_PAR] = {
    "M", "g", "I[1,1]", "I[2,2]", "I[3,3]", "I[1,2]", "I[1,3]", "I[2,3]", "max_substep",
    "R0[1,1]", "R0[1,2]", "R0[1,3]", "R0[2,1]", "R0[2,2]", "R0[2,3]", "R0[3,1]", "R0[3,2]",
    "R0[3,3]", "o0_world[1]", "o0_world[2]", "o0_world[3]", "V0_body[1]", "V0_body[2]",
    "V0_body[3]", "Omega0_body[1]", "Omega0_body[2]", "Omega0_body[3]",
    "thrust_min", "thrust_max", "torque_max[1]", "torque_max[2]", "torque_max[3]"};
static const double PAR_START[N_PAR] = {
    1.0, 1.0, 1.0, 1.0, 2.0, 0.0, 0.0, 0.0, 0.01,
    1, 0, 0, 0, 1, 0, 0, 0, 1,
    0, 0, 0, 0, 0, 0, 0, 0, 0,
    0.0, 2.0, 1.0, 1.0, 1.0};
static const char *const STATE_NAMES[NX] = {
    "state.R[1,1]", "state.R[1,2]", "state.R[1,3]", "state.R[2,1]", "state.R[2,2]",
    "state.R[2,3]", "state.R[3,1]", "state.R[3,2]", "state.R[3,3]",
    "state.o[1]", "state.o[2]", "state.o[3]", "state.V[1]", "state.V[2]", "state.V[3]",
    "state.Omega[1]", "state.Omega[2]", "state.Omega[3]"};

/* tolerance on max |R0^T R0 - I| of the initial attitude (within it R0 is projected) */
#define R0_TOLERANCE 1e-6
/* more substeps than this in one communication step is refused */
#define MAX_SUBSTEPS 100000000.0

/* ------------------------------------------------------------------ instance */
typedef enum {
    PH_INSTANTIATED = 1 << 0,
    PH_INIT = 1 << 1,
    PH_STEP_COMPLETE = 1 << 2, /* Co-Simulation */
    PH_EVENT = 1 << 3,         /* Model Exchange */
    PH_CONT = 1 << 4,          /* Model Exchange */
    PH_TERMINATED = 1 << 5,
    PH_ERROR = 1 << 6
} Phase;

#define PH_ANY (PH_INSTANTIATED | PH_INIT | PH_STEP_COMPLETE | PH_EVENT | PH_CONT | \
                PH_TERMINATED | PH_ERROR)
#define PH_RUNNING (PH_STEP_COMPLETE | PH_EVENT | PH_CONT)

/* Everything an FMU state saves: numbers only, so a copy is a bit-exact snapshot. */
typedef struct {
    double p[N_PAR];
    double u[N_IN];
    double x[NX];
    double time;
    double chol[6]; /* I = L L^T: l11, l21, l22, l31, l32, l33 */
    int phase;
    int x_from_params; /* x is the initial state of the current parameters */
    int chol_ok;       /* chol holds the factor of the current I */
    int limits; /* the Boolean parameter: the actuators saturate */
} Data;

typedef struct {
    Data d;
    fmi2Type type;
    int log_errors;
    char *name;
    fmi2CallbackFunctions cb;
} Instance;

#define SNAPSHOT_MAGIC 0x43504c54u /* "CPLT" */
typedef struct {
    unsigned magic;
    unsigned size;
    Data d;
} Snapshot;

static const char SERIAL_HEADER[8] = {'c', '_', 'p', 'l', 'a', 'n', 't', '1'};
#define SERIAL_SIZE (sizeof SERIAL_HEADER + sizeof(unsigned) + sizeof(Data))

/* ------------------------------------------------------------------ logging */
static void vlog_to(const fmi2CallbackFunctions *cb, int enabled, fmi2String instance,
                    fmi2Status status, const char *fmt, va_list ap)
{
    char msg[1024];
    if (!enabled || cb == NULL || cb->logger == NULL) return;
    vsnprintf(msg, sizeof msg, fmt, ap);
    /* the logger's message is a printf format: pass ours as an argument */
    cb->logger(cb->componentEnvironment, instance, status, "logStatusError", "%s", msg);
}

static void log_error(Instance *c, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog_to(&c->cb, c->log_errors, c->name, fmi2Error, fmt, ap);
    va_end(ap);
}

static const char *phase_name(int ph)
{
    switch (ph) {
    case PH_INSTANTIATED: return "instantiated";
    case PH_INIT: return "initialization mode";
    case PH_STEP_COMPLETE: return "step complete";
    case PH_EVENT: return "event mode";
    case PH_CONT: return "continuous-time mode";
    case PH_TERMINATED: return "terminated";
    case PH_ERROR: return "error";
    default: return "unknown";
    }
}

/* Report an error and put the instance into the error state. */
static fmi2Status fail(Instance *c, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog_to(&c->cb, c->log_errors, c->name, fmi2Error, fmt, ap);
    va_end(ap);
    c->d.phase = PH_ERROR;
    return fmi2Error;
}

/* Is function fname allowed in the current phase (mask of Phase bits)?  Calls refused in
 * the error state are not logged again: the error that led there has been. */
static int allowed(Instance *c, const char *fname, int mask)
{
    if (c->d.phase & mask) return 1;
    if (c->d.phase != PH_ERROR)
        fail(c, "%s: not allowed in state '%s'", fname, phase_name(c->d.phase));
    return 0;
}

#define CHECK(fname, mask)                                          \
    do {                                                            \
        if (c == NULL) return fmi2Error;                            \
        if (!allowed(c, fname, (mask))) return fmi2Error;           \
    } while (0)

/* ------------------------------------------------------------------ small linear algebra */
static void cross(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

/* max |R^T R - I| over the six distinct entries */
static double ortho_error(const double R[9])
{
    double e = 0.0;
    int i, j, k;
    for (i = 0; i < 3; i++)
        for (j = i; j < 3; j++) {
            double s = 0.0;
            for (k = 0; k < 3; k++) s += R[3 * k + i] * R[3 * k + j];
            s = fabs(s - (i == j ? 1.0 : 0.0));
            if (s > e || s != s) e = s;
        }
    return e;
}

static double det3(const double A[9])
{
    return A[0] * (A[4] * A[8] - A[5] * A[7]) - A[1] * (A[3] * A[8] - A[5] * A[6]) +
           A[2] * (A[3] * A[7] - A[4] * A[6]);
}

/* Replace X by its polar factor (nearest orthogonal matrix), Newton-Schulz iteration;
 * X must be orthonormal to well within 1. */
static void project_so3(double X[9])
{
    double e_prev = HUGE_VAL;
    int it;
    for (it = 0; it < 8; it++) {
        double E[9], Y[9];
        double e = 0.0;
        int i, j, k;
        for (i = 0; i < 3; i++)
            for (j = 0; j < 3; j++) {
                double s = 0.0;
                for (k = 0; k < 3; k++) s += X[3 * k + i] * X[3 * k + j];
                E[3 * i + j] = s - (i == j ? 1.0 : 0.0); /* X^T X - I */
                if (fabs(E[3 * i + j]) > e) e = fabs(E[3 * i + j]);
            }
        if (!(e > 1e-15) || !(e < e_prev)) return; /* converged, stagnant or not finite */
        e_prev = e;
        for (i = 0; i < 3; i++)
            for (j = 0; j < 3; j++) {
                double s = 0.0;
                for (k = 0; k < 3; k++) s += X[3 * i + k] * E[3 * k + j];
                Y[3 * i + j] = X[3 * i + j] - 0.5 * s; /* X (I - E/2) = X (3I - X^T X)/2 */
            }
        memcpy(X, Y, sizeof Y);
    }
}

/* Cholesky factor of the symmetric I from its six parameters.  Returns 0 if I is positive
 * definite, else the number (1-3) of the first pivot that is not positive (its value in
 * *pivot). */
static int cholesky(const double *p, double L[6], double *pivot)
{
    double a11 = p[P_I11], a22 = p[P_I22], a33 = p[P_I33];
    double a21 = p[P_I12], a31 = p[P_I13], a32 = p[P_I23];
    double d;
    d = a11;
    if (!(d > 0.0)) { *pivot = d; return 1; }
    L[0] = sqrt(d);
    L[1] = a21 / L[0];
    d = a22 - L[1] * L[1];
    if (!(d > 0.0)) { *pivot = d; return 2; }
    L[2] = sqrt(d);
    L[3] = a31 / L[0];
    L[4] = (a32 - L[3] * L[1]) / L[2];
    d = a33 - L[3] * L[3] - L[4] * L[4];
    if (!(d > 0.0)) { *pivot = d; return 3; }
    L[5] = sqrt(d);
    return 0;
}

/* solve L L^T y = b */
static void chol_solve(const double L[6], const double b[3], double y[3])
{
    double z0 = b[0] / L[0];
    double z1 = (b[1] - L[1] * z0) / L[2];
    double z2 = (b[2] - L[3] * z0 - L[4] * z1) / L[5];
    y[2] = z2 / L[5];
    y[1] = (z1 - L[4] * y[2]) / L[2];
    y[0] = (z0 - L[1] * y[1] - L[3] * y[2]) / L[0];
}

/* ------------------------------------------------------------------ the model */
/* v clipped to [lo, hi] */
static double clip(double v, double lo, double hi)
{
    return v > hi ? hi : (v < lo ? lo : v);
}

/* The thrust and torques acting on the body: the commands, clipped to the actuators' box
 * if the Boolean parameter limits is true (thrust to [thrust_min, thrust_max], torque i
 * to [-torque_max[i], torque_max[i]]). */
static void applied(const Data *d, double out[4])
{
    int i;
    out[0] = d->u[U_F];
    for (i = 0; i < 3; i++) out[1 + i] = d->u[U_TAU + i];
    if (!d->limits) return;
    out[0] = clip(out[0], d->p[P_FMIN], d->p[P_FMAX]);
    for (i = 0; i < 3; i++) out[1 + i] = clip(out[1 + i], -d->p[P_TMAX + i], d->p[P_TMAX + i]);
}

/* dx = f(x, u; p), eqs. (2)-(5).  Needs d->chol_ok. */
static void rhs(const Data *d, const double x[NX], double dx[NX])
{
    const double *p = d->p, *u = d->u;
    double act[4];
    const double *R = x + X_R, *V = x + X_V, *W = x + X_W;
    double a[3], IW[3], c[3];
    int i, j;
    /* (2) R' = R hat(W): each row r of R moves as r x W */
    for (i = 0; i < 3; i++) cross(R + 3 * i, W, dx + X_R + 3 * i);
    /* (3) o' = R V */
    for (i = 0; i < 3; i++) dx[X_O + i] = R[3 * i] * V[0] + R[3 * i + 1] * V[1] + R[3 * i + 2] * V[2];
    /* (4) V' = V x W + (f/M) e3 + R^T (dchi - g e3) */
    a[0] = u[U_DCHI];
    a[1] = u[U_DCHI + 1];
    a[2] = u[U_DCHI + 2] - p[P_G];
    cross(V, W, dx + X_V);
    for (j = 0; j < 3; j++) dx[X_V + j] += R[j] * a[0] + R[3 + j] * a[1] + R[6 + j] * a[2];
    applied(d, act);
    dx[X_V + 2] += act[0] / p[P_M];
    /* (5) W' = I^-1 ((I W) x W + tau) + dT */
    IW[0] = p[P_I11] * W[0] + p[P_I12] * W[1] + p[P_I13] * W[2];
    IW[1] = p[P_I12] * W[0] + p[P_I22] * W[1] + p[P_I23] * W[2];
    IW[2] = p[P_I13] * W[0] + p[P_I23] * W[1] + p[P_I33] * W[2];
    cross(IW, W, c);
    for (i = 0; i < 3; i++) c[i] += act[1 + i];
    chol_solve(d->chol, c, dx + X_W);
    for (i = 0; i < 3; i++) dx[X_W + i] += u[U_DT + i];
}

/* One RK4 substep of length dt, then R back onto SO(3). */
static void substep(const Data *d, double x[NX], double dt)
{
    double k1[NX], k2[NX], k3[NX], k4[NX], y[NX];
    int i;
    rhs(d, x, k1);
    for (i = 0; i < NX; i++) y[i] = x[i] + 0.5 * dt * k1[i];
    rhs(d, y, k2);
    for (i = 0; i < NX; i++) y[i] = x[i] + 0.5 * dt * k2[i];
    rhs(d, y, k3);
    for (i = 0; i < NX; i++) y[i] = x[i] + dt * k3[i];
    rhs(d, y, k4);
    for (i = 0; i < NX; i++) x[i] += dt / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    project_so3(x + X_R);
}

static void outputs(const Data *d, const double x[NX], double y[N_OUT])
{
    const double *R = x + X_R, *V = x + X_V;
    double act[4];
    int i;
    for (i = 0; i < 3; i++) y[Y_O + i] = x[X_O + i];
    for (i = 0; i < 9; i++) y[Y_R + i] = R[i];
    for (i = 0; i < 3; i++) y[Y_VW + i] = R[3 * i] * V[0] + R[3 * i + 1] * V[1] + R[3 * i + 2] * V[2];
    for (i = 0; i < 3; i++) y[Y_VB + i] = V[i];
    for (i = 0; i < 3; i++) y[Y_W + i] = x[X_W + i];
    y[Y_ORTHO] = ortho_error(R);
    applied(d, act);
    y[Y_FA] = act[0];
    for (i = 0; i < 3; i++) y[Y_TA + i] = act[1 + i];
}

/* x and the Cholesky factor from the current parameters (no checks, no messages): what
 * fmi2GetReal shows in initialization mode, and the start of the simulation. */
static void from_parameters(Data *d)
{
    double piv;
    int i;
    for (i = 0; i < 9; i++) d->x[X_R + i] = d->p[P_R0 + i];
    if (ortho_error(d->x + X_R) <= R0_TOLERANCE && det3(d->x + X_R) > 0.0) project_so3(d->x + X_R);
    for (i = 0; i < 3; i++) {
        d->x[X_O + i] = d->p[P_O0 + i];
        d->x[X_V + i] = d->p[P_V0 + i];
        d->x[X_W + i] = d->p[P_W0 + i];
    }
    d->chol_ok = cholesky(d->p, d->chol, &piv) == 0;
    d->x_from_params = 1;
}

static void set_defaults(Data *d, double start_time)
{
    memset(d, 0, sizeof *d);
    memcpy(d->p, PAR_START, sizeof d->p);
    memcpy(d->u, IN_START, sizeof d->u);
    d->time = start_time;
    d->phase = PH_INSTANTIATED;
    from_parameters(d);
}

static void matrix_text(char *buf, size_t n, const double A[9])
{
    snprintf(buf, n, "[[%.15g, %.15g, %.15g], [%.15g, %.15g, %.15g], [%.15g, %.15g, %.15g]]",
             A[0], A[1], A[2], A[3], A[4], A[5], A[6], A[7], A[8]);
}

/* Check every parameter; log one message per problem.  Returns the number of problems. */
static int validate(Instance *c)
{
    const double *p = c->d.p;
    char m[400];
    int bad = 0, i, k;
    double piv, L[6];
    for (i = 0; i < N_PAR; i++)
        if (!isfinite(p[i])) {
            log_error(c, "parameter '%s' = %.15g is invalid: not finite", PAR_NAMES[i], p[i]);
            bad++;
        }
    if (bad) return bad;
    if (!(p[P_M] > 0.0)) {
        log_error(c, "parameter 'M' = %.15g kg is invalid: the mass must be > 0", p[P_M]);
        bad++;
    }
    k = cholesky(p, L, &piv);
    if (k) {
        double I[9] = {p[P_I11], p[P_I12], p[P_I13], p[P_I12], p[P_I22], p[P_I23],
                       p[P_I13], p[P_I23], p[P_I33]};
        matrix_text(m, sizeof m, I);
        log_error(c, "parameter 'I' = %s kg.m2 is invalid: the inertia tensor is not "
                  "positive definite (Cholesky pivot %d = %.15g <= 0)", m, k, piv);
        bad++;
    }
    matrix_text(m, sizeof m, p + P_R0);
    if (ortho_error(p + P_R0) > R0_TOLERANCE) {
        log_error(c, "parameter 'R0' = %s is invalid: not a rotation matrix, "
                  "max |R0^T R0 - I| = %.3g > %g", m, ortho_error(p + P_R0), R0_TOLERANCE);
        bad++;
    } else if (!(det3(p + P_R0) > 0.0)) {
        log_error(c, "parameter 'R0' = %s is invalid: det R0 = %.15g, a reflection, not a "
                  "rotation", m, det3(p + P_R0));
        bad++;
    }
    if (!(p[P_MAXSUB] > 0.0)) {
        log_error(c, "parameter 'max_substep' = %.15g s is invalid: the largest substep "
                  "must be > 0", p[P_MAXSUB]);
        bad++;
    }
    /* the actuator limits are checked whether or not limits is on */
    if (!(p[P_FMAX] > p[P_FMIN])) {
        log_error(c, "parameter 'thrust_max' = %.15g N is invalid: must be > thrust_min = "
                  "%.15g N", p[P_FMAX], p[P_FMIN]);
        bad++;
    }
    for (i = 0; i < 3; i++)
        if (!(p[P_TMAX + i] > 0.0)) {
            log_error(c, "parameter 'torque_max[%d]' = %.15g N.m is invalid: the torque "
                      "limit must be > 0", i + 1, p[P_TMAX + i]);
            bad++;
        }
    return bad;
}

static int all_finite(const double *v, int n)
{
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* ================================================================== FMI 2 common */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    CHECK("fmi2SetDebugLogging", PH_ANY);
    if (nCategories == 0) {
        c->log_errors = loggingOn ? 1 : 0;
        return fmi2OK;
    }
    for (i = 0; i < nCategories; i++) {
        if (categories[i] != NULL && strcmp(categories[i], "logStatusError") == 0)
            c->log_errors = loggingOn ? 1 : 0;
        else
            return fail(c, "fmi2SetDebugLogging: unknown log category '%s' (this FMU has "
                        "only 'logStatusError')", categories[i] ? categories[i] : "(null)");
    }
    return fmi2OK;
}

static char *copy_string(const fmi2CallbackFunctions *cb, const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = (char *)cb->allocateMemory(n, 1);
    if (d) memcpy(d, s, n);
    return d;
}

static void log_before_instance(const fmi2CallbackFunctions *cb, int on, fmi2String name,
                                const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog_to(cb, on, name, fmi2Error, fmt, ap);
    va_end(ap);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Instance *c;
    const char *name = instanceName ? instanceName : "";
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL) return NULL;
    if (functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        log_before_instance(functions, loggingOn, name, "fmi2Instantiate: this FMU needs the "
                            "allocateMemory and freeMemory callbacks");
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        log_before_instance(functions, loggingOn, name, "fmi2Instantiate: unknown fmuType %d",
                            (int)fmuType);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_before_instance(functions, loggingOn, name, "fmi2Instantiate: GUID %s does not "
                            "match this FMU's %s", fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (c == NULL) return NULL;
    c->cb = *functions;
    c->name = copy_string(functions, name);
    if (c->name == NULL) {
        functions->freeMemory(c);
        return NULL;
    }
    c->type = fmuType;
    c->log_errors = loggingOn ? 1 : 0;
    set_defaults(&c->d, 0.0);
    return c;
}

void fmi2FreeInstance(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    fmi2CallbackFreeMemory release;
    if (c == NULL) return;
    release = c->cb.freeMemory;
    release(c->name);
    release(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = (Instance *)comp;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK("fmi2SetupExperiment", PH_INSTANTIATED);
    if (!isfinite(startTime))
        return fail(c, "fmi2SetupExperiment: start time %.15g s is not finite", startTime);
    c->d.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    CHECK("fmi2EnterInitializationMode", PH_INSTANTIATED);
    c->d.phase = PH_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    int bad;
    CHECK("fmi2ExitInitializationMode", PH_INIT);
    bad = validate(c);
    if (bad)
        return fail(c, "fmi2ExitInitializationMode: %d invalid parameter value%s (see above); "
                    "the instance cannot be initialized", bad, bad == 1 ? "" : "s");
    from_parameters(&c->d);
    c->d.phase = c->type == fmi2CoSimulation ? PH_STEP_COMPLETE : PH_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    if (c->d.phase == PH_ERROR) return fmi2Error; /* already reported */
    CHECK("fmi2Terminate", PH_RUNNING);
    c->d.phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    CHECK("fmi2Reset", PH_ANY);
    set_defaults(&c->d, 0.0);
    return fmi2OK;
}

/* ------------------------------------------------------------------ get / set */
fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    double y[N_OUT], dx[NX];
    int have_y = 0, have_dx = 0;
    size_t k;
    CHECK("fmi2GetReal", PH_INIT | PH_RUNNING | PH_TERMINATED | PH_ERROR);
    if (nvr > 0 && (vr == NULL || value == NULL))
        return fail(c, "fmi2GetReal: NULL value reference or value array");
    if (c->d.phase == PH_INIT && !c->d.x_from_params) from_parameters(&c->d);
    for (k = 0; k < nvr; k++) {
        fmi2ValueReference r = vr[k];
        if (r >= VR_OUT && r < VR_OUT + N_OUT) {
            if (!have_y) { outputs(&c->d, c->d.x, y); have_y = 1; }
            value[k] = y[r - VR_OUT];
        } else if (r >= VR_IN && r < VR_IN + N_IN) {
            value[k] = c->d.u[r - VR_IN];
        } else if (r >= VR_PAR && r < VR_PAR + N_PAR) {
            value[k] = c->d.p[r - VR_PAR];
        } else if (r >= VR_X && r < VR_X + NX) {
            value[k] = c->d.x[r - VR_X];
        } else if (r >= VR_DX && r < VR_DX + NX) {
            if (!have_dx) {
                if (!c->d.chol_ok)
                    return fail(c, "fmi2GetReal: '%s' needs the inertia tensor I, which is "
                                "not positive definite", STATE_NAMES[r - VR_DX]);
                rhs(&c->d, c->d.x, dx);
                have_dx = 1;
            }
            value[k] = dx[r - VR_DX];
        } else {
            return fail(c, "fmi2GetReal: unknown value reference %u", (unsigned)r);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    CHECK("fmi2SetReal", PH_INSTANTIATED | PH_INIT | PH_RUNNING);
    if (nvr > 0 && (vr == NULL || value == NULL))
        return fail(c, "fmi2SetReal: NULL value reference or value array");
    for (k = 0; k < nvr; k++) {
        fmi2ValueReference r = vr[k];
        double v = value[k];
        if (r >= VR_IN && r < VR_IN + N_IN) {
            if (!isfinite(v))
                return fail(c, "fmi2SetReal: input '%s' = %.15g at t = %.15g s is not finite "
                            "(value rejected)", IN_NAMES[r - VR_IN], v, c->d.time);
            c->d.u[r - VR_IN] = v;
        } else if (r >= VR_PAR && r < VR_PAR + N_PAR) {
            const char *n = PAR_NAMES[r - VR_PAR];
            if (!(c->d.phase & (PH_INSTANTIATED | PH_INIT)))
                return fail(c, "fmi2SetReal: parameter '%s' is fixed: it can only be set "
                            "before fmi2ExitInitializationMode", n);
            if (!isfinite(v))
                return fail(c, "fmi2SetReal: parameter '%s' = %.15g is not finite (value "
                            "rejected)", n, v);
            c->d.p[r - VR_PAR] = v;
            c->d.x_from_params = 0;
        } else if (r >= VR_OUT && r < VR_OUT + N_OUT) {
            return fail(c, "fmi2SetReal: '%s' is an output and cannot be set",
                        OUT_NAMES[r - VR_OUT]);
        } else if (r >= VR_X && r < VR_X + NX) {
            return fail(c, "fmi2SetReal: '%s' is a state (calculated); set it with "
                        "fmi2SetContinuousStates", STATE_NAMES[r - VR_X]);
        } else if (r >= VR_DX && r < VR_DX + NX) {
            return fail(c, "fmi2SetReal: 'der(%s)' is calculated and cannot be set",
                        STATE_NAMES[r - VR_DX]);
        } else {
            return fail(c, "fmi2SetReal: unknown value reference %u", (unsigned)r);
        }
    }
    return fmi2OK;
}

/* There are no Integer, Boolean or String variables. */
#define NO_VARIABLES(fname)                                                          \
    do {                                                                             \
        (void)value;                                                                 \
        CHECK(fname, PH_ANY);                                                        \
        if (nvr == 0) return fmi2OK;                                                 \
        return fail(c, "%s: unknown value reference %u (this FMU has Real variables " \
                    "and one Boolean, limits)", fname, vr ? (unsigned)vr[0] : 0u);    \
    } while (0)

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    Instance *c = (Instance *)comp;
    NO_VARIABLES("fmi2GetInteger");
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    CHECK("fmi2GetBoolean", PH_INIT | PH_RUNNING | PH_TERMINATED | PH_ERROR);
    if (nvr > 0 && (vr == NULL || value == NULL))
        return fail(c, "fmi2GetBoolean: NULL value reference or value array");
    for (k = 0; k < nvr; k++) {
        if (vr[k] != VR_LIMITS)
            return fail(c, "fmi2GetBoolean: unknown value reference %u (the one Boolean is "
                        "limits, %u)", (unsigned)vr[k], VR_LIMITS);
        value[k] = c->d.limits ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    Instance *c = (Instance *)comp;
    NO_VARIABLES("fmi2GetString");
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    Instance *c = (Instance *)comp;
    NO_VARIABLES("fmi2SetInteger");
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    CHECK("fmi2SetBoolean", PH_INSTANTIATED | PH_INIT | PH_RUNNING);
    if (nvr > 0 && (vr == NULL || value == NULL))
        return fail(c, "fmi2SetBoolean: NULL value reference or value array");
    for (k = 0; k < nvr; k++) {
        if (vr[k] != VR_LIMITS)
            return fail(c, "fmi2SetBoolean: unknown value reference %u (the one Boolean is "
                        "limits, %u)", (unsigned)vr[k], VR_LIMITS);
        if (!(c->d.phase & (PH_INSTANTIATED | PH_INIT)))
            return fail(c, "fmi2SetBoolean: parameter 'limits' is fixed: it can only be set "
                        "before fmi2ExitInitializationMode");
        c->d.limits = value[k] ? 1 : 0;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    Instance *c = (Instance *)comp;
    NO_VARIABLES("fmi2SetString");
}

/* ------------------------------------------------------------------ FMU state */
#define STATE_PHASES (PH_INSTANTIATED | PH_INIT | PH_RUNNING | PH_TERMINATED | PH_ERROR)

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)comp;
    Snapshot *s;
    CHECK("fmi2GetFMUstate", STATE_PHASES);
    if (FMUstate == NULL) return fail(c, "fmi2GetFMUstate: NULL state pointer");
    s = (Snapshot *)*FMUstate;
    if (s != NULL && s->magic != SNAPSHOT_MAGIC)
        return fail(c, "fmi2GetFMUstate: *FMUstate is not a state of this FMU");
    if (s == NULL) {
        s = (Snapshot *)c->cb.allocateMemory(1, sizeof(Snapshot));
        if (s == NULL) return fail(c, "fmi2GetFMUstate: out of memory");
        s->magic = SNAPSHOT_MAGIC;
        s->size = (unsigned)sizeof(Data);
    }
    s->d = c->d;
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    Instance *c = (Instance *)comp;
    const Snapshot *s = (const Snapshot *)FMUstate;
    CHECK("fmi2SetFMUstate", STATE_PHASES);
    if (s == NULL || s->magic != SNAPSHOT_MAGIC || s->size != sizeof(Data))
        return fail(c, "fmi2SetFMUstate: not a state of this FMU");
    c->d = s->d;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)comp;
    Snapshot *s;
    if (c == NULL) return fmi2Error;
    if (FMUstate == NULL || *FMUstate == NULL) return fmi2OK;
    s = (Snapshot *)*FMUstate;
    if (s->magic != SNAPSHOT_MAGIC) return fail(c, "fmi2FreeFMUstate: not a state of this FMU");
    s->magic = 0;
    c->cb.freeMemory(s);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size)
{
    Instance *c = (Instance *)comp;
    (void)FMUstate;
    CHECK("fmi2SerializedFMUstateSize", STATE_PHASES);
    if (size == NULL) return fail(c, "fmi2SerializedFMUstateSize: NULL size pointer");
    *size = SERIAL_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size)
{
    Instance *c = (Instance *)comp;
    const Snapshot *s = (const Snapshot *)FMUstate;
    unsigned n = (unsigned)sizeof(Data);
    CHECK("fmi2SerializeFMUstate", STATE_PHASES);
    if (s == NULL || s->magic != SNAPSHOT_MAGIC)
        return fail(c, "fmi2SerializeFMUstate: not a state of this FMU");
    if (serializedState == NULL || size < SERIAL_SIZE)
        return fail(c, "fmi2SerializeFMUstate: buffer of %lu bytes, %lu needed",
                    (unsigned long)size, (unsigned long)SERIAL_SIZE);
    memcpy(serializedState, SERIAL_HEADER, sizeof SERIAL_HEADER);
    memcpy(serializedState + sizeof SERIAL_HEADER, &n, sizeof n);
    memcpy(serializedState + sizeof SERIAL_HEADER + sizeof n, &s->d, sizeof(Data));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)comp;
    Snapshot *s;
    unsigned n;
    CHECK("fmi2DeSerializeFMUstate", STATE_PHASES);
    if (FMUstate == NULL || serializedState == NULL)
        return fail(c, "fmi2DeSerializeFMUstate: NULL argument");
    if (size != SERIAL_SIZE || memcmp(serializedState, SERIAL_HEADER, sizeof SERIAL_HEADER) != 0)
        return fail(c, "fmi2DeSerializeFMUstate: %lu bytes that are not a serialized state of "
                    "this FMU (expected %lu)", (unsigned long)size, (unsigned long)SERIAL_SIZE);
    memcpy(&n, serializedState + sizeof SERIAL_HEADER, sizeof n);
    if (n != sizeof(Data))
        return fail(c, "fmi2DeSerializeFMUstate: state layout of %u bytes, this build has %lu",
                    n, (unsigned long)sizeof(Data));
    s = (Snapshot *)*FMUstate;
    if (s != NULL && s->magic != SNAPSHOT_MAGIC)
        return fail(c, "fmi2DeSerializeFMUstate: *FMUstate is not a state of this FMU");
    if (s == NULL) {
        s = (Snapshot *)c->cb.allocateMemory(1, sizeof(Snapshot));
        if (s == NULL) return fail(c, "fmi2DeSerializeFMUstate: out of memory");
        s->magic = SNAPSHOT_MAGIC;
        s->size = (unsigned)sizeof(Data);
    }
    memcpy(&s->d, serializedState + sizeof SERIAL_HEADER + sizeof n, sizeof(Data));
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp,
                                        const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    Instance *c = (Instance *)comp;
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown;
    (void)dvKnown; (void)dvUnknown;
    CHECK("fmi2GetDirectionalDerivative", PH_ANY);
    return fail(c, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative "
                "is false)");
}

/* ================================================================== Model Exchange */
#define ME_ONLY(fname)                                                                    \
    do {                                                                                  \
        if (c != NULL && c->type != fmi2ModelExchange && c->d.phase != PH_ERROR)          \
            return fail(c, "%s: this instance is Co-Simulation, not Model Exchange", fname); \
    } while (0)

fmi2Status fmi2EnterEventMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    ME_ONLY("fmi2EnterEventMode");
    CHECK("fmi2EnterEventMode", PH_EVENT | PH_CONT);
    c->d.phase = PH_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info)
{
    Instance *c = (Instance *)comp;
    ME_ONLY("fmi2NewDiscreteStates");
    CHECK("fmi2NewDiscreteStates", PH_EVENT);
    if (info == NULL) return fail(c, "fmi2NewDiscreteStates: NULL event info");
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    ME_ONLY("fmi2EnterContinuousTimeMode");
    CHECK("fmi2EnterContinuousTimeMode", PH_EVENT);
    c->d.phase = PH_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp,
                                       fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation)
{
    Instance *c = (Instance *)comp;
    (void)noSetFMUStatePriorToCurrentPoint;
    ME_ONLY("fmi2CompletedIntegratorStep");
    CHECK("fmi2CompletedIntegratorStep", PH_CONT);
    if (enterEventMode) *enterEventMode = fmi2False;
    if (terminateSimulation) *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time)
{
    Instance *c = (Instance *)comp;
    ME_ONLY("fmi2SetTime");
    CHECK("fmi2SetTime", PH_EVENT | PH_CONT);
    if (!isfinite(time)) return fail(c, "fmi2SetTime: time %.15g s is not finite", time);
    c->d.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)comp;
    size_t i;
    ME_ONLY("fmi2SetContinuousStates");
    CHECK("fmi2SetContinuousStates", PH_CONT);
    if (nx != NX || x == NULL)
        return fail(c, "fmi2SetContinuousStates: %lu states given, the model has %d",
                    (unsigned long)nx, NX);
    for (i = 0; i < NX; i++)
        if (!isfinite(x[i]))
            return fail(c, "fmi2SetContinuousStates: state '%s' = %.15g at t = %.15g s is not "
                        "finite (the solution diverged)", STATE_NAMES[i], x[i], c->d.time);
    memcpy(c->d.x, x, sizeof c->d.x);
    c->d.x_from_params = 0;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx)
{
    Instance *c = (Instance *)comp;
    ME_ONLY("fmi2GetDerivatives");
    CHECK("fmi2GetDerivatives", PH_INIT | PH_EVENT | PH_CONT | PH_TERMINATED | PH_ERROR);
    if (nx != NX || derivatives == NULL)
        return fail(c, "fmi2GetDerivatives: %lu derivatives asked for, the model has %d",
                    (unsigned long)nx, NX);
    if (c->d.phase == PH_INIT && !c->d.x_from_params) from_parameters(&c->d);
    if (!c->d.chol_ok)
        return fail(c, "fmi2GetDerivatives: the inertia tensor I is not positive definite");
    rhs(&c->d, c->d.x, derivatives);
    if (!all_finite(derivatives, NX))
        return fail(c, "fmi2GetDerivatives: the derivatives at t = %.15g s are not finite",
                    c->d.time);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni)
{
    Instance *c = (Instance *)comp;
    (void)eventIndicators;
    ME_ONLY("fmi2GetEventIndicators");
    CHECK("fmi2GetEventIndicators", PH_INIT | PH_EVENT | PH_CONT | PH_TERMINATED | PH_ERROR);
    if (ni != 0)
        return fail(c, "fmi2GetEventIndicators: %lu indicators asked for, the model has none",
                    (unsigned long)ni);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)comp;
    ME_ONLY("fmi2GetContinuousStates");
    CHECK("fmi2GetContinuousStates", PH_INIT | PH_EVENT | PH_CONT | PH_TERMINATED | PH_ERROR);
    if (nx != NX || x == NULL)
        return fail(c, "fmi2GetContinuousStates: %lu states asked for, the model has %d",
                    (unsigned long)nx, NX);
    if (c->d.phase == PH_INIT && !c->d.x_from_params) from_parameters(&c->d);
    memcpy(x, c->d.x, sizeof c->d.x);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[],
                                             size_t nx)
{
    Instance *c = (Instance *)comp;
    size_t i;
    ME_ONLY("fmi2GetNominalsOfContinuousStates");
    CHECK("fmi2GetNominalsOfContinuousStates", PH_ANY);
    if (nx != NX || x_nominal == NULL)
        return fail(c, "fmi2GetNominalsOfContinuousStates: %lu states asked for, the model "
                    "has %d", (unsigned long)nx, NX);
    for (i = 0; i < NX; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}

/* ================================================================== Co-Simulation */
#define CS_ONLY(fname)                                                                    \
    do {                                                                                  \
        if (c != NULL && c->type != fmi2CoSimulation && c->d.phase != PH_ERROR)           \
            return fail(c, "%s: this instance is Model Exchange, not Co-Simulation", fname); \
    } while (0)

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    (void)vr; (void)nvr; (void)order; (void)value;
    CHECK("fmi2SetRealInputDerivatives", PH_ANY);
    return fail(c, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    (void)vr; (void)nvr; (void)order; (void)value;
    CHECK("fmi2GetRealOutputDerivatives", PH_ANY);
    return fail(c, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder "
                "is 0)");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *c = (Instance *)comp;
    double t = currentCommunicationPoint, h = communicationStepSize;
    double saved[NX], ratio, n, dt;
    long k, nsub;
    (void)noSetFMUStatePriorToCurrentPoint;
    CS_ONLY("fmi2DoStep");
    CHECK("fmi2DoStep", PH_STEP_COMPLETE);
    if (!isfinite(t) || !isfinite(h) || !(h > 0.0))
        return fail(c, "fmi2DoStep: communication step size must be > 0 s and finite, got "
                    "h = %.15g s at t = %.15g s", h, t);
    if (fabs(t - c->d.time) > 1e-9 * (1.0 + fabs(t)))
        return fail(c, "fmi2DoStep: currentCommunicationPoint = %.17g s, but the instance is "
                    "at t = %.17g s", t, c->d.time);
    /* ceil(h / max_substep), with a relative slack so that rounding of h / max_substep
     * (0.07 / 0.01 = 7.000000000000001) does not add a substep */
    ratio = h / c->d.p[P_MAXSUB];
    n = ceil(ratio * (1.0 - 1e-12));
    if (n < 1.0) n = 1.0;
    if (!(n <= MAX_SUBSTEPS))
        return fail(c, "fmi2DoStep: a step of h = %.15g s with max_substep = %.15g s needs "
                    "%.15g substeps, more than %.0f", h, c->d.p[P_MAXSUB], n, MAX_SUBSTEPS);
    nsub = (long)n;
    dt = h / n;
    memcpy(saved, c->d.x, sizeof saved);
    for (k = 0; k < nsub; k++) substep(&c->d, c->d.x, dt);
    if (!all_finite(c->d.x, NX)) {
        memcpy(c->d.x, saved, sizeof saved);
        return fail(c, "fmi2DoStep: the vehicle state became non-finite in the step from "
                    "t = %.15g s with h = %.15g s (%ld substeps of %.15g s); the state at "
                    "t = %.15g s is kept", t, h, nsub, dt, t);
    }
    c->d.x_from_params = 0;
    c->d.time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    CHECK("fmi2CancelStep", PH_ANY);
    return fail(c, "fmi2CancelStep: not supported (fmi2DoStep never returns fmi2Pending)");
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    Instance *c = (Instance *)comp;
    (void)s; (void)value;
    CHECK("fmi2GetStatus", PH_ANY);
    return fmi2Discard; /* only meaningful for asynchronous steps */
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *c = (Instance *)comp;
    CHECK("fmi2GetRealStatus", PH_ANY);
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = c->d.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    Instance *c = (Instance *)comp;
    (void)s; (void)value;
    CHECK("fmi2GetIntegerStatus", PH_ANY);
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *c = (Instance *)comp;
    CHECK("fmi2GetBooleanStatus", PH_ANY);
    if (s == fmi2Terminated && value != NULL) {
        *value = fmi2False; /* the FMU never asks to stop */
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    Instance *c = (Instance *)comp;
    (void)s; (void)value;
    CHECK("fmi2GetStringStatus", PH_ANY);
    return fmi2Discard;
}
