/* FMI 2.0 Co-Simulation interface over the engine. Every function of the
 * standard is exported; Model Exchange functions return fmi2Error. */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#include "engine.h"

typedef struct {
    fmi2CallbackFunctions callbacks;
    Instance *engine;
} Fmi2Component;

static fmi2Status to_fmi2(EngineStatus s)
{
    switch (s) {
    case ENG_OK: return fmi2OK;
    case ENG_WARNING: return fmi2Warning;
    case ENG_DISCARD: return fmi2Discard;
    case ENG_ERROR: return fmi2Error;
    default: return fmi2Fatal;
    }
}

static void log_fmi2(void *env, const char *instance_name, EngineStatus status,
                     const char *category, const char *message)
{
    const fmi2CallbackFunctions *cb = env;
    if (cb && cb->logger) {
        /* the message goes through as an argument: '%' in it is safe */
        cb->logger(cb->componentEnvironment, instance_name, to_fmi2(status), category, "%s", message);
    }
}

#define ENGINE(c) ((c) ? ((Fmi2Component *)(c))->engine : NULL)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation; /* no resources needed; the URI may or may not end in '/' */
    (void)visible;
    if (!functions) return NULL;
    Fmi2Component *c = calloc(1, sizeof(Fmi2Component));
    if (!c) return NULL;
    c->callbacks = *functions;
    if (fmuType != fmi2CoSimulation) {
        log_fmi2(&c->callbacks, instanceName ? instanceName : "", ENG_ERROR, "logStatusError",
                 "fmi2Instantiate: this FMU implements Co-Simulation only (fmuType must be fmi2CoSimulation)");
        free(c);
        return NULL;
    }
    c->engine = engine_instantiate(instanceName, fmuGUID, log_fmi2, &c->callbacks, loggingOn != fmi2False);
    if (!c->engine) {
        free(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (!c) return;
    engine_free(ENGINE(c));
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    return to_fmi2(engine_set_debug_logging(ENGINE(c), loggingOn != fmi2False, nCategories, categories));
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    return to_fmi2(engine_set_start_time(ENGINE(c), "fmi2SetupExperiment", startTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return to_fmi2(engine_enter_initialization(ENGINE(c), "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return to_fmi2(engine_exit_initialization(ENGINE(c), "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    return to_fmi2(engine_terminate(ENGINE(c), "fmi2Terminate"));
}

fmi2Status fmi2Reset(fmi2Component c)
{
    return to_fmi2(engine_reset(ENGINE(c), "fmi2Reset"));
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return to_fmi2(engine_get_real(ENGINE(c), "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return to_fmi2(engine_set_real(ENGINE(c), "fmi2SetReal", vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return to_fmi2(engine_get_int(ENGINE(c), "fmi2GetInteger", vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return to_fmi2(engine_set_int(ENGINE(c), "fmi2SetInteger", vr, nvr, value));
}

/* This FMU has no Boolean variables: any value reference is unknown. */
static fmi2Status no_such_variables(fmi2Component c, const char *fn, size_t nvr)
{
    if (nvr == 0) return ENGINE(c) ? fmi2OK : fmi2Error;
    engine_log(ENGINE(c), ENG_ERROR, LOG_ERROR, "%s: this FMU has no variables of this type", fn);
    return fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void)vr; (void)value;
    return no_such_variables(c, "fmi2GetBoolean", nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    (void)vr; (void)value;
    return no_such_variables(c, "fmi2SetBoolean", nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    return to_fmi2(engine_get_string(ENGINE(c), "fmi2GetString", vr, nvr, value));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    return to_fmi2(engine_set_string(ENGINE(c), "fmi2SetString", vr, nvr, value));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return to_fmi2(engine_get_state(ENGINE(c), "fmi2GetFMUstate", FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    return to_fmi2(engine_set_state(ENGINE(c), "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return to_fmi2(engine_free_state(ENGINE(c), "fmi2FreeFMUstate", FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    if (!ENGINE(c) || !size) return fmi2Error;
    *size = engine_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    return to_fmi2(engine_serialize_state(ENGINE(c), "fmi2SerializeFMUstate", FMUstate,
                                          (uint8_t *)serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    return to_fmi2(engine_deserialize_state(ENGINE(c), "fmi2DeSerializeFMUstate",
                                            (const uint8_t *)serializedState, size, FMUstate));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2GetDirectionalDerivative"));
}

/* ---- Co-Simulation ---- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2SetRealInputDerivatives (canInterpolateInputs is false)"));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder is 0)"));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    return to_fmi2(engine_do_step(ENGINE(c), "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2CancelStep (steps are never asynchronous)"));
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2GetStatus (steps are never asynchronous)"));
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    if (!ENGINE(c) || !value) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = engine_time(ENGINE(c));
        return fmi2OK;
    }
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2GetRealStatus for this status kind"));
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2GetIntegerStatus"));
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (!ENGINE(c) || !value) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2GetBooleanStatus for this status kind"));
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2GetStringStatus"));
}

/* ---- Model Exchange: not implemented by this FMU ---- */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2EnterEventMode"));
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo)
{
    (void)fmi2eventInfo;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2NewDiscreteStates"));
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2EnterContinuousTimeMode"));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2CompletedIntegratorStep"));
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    (void)time;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2SetTime"));
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    (void)x; (void)nx;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2SetContinuousStates"));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    (void)derivatives; (void)nx;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2GetDerivatives"));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    (void)eventIndicators; (void)ni;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2GetEventIndicators"));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    (void)x; (void)nx;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2GetContinuousStates"));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    (void)x_nominal; (void)nx;
    return to_fmi2(engine_unsupported(ENGINE(c), "fmi2GetNominalsOfContinuousStates"));
}
