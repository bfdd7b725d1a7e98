/*
 * fmi2_host.c: a minimal FMI 2.0 co-simulation host in C, compiled by the tests (and the
 * benchmark) with gcc. No Python anywhere in it: it dlopens an FMU's binary and drives it.
 *
 *   fmi2_host LIBRARY UNZIPDIR GUID CYCLES STEPS VR [INPUT_VR INPUT_VALUE]
 *
 * CYCLES times: instantiate, set up, initialise, (set INPUT_VR), STEPS steps of 1 ms with
 * one fmi2GetReal(VR) after each, terminate, free. Prints "value <last VR>" and
 * "per_step_us <median over cycles of the wall time of one doStep + getReal>"; every FMU
 * log message goes to stdout as "log: ...". Exit code 0 only if every call returned fmi2OK.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    char buf[8192];
    va_list ap;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    printf("log: [%s] %s status %d: %s\n", category ? category : "", name ? name : "", (int)status, buf);
    fflush(stdout);
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); \
    if (!name) { printf("missing %s\n", #name); return 3; }
#define CHECK(call) do { fmi2Status s_ = (call); if (s_ != fmi2OK) { \
    printf("%s returned %d\n", #call, (int)s_); return 4; } } while (0)

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: %s LIBRARY UNZIPDIR GUID CYCLES STEPS VR [INPUT_VR INPUT_VALUE]\n", argv[0]);
        return 2;
    }
    const char *library = argv[1], *unzip = argv[2], *guid = argv[3];
    int cycles = atoi(argv[4]), steps = atoi(argv[5]);
    fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[6]);
    int has_input = argc >= 9;
    fmi2ValueReference in_vr = has_input ? (fmi2ValueReference)atoi(argv[7]) : 0;
    fmi2Real in_value = has_input ? atof(argv[8]) : 0.0;

    void *lib = dlopen(library, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("cannot load %s: %s\n", library, dlerror()); return 3; }
    LOAD(fmi2Instantiate) LOAD(fmi2FreeInstance) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2SetReal) LOAD(fmi2Terminate)

    char resources[4200];
    snprintf(resources, sizeof resources, "file://%s/resources", unzip);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    double *per_step = calloc((size_t)cycles, sizeof(double));
    fmi2Real value = 0.0;
    for (int k = 0; k < cycles; k++) {
        fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, guid, resources, &cb, fmi2False, fmi2False);
        if (!c) { printf("fmi2Instantiate returned NULL\n"); return 5; }
        CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        CHECK(fmi2EnterInitializationMode(c));
        if (has_input) CHECK(fmi2SetReal(c, &in_vr, 1, &in_value));
        CHECK(fmi2ExitInitializationMode(c));
        double t0 = now();
        for (int i = 0; i < steps; i++) {
            CHECK(fmi2DoStep(c, i * 1e-3, 1e-3, fmi2True));
            CHECK(fmi2GetReal(c, &vr, 1, &value));
        }
        per_step[k] = steps ? (now() - t0) / steps * 1e6 : 0.0;
        CHECK(fmi2Terminate(c));
        fmi2FreeInstance(c);
    }
    qsort(per_step, (size_t)cycles, sizeof(double), cmp);
    printf("value %.17g\nper_step_us %.3f\n", value, cycles ? per_step[cycles / 2] : 0.0);
    free(per_step);
    return 0;
}
