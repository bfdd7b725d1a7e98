/* Ball: a bouncing ball as a model-exchange-only FMU, FMI 2.0 (default) or FMI 3.0 (-DFMI3).
 * modelDescription written by tools/testfmus/kinds.py.
 *
 *   states h (height, m), v (velocity, m/s):   h' = v,  v' = -g
 *   state event:  event indicator z = h; when h reaches 0 with v < 0:  v := -e*v, h := 0
 *   time event:   at t = t_kick (once):  v := v + dv_kick
 *   outputs h, v, bounces (Integer: number of bounces so far), kicked (Boolean)
 *   parameters g (9.81), e (0.7), h0 (1), v0 (0), t_kick (1.2), dv_kick (3), all fixed
 *
 * Value references (FMI 2.0 / FMI 3.0):
 *   0 time (FMI 3.0 only)  1 h  2 der(h)  3 v  4 der(v)  5 g  6 e  7 h0  8 v0  9 t_kick  10 dv_kick
 *   11 bounces  12 kicked  13 z (FMI 3.0: the event indicator variable, = h)
 * FMU state: get/set (a copy of the data).
 *
 * Compiled with -DFAULTS (BadBall, BadBall3): the same ball plus two parameters that make it misbehave,
 * for the master's tests of broken model-exchange FMUs:
 *   14 fault (0: none, 1: newDiscreteStatesNeeded stays true in every event update,
 *             2: der(v) is NaN for t >= t_fault, 3: the derivatives call fails for t >= t_fault,
 *             4: the event indicators call fails for t >= t_fault)
 *   15 t_fault (0.5 s)
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef FMI3
#include "fmi3Functions.h"
#ifdef FAULTS
#define TOKEN "{a1b2c3d4-0000-4000-8000-0000000000d3}"
#else
#define TOKEN "{a1b2c3d4-0000-4000-8000-0000000000b3}"
#endif
#else
#include "fmi2Functions.h"
#ifdef FAULTS
#define TOKEN "{a1b2c3d4-0000-4000-8000-0000000000d2}"
#else
#define TOKEN "{a1b2c3d4-0000-4000-8000-0000000000b2}"
#endif
#endif
#include "fmi_test_stubs.h"

typedef struct {
    double time, h, v, g, e, h0, v0, t_kick, dv_kick, fault, t_fault;
    int bounces, kicked, initialized;
} Data;

typedef struct {
    Data d;
    char name[128];
#ifdef FMI3
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
#else
    fmi2CallbackFunctions cb;
#endif
} Inst;

static void say(Inst *s, int status, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
#ifdef FMI3
    if (s->log) s->log(s->env, (fmi3Status)status, status ? "logStatusError" : "logEvents", buf);
#else
    if (s->cb.logger) s->cb.logger(s->cb.componentEnvironment, s->name, (fmi2Status)status,
                                   status ? "logStatusError" : "logEvents", "%s", buf);
#endif
}

static void defaults(Data *d) {
    memset(d, 0, sizeof *d);
    d->g = 9.81; d->e = 0.7; d->h0 = 1.0; d->v0 = 0.0; d->t_kick = 1.2; d->dv_kick = 3.0;
    d->fault = 0.0; d->t_fault = 0.5;
}

static Inst *create(const char *name) {
    Inst *s = (Inst *)calloc(1, sizeof *s);
    if (!s) return NULL;
    strncpy(s->name, name ? name : "?", sizeof s->name - 1);
    defaults(&s->d);
    return s;
}

static void start(Data *d) { d->h = d->h0; d->v = d->v0; d->initialized = 1; }

/* event iteration; returns the next time event (or -1 if none) */
static double update(Inst *s) {
    Data *d = &s->d;
    if (d->h <= 0.0 && d->v < 0.0) {
        d->h = 0.0;
        d->v = -d->e * d->v;
        d->bounces += 1;
        say(s, 0, "bounce %d at t = %.9g, v = %.9g", d->bounces, d->time, d->v);
    }
    if (!d->kicked && d->time >= d->t_kick) {
        d->v += d->dv_kick;
        d->kicked = 1;
        say(s, 0, "kick at t = %.9g", d->time);
    }
    return d->kicked ? -1.0 : d->t_kick;
}

static double real_of(Data *d, unsigned vr, int *ok) {
    *ok = 1;
    switch (vr) {
    case 0: return d->time;
    case 1: return d->initialized ? d->h : d->h0;
    case 2: return d->initialized ? d->v : d->v0;
    case 3: return d->initialized ? d->v : d->v0;
    case 4: return -d->g;
    case 5: return d->g; case 6: return d->e; case 7: return d->h0; case 8: return d->v0;
    case 9: return d->t_kick; case 10: return d->dv_kick;
    case 13: return d->initialized ? d->h : d->h0;  /* event indicator z = h (FMI 3.0) */
#ifdef FAULTS
    case 14: return d->fault; case 15: return d->t_fault;
#endif
    }
    *ok = 0;
    return 0;
}

static int set_real(Data *d, unsigned vr, double x) {
    switch (vr) {
    case 5: d->g = x; return 1; case 6: d->e = x; return 1; case 7: d->h0 = x; return 1;
    case 8: d->v0 = x; return 1; case 9: d->t_kick = x; return 1; case 10: d->dv_kick = x; return 1;
#ifdef FAULTS
    case 14: d->fault = x; return 1; case 15: d->t_fault = x; return 1;
#endif
    }
    return 0;
}

#ifdef FAULTS
#define FAULTY(d, k) ((d)->fault == (k) && (d)->time >= (d)->t_fault)
#define STUCK(d) ((d)->fault == 1)
#else
#define FAULTY(d, k) 0
#define STUCK(d) 0
#endif

/* Continuous-time mode, the same in FMI 2.0 and 3.0: states x = (h, v), derivatives (v, -g),
 * event indicator z = h. P is the prefix (fmi2, fmi3); INSTANCE, REAL and DERIVATIVES the names
 * the versions spell differently. */
#define BALL_CONTINUOUS_TIME(P, INSTANCE, REAL, DERIVATIVES) \
P##Status P##EnterContinuousTimeMode(P##INSTANCE c) { return P##OK; } \
P##Status P##CompletedIntegratorStep(P##INSTANCE c, P##Boolean np, P##Boolean *enter, P##Boolean *term) { \
    *enter = P##False; *term = P##False; return P##OK; \
} \
P##Status P##SetTime(P##INSTANCE c, P##REAL t) { ((Inst *)c)->d.time = t; return P##OK; } \
P##Status P##SetContinuousStates(P##INSTANCE c, const P##REAL x[], size_t n) { \
    if (n != 2) return P##Error; \
    ((Inst *)c)->d.h = x[0]; ((Inst *)c)->d.v = x[1]; return P##OK; \
} \
P##Status P##DERIVATIVES(P##INSTANCE c, P##REAL dx[], size_t n) { \
    Data *d = &((Inst *)c)->d; \
    if (n != 2) return P##Error; \
    if (FAULTY(d, 3)) { say((Inst *)c, 3, "derivatives unavailable at t = %.9g s (fault 3)", d->time); return P##Error; } \
    dx[0] = d->v; dx[1] = FAULTY(d, 2) ? NAN : -d->g; return P##OK; \
} \
P##Status P##GetEventIndicators(P##INSTANCE c, P##REAL z[], size_t n) { \
    if (n != 1) return P##Error; \
    if (FAULTY(&((Inst *)c)->d, 4)) { \
        say((Inst *)c, 3, "event indicators unavailable at t = %.9g s (fault 4)", ((Inst *)c)->d.time); \
        return P##Error; \
    } \
    z[0] = ((Inst *)c)->d.h; return P##OK; \
} \
P##Status P##GetContinuousStates(P##INSTANCE c, P##REAL x[], size_t n) { \
    if (n != 2) return P##Error; \
    x[0] = ((Inst *)c)->d.h; x[1] = ((Inst *)c)->d.v; return P##OK; \
} \
P##Status P##GetNominalsOfContinuousStates(P##INSTANCE c, P##REAL x[], size_t n) { \
    size_t i; for (i = 0; i < n; i++) x[i] = 1.0; return P##OK; \
}

#ifdef FMI3
/* ===================================================================== FMI 3.0 */
FMI3_VERSION_AND_LOGGING
fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) {
    Inst *s;
    if (!token || strcmp(token, TOKEN)) return NULL;
    s = create(name);
    if (!s) return NULL;
    s->env = env; s->log = log;
    return s;
}
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean em, fmi3Boolean er,
                                         const fmi3ValueReference req[], size_t nreq, fmi3InstanceEnvironment env,
                                         fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback iu) {
    if (log) log(env, fmi3Error, "logStatusError", "Ball3: model exchange only");
    return NULL;
}
fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                               fmi3LogMessageCallback log, fmi3ClockUpdateCallback cu,
                                               fmi3LockPreemptionCallback lp, fmi3UnlockPreemptionCallback up) { return NULL; }
void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean td, fmi3Float64 tol, fmi3Float64 t0,
                                       fmi3Boolean sd, fmi3Float64 stop) { ((Inst *)c)->d.time = t0; return fmi3OK; }
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { start(&((Inst *)c)->d); return fmi3OK; }
fmi3Status fmi3EnterEventMode(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { defaults(&((Inst *)c)->d); return fmi3OK; }

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[], size_t nv) {
    size_t i; int ok;
    for (i = 0; i < nvr; i++) {
        v[i] = real_of(&((Inst *)c)->d, vr[i], &ok);
        if (!ok) { say((Inst *)c, 3, "fmi3GetFloat64: bad value reference %u", (unsigned)vr[i]); return fmi3Error; }
    }
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 v[], size_t nv) {
    size_t i;
    for (i = 0; i < nvr; i++)
        if (!set_real(&((Inst *)c)->d, vr[i], v[i])) { say((Inst *)c, 3, "fmi3SetFloat64: bad value reference %u", (unsigned)vr[i]); return fmi3Error; }
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 v[], size_t nv) {
    size_t i;
    for (i = 0; i < nvr; i++) { if (vr[i] != 11) return fmi3Error; v[i] = ((Inst *)c)->d.bounces; }
    return fmi3OK;
}
fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean v[], size_t nv) {
    size_t i;
    for (i = 0; i < nvr; i++) { if (vr[i] != 12) return fmi3Error; v[i] = ((Inst *)c)->d.kicked; }
    return fmi3OK;
}
#define NOPE_GET(N, T) fmi3Status fmi3Get##N(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T v[], size_t nv) { return fmi3Error; }
#define NOPE_SET(N, T) fmi3Status fmi3Set##N(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const T v[], size_t nv) { return fmi3Error; }
NOPE_GET(Float32, fmi3Float32) NOPE_GET(Int8, fmi3Int8) NOPE_GET(UInt8, fmi3UInt8) NOPE_GET(Int16, fmi3Int16)
NOPE_GET(UInt16, fmi3UInt16) NOPE_GET(UInt32, fmi3UInt32) NOPE_GET(Int64, fmi3Int64) NOPE_GET(UInt64, fmi3UInt64)
NOPE_GET(String, fmi3String)
NOPE_SET(Float32, fmi3Float32) NOPE_SET(Int8, fmi3Int8) NOPE_SET(UInt8, fmi3UInt8) NOPE_SET(Int16, fmi3Int16)
NOPE_SET(UInt16, fmi3UInt16) NOPE_SET(Int32, fmi3Int32) NOPE_SET(UInt32, fmi3UInt32) NOPE_SET(Int64, fmi3Int64)
NOPE_SET(UInt64, fmi3UInt64) NOPE_SET(Boolean, fmi3Boolean) NOPE_SET(String, fmi3String)
fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t sz[], fmi3Binary v[], size_t nv) { return fmi3Error; }
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t sz[], const fmi3Binary v[], size_t nv) { return fmi3Error; }
FMI3_BASIC_ONLY
FMI3_FMU_STATE_AS_COPY_OF_DATA
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState st, size_t *n) { return fmi3Error; }
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState st, fmi3Byte b[], size_t n) { return fmi3Error; }
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte b[], size_t n, fmi3FMUState *st) { return fmi3Error; }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *needUpdate, fmi3Boolean *terminate,
                                    fmi3Boolean *nominalsChanged, fmi3Boolean *valuesChanged,
                                    fmi3Boolean *nextDefined, fmi3Float64 *next) {
    double te = update((Inst *)c);
    *needUpdate = STUCK(&((Inst *)c)->d) ? fmi3True : fmi3False; *terminate = fmi3False; *nominalsChanged = fmi3False;
    *valuesChanged = fmi3True;
    *nextDefined = te >= 0 ? fmi3True : fmi3False;
    *next = te;
    return fmi3OK;
}
BALL_CONTINUOUS_TIME(fmi3, Instance, Float64, GetContinuousStateDerivatives)
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { *n = 1; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { *n = 2; return fmi3OK; }
fmi3Status fmi3EnterStepMode(fmi3Instance c) { return fmi3Error; }
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean np, fmi3Boolean *a, fmi3Boolean *b, fmi3Boolean *e, fmi3Float64 *l) { return fmi3Error; }

#else
/* ===================================================================== FMI 2.0 */
FMI2_VERSION_AND_LOGGING
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
    Inst *s;
    if (type != fmi2ModelExchange || !guid || strcmp(guid, TOKEN)) {
        if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                                         "Ball: model exchange only, and the GUID must match");
        return NULL;
    }
    s = create(name);
    if (!s) return NULL;
    s->cb = *cb;
    return s;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real stop) {
    ((Inst *)c)->d.time = t0; return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { start(&((Inst *)c)->d); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { defaults(&((Inst *)c)->d); return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real v[]) {
    size_t i; int ok;
    for (i = 0; i < nvr; i++) {
        v[i] = real_of(&((Inst *)c)->d, vr[i], &ok);
        if (!ok || vr[i] == 0) { say((Inst *)c, 3, "fmi2GetReal: bad value reference %u", (unsigned)vr[i]); return fmi2Error; }
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real v[]) {
    size_t i;
    for (i = 0; i < nvr; i++)
        if (!set_real(&((Inst *)c)->d, vr[i], v[i])) { say((Inst *)c, 3, "fmi2SetReal: bad value reference %u", (unsigned)vr[i]); return fmi2Error; }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer v[]) {
    size_t i;
    for (i = 0; i < nvr; i++) { if (vr[i] != 11) return fmi2Error; v[i] = ((Inst *)c)->d.bounces; }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer v[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean v[]) {
    size_t i;
    for (i = 0; i < nvr; i++) { if (vr[i] != 12) return fmi2Error; v[i] = ((Inst *)c)->d.kicked; }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean v[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String v[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String v[]) { return nvr ? fmi2Error : fmi2OK; }
FMI2_FMU_STATE_AS_COPY_OF_DATA
FMI2_NO_SERIALIZATION_NO_DERIVATIVES
fmi2Status fmi2EnterEventMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *ei) {
    double te = update((Inst *)c);
    ei->newDiscreteStatesNeeded = STUCK(&((Inst *)c)->d) ? fmi2True : fmi2False;
    ei->terminateSimulation = fmi2False;
    ei->nominalsOfContinuousStatesChanged = fmi2False;
    ei->valuesOfContinuousStatesChanged = fmi2True;
    ei->nextEventTimeDefined = te >= 0 ? fmi2True : fmi2False;
    ei->nextEventTime = te;
    return fmi2OK;
}
BALL_CONTINUOUS_TIME(fmi2, Component, Real, GetDerivatives)
#endif
