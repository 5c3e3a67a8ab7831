/* Steps an FMU's shared library directly and prints the cost of one doStep.
 *
 *   step_driver FMI_VERSION LIBRARY TOKEN VR_TAU VR_TIP VR_N_MODES N_MODES STEPS [FEEDBACK]
 *
 * prints one line: "<ns per step> <tip_angle at the end>". A step is setting
 * tau, doStep and reading tip_angle; with FEEDBACK = 1 tau also gets pyilc's
 * default PD feedback of the tip angle (0.5 N.m/rad, 0.02 N.m.s/rad at 1 ms,
 * no derivative at the first step) against sin(pi t/3): the floor for a
 * master with the same feedback. */
#include <math.h>
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...)
{
    (void)env; (void)name; (void)category;
    fprintf(stderr, "[%d] %s\n", (int)status, message);
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env; (void)category;
    fprintf(stderr, "[%d] %s\n", (int)status, message);
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

#define LOAD(lib, T, name) T name = (T)dlsym(lib, #name); if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }

int main(int argc, char **argv)
{
    if (argc != 9 && argc != 10) {
        fprintf(stderr, "usage: %s FMI_VERSION LIBRARY TOKEN VR_TAU VR_TIP VR_N_MODES N_MODES STEPS [FEEDBACK]\n",
                argv[0]);
        return 2;
    }
    int version = atoi(argv[1]);
    const char *token = argv[3];
    const unsigned vr_tau = (unsigned)atoi(argv[4]), vr_tip = (unsigned)atoi(argv[5]);
    unsigned vr_modes = (unsigned)atoi(argv[6]);
    int n_modes = atoi(argv[7]);
    long steps = atol(argv[8]);
    const double h = 1e-3;
    const int feedback = argc == 10 && atoi(argv[9]) != 0;
    double *reference = malloc((size_t)steps * sizeof(double)), e_previous = 0.0;
    if (!reference) return 2;
    for (long k = 0; k < steps; k++) reference[k] = sin(3.14159265358979323846 * (double)k * h / 3.0);
    void *lib = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    double start, stop, tip = 0.0;
    if (version == 2) {
        LOAD(lib, fmi2InstantiateTYPE *, fmi2Instantiate)
        LOAD(lib, fmi2SetupExperimentTYPE *, fmi2SetupExperiment)
        LOAD(lib, fmi2EnterInitializationModeTYPE *, fmi2EnterInitializationMode)
        LOAD(lib, fmi2ExitInitializationModeTYPE *, fmi2ExitInitializationMode)
        LOAD(lib, fmi2SetIntegerTYPE *, fmi2SetInteger)
        LOAD(lib, fmi2SetRealTYPE *, fmi2SetReal)
        LOAD(lib, fmi2GetRealTYPE *, fmi2GetReal)
        LOAD(lib, fmi2DoStepTYPE *, fmi2DoStep)
        LOAD(lib, fmi2FreeInstanceTYPE *, fmi2FreeInstance)
        fmi2CallbackFunctions cb = {logger2, calloc, free, NULL, NULL};
        fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, token, "", &cb, fmi2False, fmi2False);
        if (!c) return 3;
        fmi2Integer modes = n_modes;
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        if (fmi2SetInteger(c, &vr_modes, 1, &modes) != fmi2OK) return 3;
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        start = now();
        for (long k = 0; k < steps; k++) {
            fmi2Real u = k < 100 ? 1.0 : 0.0;
            if (feedback) {
                double e = reference[k] - tip;
                u += 0.5 * e + (k ? 20.0 * (e - e_previous) : 0.0);
                e_previous = e;
            }
            fmi2SetReal(c, &vr_tau, 1, &u);
            if (fmi2DoStep(c, k * h, h, fmi2True) != fmi2OK) return 4;
            fmi2GetReal(c, &vr_tip, 1, &tip);
        }
        stop = now();
        fmi2FreeInstance(c);
    } else {
        LOAD(lib, fmi3InstantiateCoSimulationTYPE *, fmi3InstantiateCoSimulation)
        LOAD(lib, fmi3EnterInitializationModeTYPE *, fmi3EnterInitializationMode)
        LOAD(lib, fmi3ExitInitializationModeTYPE *, fmi3ExitInitializationMode)
        LOAD(lib, fmi3SetInt32TYPE *, fmi3SetInt32)
        LOAD(lib, fmi3SetFloat64TYPE *, fmi3SetFloat64)
        LOAD(lib, fmi3GetFloat64TYPE *, fmi3GetFloat64)
        LOAD(lib, fmi3DoStepTYPE *, fmi3DoStep)
        LOAD(lib, fmi3FreeInstanceTYPE *, fmi3FreeInstance)
        fmi3Instance c = fmi3InstantiateCoSimulation("bench", token, "", fmi3False, fmi3False, fmi3False, fmi3False,
                                                     NULL, 0, NULL, logger3, NULL);
        if (!c) return 3;
        fmi3Int32 modes = n_modes;
        if (fmi3SetInt32(c, &vr_modes, 1, &modes, 1) != fmi3OK) return 3;
        fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
        fmi3ExitInitializationMode(c);
        fmi3Boolean event, terminate, early;
        fmi3Float64 last;
        start = now();
        for (long k = 0; k < steps; k++) {
            fmi3Float64 u = k < 100 ? 1.0 : 0.0;
            if (feedback) {
                double e = reference[k] - tip;
                u += 0.5 * e + (k ? 20.0 * (e - e_previous) : 0.0);
                e_previous = e;
            }
            fmi3SetFloat64(c, &vr_tau, 1, &u, 1);
            if (fmi3DoStep(c, k * h, h, fmi3True, &event, &terminate, &early, &last) != fmi3OK) return 4;
            fmi3GetFloat64(c, &vr_tip, 1, &tip, 1);
        }
        stop = now();
        fmi3FreeInstance(c);
    }
    free(reference);
    printf("%.3f %.17g\n", 1e9 * (stop - start) / (double)steps, tip);
    dlclose(lib);
    return 0;
}
