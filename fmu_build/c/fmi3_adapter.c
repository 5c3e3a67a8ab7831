/* FMI 3.0 Co-Simulation interface over the engine. Every function of the
 * standard is exported; those of other interface types, of clocks and of
 * variable types this FMU does not have return fmi3Error with a message. */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#include "engine.h"

typedef struct {
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
    Instance *engine;
} Fmi3Component;

static fmi3Status to_fmi3(EngineStatus s)
{
    switch (s) {
    case ENG_OK: return fmi3OK;
    case ENG_WARNING: return fmi3Warning;
    case ENG_DISCARD: return fmi3Discard;
    case ENG_ERROR: return fmi3Error;
    default: return fmi3Fatal;
    }
}

static void log_fmi3(void *env, const char *instance_name, EngineStatus status,
                     const char *category, const char *message)
{
    const Fmi3Component *c = env;
    (void)instance_name;
    if (c && c->log_message) c->log_message(c->environment, to_fmi3(status), category, message);
}

#define ENGINE(c) ((c) ? ((Fmi3Component *)(c))->engine : NULL)
#define UNSUPPORTED(c, name) to_fmi3(engine_unsupported(ENGINE(c), name))

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    return to_fmi3(engine_set_debug_logging(ENGINE(instance), loggingOn, nCategories, categories));
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU implements Co-Simulation only");
    }
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath; /* no resources needed; the path may or may not end in '/' */
    (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    Fmi3Component *c = calloc(1, sizeof(Fmi3Component));
    if (!c) return NULL;
    c->environment = instanceEnvironment;
    c->log_message = logMessage;
    if (eventModeUsed) {
        log_fmi3(c, instanceName, ENG_ERROR, "logStatusError",
                 "fmi3InstantiateCoSimulation: eventModeUsed is not supported (hasEventMode is false)");
        free(c);
        return NULL;
    }
    c->engine = engine_instantiate(instanceName, instantiationToken, log_fmi3, c, loggingOn);
    if (!c->engine) {
        free(c);
        return NULL;
    }
    return c;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU implements Co-Simulation only");
    }
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    if (!instance) return;
    engine_free(ENGINE(instance));
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    const char *fn = "fmi3EnterInitializationMode";
    if (engine_set_start_time(ENGINE(instance), fn, startTime) != ENG_OK) return fmi3Error;
    return to_fmi3(engine_enter_initialization(ENGINE(instance), fn));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return to_fmi3(engine_exit_initialization(ENGINE(instance), "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return UNSUPPORTED(instance, "fmi3EnterEventMode (hasEventMode is false)");
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    return to_fmi3(engine_terminate(ENGINE(instance), "fmi3Terminate"));
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    return to_fmi3(engine_reset(ENGINE(instance), "fmi3Reset"));
}

/* FMI 3 passes nValues separately; this FMU has scalar variables only. */
static bool scalar_counts(fmi3Instance instance, const char *fn, size_t nvr, size_t nvalues)
{
    if (nvr == nvalues) return true;
    engine_log(ENGINE(instance), ENG_ERROR, LOG_ERROR,
               "%s: nValues = %zu must equal nValueReferences = %zu (all variables are scalars)",
               fn, nvalues, nvr);
    return false;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    const char *fn = "fmi3GetFloat64";
    if (!scalar_counts(instance, fn, nValueReferences, nValues)) return fmi3Error;
    return to_fmi3(engine_get_real(ENGINE(instance), fn, valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    const char *fn = "fmi3SetFloat64";
    if (!scalar_counts(instance, fn, nValueReferences, nValues)) return fmi3Error;
    return to_fmi3(engine_set_real(ENGINE(instance), fn, valueReferences, nValueReferences, values));
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    const char *fn = "fmi3GetInt32";
    if (!scalar_counts(instance, fn, nValueReferences, nValues)) return fmi3Error;
    return to_fmi3(engine_get_int(ENGINE(instance), fn, valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues)
{
    const char *fn = "fmi3SetInt32";
    if (!scalar_counts(instance, fn, nValueReferences, nValues)) return fmi3Error;
    return to_fmi3(engine_set_int(ENGINE(instance), fn, valueReferences, nValueReferences, values));
}

/* Types this FMU has no variables of: an empty call is fine, any value
 * reference is unknown. */
static fmi3Status no_such_variables(fmi3Instance instance, const char *fn, size_t nvr)
{
    if (!ENGINE(instance)) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    engine_log(ENGINE(instance), ENG_ERROR, LOG_ERROR, "%s: this FMU has no variables of this type", fn);
    return fmi3Error;
}

#define NO_VARIABLES_GET(NAME, TYPE)                                                          \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],       \
                    size_t nValueReferences, TYPE values[], size_t nValues)                 \
    {                                                                                         \
        (void)valueReferences; (void)values; (void)nValues;                                   \
        return no_such_variables(instance, #NAME, nValueReferences);                          \
    }
#define NO_VARIABLES_SET(NAME, TYPE)                                                          \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],       \
                    size_t nValueReferences, const TYPE values[], size_t nValues)           \
    {                                                                                         \
        (void)valueReferences; (void)values; (void)nValues;                                   \
        return no_such_variables(instance, #NAME, nValueReferences);                          \
    }

NO_VARIABLES_GET(fmi3GetFloat32, fmi3Float32)
NO_VARIABLES_GET(fmi3GetInt8, fmi3Int8)
NO_VARIABLES_GET(fmi3GetUInt8, fmi3UInt8)
NO_VARIABLES_GET(fmi3GetInt16, fmi3Int16)
NO_VARIABLES_GET(fmi3GetUInt16, fmi3UInt16)
NO_VARIABLES_GET(fmi3GetUInt32, fmi3UInt32)
NO_VARIABLES_GET(fmi3GetInt64, fmi3Int64)
NO_VARIABLES_GET(fmi3GetUInt64, fmi3UInt64)
NO_VARIABLES_GET(fmi3GetBoolean, fmi3Boolean)
NO_VARIABLES_SET(fmi3SetFloat32, fmi3Float32)
NO_VARIABLES_SET(fmi3SetInt8, fmi3Int8)
NO_VARIABLES_SET(fmi3SetUInt8, fmi3UInt8)
NO_VARIABLES_SET(fmi3SetInt16, fmi3Int16)
NO_VARIABLES_SET(fmi3SetUInt16, fmi3UInt16)
NO_VARIABLES_SET(fmi3SetUInt32, fmi3UInt32)
NO_VARIABLES_SET(fmi3SetInt64, fmi3Int64)
NO_VARIABLES_SET(fmi3SetUInt64, fmi3UInt64)
NO_VARIABLES_SET(fmi3SetBoolean, fmi3Boolean)

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, fmi3String values[], size_t nValues)
{
    const char *fn = "fmi3GetString";
    if (!scalar_counts(instance, fn, nValueReferences, nValues)) return fmi3Error;
    return to_fmi3(engine_get_string(ENGINE(instance), fn, valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const fmi3String values[], size_t nValues)
{
    const char *fn = "fmi3SetString";
    if (!scalar_counts(instance, fn, nValueReferences, nValues)) return fmi3Error;
    return to_fmi3(engine_set_string(ENGINE(instance), fn, valueReferences, nValueReferences, values));
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3GetBinary", nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues)
{
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3SetBinary", nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences; (void)values;
    return no_such_variables(instance, "fmi3GetClock", nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences; (void)values;
    return no_such_variables(instance, "fmi3SetClock", nValueReferences);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return UNSUPPORTED(instance, "fmi3GetNumberOfVariableDependencies (providesPerElementDependencies is false)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return UNSUPPORTED(instance, "fmi3GetVariableDependencies (providesPerElementDependencies is false)");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return to_fmi3(engine_get_state(ENGINE(instance), "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    return to_fmi3(engine_set_state(ENGINE(instance), "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return to_fmi3(engine_free_state(ENGINE(instance), "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    if (!ENGINE(instance) || !size) return fmi3Error;
    *size = engine_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    return to_fmi3(engine_serialize_state(ENGINE(instance), "fmi3SerializeFMUState", FMUState,
                                          serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    return to_fmi3(engine_deserialize_state(ENGINE(instance), "fmi3DeserializeFMUState",
                                            serializedState, size, FMUState));
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return UNSUPPORTED(instance, "fmi3GetDirectionalDerivative (providesDirectionalDerivatives is false)");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                    size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return UNSUPPORTED(instance, "fmi3GetAdjointDerivative (providesAdjointDerivatives is false)");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return UNSUPPORTED(instance, "fmi3EnterConfigurationMode (this FMU has no structural parameters)");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return UNSUPPORTED(instance, "fmi3ExitConfigurationMode (this FMU has no structural parameters)");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    return UNSUPPORTED(instance, "fmi3GetIntervalDecimal (this FMU has no clocks)");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    return UNSUPPORTED(instance, "fmi3GetIntervalFraction (this FMU has no clocks)");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return UNSUPPORTED(instance, "fmi3GetShiftDecimal (this FMU has no clocks)");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return UNSUPPORTED(instance, "fmi3GetShiftFraction (this FMU has no clocks)");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    return UNSUPPORTED(instance, "fmi3SetIntervalDecimal (this FMU has no clocks)");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return UNSUPPORTED(instance, "fmi3SetIntervalFraction (this FMU has no clocks)");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return UNSUPPORTED(instance, "fmi3SetShiftDecimal (this FMU has no clocks)");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return UNSUPPORTED(instance, "fmi3SetShiftFraction (this FMU has no clocks)");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return UNSUPPORTED(instance, "fmi3EvaluateDiscreteStates (hasEventMode is false)");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return UNSUPPORTED(instance, "fmi3UpdateDiscreteStates (hasEventMode is false)");
}

/* ---- Model Exchange: not implemented by this FMU ---- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return UNSUPPORTED(instance, "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return UNSUPPORTED(instance, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return UNSUPPORTED(instance, "fmi3SetTime");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return UNSUPPORTED(instance, "fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates;
    return UNSUPPORTED(instance, "fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators;
    return UNSUPPORTED(instance, "fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return UNSUPPORTED(instance, "fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates;
    return UNSUPPORTED(instance, "fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return UNSUPPORTED(instance, "fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return UNSUPPORTED(instance, "fmi3GetNumberOfContinuousStates");
}

/* ---- Co-Simulation ---- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    return UNSUPPORTED(instance, "fmi3EnterStepMode (hasEventMode is false: the FMU is in Step Mode "
                       "after fmi3ExitInitializationMode)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return UNSUPPORTED(instance, "fmi3GetOutputDerivatives (maxOutputDerivativeOrder is 0)");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    fmi3Status status = to_fmi3(engine_do_step(ENGINE(instance), "fmi3DoStep", currentCommunicationPoint,
                                               communicationStepSize));
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = engine_time(ENGINE(instance));
    return status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return UNSUPPORTED(instance, "fmi3ActivateModelPartition");
}
