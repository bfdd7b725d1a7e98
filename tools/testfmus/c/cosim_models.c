/* Tiny FMI 2.0 co-simulation FMUs for testing the armcosim master.
 *
 * One source, compiled four times with -DMODEL_GAIN, -DMODEL_INTEGRATOR,
 * -DMODEL_SOURCE or -DMODEL_FUNC (and the matching modelDescription.xml written by
 * tools/testfmus/cosim.py).  Value references:
 *
 *   Gain        y = bypass ? u : k*u            0 u (in)  1 y (out, deps u,bypass)  2 k (tunable)  3 bypass (Boolean in)
 *   Integrator  x' = u, y = x (explicit Euler,   0 u (in)  1 y (out, no deps)      2 x0 (fixed)
 *               exact for inputs held over a step) 3 warn_time (fixed): the step that ends after it
 *                                                  returns fmi2Warning (once, with a log line)
 *   Source      y = offset + slope*t             0 y (out) 1 offset 2 slope 3 fail_time 4 nan_time
 *               fails (fmi2Error + log) on a     5 steps (Integer out) 6 odd (Boolean out) 7 enabled (Boolean param)
 *               step that ends after fail_time   8 mode (Integer param, y += mode)
 *   Func        y = a*u + b + c*cos(u)           0 u (in)  1 y (out, deps u)  2 a  3 b  4 c (tunable)
 *               (algebraic-loop tests: linear with c = 0, x = cos(x) with a = b = 0, c = 1)
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "fmi_test_stubs.h"

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    double time;
    double r[16];
    int i[16];
    int failed;
    int warned;
} Inst;

#define LOG(inst, status, cat, ...) \
    do { if ((inst)->cb.logger) (inst)->cb.logger((inst)->cb.componentEnvironment, (inst)->name, status, cat, __VA_ARGS__); } while (0)

#if defined(MODEL_GAIN)
enum { NR = 3, NI = 4 };           /* reals 0..2, booleans at 3 */
#elif defined(MODEL_INTEGRATOR)
enum { NR = 4, NI = 0 };
#elif defined(MODEL_SOURCE)
enum { NR = 5, NI = 9 };           /* reals 0..4, ints/bools 5..8 */
#elif defined(MODEL_FUNC)
enum { NR = 5, NI = 5 };
#else
#error define MODEL_GAIN, MODEL_INTEGRATOR, MODEL_SOURCE or MODEL_FUNC
#endif

static void compute(Inst *s) {
#if defined(MODEL_GAIN)
    s->r[1] = s->i[3] ? s->r[0] : s->r[2] * s->r[0];
#elif defined(MODEL_FUNC)
    s->r[1] = s->r[2] * s->r[0] + s->r[3] + s->r[4] * cos(s->r[0]);
#elif defined(MODEL_SOURCE)
    s->r[0] = s->i[7] ? s->r[1] + s->r[2] * s->time + s->i[8] : s->r[1];
    if (s->time >= s->r[4]) s->r[0] = NAN;
    s->i[6] = s->i[5] % 2;
#endif
}

FMI2_VERSION_AND_LOGGING


fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
    Inst *s = (Inst *)calloc(1, sizeof(Inst));
    if (!s) return NULL;
    s->cb = *cb;
    strncpy(s->name, name ? name : "?", sizeof(s->name) - 1);
#if defined(MODEL_GAIN)
    s->r[2] = 1.0;
#elif defined(MODEL_INTEGRATOR)
    s->r[3] = 1e300;
#elif defined(MODEL_SOURCE)
    s->r[2] = 1.0; s->r[3] = 1e300; s->r[4] = 1e300; s->i[7] = 1;
#endif
    LOG(s, fmi2OK, "logAll", "instantiated %s", s->name);
    return s;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop) {
    ((Inst *)c)->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Inst *s = (Inst *)c;
#if defined(MODEL_INTEGRATOR)
    s->r[1] = s->r[2];
#endif
    compute(s);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2Error; }

static int bad_vr(Inst *s, fmi2ValueReference v, int lo, int hi) {
    if ((int)v < lo || (int)v >= hi) {
        LOG(s, fmi2Error, "logStatusError", "value reference %u out of range", v);
        return 1;
    }
    return 0;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Inst *s = (Inst *)c;
#if defined(MODEL_GAIN) || defined(MODEL_FUNC)
    compute(s);
#endif
    for (size_t j = 0; j < nvr; j++) {
        if (bad_vr(s, vr[j], 0, NR)) return fmi2Error;
        value[j] = s->r[vr[j]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Inst *s = (Inst *)c;
    for (size_t j = 0; j < nvr; j++) {
        if (bad_vr(s, vr[j], 0, NR)) return fmi2Error;
        s->r[vr[j]] = value[j];
    }
#if defined(MODEL_SOURCE)
    compute(s);
#endif
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Inst *s = (Inst *)c;
    for (size_t j = 0; j < nvr; j++) {
        if (bad_vr(s, vr[j], NR, NI)) return fmi2Error;
        value[j] = s->i[vr[j]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Inst *s = (Inst *)c;
    for (size_t j = 0; j < nvr; j++) {
        if (bad_vr(s, vr[j], NR, NI)) return fmi2Error;
        s->i[vr[j]] = value[j];
    }
    compute(s);
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    return fmi2GetInteger(c, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    return fmi2SetInteger(c, vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) { return fmi2Error; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) { return fmi2Error; }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    Inst *s = (Inst *)c;
    if (s->failed) return fmi2Error;
#if defined(MODEL_INTEGRATOR)
    s->r[1] += h * s->r[0];
    if (!s->warned && t + h > s->r[3] * (1.0 + 1e-12)) {
        s->warned = 1;
        s->time = t + h;
        LOG(s, fmi2Warning, "logStatusWarning", "simulated warning in step from t=%g to t=%g (warn_time=%g)", t, t + h, s->r[3]);
        return fmi2Warning;
    }
#elif defined(MODEL_SOURCE)
    if (t + h > s->r[3] * (1.0 + 1e-12)) {
        s->failed = 1;
        LOG(s, fmi2Error, "logStatusError", "simulated failure in step from t=%g to t=%g (fail_time=%g)", t, t + h, s->r[3]);
        return fmi2Error;
    }
    s->i[5] += 1;
#endif
    s->time = t + h;
    compute(s);
    return fmi2OK;
}

FMI2_CS_SYNCHRONOUS(((Inst *)c)->time)
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { return fmi2Discard; }
/* FMU state: a copy of the instance (declared in the modelDescription only by the "...S" variants,
 * canGetAndSetFMUstate="true", for the adaptive algorithm's rollback) */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) {
    Inst *copy = (Inst *)malloc(sizeof(Inst));
    if (!copy) return fmi2Error;
    memcpy(copy, c, sizeof(Inst));
    *st = copy;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) {
    if (!st) return fmi2Error;
    memcpy(c, st, sizeof(Inst));
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) {
    if (st && *st) { free(*st); *st = NULL; }
    return fmi2OK;
}
FMI2_NO_SERIALIZATION_NO_DERIVATIVES
