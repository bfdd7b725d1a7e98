/* AllTypes3: an FMI 3.0 co-simulation FMU with arrays and every FMI 3.0 variable type, for
 * testing the armcosim master (modelDescription written by tools/testfmus/kinds.py).
 *
 *   vr  name        type        causality/variability  equation
 *    0  time        Float64     independent
 *    1  k           Float64     parameter, tunable      (start 2)
 *    2  u[3]        Float64[3]  input                   (start 1 2 3)
 *    3  y[3]        Float64[3]  output                  y = k*u
 *    4  x           Float64     output                  x' = u[1] (explicit Euler, exact for held inputs), x(0) = 0
 *    5  f32_in      Float32     input ;  6 f32_out = 0.5*f32_in
 *    7/8  Int8 in/out, 9/10 UInt8, 11/12 Int16, 13/14 UInt16, 15/16 Int32, 17/18 UInt32,
 *    19/20 Int64, 21/22 UInt64: out = in + 1
 *   23  b_in  Boolean input ;     24 b_out = !b_in
 *   25  s_in  String input ;      26 s_out = prefix + s_in ;  27 prefix String parameter (start "got ")
 *   28  e_in  Enumeration input ; 29 e_out = e_in
 *   30  m[2,2] Float64 output     m = [[k, 2k], [3k, t]]  (row-major)
 *   31  stop_time Float64 parameter, fixed (start 1e300): the step that reaches it completes and
 *       returns terminateSimulation = true (what a Modelica terminate() does)
 *   32  steps Int32 output        number of completed steps
 *
 * FMU state: get/set/serialize (a copy of the plain data; strings are fixed-size buffers).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"
#include "fmi_test_stubs.h"

#define TOKEN "{a1b2c3d4-0000-4000-8000-0000000000a3}"
#define NSTR 64

typedef struct {
    double time, k, u[3], y[3], x, m[4], stop_time;
    float f32_in, f32_out;
    int64_t ints[16];           /* vr 7..22 -> ints[vr-7] */
    int b_in, b_out;
    char s_in[NSTR], s_out[2 * NSTR], prefix[NSTR];
    int64_t e_in, e_out;
    int32_t steps;
    int terminated;
} Data;

typedef struct {
    Data d;
    char name[128];
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Inst;

static void logf_(Inst *s, fmi3Status st, const char *cat, const char *fmt, ...) __attribute__((format(printf, 4, 5)));
#include <stdarg.h>
static void logf_(Inst *s, fmi3Status st, const char *cat, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    if (!s || !s->log) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    s->log(s->env, st, cat, buf);
}

static void compute(Data *d) {
    int i;
    for (i = 0; i < 3; i++) d->y[i] = d->k * d->u[i];
    d->f32_out = 0.5f * d->f32_in;
    for (i = 0; i < 16; i += 2) d->ints[i + 1] = d->ints[i] + 1;
    /* wrap to the type's range */
    d->ints[1] = (int8_t)d->ints[1]; d->ints[3] = (uint8_t)d->ints[3];
    d->ints[5] = (int16_t)d->ints[5]; d->ints[7] = (uint16_t)d->ints[7];
    d->ints[9] = (int32_t)d->ints[9]; d->ints[11] = (uint32_t)d->ints[11];
    d->b_out = !d->b_in;
    snprintf(d->s_out, sizeof d->s_out, "%s%s", d->prefix, d->s_in);
    d->e_out = d->e_in;
    d->m[0] = d->k; d->m[1] = 2 * d->k; d->m[2] = 3 * d->k; d->m[3] = d->time;
}

static void defaults(Data *d) {
    memset(d, 0, sizeof *d);
    d->k = 2.0; d->u[0] = 1; d->u[1] = 2; d->u[2] = 3;
    d->stop_time = 1e300;
    strcpy(d->prefix, "got ");
    d->e_in = 1;
    compute(d);
}

FMI3_VERSION_AND_LOGGING

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) { return NULL; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference req[],
                                         size_t nreq, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback iu) {
    Inst *s;
    if (!token || strcmp(token, TOKEN) != 0) {
        if (log) log(env, fmi3Error, "logStatusError", "AllTypes3: wrong instantiationToken");
        return NULL;
    }
    s = (Inst *)calloc(1, sizeof *s);
    if (!s) return NULL;
    strncpy(s->name, name ? name : "?", sizeof s->name - 1);
    s->env = env;
    s->log = log;
    defaults(&s->d);
    return s;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                               fmi3LogMessageCallback log, fmi3ClockUpdateCallback cu,
                                               fmi3LockPreemptionCallback lp, fmi3UnlockPreemptionCallback up) {
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) { free(c); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDef, fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stopDef, fmi3Float64 stop) {
    ((Inst *)c)->d.time = start;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { compute(&((Inst *)c)->d); return fmi3OK; }
fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    logf_((Inst *)c, fmi3Error, "logStatusError", "AllTypes3: event mode is not supported");
    return fmi3Error;
}
fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { defaults(&((Inst *)c)->d); return fmi3OK; }

static fmi3Status bad(Inst *s, const char *fn, fmi3ValueReference vr) {
    logf_(s, fmi3Error, "logStatusError", "AllTypes3: %s: value reference %u is not of this type", fn, (unsigned)vr);
    return fmi3Error;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[], size_t nv) {
    Inst *s = (Inst *)c;
    Data *d = &s->d;
    size_t i, j = 0;
    compute(d);
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case 0: v[j++] = d->time; break;
        case 1: v[j++] = d->k; break;
        case 2: memcpy(v + j, d->u, 3 * sizeof(double)); j += 3; break;
        case 3: memcpy(v + j, d->y, 3 * sizeof(double)); j += 3; break;
        case 4: v[j++] = d->x; break;
        case 30: memcpy(v + j, d->m, 4 * sizeof(double)); j += 4; break;
        case 31: v[j++] = d->stop_time; break;
        default: return bad(s, "fmi3GetFloat64", vr[i]);
        }
    }
    if (j != nv) {
        logf_(s, fmi3Error, "logStatusError", "AllTypes3: fmi3GetFloat64: nValues = %zu, expected %zu", nv, j);
        return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 v[], size_t nv) {
    Inst *s = (Inst *)c;
    Data *d = &s->d;
    size_t i, j = 0;
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case 1: d->k = v[j++]; break;
        case 2: memcpy(d->u, v + j, 3 * sizeof(double)); j += 3; break;
        case 31: d->stop_time = v[j++]; break;
        default: return bad(s, "fmi3SetFloat64", vr[i]);
        }
    }
    if (j != nv) return bad(s, "fmi3SetFloat64 (nValues)", (fmi3ValueReference)nv);
    return fmi3OK;
}

fmi3Status fmi3GetFloat32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float32 v[], size_t nv) {
    Inst *s = (Inst *)c;
    size_t i;
    compute(&s->d);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 5) v[i] = s->d.f32_in;
        else if (vr[i] == 6) v[i] = s->d.f32_out;
        else return bad(s, "fmi3GetFloat32", vr[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float32 v[], size_t nv) {
    Inst *s = (Inst *)c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 5) s->d.f32_in = v[i];
        else return bad(s, "fmi3SetFloat32", vr[i]);
    }
    return fmi3OK;
}

/* the integer types: vr 7..22, pairs (in, out) of Int8, UInt8, Int16, UInt16, Int32, UInt32, Int64, UInt64 */
#define INT_ACCESS(NAME, CT, LO)                                                                      \
fmi3Status fmi3Get##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, CT v[], size_t nv) { \
    Inst *s = (Inst *)c; size_t i; compute(&s->d);                                                    \
    for (i = 0; i < nvr; i++) {                                                                       \
        if (vr[i] != LO && vr[i] != LO + 1) return bad(s, "fmi3Get" #NAME, vr[i]);                    \
        v[i] = (CT)s->d.ints[vr[i] - 7];                                                              \
    }                                                                                                 \
    return fmi3OK;                                                                                    \
}                                                                                                     \
fmi3Status fmi3Set##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const CT v[], size_t nv) { \
    Inst *s = (Inst *)c; size_t i;                                                                    \
    for (i = 0; i < nvr; i++) {                                                                       \
        if (vr[i] != LO) return bad(s, "fmi3Set" #NAME, vr[i]);                                       \
        s->d.ints[vr[i] - 7] = (int64_t)v[i];                                                         \
    }                                                                                                 \
    return fmi3OK;                                                                                    \
}
INT_ACCESS(Int8, fmi3Int8, 7)
INT_ACCESS(UInt8, fmi3UInt8, 9)
INT_ACCESS(Int16, fmi3Int16, 11)
INT_ACCESS(UInt16, fmi3UInt16, 13)
INT_ACCESS(UInt32, fmi3UInt32, 17)
INT_ACCESS(UInt64, fmi3UInt64, 21)

/* Int64 also carries the enumerations (vr 28 in, 29 out) */
fmi3Status fmi3GetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int64 v[], size_t nv) {
    Inst *s = (Inst *)c; size_t i; compute(&s->d);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 19 || vr[i] == 20) v[i] = s->d.ints[vr[i] - 7];
        else if (vr[i] == 28) v[i] = s->d.e_in;
        else if (vr[i] == 29) v[i] = s->d.e_out;
        else return bad(s, "fmi3GetInt64", vr[i]);
    }
    return fmi3OK;
}
fmi3Status fmi3SetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int64 v[], size_t nv) {
    Inst *s = (Inst *)c; size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 19) s->d.ints[12] = v[i];
        else if (vr[i] == 28) {
            if (v[i] < 1 || v[i] > 3) {
                logf_(s, fmi3Error, "logStatusError", "AllTypes3: e_in = %lld is not an item of Mode (1..3)", (long long)v[i]);
                return fmi3Error;
            }
            s->d.e_in = v[i];
        }
        else return bad(s, "fmi3SetInt64", vr[i]);
    }
    return fmi3OK;
}

/* Int32 also carries the step counter (vr 32); Enumerations go through Int64 (vr 28, 29) */
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 v[], size_t nv) {
    Inst *s = (Inst *)c; size_t i; compute(&s->d);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 15 || vr[i] == 16) v[i] = (fmi3Int32)s->d.ints[vr[i] - 7];
        else if (vr[i] == 32) v[i] = s->d.steps;
        else return bad(s, "fmi3GetInt32", vr[i]);
    }
    return fmi3OK;
}
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 v[], size_t nv) {
    Inst *s = (Inst *)c; size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 15) s->d.ints[8] = v[i];
        else return bad(s, "fmi3SetInt32", vr[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean v[], size_t nv) {
    Inst *s = (Inst *)c; size_t i; compute(&s->d);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 23) v[i] = s->d.b_in;
        else if (vr[i] == 24) v[i] = s->d.b_out;
        else return bad(s, "fmi3GetBoolean", vr[i]);
    }
    return fmi3OK;
}
fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean v[], size_t nv) {
    Inst *s = (Inst *)c; size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 23) s->d.b_in = v[i] ? 1 : 0;
        else return bad(s, "fmi3SetBoolean", vr[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String v[], size_t nv) {
    Inst *s = (Inst *)c; size_t i; compute(&s->d);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 25) v[i] = s->d.s_in;
        else if (vr[i] == 26) v[i] = s->d.s_out;
        else if (vr[i] == 27) v[i] = s->d.prefix;
        else return bad(s, "fmi3GetString", vr[i]);
    }
    return fmi3OK;
}
fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String v[], size_t nv) {
    Inst *s = (Inst *)c; size_t i;
    for (i = 0; i < nvr; i++) {
        char *dst = vr[i] == 25 ? s->d.s_in : (vr[i] == 27 ? s->d.prefix : NULL);
        if (!dst) return bad(s, "fmi3SetString", vr[i]);
        strncpy(dst, v[i] ? v[i] : "", NSTR - 1);
        dst[NSTR - 1] = 0;
    }
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t sz[], fmi3Binary v[], size_t nv) { return bad((Inst *)c, "fmi3GetBinary", nvr ? vr[0] : 0); }
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t sz[], const fmi3Binary v[], size_t nv) { return bad((Inst *)c, "fmi3SetBinary", nvr ? vr[0] : 0); }
FMI3_BASIC_ONLY

FMI3_FMU_STATE_AS_COPY_OF_DATA
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState st, size_t *n) { *n = sizeof(Data); return fmi3OK; }
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState st, fmi3Byte b[], size_t n) {
    if (n < sizeof(Data)) return fmi3Error;
    memcpy(b, st, sizeof(Data));
    return fmi3OK;
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte b[], size_t n, fmi3FMUState *st) {
    if (n != sizeof(Data)) return fmi3Error;
    if (!*st) *st = malloc(sizeof(Data));
    if (!*st) return fmi3Error;
    memcpy(*st, b, sizeof(Data));
    return fmi3OK;
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { return fmi3Error; }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *a, fmi3Boolean *b, fmi3Boolean *d, fmi3Boolean *e, fmi3Boolean *f, fmi3Float64 *g) { return fmi3Error; }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { return fmi3Error; }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean n, fmi3Boolean *a, fmi3Boolean *b) { return fmi3Error; }
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) { return fmi3Error; }
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n) { return fmi3Error; }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t n) { return fmi3Error; }
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t n) { return fmi3Error; }
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) { return fmi3Error; }
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) { return fmi3Error; }
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { *n = 0; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { *n = 0; return fmi3OK; }
fmi3Status fmi3EnterStepMode(fmi3Instance c) { return fmi3OK; }

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noPrior, fmi3Boolean *eventNeeded,
                      fmi3Boolean *terminate, fmi3Boolean *earlyReturn, fmi3Float64 *lastTime) {
    Inst *s = (Inst *)c;
    Data *d = &s->d;
    *eventNeeded = fmi3False;
    *earlyReturn = fmi3False;
    *terminate = fmi3False;
    if (d->terminated) {
        logf_(s, fmi3Error, "logStatusError", "AllTypes3: fmi3DoStep after the FMU asked to terminate");
        return fmi3Error;
    }
    d->x += h * d->u[0];
    d->time = t + h;
    d->steps += 1;
    compute(d);
    *lastTime = d->time;
    if (d->time >= d->stop_time * (1.0 - 1e-12)) {
        d->terminated = 1;
        *terminate = fmi3True;
        logf_(s, fmi3OK, "logEvents", "AllTypes3: stop_time %g reached at t = %g: terminateSimulation", d->stop_time, d->time);
    }
    return fmi3OK;
}

