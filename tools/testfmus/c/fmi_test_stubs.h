/* fmi_test_stubs.h: the FMI functions that the C test FMUs of this folder (cosim_models.c,
 * stopper.c, ball.c, alltypes3.c) implement alike, written once.
 *
 * Include it after fmi2Functions.h or fmi3Functions.h; each macro below expands to the
 * function definitions it names. What a test FMU does differently (its values, steps,
 * events, status queries it answers) stays in its own file.
 *
 * The FMU-state macros need `typedef struct {...} Data;` (everything that is the state) and
 * an instance type `Inst` with a member `Data d`: a state is a malloc'ed copy of `d`.
 */
#ifndef FMI_TEST_STUBS_H
#define FMI_TEST_STUBS_H

#include <stdlib.h>

/* The FMU state is a malloc'ed copy of the instance's `Data d`, in FMI 2.0 or 3.0: P is the
 * prefix (fmi2, fmi3), STATE and INSTANCE the two names the versions spell differently. */
#define FMU_STATE_AS_COPY_OF_DATA(P, STATE, INSTANCE) \
P##Status P##Get##STATE(P##INSTANCE c, P##STATE *st) { \
    Data *copy = *st ? (Data *)*st : (Data *)malloc(sizeof(Data)); \
    if (!copy) return P##Error; \
    *copy = ((Inst *)c)->d; *st = copy; return P##OK; \
} \
P##Status P##Set##STATE(P##INSTANCE c, P##STATE st) { ((Inst *)c)->d = *(Data *)st; return P##OK; } \
P##Status P##Free##STATE(P##INSTANCE c, P##STATE *st) { free(*st); *st = NULL; return P##OK; }
#define FMI2_FMU_STATE_AS_COPY_OF_DATA FMU_STATE_AS_COPY_OF_DATA(fmi2, FMUstate, Component)
#define FMI3_FMU_STATE_AS_COPY_OF_DATA FMU_STATE_AS_COPY_OF_DATA(fmi3, FMUState, Instance)

#ifdef fmi2Functions_h
/* fmi2GetTypesPlatform, fmi2GetVersion, fmi2SetDebugLogging (accepted, changes nothing) */
#define FMI2_VERSION_AND_LOGGING \
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; } \
const char *fmi2GetVersion(void) { return fmi2Version; } \
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

/* no FMU state serialization, no directional derivatives */
#define FMI2_NO_SERIALIZATION_NO_DERIVATIVES \
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *n) { return fmi2Error; } \
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t n) { return fmi2Error; } \
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *st) { return fmi2Error; } \
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[]) { return fmi2Error; }

/* no FMU state at all */
#define FMI2_NO_FMU_STATE \
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) { return fmi2Error; } \
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) { return fmi2Error; } \
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) { return fmi2Error; }

/* co-simulation, synchronous steps only: no cancel, no input/output derivatives; of the
 * status queries only fmi2LastSuccessfulTime (= TIME, an expression of `c`), and
 * fmi2GetBooleanStatus left to the FMU */
#define FMI2_CS_SYNCHRONOUS(TIME) \
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; } \
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { return fmi2Discard; } \
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { \
    if (k == fmi2LastSuccessfulTime) { *v = (TIME); return fmi2OK; } \
    return fmi2Discard; \
} \
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { return fmi2Discard; } \
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { return fmi2Discard; } \
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; } \
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
#endif /* fmi2Functions_h */

#ifdef fmi3Functions_h
/* fmi3GetVersion, fmi3SetDebugLogging (accepted, changes nothing) */
#define FMI3_VERSION_AND_LOGGING \
const char *fmi3GetVersion(void) { return fmi3Version; } \
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cats[]) { return fmi3OK; }

/* no clocks, no configuration mode, no variable dependencies at run time, no derivatives,
 * no model partitions (basic FMI 3.0) */
#define FMI3_BASIC_ONLY \
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock v[]) { return fmi3Error; } \
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock v[]) { return fmi3Error; } \
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n) { return fmi3Error; } \
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dep, size_t e1[], fmi3ValueReference ind[], size_t e2[], fmi3DependencyKind k[], size_t n) { return fmi3Error; } \
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu, const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[], size_t ns, fmi3Float64 sens[], size_t nse) { return fmi3Error; } \
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu, const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[], size_t ns, fmi3Float64 sens[], size_t nse) { return fmi3Error; } \
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { return fmi3Error; } \
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { return fmi3Error; } \
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 iv[], fmi3IntervalQualifier q[]) { return fmi3Error; } \
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3UInt64 cn[], fmi3UInt64 r[], fmi3IntervalQualifier q[]) { return fmi3Error; } \
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 sh[]) { return fmi3Error; } \
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3UInt64 cn[], fmi3UInt64 r[]) { return fmi3Error; } \
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 iv[]) { return fmi3Error; } \
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 cn[], const fmi3UInt64 r[]) { return fmi3Error; } \
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 sh[]) { return fmi3Error; } \
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 cn[], const fmi3UInt64 r[]) { return fmi3Error; } \
fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Int32 o[], fmi3Float64 v[], size_t nv) { return fmi3Error; } \
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clk, fmi3Float64 t) { return fmi3Error; }
#endif /* fmi3Functions_h */

#endif /* FMI_TEST_STUBS_H */
