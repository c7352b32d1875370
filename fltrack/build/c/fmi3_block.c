/* fmi3_block.c -- the one FMI 3.0 layer (Model Exchange and Co-Simulation) of fltrack's
 * compiled FMUs, for every block: the FMI 3 functions on block_core.c (shared with the FMI 2
 * layer, fmi2_block.c), which calls the block's generated functions (blk_gen.c) with its
 * tables (block.h).  Value references as in the Python FMI 3 FMU (fltrack/build/fmi3.py):
 *   0 .. N_VARS-1                 the interface table
 *   N_VARS                        time (the independent variable)
 *   N_VARS+1 .. N_VARS+N_X        the continuous states x.*
 *   N_VARS+N_X+1 .. N_VARS+2 N_X  their derivatives der(x.*)
 * Messages are the Python FMI 3 FMU's where it has one (type errors of get/set name the FMI 3
 * types); they go to logMessage only with loggingOn (FMI 3.0).  No events: no event
 * indicators, no time events, fmi3UpdateDiscreteStates asks for nothing (or for termination
 * when the instance cannot go on).  Needs libc and libm only. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "block_core.h"
#include "guid.h"  /* FMU_GUID: the modelDescription.xml's instantiationToken of this binary */

#define VR_TIME N_VARS
#define VR_X (N_VARS + 1)
#define VR_DX (N_VARS + 1 + N_X)
#define N_VR (N_VARS + 1 + 2 * N_X)

typedef struct {
    Core core;  /* first: an Instance is its Core */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logMessage;
    char name[256];
    int logging;
    int model_exchange;
} Instance;

static const char SERIAL_MAGIC[8] = {'f', 'l', 't', 'r', 'k', 'C', '3', '1'};

/* ------------------------------------------------------------------ logging */
static void log_fmi3(Core *core, int status, const char *msg)
{
    Instance *c = (Instance *)core;
    /* FMI 3.0: with loggingOn = false the FMU does not call logMessage */
    if (!c->logMessage || !c->logging) return;
    c->logMessage(c->env, (fmi3Status)status, core_category(status), msg);
}

#define LOG_ERROR(c, ...) CORE_ERR(&(c)->core, __VA_ARGS__)

/* a message of the core without the model name it starts with */
static const char *unprefixed(const char *msg)
{
    size_t n = strlen(MODEL_NAME);
    return strncmp(msg, MODEL_NAME, n) == 0 && msg[n] == ':' && msg[n + 1] == ' ' ? msg + n + 2 : msg;
}

/* ------------------------------------------------------------------ value references */
static const char *var_type(fmi3ValueReference vr)
{
    if (vr >= N_VARS) return "Float64";
    return VAR_BOOLEAN[vr] ? "Boolean" : VAR_INTEGER[vr] ? "Int32" : "Float64";
}

static void var_label(fmi3ValueReference vr, char *out, size_t n)
{
    if (vr < N_VARS) snprintf(out, n, "%s", VAR_NAMES[vr]);
    else if (vr == VR_TIME) snprintf(out, n, "time");
    else if (vr < VR_DX) snprintf(out, n, "%s", STATE_NAMES[vr - VR_X]);
    else snprintf(out, n, "der(%s)", STATE_NAMES[vr - VR_DX]);
}

/* 0 if every vr is a variable of type want, else 1 with the Python FMI 3 FMU's message */
static int check_types(Instance *c, const char *fname, const fmi3ValueReference vr[], size_t nvr,
                       size_t nValues, const char *want)
{
    size_t i;
    char label[256];
    if (nValues != nvr) {
        LOG_ERROR(c, "%s: %s: %lu values for %lu value references (scalar variables only)",
                  MODEL_NAME, fname, (unsigned long)nValues, (unsigned long)nvr);
        return 1;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VR) {
            LOG_ERROR(c, "%s: %s: unknown value reference %u", MODEL_NAME, fname, (unsigned)vr[i]);
            return 1;
        }
        if (strcmp(var_type(vr[i]), want) != 0) {
            var_label(vr[i], label, sizeof label);
            LOG_ERROR(c, "%s: %s: '%s' (value reference %u) is of type %s, not %s", MODEL_NAME,
                      fname, label, (unsigned)vr[i], var_type(vr[i]), want);
            return 1;
        }
    }
    return 0;
}

/* ------------------------------------------------------------------ life cycle */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    (void)nCategories; (void)categories;
    ((Instance *)instance)->logging = loggingOn ? 1 : 0;
    return fmi3OK;
}

/* FMI 3.0: instantiationToken must be the modelDescription.xml's (else NULL and a message,
 * to logMessage with loggingOn as every message of this layer); resourcePath is a native path
 * of the resources directory or NULL -- these FMUs have no resources, so it is never read. */
static Instance *instantiate(fmi3String instanceName, fmi3String token, fmi3Boolean loggingOn,
                             fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage,
                             int model_exchange)
{
    Instance *c;
    if (!token || strcmp(token, FMU_GUID) != 0) {
        char msg[512];
        snprintf(msg, sizeof msg, "%s: %s: instantiationToken %s is not this binary's %s (its "
                 "modelDescription.xml is another build's)", MODEL_NAME,
                 model_exchange ? "fmi3InstantiateModelExchange" : "fmi3InstantiateCoSimulation",
                 token ? token : "(null)", FMU_GUID);
        if (logMessage && loggingOn) logMessage(env, fmi3Error, "logStatusError", msg);
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->env = env;
    c->logMessage = logMessage;
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : MODEL_NAME);
    c->logging = loggingOn ? 1 : 0;
    c->model_exchange = model_exchange;
    c->core.log = log_fmi3;
    core_reset(&c->core);
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)resourcePath; (void)visible;
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, 1);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed) {  /* hasEventMode="false": the FMU has no events to handle */
        if (logMessage && loggingOn)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       MODEL_NAME ": fmi3InstantiateCoSimulation: eventModeUsed is not supported "
                       "(hasEventMode=\"false\")");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, 0);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage && loggingOn)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   MODEL_NAME ": the FMU has no Scheduled Execution interface");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Instance *c = (Instance *)instance;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    c->core.s.start_time = c->core.s.time = startTime;
    c->core.s.outputs_stale = 1;
    c->core.s.phase = PH_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (!core_ensure_parameters(&c->core)) {
        c->core.s.phase = PH_ERROR;
        return fmi3Error;
    }
    c->core.s.phase = PH_RUN;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3EnterStepMode(fmi3Instance instance) { (void)instance; return fmi3OK; }

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    ((Instance *)instance)->core.s.phase = PH_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    core_reset(&((Instance *)instance)->core);
    return fmi3OK;
}

static fmi3Status unsupported(fmi3Instance instance, const char *fname, const char *why)
{
    LOG_ERROR((Instance *)instance, "%s: %s: %s", MODEL_NAME, fname, why);
    return fmi3Error;
}

/* ------------------------------------------------------------------ Float64 */
fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    double dx[N_X];
    size_t i;
    int need_dx = 0, guard_failed;
    if (check_types(c, "fmi3GetFloat64", vr, nvr, nValues, "Float64")) return fmi3Error;
    for (i = 0; i < nvr; i++) if (vr[i] >= VR_DX) need_dx = 1;
    guard_failed = core_refresh_outputs(&c->core);
    if (need_dx && core_derivatives(&c->core, "fmi3GetFloat64", dx, N_X) != CORE_OK) return fmi3Error;
    for (i = 0; i < nvr; i++) {
        fmi3ValueReference r = vr[i];
        if (r < N_VARS) values[i] = c->core.s.v[r];
        else if (r == VR_TIME) values[i] = c->core.s.time;
        else if (r < VR_DX) values[i] = c->core.s.x[r - VR_X];
        else values[i] = dx[r - VR_DX];
    }
    return guard_failed ? fmi3Error : fmi3OK;  /* the last outputs, the core's message logged */
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t i;
    fmi3Status status = fmi3OK;
    if (check_types(c, "fmi3SetFloat64", vr, nvr, nValues, "Float64")) return fmi3Error;
    for (i = 0; i < nvr; i++) {
        fmi3ValueReference r = vr[i];
        if (r >= N_VARS) {
            char label[256];
            var_label(r, label, sizeof label);
            LOG_ERROR(c, "%s: fmi3SetFloat64: '%s' %s", MODEL_NAME, label,
                      r == VR_TIME ? "is the independent variable: set it with fmi3SetTime"
                      : r < VR_DX ? "is a continuous state: set it with fmi3SetContinuousStates"
                      : "is a state derivative and cannot be set");
            status = fmi3Error;
        } else if (core_set_real(&c->core, "fmi3SetFloat64", r, values[i]) != CORE_OK) {
            status = fmi3Error;
        }
    }
    return status;
}

/* ------------------------------------------------------------------ Int32, Boolean */
/* the table's Integer and Boolean variables, stored as doubles (v: the stored value, w: the
 * value set) */
#define GET_DISCRETE(fname, type, ctype, value_of)                                            \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,       \
                     ctype values[], size_t nValues)                                         \
    {                                                                                        \
        Instance *c = (Instance *)instance;                                                  \
        size_t i;                                                                            \
        if (check_types(c, #fname, vr, nvr, nValues, type)) return fmi3Error;                \
        for (i = 0; i < nvr; i++) {                                                          \
            double v = c->core.s.v[vr[i]];                                                   \
            values[i] = value_of;                                                            \
        }                                                                                    \
        return fmi3OK;                                                                       \
    }
#define SET_DISCRETE(fname, type, ctype, as_double)                                           \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,       \
                     const ctype values[], size_t nValues)                                   \
    {                                                                                        \
        Instance *c = (Instance *)instance;                                                  \
        size_t i;                                                                            \
        fmi3Status status = fmi3OK;                                                          \
        if (check_types(c, #fname, vr, nvr, nValues, type)) return fmi3Error;                \
        for (i = 0; i < nvr; i++) {                                                          \
            ctype w = values[i];                                                             \
            if (core_set_discrete(&c->core, #fname, vr[i], as_double) != CORE_OK)            \
                status = fmi3Error;                                                          \
        }                                                                                    \
        return status;                                                                       \
    }

GET_DISCRETE(fmi3GetInt32, "Int32", fmi3Int32, (fmi3Int32)v)
SET_DISCRETE(fmi3SetInt32, "Int32", fmi3Int32, (double)w)
GET_DISCRETE(fmi3GetBoolean, "Boolean", fmi3Boolean, v != 0.0 ? fmi3True : fmi3False)
SET_DISCRETE(fmi3SetBoolean, "Boolean", fmi3Boolean, w ? 1.0 : 0.0)

/* ------------------------------------------------------------------ the types no variable has */
/* no variable has the type: nothing to get or set (nvr = 0), else the Python FMU's message */
#define NO_VARIABLES(fname, type, ctype, constness)                                          \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,       \
                     constness ctype values[], size_t nValues)                               \
    {                                                                                        \
        (void)values;                                                                        \
        return check_types((Instance *)instance, #fname, vr, nvr, nValues, type) ? fmi3Error \
                                                                                 : fmi3OK;   \
    }

NO_VARIABLES(fmi3GetFloat32, "Float32", fmi3Float32, )
NO_VARIABLES(fmi3SetFloat32, "Float32", fmi3Float32, const)
NO_VARIABLES(fmi3GetInt8, "Int8", fmi3Int8, )
NO_VARIABLES(fmi3SetInt8, "Int8", fmi3Int8, const)
NO_VARIABLES(fmi3GetUInt8, "UInt8", fmi3UInt8, )
NO_VARIABLES(fmi3SetUInt8, "UInt8", fmi3UInt8, const)
NO_VARIABLES(fmi3GetInt16, "Int16", fmi3Int16, )
NO_VARIABLES(fmi3SetInt16, "Int16", fmi3Int16, const)
NO_VARIABLES(fmi3GetUInt16, "UInt16", fmi3UInt16, )
NO_VARIABLES(fmi3SetUInt16, "UInt16", fmi3UInt16, const)
NO_VARIABLES(fmi3GetUInt32, "UInt32", fmi3UInt32, )
NO_VARIABLES(fmi3SetUInt32, "UInt32", fmi3UInt32, const)
NO_VARIABLES(fmi3GetInt64, "Int64", fmi3Int64, )
NO_VARIABLES(fmi3SetInt64, "Int64", fmi3Int64, const)
NO_VARIABLES(fmi3GetUInt64, "UInt64", fmi3UInt64, )
NO_VARIABLES(fmi3SetUInt64, "UInt64", fmi3UInt64, const)
NO_VARIABLES(fmi3GetString, "String", fmi3String, )
NO_VARIABLES(fmi3SetString, "String", fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values;
    return check_types((Instance *)instance, "fmi3GetBinary", vr, nvr, nValues, "Binary")
           ? fmi3Error : fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values;
    return check_types((Instance *)instance, "fmi3SetBinary", vr, nvr, nValues, "Binary")
           ? fmi3Error : fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    (void)values;
    return check_types((Instance *)instance, "fmi3GetClock", vr, nvr, nvr, "Clock") ? fmi3Error : fmi3OK;
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    (void)values;
    return check_types((Instance *)instance, "fmi3SetClock", vr, nvr, nvr, "Clock") ? fmi3Error : fmi3OK;
}

/* a function of a capability the FMU does not declare: fmi3Error and a message (the
 * prototype is fmi3Functions.h's; the parameters are unused) */
#define UNSUPPORTED(fname, why, params) \
    fmi3Status fname params { return unsupported(instance, #fname, why); }
#define NO_CLOCKS "the FMU has no clocks"
#define NO_DEPENDENCIES "providesPerElementDependencies is false (see ModelStructure)"

UNSUPPORTED(fmi3GetIntervalDecimal, NO_CLOCKS,
            (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
             fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]))
UNSUPPORTED(fmi3GetIntervalFraction, NO_CLOCKS,
            (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
             fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]))
UNSUPPORTED(fmi3GetShiftDecimal, NO_CLOCKS,
            (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]))
UNSUPPORTED(fmi3GetShiftFraction, NO_CLOCKS,
            (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
             fmi3UInt64 counters[], fmi3UInt64 resolutions[]))
UNSUPPORTED(fmi3SetIntervalDecimal, NO_CLOCKS,
            (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
             const fmi3Float64 intervals[]))
UNSUPPORTED(fmi3SetIntervalFraction, NO_CLOCKS,
            (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
             const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]))
UNSUPPORTED(fmi3SetShiftDecimal, NO_CLOCKS,
            (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
             const fmi3Float64 shifts[]))
UNSUPPORTED(fmi3SetShiftFraction, NO_CLOCKS,
            (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
             const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]))
UNSUPPORTED(fmi3ActivateModelPartition, NO_CLOCKS,
            (fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime))
UNSUPPORTED(fmi3EvaluateDiscreteStates, "providesEvaluateDiscreteStates is false",
            (fmi3Instance instance))
UNSUPPORTED(fmi3GetNumberOfVariableDependencies, NO_DEPENDENCIES,
            (fmi3Instance instance, fmi3ValueReference valueReference, size_t *nDependencies))
UNSUPPORTED(fmi3GetVariableDependencies, NO_DEPENDENCIES,
            (fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
             fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
             fmi3DependencyKind dependencyKinds[], size_t nDependencies))
UNSUPPORTED(fmi3GetOutputDerivatives, "maxOutputDerivativeOrder is 0",
            (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
             const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues))
UNSUPPORTED(fmi3EnterConfigurationMode, "the FMU has no structural parameters",
            (fmi3Instance instance))
UNSUPPORTED(fmi3ExitConfigurationMode, "the FMU has no structural parameters",
            (fmi3Instance instance))

/* ------------------------------------------------------------------ FMU state */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    State *s = core_state_save(&((Instance *)instance)->core, "fmi3GetFMUState", *FMUState);
    if (!s) return fmi3Error;
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    Instance *c = (Instance *)instance;
    if (!FMUState) { LOG_ERROR(c, "%s: fmi3SetFMUState: no state", MODEL_NAME); return fmi3Error; }
    memcpy(&c->core.s, FMUState, sizeof(State));
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    (void)instance;
    if (FMUState && *FMUState) { free(*FMUState); *FMUState = NULL; }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)instance; (void)FMUState;
    *size = CORE_SERIAL_SIZE;
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size)
{
    return (fmi3Status)core_state_serialize(&((Instance *)instance)->core, "fmi3SerializeFMUState",
                                            SERIAL_MAGIC, FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState)
{
    State *s = core_state_deserialize(&((Instance *)instance)->core, "fmi3DeserializeFMUState",
                                      SERIAL_MAGIC, serializedState, size, *FMUState);
    if (!s) return fmi3Error;
    *FMUState = s;
    return fmi3OK;
}

/* ------------------------------------------------------------------ derivatives of the model */
/* rows/cols of the traced Jacobian d(dx, y)/d(x, u): unknowns are derivatives or outputs,
 * knowns states or inputs */
static int jac_row(fmi3ValueReference vr)
{
    int k;
    if (vr >= VR_DX && vr < N_VR) return (int)(vr - VR_DX);
    k = core_output_index(vr);
    return k < 0 ? -1 : N_X + k;
}

static int jac_col(fmi3ValueReference vr)
{
    int k;
    if (vr >= VR_X && vr < VR_DX) return (int)(vr - VR_X);
    k = core_input_index(vr);
    return k < 0 ? -1 : N_X + k;
}

static fmi3Status sensitivities(Instance *c, const char *fname, const fmi3ValueReference unknowns[],
                                size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                size_t nSensitivity, int adjoint)
{
    int rows[JAC_ROWS], cols[JAC_COLS];
    size_t i, k;
    if (nUnknowns > JAC_ROWS || nKnowns > JAC_COLS) {
        LOG_ERROR(c, "%s: %s: %lu unknowns and %lu knowns, at most %d and %d", MODEL_NAME, fname,
                  (unsigned long)nUnknowns, (unsigned long)nKnowns, JAC_ROWS, JAC_COLS);
        return fmi3Error;
    }
    if (nSeed != (adjoint ? nUnknowns : nKnowns) || nSensitivity != (adjoint ? nKnowns : nUnknowns)) {
        LOG_ERROR(c, "%s: %s: %lu seeds and %lu sensitivities for %lu unknowns and %lu knowns",
                  MODEL_NAME, fname, (unsigned long)nSeed, (unsigned long)nSensitivity,
                  (unsigned long)nUnknowns, (unsigned long)nKnowns);
        return fmi3Error;
    }
    for (i = 0; i < nUnknowns; i++)
        if ((rows[i] = jac_row(unknowns[i])) < 0) {
            LOG_ERROR(c, "%s: %s: value reference %u is not a state derivative or an output",
                      MODEL_NAME, fname, (unsigned)unknowns[i]);
            return fmi3Error;
        }
    for (k = 0; k < nKnowns; k++)
        if ((cols[k] = jac_col(knowns[k])) < 0) {
            LOG_ERROR(c, "%s: %s: value reference %u is not a continuous state or an input",
                      MODEL_NAME, fname, (unsigned)knowns[k]);
            return fmi3Error;
        }
    return core_sensitivities(&c->core, rows, nUnknowns, cols, nKnowns, seed, sensitivity, adjoint)
           ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    return sensitivities((Instance *)instance, "fmi3GetDirectionalDerivative", unknowns, nUnknowns,
                         knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity, 0);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    return sensitivities((Instance *)instance, "fmi3GetAdjointDerivative", unknowns, nUnknowns,
                         knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity, 1);
}

/* ------------------------------------------------------------------ Model Exchange */
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    /* no events: nothing to update; termination asked for (as the Python FMI 3 FMU) when the
     * parameters are unusable or a step failed */
    Instance *c = (Instance *)instance;
    const char *why = NULL;
    if (!core_ensure_parameters(&c->core)) why = c->core.s.param_error;
    else if (c->core.s.failed) why = c->core.s.failure;
    if (why)
        LOG_ERROR(c, "%s: requesting termination: %s", MODEL_NAME, unprefixed(why));
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = why ? fmi3True : fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)instance; (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    Instance *c = (Instance *)instance;
    if (c->core.s.phase == PH_INSTANTIATED || c->core.s.phase == PH_INIT)
        c->core.s.start_time = time;  /* the initial state computed at exit starts here */
    c->core.s.time = time;
    c->core.s.outputs_stale = 1;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx)
{
    /* a non-finite state is refused with the Python FMI 3 FMU's message (the state is kept) */
    Instance *c = (Instance *)instance;
    char bad[MSG_LEN / 2], num[64];
    size_t used = 0, k;
    int nbad = 0;
    bad[0] = 0;
    for (k = 0; k < nx && k < (size_t)N_X; k++)
        if (!isfinite(x[k])) {
            if (++nbad <= 4) {
                core_repr(x[k], num, sizeof num);
                used += (size_t)snprintf(bad + used, sizeof bad - used, "%s%s = %s",
                                         nbad > 1 ? ", " : "", STATE_NAMES[k], num);
                if (used >= sizeof bad) used = sizeof bad - 1;
            }
        }
    if (nbad && nx == N_X) {
        LOG_ERROR(c, "%s: fmi3SetContinuousStates: state %s%s is not finite (at t = %.6g s)",
                  MODEL_NAME, bad, nbad > 4 ? " ..." : "", c->core.s.time);
        return fmi3Error;
    }
    return (fmi3Status)core_set_states(&c->core, "fmi3SetContinuousStates", x, nx);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx)
{
    return (fmi3Status)core_get_states(&((Instance *)instance)->core, "fmi3GetContinuousStates", x, nx);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nx)
{
    Instance *c = (Instance *)instance;
    if (nx == N_X && !c->core.s.params_dirty && !c->core.s.params_ok) {
        LOG_ERROR(c, "%s: cannot evaluate the derivatives: %s", MODEL_NAME,
                  unprefixed(c->core.s.param_error));
        return fmi3Error;
    }
    return (fmi3Status)core_derivatives(&c->core, "fmi3GetContinuousStateDerivatives", derivatives, nx);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t ni)
{
    (void)eventIndicators;
    if (ni == 0) return fmi3OK;
    LOG_ERROR((Instance *)instance, "%s: fmi3GetEventIndicators: %lu asked for, the FMU has none",
              MODEL_NAME, (unsigned long)ni);
    return fmi3Error;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nx)
{
    size_t k;
    (void)instance;
    for (k = 0; k < nx; k++) nominals[k] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)instance;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)instance;
    *nContinuousStates = N_X;
    return fmi3OK;
}

/* ------------------------------------------------------------------ Co-Simulation */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    /* as the Python FMI 3 FMU: any failure (a guard's model error included) is fmi3Error with
     * terminateSimulation = true; the state stays at the step's start */
    Instance *c = (Instance *)instance;
    int st;
    (void)noSetFMUStatePriorToCurrentPoint;
    st = core_do_step(&c->core, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (terminateSimulation) *terminateSimulation = st == CORE_OK ? fmi3False : fmi3True;
    if (lastSuccessfulTime) *lastSuccessfulTime = c->core.s.time;
    return st == CORE_OK ? fmi3OK : fmi3Error;
}
