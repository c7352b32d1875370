/*
 * fmi3_shim.c - FMI 3.0 Co-Simulation FMUs behind the FMI 2.0 calls of fmi2_host.c.
 *
 * Compiled together with fmi2_host.c (fltrack/toolchains/c_host.py compile_host).  The host
 * keeps one table of FMI 2 function pointers per component; for a component declared with
 * "fmu3" in the plan it fills that table with the functions below, which take the FMI 2
 * arguments and call the FMU's FMI 3 functions:
 *
 *   fmi2Instantiate        -> fmi3InstantiateCoSimulation (no event mode, no early return,
 *                             resource path DIR/resources/, the instantiation token for
 *                             the GUID); fmi3_shim_instantiate, called by the host itself
 *   fmi2SetupExperiment    -> remembered; its start, stop and tolerance go with ...
 *   fmi2EnterInitializationMode -> fmi3EnterInitializationMode(tolerance, start, stop)
 *   fmi2ExitInitializationMode  -> fmi3ExitInitializationMode
 *   fmi2SetReal / fmi2GetReal   -> fmi3SetFloat64 / fmi3GetFloat64
 *   fmi2SetInteger         -> fmi3SetInt32 (the plan writer refuses other integer types)
 *   fmi2SetBoolean         -> fmi3SetBoolean (int -> bool)
 *   fmi2DoStep             -> fmi3DoStep; a request to end the simulation
 *                             (terminateSimulation) is logged as an error: this host runs
 *                             to the plan's stop time or fails
 *   fmi2Terminate, fmi2FreeInstance -> fmi3Terminate, fmi3FreeInstance
 *
 * The FMU's log messages (FMI 3: plain text) reach the host's FMI 2 logger with "%s".
 * Statuses have the same values in both standards (OK 0 ... Fatal 4).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

typedef void *(*Fmi3SymbolFn)(void *ctx, const char *name);

typedef struct {
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3EnterInitializationModeTYPE *enter_init;
    fmi3ExitInitializationModeTYPE *exit_init;
    fmi3TerminateTYPE *terminate;
    fmi3SetFloat64TYPE *set_float64;
    fmi3GetFloat64TYPE *get_float64;
    fmi3SetInt32TYPE *set_int32;
    fmi3SetBooleanTYPE *set_boolean;
    fmi3DoStepTYPE *do_step;
} Fmi3Api;

typedef struct {
    const Fmi3Api *api;
    fmi3Instance inst;
    char *name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    fmi3Boolean tol_defined, stop_defined;
    fmi3Float64 tol, start, stop;
} Fmi3Shim;

/* the FMI 3 name of an FMI 2 function the host names in its messages */
const char *fmi3_shim_name(const char *fmi2_name)
{
    static const char *names[][2] = {
        {"fmi2Instantiate", "fmi3InstantiateCoSimulation"},
        {"fmi2SetupExperiment", "fmi3EnterInitializationMode (start, stop)"},
        {"fmi2EnterInitializationMode", "fmi3EnterInitializationMode"},
        {"fmi2ExitInitializationMode", "fmi3ExitInitializationMode"},
        {"fmi2SetReal", "fmi3SetFloat64"}, {"fmi2GetReal", "fmi3GetFloat64"},
        {"fmi2SetInteger", "fmi3SetInt32"}, {"fmi2SetBoolean", "fmi3SetBoolean"},
        {"fmi2DoStep", "fmi3DoStep"}, {"fmi2Terminate", "fmi3Terminate"},
        {"fmi2FreeInstance", "fmi3FreeInstance"}};
    size_t i;
    for (i = 0; i < sizeof names / sizeof names[0]; i++)
        if (strcmp(names[i][0], fmi2_name) == 0) return names[i][1];
    return fmi2_name;
}

/* dlsym-like lookups return void*; C99 has no cast from it to a function pointer */
#define LOAD3(api, field, name) do { void *p_ = sym(ctx, name); \
    memcpy(&(api)->field, &p_, sizeof p_); } while (0)

/* The FMI 3 functions the host calls, resolved with sym(ctx, name) (which stops the host
 * with a message naming the missing function). */
void *fmi3_shim_load(Fmi3SymbolFn sym, void *ctx)
{
    Fmi3Api *api = calloc(1, sizeof *api);
    if (!api) return NULL;
    LOAD3(api, instantiate, "fmi3InstantiateCoSimulation");
    LOAD3(api, free_instance, "fmi3FreeInstance");
    LOAD3(api, enter_init, "fmi3EnterInitializationMode");
    LOAD3(api, exit_init, "fmi3ExitInitializationMode");
    LOAD3(api, terminate, "fmi3Terminate");
    LOAD3(api, set_float64, "fmi3SetFloat64");
    LOAD3(api, get_float64, "fmi3GetFloat64");
    LOAD3(api, set_int32, "fmi3SetInt32");
    LOAD3(api, set_boolean, "fmi3SetBoolean");
    LOAD3(api, do_step, "fmi3DoStep");
    return api;
}

static void log3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                 fmi3String message)
{
    Fmi3Shim *s = env;
    s->logger(s->env, s->name, (fmi2Status)status, category, "%s", message ? message : "");
}

/* fmi3InstantiateCoSimulation for the FMU unzipped in dir; NULL if it returns NULL. */
fmi2Component fmi3_shim_instantiate(void *api, fmi2String name, fmi2String token,
                                    const char *dir, const fmi2CallbackFunctions *cb,
                                    fmi2Boolean logging_on)
{
    Fmi3Shim *s = calloc(1, sizeof *s);
    size_t n = strlen(dir) + sizeof "/resources/";
    char *resources = malloc(n);
    if (!s || !resources || !(s->name = malloc(strlen(name) + 1))) {
        free(s ? s->name : NULL);
        free(s);
        free(resources);
        return NULL;
    }
    strcpy(s->name, name);
    snprintf(resources, n, "%s/resources/", dir);
    s->api = api;
    s->logger = cb->logger;
    s->env = cb->componentEnvironment;
    s->inst = s->api->instantiate(name, token, resources, fmi3False, logging_on ? fmi3True : fmi3False,
                                  fmi3False, fmi3False, NULL, 0, s, log3, NULL);
    free(resources);
    if (!s->inst) {
        free(s->name);
        free(s);
        return NULL;
    }
    return s;
}

void fmi3_shim_free_instance(fmi2Component c)
{
    Fmi3Shim *s = c;
    s->api->free_instance(s->inst);
    free(s->name);
    free(s);
}

fmi2Status fmi3_shim_setup_experiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop)
{
    Fmi3Shim *s = c;
    s->tol_defined = tol_defined ? fmi3True : fmi3False;
    s->tol = tol;
    s->start = start;
    s->stop_defined = stop_defined ? fmi3True : fmi3False;
    s->stop = stop;
    return fmi2OK;
}

fmi2Status fmi3_shim_enter_init(fmi2Component c)
{
    Fmi3Shim *s = c;
    return (fmi2Status)s->api->enter_init(s->inst, s->tol_defined, s->tol, s->start,
                                          s->stop_defined, s->stop);
}

fmi2Status fmi3_shim_exit_init(fmi2Component c)
{
    Fmi3Shim *s = c;
    return (fmi2Status)s->api->exit_init(s->inst);
}

fmi2Status fmi3_shim_terminate(fmi2Component c)
{
    Fmi3Shim *s = c;
    return (fmi2Status)s->api->terminate(s->inst);
}

fmi2Status fmi3_shim_set_real(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              const fmi2Real value[])
{
    Fmi3Shim *s = c;
    return (fmi2Status)s->api->set_float64(s->inst, vr, n, value, n);
}

fmi2Status fmi3_shim_get_real(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              fmi2Real value[])
{
    Fmi3Shim *s = c;
    return (fmi2Status)s->api->get_float64(s->inst, vr, n, value, n);
}

fmi2Status fmi3_shim_set_integer(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Integer value[])
{
    Fmi3Shim *s = c;
    fmi3Int32 *v = malloc((n ? n : 1) * sizeof *v);
    fmi2Status st;
    size_t i;
    if (!v) return fmi2Error;
    for (i = 0; i < n; i++) v[i] = (fmi3Int32)value[i];
    st = (fmi2Status)s->api->set_int32(s->inst, vr, n, v, n);
    free(v);
    return st;
}

fmi2Status fmi3_shim_set_boolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Boolean value[])
{
    Fmi3Shim *s = c;
    fmi3Boolean *v = malloc((n ? n : 1) * sizeof *v);
    fmi2Status st;
    size_t i;
    if (!v) return fmi2Error;
    for (i = 0; i < n; i++) v[i] = value[i] ? fmi3True : fmi3False;
    st = (fmi2Status)s->api->set_boolean(s->inst, vr, n, v, n);
    free(v);
    return st;
}

fmi2Status fmi3_shim_do_step(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior)
{
    Fmi3Shim *s = c;
    fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
    fmi3Float64 last = t;
    fmi3Status st = s->api->do_step(s->inst, t, h, no_set_prior ? fmi3True : fmi3False, &event,
                                    &terminate, &early, &last);
    if (st <= fmi3Warning && terminate) {
        char msg[160];
        snprintf(msg, sizeof msg, "fmi3DoStep: the FMU asks to end the simulation "
                 "(terminateSimulation) at t = %.17g s; this host runs to the plan's stop time",
                 last);
        s->logger(s->env, s->name, fmi2Error, "fmi2_host", "%s", msg);
    }
    return (fmi2Status)st;
}
