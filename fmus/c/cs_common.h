/*
 * Shared FMI 2.0 co-simulation plumbing of the hand-written armcosim C FMUs
 * (EllipseTrajectoryC, AdaptiveComputedTorqueC).
 *
 * A model file defines, before including this header:
 *   MODEL_NAME, STATE_MAGIC, STATE_VERSION
 *   typedef struct { ...; double time; int mode; } ModelData;   -- plain data, the FMU state
 *   static void model_defaults(ModelData *d);
 *   static void model_changed(Inst *a);       -- drops the cache (after setup, init, step, state
 *                                                restore; model_set_* drop what they must)
 *   static fmi2Status model_exit_init(Inst *a);
 *   static fmi2Status model_do_step(Inst *a, double t, double h);
 *   static fmi2Status model_get_real / model_set_real / model_get_integer / model_set_integer /
 *                     model_get_boolean / model_set_boolean (Inst *, vr[], n, value[]);
 * and a struct ModelCache (derived values, not part of the FMU state; model_changed drops it).
 *
 * The FMU state is the whole ModelData (no pointers): get/set copy it; serialisation writes
 * a header (magic, version, size) and the struct bytes (same machine architecture only).
 */
#ifndef ARMCOSIM_CS_COMMON_H
#define ARMCOSIM_CS_COMMON_H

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
} Inst;

static void model_defaults(ModelData *d);
static void model_changed(Inst *a);
static fmi2Status model_exit_init(Inst *a);
static fmi2Status model_do_step(Inst *a, double t, double h);
static fmi2Status model_get_real(Inst *a, const fmi2ValueReference vr[], size_t n, fmi2Real v[]);
static fmi2Status model_set_real(Inst *a, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]);
static fmi2Status model_get_integer(Inst *a, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]);
static fmi2Status model_set_integer(Inst *a, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]);
static fmi2Status model_get_boolean(Inst *a, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]);
static fmi2Status model_set_boolean(Inst *a, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]);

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

/* ------------------------------------------------------------------ FMI: common */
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
    if (fmuType != fmi2CoSimulation) {
        fail(&probe, fmi2Error, MODEL_NAME ": only co-simulation is supported (fmuType = %d)", (int)fmuType);
        return NULL;
    }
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
    model_defaults(&a->d);
    a->d.mode = MODE_INSTANTIATED;
    model_changed(a);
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

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    if (!c) return fmi2Error;
    ((Inst *)c)->d.mode = MODE_INIT;
    return fmi2OK;
}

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

fmi2Status fmi2Terminate(fmi2Component c)
{
    if (!c) return fmi2Error;
    ((Inst *)c)->d.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Inst *a = (Inst *)c;
    if (!a) return fmi2Error;
    model_defaults(&a->d);
    a->d.mode = MODE_INSTANTIATED;
    model_changed(a);
    return fmi2OK;
}

/* ------------------------------------------------------------------ get / set */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    if (!c) return fmi2Error;
    return model_get_real((Inst *)c, vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    fmi2Status s;
    if (!c) return fmi2Error;
    s = model_set_real((Inst *)c, vr, nvr, value);   /* drops its caches itself */
    return s;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    if (!c) return fmi2Error;
    return model_get_integer((Inst *)c, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    fmi2Status s;
    if (!c) return fmi2Error;
    s = model_set_integer((Inst *)c, vr, nvr, value);   /* drops its caches itself */
    return s;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    if (!c) return fmi2Error;
    return model_get_boolean((Inst *)c, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    fmi2Status s;
    if (!c) return fmi2Error;
    s = model_set_boolean((Inst *)c, vr, nvr, value);   /* drops its caches itself */
    return s;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)value;
    if (nvr == 0) return fmi2OK;
    return fail((Inst *)c, fmi2Error, MODEL_NAME ": fmi2GetString: %u: there are no String variables",
                (unsigned)vr[0]);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)value;
    if (nvr == 0) return fmi2OK;
    return fail((Inst *)c, fmi2Error, MODEL_NAME ": fmi2SetString: %u: there are no String variables",
                (unsigned)vr[0]);
}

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

#endif /* ARMCOSIM_CS_COMMON_H */
