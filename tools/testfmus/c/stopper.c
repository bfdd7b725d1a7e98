/* Stopper: an FMI 2.0 co-simulation FMU that asks to stop, with String ports, for testing the
 * armcosim master (modelDescription written by tools/testfmus/kinds.py).
 *
 *   vr  Real     0 y (output) = t      1 stop_time (parameter, fixed, start 0.5)
 *   vr  Boolean  2 terminate (parameter, fixed, start true)
 *   vr  String   3 note (input)        4 echo (output) = label + ":" + note
 *                5 label (parameter, tunable, start "stopper")
 *   vr  Integer  6 steps (output)
 *
 * The step that would pass stop_time ends there: fmi2DoStep returns fmi2Discard,
 * fmi2GetRealStatus(fmi2LastSuccessfulTime) = stop_time and, when terminate is true,
 * fmi2GetBooleanStatus(fmi2Terminated) = true (what a Modelica terminate() does). With
 * terminate = false it is a discard without termination.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "fmi_test_stubs.h"

#define TOKEN "{a1b2c3d4-0000-4000-8000-0000000000c2}"
#define NSTR 128

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    double time, stop_time;
    int terminate, terminated, steps;
    char note[NSTR], echo[2 * NSTR + 2], label[NSTR];
} Inst;

#define LOG(s, st, ...) do { if ((s)->cb.logger) (s)->cb.logger((s)->cb.componentEnvironment, (s)->name, st, st ? "logStatusDiscard" : "logAll", __VA_ARGS__); } while (0)

static void compute(Inst *s) { snprintf(s->echo, sizeof s->echo, "%s:%s", s->label, s->note); }

FMI2_VERSION_AND_LOGGING
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
    Inst *s;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, TOKEN)) return NULL;
    s = (Inst *)calloc(1, sizeof *s);
    if (!s) return NULL;
    s->cb = *cb;
    strncpy(s->name, name ? name : "?", sizeof s->name - 1);
    s->stop_time = 0.5;
    s->terminate = 1;
    strcpy(s->label, "stopper");
    compute(s);
    return s;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real stop) {
    ((Inst *)c)->time = t0; return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { compute((Inst *)c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2Error; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real v[]) {
    Inst *s = (Inst *)c; size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 0) v[i] = s->time;
        else if (vr[i] == 1) v[i] = s->stop_time;
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real v[]) {
    Inst *s = (Inst *)c; size_t i;
    for (i = 0; i < nvr; i++) { if (vr[i] != 1) return fmi2Error; s->stop_time = v[i]; }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer v[]) {
    Inst *s = (Inst *)c; size_t i;
    for (i = 0; i < nvr; i++) { if (vr[i] != 6) return fmi2Error; v[i] = s->steps; }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer v[]) { return nvr ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean v[]) {
    Inst *s = (Inst *)c; size_t i;
    for (i = 0; i < nvr; i++) { if (vr[i] != 2) return fmi2Error; v[i] = s->terminate; }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean v[]) {
    Inst *s = (Inst *)c; size_t i;
    for (i = 0; i < nvr; i++) { if (vr[i] != 2) return fmi2Error; s->terminate = v[i] ? 1 : 0; }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String v[]) {
    Inst *s = (Inst *)c; size_t i;
    compute(s);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 3) v[i] = s->note;
        else if (vr[i] == 4) v[i] = s->echo;
        else if (vr[i] == 5) v[i] = s->label;
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String v[]) {
    Inst *s = (Inst *)c; size_t i;
    for (i = 0; i < nvr; i++) {
        char *dst = vr[i] == 3 ? s->note : (vr[i] == 5 ? s->label : NULL);
        if (!dst) return fmi2Error;
        strncpy(dst, v[i] ? v[i] : "", NSTR - 1);
        dst[NSTR - 1] = 0;
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    Inst *s = (Inst *)c;
    if (s->terminated) {
        LOG(s, fmi2Error, "fmi2DoStep after termination");
        return fmi2Error;
    }
    if (t + h > s->stop_time * (1.0 + 1e-12)) {
        s->time = s->stop_time > t ? s->stop_time : t;
        s->terminated = s->terminate;
        LOG(s, fmi2Discard, "stop_time %g reached in the step from t = %g to %g%s", s->stop_time, t, t + h,
            s->terminate ? ": terminate" : " (no termination)");
        return fmi2Discard;
    }
    s->time = t + h;
    s->steps += 1;
    return fmi2OK;
}
FMI2_CS_SYNCHRONOUS(((Inst *)c)->time)
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    if (k == fmi2Terminated) { *v = ((Inst *)c)->terminated; return fmi2OK; }
    return fmi2Discard;
}
FMI2_NO_FMU_STATE
FMI2_NO_SERIALIZATION_NO_DERIVATIVES
