/* Instantiates, steps, resets, saves and restores state and frees an FMU
 * many times, for valgrind memcheck (tests/test_hardening.py).
 *
 *   lifecycle_driver FMI_VERSION LIBRARY TOKEN VR_TAU VR_N_MODES CYCLES */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...)
{
    (void)env; (void)name; (void)status; (void)category; (void)message;
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env; (void)status; (void)category; (void)message;
}

#define LOAD(T, name) T *name = (T *)dlsym(lib, #name); if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }
#define CHECK(call) do { if ((call) > 1) { fprintf(stderr, "%s failed\n", #call); return 3; } } while (0)

static int run2(void *lib, const char *token, unsigned vr_tau, unsigned vr_modes, int cycles)
{
    LOAD(fmi2InstantiateTYPE, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    LOAD(fmi2SetIntegerTYPE, fmi2SetInteger)
    LOAD(fmi2SetRealTYPE, fmi2SetReal)
    LOAD(fmi2DoStepTYPE, fmi2DoStep)
    LOAD(fmi2ResetTYPE, fmi2Reset)
    LOAD(fmi2GetFMUstateTYPE, fmi2GetFMUstate)
    LOAD(fmi2SetFMUstateTYPE, fmi2SetFMUstate)
    LOAD(fmi2FreeFMUstateTYPE, fmi2FreeFMUstate)
    LOAD(fmi2SerializedFMUstateSizeTYPE, fmi2SerializedFMUstateSize)
    LOAD(fmi2SerializeFMUstateTYPE, fmi2SerializeFMUstate)
    LOAD(fmi2DeSerializeFMUstateTYPE, fmi2DeSerializeFMUstate)
    LOAD(fmi2TerminateTYPE, fmi2Terminate)
    LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    fmi2CallbackFunctions cb = {logger2, calloc, free, NULL, NULL};
    for (int c = 0; c < cycles; c++) {
        fmi2Component comp = fmi2Instantiate("cycle", fmi2CoSimulation, token, "file:///tmp/", &cb, fmi2False, fmi2False);
        if (!comp) return 4;
        for (int r = 0; r < 2; r++) {
            fmi2Integer modes = 1 + (c + r) % 8;
            CHECK(fmi2SetupExperiment(comp, fmi2False, 0.0, 0.0, fmi2False, 0.0));
            CHECK(fmi2SetInteger(comp, &vr_modes, 1, &modes));
            CHECK(fmi2EnterInitializationMode(comp));
            CHECK(fmi2ExitInitializationMode(comp));
            fmi2FMUstate state = NULL, copy = NULL;
            CHECK(fmi2GetFMUstate(comp, &state));
            for (int k = 0; k < 50; k++) {
                fmi2Real u = k < 10 ? 1.0 : 0.0;
                CHECK(fmi2SetReal(comp, &vr_tau, 1, &u));
                CHECK(fmi2DoStep(comp, k * 1e-3, k % 7 ? 1e-3 : 1e-3, fmi2True));
            }
            size_t size = 0;
            CHECK(fmi2SerializedFMUstateSize(comp, state, &size));
            fmi2Byte *bytes = malloc(size);
            CHECK(fmi2SerializeFMUstate(comp, state, bytes, size));
            CHECK(fmi2DeSerializeFMUstate(comp, bytes, size, &copy));
            free(bytes);
            CHECK(fmi2SetFMUstate(comp, copy));
            CHECK(fmi2FreeFMUstate(comp, &copy));
            CHECK(fmi2FreeFMUstate(comp, &state));
            fmi2Real bad = 0.0 / 0.0;
            if (fmi2SetReal(comp, &vr_tau, 1, &bad) != fmi2Error) return 5;  /* refused, not crashed */
            CHECK(fmi2Terminate(comp));
            CHECK(fmi2Reset(comp));
        }
        fmi2FreeInstance(comp);
    }
    if (fmi2Instantiate("bad", fmi2CoSimulation, "{not-the-token}", "", &cb, fmi2False, fmi2False) != NULL) return 6;
    return 0;
}

static int run3(void *lib, const char *token, unsigned vr_tau, unsigned vr_modes, int cycles)
{
    LOAD(fmi3InstantiateCoSimulationTYPE, fmi3InstantiateCoSimulation)
    LOAD(fmi3EnterInitializationModeTYPE, fmi3EnterInitializationMode)
    LOAD(fmi3ExitInitializationModeTYPE, fmi3ExitInitializationMode)
    LOAD(fmi3SetInt32TYPE, fmi3SetInt32)
    LOAD(fmi3SetFloat64TYPE, fmi3SetFloat64)
    LOAD(fmi3DoStepTYPE, fmi3DoStep)
    LOAD(fmi3ResetTYPE, fmi3Reset)
    LOAD(fmi3GetFMUStateTYPE, fmi3GetFMUState)
    LOAD(fmi3SetFMUStateTYPE, fmi3SetFMUState)
    LOAD(fmi3FreeFMUStateTYPE, fmi3FreeFMUState)
    LOAD(fmi3TerminateTYPE, fmi3Terminate)
    LOAD(fmi3FreeInstanceTYPE, fmi3FreeInstance)
    for (int c = 0; c < cycles; c++) {
        fmi3Instance inst = fmi3InstantiateCoSimulation("cycle", token, "/tmp", fmi3False, fmi3False, fmi3False,
                                                        fmi3False, NULL, 0, NULL, logger3, NULL);
        if (!inst) return 4;
        for (int r = 0; r < 2; r++) {
            fmi3Int32 modes = 1 + (c + r) % 8;
            CHECK(fmi3SetInt32(inst, &vr_modes, 1, &modes, 1));
            CHECK(fmi3EnterInitializationMode(inst, fmi3False, 0.0, 0.0, fmi3False, 0.0));
            CHECK(fmi3ExitInitializationMode(inst));
            fmi3FMUState state = NULL;
            CHECK(fmi3GetFMUState(inst, &state));
            fmi3Boolean a, b, e;
            fmi3Float64 last;
            for (int k = 0; k < 50; k++) {
                fmi3Float64 u = k < 10 ? 1.0 : 0.0;
                CHECK(fmi3SetFloat64(inst, &vr_tau, 1, &u, 1));
                CHECK(fmi3DoStep(inst, k * 1e-3, 1e-3, fmi3True, &a, &b, &e, &last));
            }
            CHECK(fmi3SetFMUState(inst, state));
            CHECK(fmi3FreeFMUState(inst, &state));
            CHECK(fmi3Terminate(inst));
            CHECK(fmi3Reset(inst));
        }
        fmi3FreeInstance(inst);
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc != 7) {
        fprintf(stderr, "usage: %s FMI_VERSION LIBRARY TOKEN VR_TAU VR_N_MODES CYCLES\n", argv[0]);
        return 2;
    }
    void *lib = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    unsigned vr_tau = (unsigned)atoi(argv[4]), vr_modes = (unsigned)atoi(argv[5]);
    int cycles = atoi(argv[6]);
    int rc = atoi(argv[1]) == 2 ? run2(lib, argv[3], vr_tau, vr_modes, cycles)
                                : run3(lib, argv[3], vr_tau, vr_modes, cycles);
    dlclose(lib);
    if (rc == 0) printf("ok\n");
    return rc;
}
