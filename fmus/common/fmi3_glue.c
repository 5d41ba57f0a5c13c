/*
 * The fmi3* Co-Simulation entry points: each maps onto core.c with its own name for messages.
 *
 * The models have scalar Float64 and Int32 variables, no events, clocks or arrays. FMI 3.0's
 * independent variable `time` has the value reference VR_TIME. Every function of the standard
 * that these models do not provide is in the generated fmi3_stubs.c and returns fmi3Error with a
 * message; every refusal here does the same, saying what was wrong.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "fmi3Functions.h"

/* FMI 3.0's logger takes a finished string. */
static void emit(Instance *inst, Status status, const char *category, const char *text) {
    fmi3LogMessageCallback logger = (fmi3LogMessageCallback)inst->host_logger;
    if (logger) logger((fmi3InstanceEnvironment)inst->host_environment, (fmi3Status)status, category, text);
}

/* Used by fmi3_stubs.c for every function the models do not provide. */
COSIM_INTERNAL fmi3Status cosim_fmi3_unsupported(fmi3Instance instance, const char *function) {
    Instance *inst = (Instance *)instance;
    if (inst) log_error(inst, "%s: not provided by " MODEL_IDENTIFIER " (a Co-Simulation FMU without events, clocks or arrays).", function);
    return fmi3Error;
}

static int scalar_counts(Instance *inst, const char *function, size_t nvr, size_t n_values) {
    if (nvr == n_values) return 1;
    log_error(inst, "%s: every variable of " MODEL_IDENTIFIER " is a scalar: expected nValues = %zu but found %zu.", function,
              nvr, n_values);
    return 0;
}

/* ---- inquiry ---- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[]) {
    return (fmi3Status)core_set_debug_logging((Instance *)instance, "fmi3SetDebugLogging", loggingOn, nCategories, categories);
}

/* ---- creation and destruction ---- */

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)eventModeUsed; /* the models have no events: Event Mode is never entered */
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (!instantiationToken || strcmp(instantiationToken, MODEL_GUID) != 0) {
        if (logMessage) {
            char text[256];
            snprintf(text, sizeof text, "fmi3InstantiateCoSimulation: expected instantiationToken %s but was %s.", MODEL_GUID,
                     instantiationToken ? instantiationToken : "NULL");
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", text);
        }
        return NULL;
    }
    Instance *inst = core_instantiate(instanceName ? instanceName : "", loggingOn, calloc, free, emit, instanceEnvironment,
                                      (void (*)(void))logMessage);
    if (inst) log_call(inst, "fmi3InstantiateCoSimulation: instantiationToken %s", instantiationToken);
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: " MODEL_IDENTIFIER " supports only Co-Simulation.");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: " MODEL_IDENTIFIER " supports only Co-Simulation.");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (!inst) return;
    log_call(inst, "fmi3FreeInstance");
    core_free(inst);
}

/* ---- initialisation, termination, reset ---- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *inst = (Instance *)instance;
    (void)toleranceDefined;
    (void)tolerance; /* exact propagation or a fixed-step RK4: no tolerance to use */
    Status status = core_setup(inst, "fmi3EnterInitializationMode", startTime, stopTimeDefined, stopTime);
    if (status != STATUS_OK) return (fmi3Status)status;
    return (fmi3Status)core_enter_initialization(inst, "fmi3EnterInitializationMode");
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return (fmi3Status)core_exit_initialization((Instance *)instance, "fmi3ExitInitializationMode");
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    /* Without Event Mode the instance is in Step Mode as soon as initialisation ends. */
    return allowed(inst, "fmi3EnterStepMode", MODE_STEP_COMPLETE) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    return cosim_fmi3_unsupported(instance, "fmi3EnterEventMode");
}

fmi3Status fmi3Terminate(fmi3Instance instance) { return (fmi3Status)core_terminate((Instance *)instance, "fmi3Terminate"); }

fmi3Status fmi3Reset(fmi3Instance instance) { return (fmi3Status)core_reset((Instance *)instance, "fmi3Reset"); }

/* ---- getting and setting values ---- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    static const char function[] = "fmi3GetFloat64";
    if (!inst || !scalar_counts(inst, function, nValueReferences, nValues)) return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++) {
        if (valueReferences && valueReferences[i] == VR_TIME) {
            /* The independent variable: one value at a time, the others from the core. */
            for (size_t j = 0; j < nValueReferences; j++) {
                if (valueReferences[j] == VR_TIME) {
                    if (!allowed(inst, function, ANY_MODE)) return fmi3Error;
                    values[j] = inst->s.time;
                } else if (core_get_real(inst, function, &valueReferences[j], 1, &values[j]) != STATUS_OK) {
                    return fmi3Error;
                }
            }
            return fmi3OK;
        }
    }
    return (fmi3Status)core_get_real(inst, function, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    if (!inst || !scalar_counts(inst, "fmi3SetFloat64", nValueReferences, nValues)) return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++) {
        if (valueReferences && valueReferences[i] == VR_TIME) {
            log_error(inst, "fmi3SetFloat64: 'time' is the independent variable and cannot be set.");
            return fmi3Error;
        }
    }
    return (fmi3Status)core_set_real(inst, "fmi3SetFloat64", valueReferences, nValueReferences, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    if (!inst || !scalar_counts(inst, "fmi3GetInt32", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)core_get_integer(inst, "fmi3GetInt32", valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    if (!inst || !scalar_counts(inst, "fmi3SetInt32", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)core_set_integer(inst, "fmi3SetInt32", valueReferences, nValueReferences, values);
}

/* ---- FMU state ---- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)core_get_state((Instance *)instance, "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    return (fmi3Status)core_set_state((Instance *)instance, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)core_free_state((Instance *)instance, "fmi3FreeFMUState", FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    (void)FMUState;
    return (fmi3Status)core_serialized_state_size((Instance *)instance, "fmi3SerializedFMUStateSize", size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    return (fmi3Status)core_serialize((Instance *)instance, "fmi3SerializeFMUState", FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState *FMUState) {
    return (fmi3Status)core_deserialize((Instance *)instance, "fmi3DeserializeFMUState", serializedState, size, FMUState);
}

/* ---- Co-Simulation ---- */

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    if (!inst || !scalar_counts(inst, "fmi3GetOutputDerivatives", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)core_get_output_derivatives(inst, "fmi3GetOutputDerivatives", valueReferences, nValueReferences, orders,
                                                   values);
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *inst = (Instance *)instance;
    (void)noSetFMUStatePriorToCurrentPoint;
    Status status = core_do_step(inst, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime && inst) *lastSuccessfulTime = inst->s.time;
    return (fmi3Status)status;
}
