/* fmi2_block.c -- the one FMI 2.0 layer (Model Exchange and Co-Simulation) of fltrack's
 * compiled FMUs, for every block.  Generated per block by fltrack.build.compiled:
 *   block.h    the interface table (value reference = row of the table), the check table,
 *              the guard tables (the run-time checks of the traced functions)
 *   blk_gen.c  the block's core traced with CasADi: blk_init(p) -> x0, blk_checks(p) -> c,
 *              blk_substep(p, x, u, t, h, t0) -> (x1, g), blk_derivatives(p, x, u, t) -> (dx, g),
 *              blk_outputs(p, x, u, t) -> (y, g), blk_jvp(p, x, u, t, v) -> d(dx, y)/d(x, u) v
 *              (g: the values the guards of the function test, in the order of the calls)
 * What does not depend on the FMI version (the calls of the generated functions, the checks,
 * the step, the Jacobian, the FMU state) is block_core.c's, shared with fmi3_block.c.
 * Value references: 0 .. N_VARS-1 the interface table, then the N_X states, then their
 * N_X derivatives (Model Exchange).  Needs libc and libm only. */
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "block_core.h"
#include "guid.h"  /* FMU_GUID: the modelDescription.xml's guid this binary was built with */

#define VR_X N_VARS
#define VR_DX (N_VARS + N_X)
#define N_VR (N_VARS + 2 * N_X)

typedef struct {
    Core core;  /* first: an Instance is its Core */
    fmi2CallbackFunctions cb;
    char name[256];
    int logging;
    fmi2Type type;
} Instance;

static const char SERIAL_MAGIC[8] = {'f', 'l', 't', 'r', 'k', 'C', '2', '1'};

/* ------------------------------------------------------------------ logging */
static void log_fmi2(Core *core, int status, const char *msg)
{
    Instance *c = (Instance *)core;
    if (!c->cb.logger) return;
    if (!c->logging && status == fmi2OK) return;
    c->cb.logger(c->cb.componentEnvironment, c->name, (fmi2Status)status, core_category(status),
                 "%s", msg);
}

#define LOG_ERROR(c, ...) CORE_ERR(&(c)->core, __VA_ARGS__)

/* ------------------------------------------------------------------ life cycle */
/* FMI 2.0 (2.1.6, fmi2Instantiate): fmuResourceLocation is a URI (RFC 3986) of the FMU's
 * resources directory, and an FMU must understand the file scheme: file:///path,
 * file:/path, file://localhost/path or file://host/share, percent-encoded.  These FMUs have
 * no resources directory, so it is never read; NULL and "" are accepted for it (hosts pass
 * them for an FMU without resources).  1 if uri is one of these, 0 otherwise. */
static int resource_uri_ok(const char *uri)
{
    const char *q;
    if (!uri || !*uri) return 1;
    if (strncmp(uri, "file:", 5) != 0) return 0;
    q = uri + 5;
    if (q[0] != '/') return 0;
    for (; *q; q++) {
        if (*q == '%' && !(isxdigit((unsigned char)q[1]) && isxdigit((unsigned char)q[2])))
            return 0;
        if ((unsigned char)*q <= ' ') return 0;  /* no space or control character in a URI */
    }
    return 1;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Instance *c;
    const char *who = instanceName ? instanceName : MODEL_NAME;
    (void)visible;
    if (!functions) return NULL;
    if (!fmuGUID || strcmp(fmuGUID, FMU_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, who, fmi2Error, "logStatusError",
                              "%s: fmi2Instantiate: GUID %s is not this binary's %s (its "
                              "modelDescription.xml is another build's)", MODEL_NAME,
                              fmuGUID ? fmuGUID : "(null)", FMU_GUID);
        return NULL;
    }
    if (!resource_uri_ok(fmuResourceLocation) && functions->logger)
        functions->logger(functions->componentEnvironment, who, fmi2Warning, "logStatusWarning",
                          "%s: fmi2Instantiate: fmuResourceLocation '%s' is not a file URI "
                          "(file:///.../resources); ignored: the FMU has no resources",
                          MODEL_NAME, fmuResourceLocation);
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *functions;
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : MODEL_NAME);
    c->logging = loggingOn ? 1 : 0;
    c->type = fmuType;
    c->core.log = log_fmi2;
    core_reset(&c->core);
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
    c->core.s.start_time = c->core.s.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    c->core.s.phase = PH_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!core_ensure_parameters(&c->core)) {
        c->core.s.phase = PH_ERROR;
        return fmi2Error;
    }
    c->core.s.phase = PH_RUN;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    ((Instance *)comp)->core.s.phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    core_reset(&((Instance *)comp)->core);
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
    int guard_failed;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VR || (vr[i] < N_VARS && (VAR_BOOLEAN[vr[i]] || VAR_INTEGER[vr[i]]))) {
            bad_vr(c, "fmi2GetReal", vr[i]);
            return fmi2Error;
        }
        if (vr[i] >= VR_DX) need_dx = 1;
    }
    guard_failed = core_refresh_outputs(&c->core);
    if (need_dx) {
        if (fmi2GetDerivatives(comp, dx, N_X) != fmi2OK) return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        fmi2ValueReference r = vr[i];
        if (r < N_VARS) value[i] = c->core.s.v[r];
        else if (r < VR_DX) value[i] = c->core.s.x[r - VR_X];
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
    for (i = 0; i < nvr; i++)
        if (core_set_real(&c->core, "fmi2SetReal", vr[i], value[i]) != CORE_OK) status = fmi2Error;
    return status;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARS || !VAR_INTEGER[vr[i]]) { bad_vr(c, "fmi2GetInteger", vr[i]); return fmi2Error; }
        value[i] = (fmi2Integer)c->core.s.v[vr[i]];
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
        value[i] = c->core.s.v[vr[i]] != 0.0 ? fmi2True : fmi2False;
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

/* the Integer and Boolean variables are parameters (stored as doubles, inputs of the traced
 * code): one of them, checked against its type (is_type: VAR_INTEGER or VAR_BOOLEAN) */
static fmi2Status set_discrete(Instance *c, const char *fname, const int *is_type,
                               fmi2ValueReference r, double value)
{
    if (r >= N_VARS || !is_type[r] || VAR_CAUSALITY[r] != CAUS_PARAMETER) {
        bad_vr(c, fname, r);
        return fmi2Error;
    }
    return core_set_discrete(&c->core, fname, r, value) == CORE_OK ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    size_t i;
    fmi2Status status = fmi2OK;
    for (i = 0; i < nvr; i++)
        if (set_discrete((Instance *)comp, "fmi2SetInteger", VAR_INTEGER, vr[i],
                         (double)value[i]) != fmi2OK) status = fmi2Error;
    return status;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    size_t i;
    fmi2Status status = fmi2OK;
    for (i = 0; i < nvr; i++)
        if (set_discrete((Instance *)comp, "fmi2SetBoolean", VAR_BOOLEAN, vr[i],
                         value[i] ? 1.0 : 0.0) != fmi2OK) status = fmi2Error;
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
    State *s = core_state_save(&((Instance *)comp)->core, "fmi2GetFMUstate", *FMUstate);
    if (!s) return fmi2Error;
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    Instance *c = (Instance *)comp;
    if (!FMUstate) { LOG_ERROR(c, "%s: fmi2SetFMUstate: no state", MODEL_NAME); return fmi2Error; }
    memcpy(&c->core.s, FMUstate, sizeof(State));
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
    *size = CORE_SERIAL_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size)
{
    return (fmi2Status)core_state_serialize(&((Instance *)comp)->core, "fmi2SerializeFMUstate",
                                            SERIAL_MAGIC, FMUstate,
                                            (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate)
{
    State *s = core_state_deserialize(&((Instance *)comp)->core, "fmi2DeSerializeFMUstate",
                                      SERIAL_MAGIC, (const unsigned char *)serializedState, size,
                                      *FMUstate);
    if (!s) return fmi2Error;
    *FMUstate = s;
    return fmi2OK;
}

/* d(unknown)/d(known) . dvKnown from the traced Jacobian d(dx, y)/d(x, u): unknowns are
 * derivatives or outputs, knowns states or inputs (at the current time, states, inputs) */
static int jac_row(fmi2ValueReference vr)
{
    int k;
    if (vr >= VR_DX && vr < N_VR) return (int)(vr - VR_DX);
    k = core_output_index(vr);
    return k < 0 ? -1 : N_X + k;
}

static int jac_col(fmi2ValueReference vr)
{
    int k;
    if (vr >= VR_X && vr < VR_DX) return (int)(vr - VR_X);
    k = core_input_index(vr);
    return k < 0 ? -1 : N_X + k;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    Instance *c = (Instance *)comp;
    static const char *fname = "fmi2GetDirectionalDerivative";
    int rows[JAC_ROWS], cols[JAC_COLS];
    size_t i, k;
    if (nUnknown > JAC_ROWS || nKnown > JAC_COLS) {
        LOG_ERROR(c, "%s: %s: %lu unknowns and %lu knowns, at most %d and %d", MODEL_NAME, fname,
                  (unsigned long)nUnknown, (unsigned long)nKnown, JAC_ROWS, JAC_COLS);
        return fmi2Error;
    }
    for (i = 0; i < nUnknown; i++)
        if ((rows[i] = jac_row(vUnknown_ref[i])) < 0) {
            LOG_ERROR(c, "%s: %s: value reference %u is not a derivative or an output", MODEL_NAME,
                      fname, (unsigned)vUnknown_ref[i]);
            return fmi2Error;
        }
    for (k = 0; k < nKnown; k++)
        if ((cols[k] = jac_col(vKnown_ref[k])) < 0) {
            LOG_ERROR(c, "%s: %s: value reference %u is not a state or an input", MODEL_NAME,
                      fname, (unsigned)vKnown_ref[k]);
            return fmi2Error;
        }
    return core_sensitivities(&c->core, rows, nUnknown, cols, nKnown, dvKnown, dvUnknown, 0)
           ? fmi2OK : fmi2Error;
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
    c->core.s.time = time;
    c->core.s.outputs_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    return (fmi2Status)core_set_states(&((Instance *)comp)->core, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    return (fmi2Status)core_get_states(&((Instance *)comp)->core, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx)
{
    return (fmi2Status)core_derivatives(&((Instance *)comp)->core, "fmi2GetDerivatives",
                                        derivatives, nx);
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
    (void)noSetFMUStatePriorToCurrentPoint;
    /* a guard's model error: fmi2Discard, as the Python FMU (terminated: fmi2GetBooleanStatus) */
    return (fmi2Status)core_do_step(&((Instance *)comp)->core, currentCommunicationPoint,
                                    communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component comp) { (void)comp; return fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    (void)comp; (void)s; *value = fmi2OK; return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *c = (Instance *)comp;
    if (s == fmi2LastSuccessfulTime) { *value = c->core.s.time; return fmi2OK; }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)comp; (void)s; (void)value; return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *c = (Instance *)comp;
    if (s == fmi2Terminated) {
        *value = c->core.s.failed == FAIL_DISCARD ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    (void)comp; (void)s; (void)value; return fmi2Discard;
}
