/*
 * The fmi2* Co-Simulation entry points: each maps onto core.c with its own name for messages.
 * Every refusal returns fmi2Error and logs a message that says what was wrong.
 */
#include <string.h>

#include "core.h"
#include "fmi2Functions.h"

/* The host's callbacks, copied at instantiation: the instance's host_environment points at them. */
static fmi2CallbackFunctions *callbacks_of(Instance *inst) { return (fmi2CallbackFunctions *)inst->host_environment; }

/* The host's logger is variadic; the core hands over finished text, passed as an argument, never
 * as the format: it may contain '%'. */
static void emit(Instance *inst, Status status, const char *category, const char *text) {
    fmi2CallbackFunctions *callbacks = callbacks_of(inst);
    if (callbacks->logger)
        callbacks->logger(callbacks->componentEnvironment, inst->instance_name, (fmi2Status)status, category, "%s", text);
}

/* ---- inquiry ---- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    return (fmi2Status)core_set_debug_logging((Instance *)c, "fmi2SetDebugLogging", loggingOn, nCategories, categories);
}

/* ---- creation and destruction ---- */

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    const char *name = instanceName ? instanceName : "";
    if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (functions->logger) {
            if (fmuType != fmi2CoSimulation)
                functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                                  "fmi2Instantiate: " MODEL_IDENTIFIER " supports only fmi2CoSimulation.");
            else
                functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                                  "fmi2Instantiate: expected GUID %s but was %s.", MODEL_GUID,
                                  fmuGUID ? fmuGUID : "NULL");
        }
        return NULL;
    }
    /* The instance keeps a copy of the host's callbacks, the environment the logger is given back. */
    fmi2CallbackFunctions *copy = (fmi2CallbackFunctions *)functions->allocateMemory(1, sizeof *copy);
    if (!copy) return NULL;
    *copy = *functions;
    Instance *inst = core_instantiate(name, loggingOn, copy->allocateMemory, copy->freeMemory, emit, copy, NULL);
    if (!inst) {
        functions->freeMemory(copy);
        return NULL;
    }
    log_call(inst, "fmi2Instantiate: GUID %s", fmuGUID);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    log_call(inst, "fmi2FreeInstance");
    fmi2CallbackFunctions *copy = callbacks_of(inst);
    fmi2CallbackFreeMemory free_memory = copy->freeMemory;
    core_free(inst);
    free_memory(copy);
}

/* ---- initialisation, termination, reset ---- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance; /* exact propagation or a fixed-step RK4: no tolerance to use */
    return (fmi2Status)core_setup((Instance *)c, "fmi2SetupExperiment", startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return (fmi2Status)core_enter_initialization((Instance *)c, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return (fmi2Status)core_exit_initialization((Instance *)c, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) { return (fmi2Status)core_terminate((Instance *)c, "fmi2Terminate"); }

fmi2Status fmi2Reset(fmi2Component c) { return (fmi2Status)core_reset((Instance *)c, "fmi2Reset"); }

/* ---- getting and setting values ---- */


fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return (fmi2Status)core_get_real((Instance *)c, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return (fmi2Status)core_get_integer((Instance *)c, "fmi2GetInteger", vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)value;
    return (fmi2Status)core_no_such_type((Instance *)c, "fmi2GetBoolean", GET_MODES, "Boolean", vr, nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)value;
    return (fmi2Status)core_no_such_type((Instance *)c, "fmi2GetString", GET_MODES, "String", vr, nvr);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return (fmi2Status)core_set_real((Instance *)c, "fmi2SetReal", vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    return (fmi2Status)core_set_integer((Instance *)c, "fmi2SetInteger", vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)value;
    return (fmi2Status)core_no_such_type((Instance *)c, "fmi2SetBoolean", SET_MODES, "Boolean", vr, nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)value;
    return (fmi2Status)core_no_such_type((Instance *)c, "fmi2SetString", SET_MODES, "String", vr, nvr);
}

/* ---- FMU state ---- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return (fmi2Status)core_get_state((Instance *)c, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return (fmi2Status)core_set_state((Instance *)c, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return (fmi2Status)core_free_state((Instance *)c, "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    return (fmi2Status)core_serialized_state_size((Instance *)c, "fmi2SerializedFMUstateSize", size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    return (fmi2Status)core_serialize((Instance *)c, "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate) {
    return (fmi2Status)core_deserialize((Instance *)c, "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState,
                                        size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    Instance *inst = (Instance *)c;
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    if (!allowed(inst, "fmi2GetDirectionalDerivative", ANY_MODE)) return fmi2Error;
    log_error(inst, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative = false).");
    return fmi2Error;
}

/* ---- Co-Simulation ---- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    return (fmi2Status)core_set_input_derivatives((Instance *)c, "fmi2SetRealInputDerivatives", vr, nvr, order, value);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    return (fmi2Status)core_get_output_derivatives((Instance *)c, "fmi2GetRealOutputDerivatives", vr, nvr, order, value);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)core_do_step((Instance *)c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    log_error(inst, "fmi2CancelStep: doStep is synchronous in " MODEL_IDENTIFIER "; there is no step to cancel.");
    return fmi2Error;
}

static fmi2Status no_status(Instance *inst, const char *function) {
    if (inst) log_error(inst, "%s: doStep is synchronous in " MODEL_IDENTIFIER "; there is no pending status.", function);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return no_status((Instance *)c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = (Instance *)c;
    if (inst && s == fmi2LastSuccessfulTime && value) {
        *value = inst->s.time;
        return fmi2OK;
    }
    return no_status(inst, "fmi2GetRealStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return no_status((Instance *)c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    return no_status((Instance *)c, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return no_status((Instance *)c, "fmi2GetStringStatus");
}
