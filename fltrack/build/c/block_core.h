/* block_core.h -- what the FMI 2.0 layer (fmi2_block.c) and the FMI 3.0 layer (fmi3_block.c)
 * of fltrack's compiled FMUs share: the instance's values and state, the calls of the
 * generated functions (blk_gen.c), the core's parameter checks and run-time checks (guards)
 * with the core's messages, the co-simulation step, the derivatives, the Jacobian and the
 * FMU state.  No FMI header is included here: statuses are the numbers both standards give
 * them (OK 0, Warning 1, Discard 2, Error 3), messages go to the layer's logger.
 * Value references 0 .. N_VARS-1 are the interface table (block.h) in both layers; what
 * follows the table (states, derivatives, FMI 3's time) is the layer's. */
#ifndef FLTRACK_BLOCK_CORE_H
#define FLTRACK_BLOCK_CORE_H

#include <stddef.h>

#include "block.h"

/* Nothing declared here leaves the FMU's binary: the only exported symbols are the FMI
 * functions of the layer (FMI2_Export / FMI3_Export), so that two compiled FMUs in one
 * process, even loaded with RTLD_GLOBAL, never bind each other's core (the build also passes
 * -fvisibility=hidden; this holds for a rebuild without it). */
#if defined(__GNUC__) && !defined(_WIN32) && !defined(__CYGWIN__)
#pragma GCC visibility push(hidden)
#endif

#define MSG_LEN 1024

enum { CORE_OK = 0, CORE_WARNING = 1, CORE_DISCARD = 2, CORE_ERROR = 3 };
enum { PH_INSTANTIATED, PH_INIT, PH_RUN, PH_TERMINATED, PH_ERROR };
enum { CAUS_PARAMETER, CAUS_INPUT, CAUS_OUTPUT };
/* how a failed instance answers a step: FAIL_ERROR (a non-finite state), FAIL_DISCARD (a model
 * error of a guard; the FMI 2 layer returns fmi2Discard as the Python FMU does) */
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

typedef struct Core Core;
/* the layer's logger: status (CORE_*), the whole message (no format) */
typedef void (*CoreLog)(Core *core, int status, const char *msg);

struct Core {
    State s;
    CoreLog log;
};

#define JAC_ROWS (N_X + N_OUT)  /* d(dx, y) */
#define JAC_COLS (N_X + N_IN)   /* d(x, u) */

void core_log(Core *c, int status, const char *fmt, ...);
/* the log category of a status (the modelDescription's LogCategories) */
const char *core_category(int status);
#define CORE_ERR(c, ...) core_log((c), CORE_ERROR, __VA_ARGS__)
/* Python's repr(float) */
void core_repr(double v, char *out, size_t n);

void core_reset(Core *c);
/* (re)compute the initial state after a change of the parameters: 0 if they are unusable
 * (the core's message logged and kept in s.param_error) */
int core_ensure_parameters(Core *c);
/* the outputs, if stale, from the state and the current inputs: 1 if a guard failed (the
 * core's message logged; the last outputs stay) */
int core_refresh_outputs(Core *c);
/* a Real parameter or input of the table (vr < N_VARS, not Boolean or Integer): CORE_OK or
 * CORE_ERROR with a message naming fname and the variable */
int core_set_real(Core *c, const char *fname, unsigned vr, double value);
/* a Boolean or Integer variable of the table (stored as a double; a parameter is fixed after
 * initialization, an output cannot be set) */
int core_set_discrete(Core *c, const char *fname, unsigned vr, double value);
/* the core's step from t over h: CORE_OK, CORE_DISCARD (a guard: the core's model error; the
 * state stays at t) or CORE_ERROR (not initialized, failed before, bad t or h, non-finite) */
int core_do_step(Core *c, double t, double h);
/* the derivatives at the current time, state and inputs: CORE_OK or CORE_ERROR (logged) */
int core_derivatives(Core *c, const char *fname, double *dx, size_t nx);
int core_set_states(Core *c, const char *fname, const double *x, size_t nx);
int core_get_states(Core *c, const char *fname, double *x, size_t nx);
/* index k of vr in the outputs / inputs of the table, or -1 */
int core_output_index(unsigned vr);
int core_input_index(unsigned vr);
/* sensitivities of the traced J = d(dx, y)/d(x, u) at the current point (blk_jvp: J v,
 * forward mode; the adjoint one column at a time): rows[i] and cols[k] index J; forward: out[i] = sum_k J[rows[i], cols[k]] seed[k]; adjoint:
 * out[k] = sum_i seed[i] J[rows[i], cols[k]].  0 if the parameters are unusable. */
int core_sensitivities(Core *c, const int *rows, size_t nrows, const int *cols, size_t ncols,
                       const double *seed, double *out, int adjoint);

/* FMU state: a copy of State, serialized after an 8-byte magic of the layer */
#define CORE_SERIAL_SIZE (8 + sizeof(State))
State *core_state_save(Core *c, const char *fname, void *existing);
int core_state_serialize(Core *c, const char *fname, const char *magic, const void *state,
                         unsigned char *buf, size_t size);
State *core_state_deserialize(Core *c, const char *fname, const char *magic,
                              const unsigned char *buf, size_t size, void *existing);

#if defined(__GNUC__) && !defined(_WIN32) && !defined(__CYGWIN__)
#pragma GCC visibility pop
#endif

#endif
