/*
 * The FMI 2.0 plumbing of the hand-written armcosim C FMUs (TwoLinkArmC, EllipseTrajectoryC,
 * AdaptiveComputedTorqueC), written once: instance, logging, life cycle, get/set dispatch,
 * FMU state and its serialisation, co-simulation, and (when asked for) model exchange.
 *
 * A model file defines, before including this header:
 *   MODEL_NAME, STATE_MAGIC, STATE_VERSION (and MODEL_GUID, from model_guid.h)
 *   typedef struct { ...; double time; int mode; } ModelData;   -- plain data, the FMU state
 *   typedef struct { ... } ModelCache;   -- derived values, not part of the FMU state
 *   MODEL_HAS_INTEGERS, MODEL_HAS_BOOLEANS  -- defined if it has variables of that type
 *                                             (otherwise get/set of that type is an error)
 *   MODEL_EXCHANGE_STATES n                 -- defined if it also offers model exchange,
 *                                             with n continuous states
 * and implements, after it:
 *   static void model_defaults(ModelData *d);
 *   static void model_changed(Inst *a);       -- drops the cache (after setup, init, step, state
 *                                                restore; model_set_* drop what they must)
 *   static fmi2Status model_exit_init(Inst *a);
 *   static fmi2Status model_do_step(Inst *a, double t, double h);   -- co-simulation
 *   static fmi2Status model_get_real / model_set_real (Inst *, vr[], n, value[]);
 *   static fmi2Status model_get_integer / model_set_integer     (with MODEL_HAS_INTEGERS)
 *   static fmi2Status model_get_boolean / model_set_boolean     (with MODEL_HAS_BOOLEANS)
 *   with MODEL_EXCHANGE_STATES:
 *   static void model_get_states(const Inst *a, double x[]);       -- any mode
 *   static void model_set_states(Inst *a, const double x[]);       -- after initialisation
 *   static fmi2Status model_derivatives(Inst *a, double dx[]);
 *   static fmi2Status model_event(Inst *a);   -- at an event and a completed integrator step
 * (model exchange here has no event indicators and no time events).
 *
 * The FMU state is the whole ModelData (no pointers): get/set copy it; serialisation writes
 * a header (magic, version, size) and the struct bytes (same machine architecture only).
 */
#ifndef ARMCOSIM_FMI2_COMMON_H
#define ARMCOSIM_FMI2_COMMON_H

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef enum { MODE_INSTANTIATED, MODE_INIT, MODE_STEP, MODE_TERMINATED, MODE_ERROR } Mode;

typedef struct {
    ModelData d;
    ModelCache cache;
    char *instance_name;
    const fmi2CallbackFunctions *cb;
    fmi2Boolean logging_on;
    fmi2Type type;
} Inst;

static void model_defaults(ModelData *d);
static void model_changed(Inst *a);
static fmi2Status model_exit_init(Inst *a);
static fmi2Status model_do_step(Inst *a, double t, double h);
static fmi2Status model_get_real(Inst *a, const fmi2ValueReference vr[], size_t n, fmi2Real v[]);
static fmi2Status model_set_real(Inst *a, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]);
#ifdef MODEL_HAS_INTEGERS
static fmi2Status model_get_integer(Inst *a, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]);
static fmi2Status model_set_integer(Inst *a, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]);
#endif
#ifdef MODEL_HAS_BOOLEANS
static fmi2Status model_get_boolean(Inst *a, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]);
static fmi2Status model_set_boolean(Inst *a, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]);
#endif
#ifdef MODEL_EXCHANGE_STATES
static void model_get_states(const Inst *a, double x[]);
static void model_set_states(Inst *a, const double x[]);
static fmi2Status model_derivatives(Inst *a, double dx[]);
static fmi2Status model_event(Inst *a);
#endif

static int in_init(const Inst *a) { return a->d.mode == MODE_INSTANTIATED || a->d.mode == MODE_INIT; }

/* ------------------------------------------------------------------ logging */
static void log_msg(const Inst *a, fmi2Status status, const char *category, const char *fmt, ...)
{
    char buf[1024], esc[2048];
    size_t i, j;
    va_list ap;
    if (!a || !a->cb || !a->cb->logger) return;
    if (status == fmi2OK && !a->logging_on) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    /* '%' doubled: hosts that printf the message and hosts that print it as is both show it right */
    for (i = 0, j = 0; buf[i] && j + 2 < sizeof esc; i++) {
        if (buf[i] == '%') esc[j++] = '%';
        esc[j++] = buf[i];
    }
    esc[j] = '\0';
    a->cb->logger(a->cb->componentEnvironment, a->instance_name, status, category, esc);
}

static fmi2Status fail(Inst *a, fmi2Status status, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_msg(a, status, status == fmi2Discard ? "logStatusDiscard" : "logStatusError", "%s", buf);
    return status;
}

static fmi2Status bad_vr(Inst *a, const char *fn, fmi2ValueReference vr, const char *what)
{
    return fail(a, fmi2Error, MODEL_NAME ": %s: value reference %u is not %s", fn, (unsigned)vr, what);
}

/* get/set of a type the model has no variables of: nothing to do for none, else an error */
#define NO_VARIABLES(hook, ValueType, fn, type)                                                   \
    static fmi2Status hook(Inst *a, const fmi2ValueReference vr[], size_t nvr, ValueType value[]) \
    {                                                                                             \
        (void)value;                                                                              \
        if (nvr == 0) return fmi2OK;                                                              \
        return fail(a, fmi2Error, MODEL_NAME ": " fn ": %u: there are no " type " variables",     \
                    (unsigned)vr[0]);                                                             \
    }
#ifndef MODEL_HAS_INTEGERS
NO_VARIABLES(model_get_integer, fmi2Integer, "fmi2GetInteger", "Integer")
NO_VARIABLES(model_set_integer, const fmi2Integer, "fmi2SetInteger", "Integer")
#endif
#ifndef MODEL_HAS_BOOLEANS
NO_VARIABLES(model_get_boolean, fmi2Boolean, "fmi2GetBoolean", "Boolean")
NO_VARIABLES(model_set_boolean, const fmi2Boolean, "fmi2SetBoolean", "Boolean")
#endif
NO_VARIABLES(model_get_string, fmi2String, "fmi2GetString", "String")
NO_VARIABLES(model_set_string, const fmi2String, "fmi2SetString", "String")

/* ------------------------------------------------------------------ FMI: common */
/* the instance as instantiated: defaults, no cache */
static void start_over(Inst *a)
{
    model_defaults(&a->d);
    a->d.mode = MODE_INSTANTIATED;
    model_changed(a);
}

static fmi2Status set_mode(fmi2Component c, Mode mode)
{
    if (!c) return fmi2Error;
    ((Inst *)c)->d.mode = mode;
    return fmi2OK;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)nCategories; (void)categories;
    if (!c) return fmi2Error;
    ((Inst *)c)->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Inst *a;
    Inst probe;
    (void)fmuResourceLocation; (void)visible;
    memset(&probe, 0, sizeof probe);
    probe.cb = functions;
    probe.instance_name = (char *)(instanceName ? instanceName : "?");
#ifdef MODEL_EXCHANGE_STATES
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        fail(&probe, fmi2Error, MODEL_NAME ": unknown fmuType %d", (int)fmuType);
        return NULL;
    }
#else
    if (fmuType != fmi2CoSimulation) {
        fail(&probe, fmi2Error, MODEL_NAME ": only co-simulation is supported (fmuType = %d)", (int)fmuType);
        return NULL;
    }
#endif
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        fail(&probe, fmi2Error, MODEL_NAME ": GUID mismatch: expected %s, got %s", MODEL_GUID,
             fmuGUID ? fmuGUID : "(null)");
        return NULL;
    }
    a = (Inst *)calloc(1, sizeof *a);
    if (!a) return NULL;
    a->instance_name = (char *)malloc(strlen(probe.instance_name) + 1);
    if (!a->instance_name) { free(a); return NULL; }
    strcpy(a->instance_name, probe.instance_name);
    a->cb = functions;
    a->logging_on = loggingOn;
    a->type = fmuType;
    start_over(a);
    return a;
}

void fmi2FreeInstance(fmi2Component c)
{
    Inst *a = (Inst *)c;
    if (!a) return;
    free(a->instance_name);
    free(a);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi2Error;
    ((Inst *)c)->d.time = startTime;
    model_changed((Inst *)c);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return set_mode(c, MODE_INIT); }

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Inst *a = (Inst *)c;
    fmi2Status s;
    if (!a) return fmi2Error;
    s = model_exit_init(a);
    model_changed(a);
    if (s == fmi2OK) a->d.mode = MODE_STEP;
    return s;
}

fmi2Status fmi2Terminate(fmi2Component c) { return set_mode(c, MODE_TERMINATED); }

fmi2Status fmi2Reset(fmi2Component c)
{
    if (!c) return fmi2Error;
    start_over((Inst *)c);
    return fmi2OK;
}

/* ------------------------------------------------------------------ get / set */
/* fmi2Get<Type> / fmi2Set<Type>: the model's hook (model_set_* drop their caches themselves) */
#define ACCESSOR(fn, ValueType, hook)                                                         \
    fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, ValueType value[]) \
    {                                                                                         \
        if (!c) return fmi2Error;                                                             \
        return hook((Inst *)c, vr, nvr, value);                                               \
    }
ACCESSOR(fmi2GetReal, fmi2Real, model_get_real)
ACCESSOR(fmi2SetReal, const fmi2Real, model_set_real)
ACCESSOR(fmi2GetInteger, fmi2Integer, model_get_integer)
ACCESSOR(fmi2SetInteger, const fmi2Integer, model_set_integer)
ACCESSOR(fmi2GetBoolean, fmi2Boolean, model_get_boolean)
ACCESSOR(fmi2SetBoolean, const fmi2Boolean, model_set_boolean)
ACCESSOR(fmi2GetString, fmi2String, model_get_string)
ACCESSOR(fmi2SetString, const fmi2String, model_set_string)

/* ------------------------------------------------------------------ FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Inst *a = (Inst *)c;
    ModelData *s;
    if (!a || !state) return fmi2Error;
    s = (ModelData *)*state;
    if (!s) {
        s = (ModelData *)malloc(sizeof *s);
        if (!s) return fail(a, fmi2Error, MODEL_NAME ": out of memory in fmi2GetFMUstate");
    }
    *s = a->d;
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    Inst *a = (Inst *)c;
    if (!a || !state) return fmi2Error;
    a->d = *(const ModelData *)state;
    model_changed(a);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)c;
    if (state && *state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

#define STATE_HEADER 12u   /* magic, version, payload size: three uint32 */

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)c; (void)state;
    if (!size) return fmi2Error;
    *size = STATE_HEADER + sizeof(ModelData);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[], size_t size)
{
    Inst *a = (Inst *)c;
    unsigned int head[3] = {STATE_MAGIC, STATE_VERSION, (unsigned int)sizeof(ModelData)};
    if (!a || !state) return fmi2Error;
    if (size < STATE_HEADER + sizeof(ModelData))
        return fail(a, fmi2Error, MODEL_NAME ": fmi2SerializeFMUstate: buffer of %zu bytes, need %zu",
                    size, (size_t)(STATE_HEADER + sizeof(ModelData)));
    memcpy(serializedState, head, STATE_HEADER);
    memcpy(serializedState + STATE_HEADER, state, sizeof(ModelData));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *state)
{
    Inst *a = (Inst *)c;
    unsigned int head[3];
    ModelData *s;
    if (!a || !state) return fmi2Error;
    if (size != STATE_HEADER + sizeof(ModelData))
        return fail(a, fmi2Error, MODEL_NAME ": fmi2DeSerializeFMUstate: expected %zu bytes, got %zu",
                    (size_t)(STATE_HEADER + sizeof(ModelData)), size);
    memcpy(head, serializedState, STATE_HEADER);
    if (head[0] != STATE_MAGIC || head[1] != STATE_VERSION || head[2] != sizeof(ModelData))
        return fail(a, fmi2Error, MODEL_NAME ": fmi2DeSerializeFMUstate: not a " MODEL_NAME
                    " state of version %u (magic %08x, version %u)", STATE_VERSION, head[0], head[1]);
    s = (ModelData *)*state;
    if (!s) {
        s = (ModelData *)malloc(sizeof *s);
        if (!s) return fail(a, fmi2Error, MODEL_NAME ": out of memory in fmi2DeSerializeFMUstate");
    }
    memcpy(s, serializedState + STATE_HEADER, sizeof *s);
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return fail((Inst *)c, fmi2Error, MODEL_NAME ": directional derivatives are not provided");
}

/* ------------------------------------------------------------------ co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((Inst *)c, fmi2Error, MODEL_NAME ": cannot interpolate inputs");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((Inst *)c, fmi2Error, MODEL_NAME ": output derivatives are not provided");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Inst *a = (Inst *)c;
    fmi2Status s;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!a) return fmi2Error;
    if (a->type != fmi2CoSimulation)
        return fail(a, fmi2Error, MODEL_NAME ": fmi2DoStep on a model-exchange instance");
    if (a->d.mode != MODE_STEP)
        return fail(a, fmi2Error, MODEL_NAME ": fmi2DoStep called outside step mode (mode %d)", a->d.mode);
    s = model_do_step(a, currentCommunicationPoint, communicationStepSize);
    model_changed(a);
    return s;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return fail((Inst *)c, fmi2Error, MODEL_NAME ": steps are synchronous; there is nothing to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return fail((Inst *)c, fmi2Discard, MODEL_NAME ": fmi2GetStatus is not provided (steps are synchronous)");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Inst *a = (Inst *)c;
    if (!a || !value) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = a->d.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

#ifdef MODEL_EXCHANGE_STATES
/* ------------------------------------------------------------------ model exchange */
static fmi2Status me_only(Inst *a, const char *fn)
{
    if (!a) return fmi2Error;
    if (a->type != fmi2ModelExchange)
        return fail(a, fmi2Error, MODEL_NAME ": %s on a co-simulation instance", fn);
    return fmi2OK;
}

static fmi2Status check_nx(Inst *a, const char *fn, size_t nx)
{
    if (nx != MODEL_EXCHANGE_STATES)
        return fail(a, fmi2Error, MODEL_NAME ": %s: nx = %zu, expected %d", fn, nx, MODEL_EXCHANGE_STATES);
    return fmi2OK;
}

fmi2Status fmi2EnterEventMode(fmi2Component c) { return me_only((Inst *)c, "fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    Inst *a = (Inst *)c;
    fmi2Status st = me_only(a, "fmi2NewDiscreteStates");
    if (st != fmi2OK || !info) return fmi2Error;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return model_event(a);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    return me_only((Inst *)c, "fmi2EnterContinuousTimeMode");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    Inst *a = (Inst *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (me_only(a, "fmi2CompletedIntegratorStep") != fmi2OK || !enterEventMode || !terminateSimulation)
        return fmi2Error;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return model_event(a);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    Inst *a = (Inst *)c;
    if (me_only(a, "fmi2SetTime") != fmi2OK) return fmi2Error;
    a->d.time = time;
    model_changed(a);
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    Inst *a = (Inst *)c;
    if (me_only(a, "fmi2SetContinuousStates") != fmi2OK) return fmi2Error;
    if (check_nx(a, "fmi2SetContinuousStates", nx) != fmi2OK) return fmi2Error;
    if (a->d.mode != MODE_STEP)
        return fail(a, fmi2Error, MODEL_NAME ": fmi2SetContinuousStates before initialisation is left");
    model_set_states(a, x);
    model_changed(a);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    Inst *a = (Inst *)c;
    if (me_only(a, "fmi2GetContinuousStates") != fmi2OK) return fmi2Error;
    if (check_nx(a, "fmi2GetContinuousStates", nx) != fmi2OK) return fmi2Error;
    model_get_states(a, x);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx)
{
    Inst *a = (Inst *)c;
    if (me_only(a, "fmi2GetDerivatives") != fmi2OK) return fmi2Error;
    if (check_nx(a, "fmi2GetDerivatives", nx) != fmi2OK) return fmi2Error;
    return model_derivatives(a, dx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz)
{
    Inst *a = (Inst *)c;
    (void)z;
    if (me_only(a, "fmi2GetEventIndicators") != fmi2OK) return fmi2Error;
    if (nz != 0) return fail(a, fmi2Error, MODEL_NAME ": there are no event indicators (nz = %zu)", nz);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominals[], size_t nx)
{
    size_t i;
    if (me_only((Inst *)c, "fmi2GetNominalsOfContinuousStates") != fmi2OK) return fmi2Error;
    for (i = 0; i < nx; i++) nominals[i] = 1.0;
    return fmi2OK;
}
#endif /* MODEL_EXCHANGE_STATES */

#endif /* ARMCOSIM_FMI2_COMMON_H */
