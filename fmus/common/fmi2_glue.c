/*
 * The fmi2* Co-Simulation entry points, shared by every model.
 *
 * Each entry point first checks, in one helper (allowed), that it is called in a mode where the
 * FMI 2.0 state machine permits it, then checks its arguments. Every refusal returns fmi2Error
 * and logs a message that says what was wrong, with expected and found values.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cosim_fmu.h"
#include "integrator.h"

#define ANY_MODE (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_TERMINATED | MODE_ERROR)
#define SERIALIZATION_MAGIC 0x434f53494d464d55ull /* "COSIMFMU" */

/* ---- logging ---- */

static void log_message(Instance *inst, fmi2Status status, const char *category, const char *format, va_list args) {
    char buffer[1024];
    vsnprintf(buffer, sizeof buffer, format, args);
    if (inst->callbacks.logger) {
        /* The message is passed as an argument, never as the format: it may contain '%'. */
        inst->callbacks.logger(inst->callbacks.componentEnvironment, inst->instance_name, status, category, "%s", buffer);
    }
}

void log_error(Instance *inst, const char *format, ...) {
    va_list args;
    va_start(args, format);
    /* Errors are always reported: a refusal without a reason helps nobody. */
    log_message(inst, fmi2Error, "logStatusError", format, args);
    va_end(args);
}

static void log_call(Instance *inst, const char *format, ...) {
    if (!inst->logging_on || !inst->log_calls) return;
    va_list args;
    va_start(args, format);
    log_message(inst, fmi2OK, "logCalls", format, args);
    va_end(args);
}

static const char *mode_name(Mode mode) {
    switch (mode) {
    case MODE_INSTANTIATED: return "instantiated";
    case MODE_INITIALIZATION: return "initialization mode";
    case MODE_STEP_COMPLETE: return "step complete";
    case MODE_TERMINATED: return "terminated";
    case MODE_ERROR: return "error";
    }
    return "unknown";
}

/* The one place where the legal call sequence is checked. */
static int allowed(Instance *inst, const char *function, int modes) {
    if (!inst) return 0;
    if (inst->s.mode & modes) return 1;
    log_error(inst, "%s must not be called in state '%s'.", function, mode_name(inst->s.mode));
    return 0;
}

/* ---- variables ---- */

static const VarInfo *variable(Instance *inst, const char *function, fmi2ValueReference vr, VarType type) {
    if (vr >= N_VARS || VARS[vr].type != type) {
        log_error(inst, "%s: unknown value reference %u for a variable of type %s.", function, vr,
                  type == TYPE_REAL ? "Real" : "Integer");
        return NULL;
    }
    return &VARS[vr];
}

/* May the variable be set now? (FMI 2.0, section 3.2.3 and 4.2.4.) */
static int settable(Instance *inst, const char *function, fmi2ValueReference vr, const VarInfo *info) {
    if (!info->has_start) {
        log_error(inst, "%s: variable '%s' (value reference %u) has causality '%s' and cannot be set.", function,
                  info->name, vr, info->causality == CAUSALITY_OUTPUT ? "output" : "calculated");
        return 0;
    }
    if (info->variability == VARIABILITY_CONSTANT) {
        log_error(inst, "%s: variable '%s' is a constant and cannot be set.", function, info->name);
        return 0;
    }
    if (inst->s.mode == MODE_STEP_COMPLETE && info->causality != CAUSALITY_INPUT &&
        info->variability != VARIABILITY_TUNABLE) {
        log_error(inst, "%s: variable '%s' is a fixed parameter and cannot be set after initialisation.", function,
                  info->name);
        return 0;
    }
    return 1;
}

static int check_range(Instance *inst, const char *function, const VarInfo *info, double value) {
    if (!isfinite(value)) {
        log_error(inst, "%s: variable '%s' must be finite, but was %.16g.", function, info->name, value);
        return 0;
    }
    if (value < info->min || value > info->max) {
        log_error(inst, "%s: variable '%s' must be in [%.16g, %.16g], but was %.16g.", function, info->name, info->min,
                  info->max, value);
        return 0;
    }
    return 1;
}

static void update_outputs(Instance *inst) {
    double u[N_INPUTS > 0 ? N_INPUTS : 1];
    cosim_inputs_at(inst, inst->s.time, u);
    model_outputs(inst, u);
}

static void set_defaults(Instance *inst) {
    memset(&inst->s, 0, sizeof inst->s);
    for (int i = 0; i < N_REAL; i++) inst->s.real[i] = REAL_START[i];
    for (int i = 0; i < N_INTEGER; i++) inst->s.integer[i] = INTEGER_START[i];
    inst->s.mode = MODE_INSTANTIATED;
}

/* ---- inquiry ---- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2SetDebugLogging", ANY_MODE)) return fmi2Error;
    inst->logging_on = loggingOn ? 1 : 0;
    inst->log_calls = loggingOn && nCategories == 0; /* no categories listed: all categories */
    for (size_t i = 0; i < nCategories; i++) {
        if (!categories[i]) continue;
        if (strcmp(categories[i], "logCalls") == 0 || strcmp(categories[i], "logAll") == 0) {
            inst->log_calls = loggingOn ? 1 : 0;
        } else if (strcmp(categories[i], "logStatusError") != 0) {
            log_error(inst, "fmi2SetDebugLogging: unknown log category '%s' (known: logAll, logCalls, logStatusError).",
                      categories[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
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
    Instance *inst = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!inst) return NULL;
    memset(inst, 0, sizeof *inst);
    inst->callbacks = *functions;
    inst->instance_name = (char *)functions->allocateMemory(strlen(name) + 1, 1);
    if (!inst->instance_name) {
        functions->freeMemory(inst);
        return NULL;
    }
    strcpy(inst->instance_name, name);
    inst->logging_on = loggingOn ? 1 : 0;
    inst->log_calls = inst->logging_on;
    set_defaults(inst);
    log_call(inst, "fmi2Instantiate: GUID %s", fmuGUID);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    log_call(inst, "fmi2FreeInstance");
    fmi2CallbackFreeMemory free_memory = inst->callbacks.freeMemory;
    free_memory(inst->instance_name);
    free_memory(inst);
}

/* ---- initialisation, termination, reset ---- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *inst = (Instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    if (!allowed(inst, "fmi2SetupExperiment", MODE_INSTANTIATED)) return fmi2Error;
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime))) {
        log_error(inst, "fmi2SetupExperiment: expected a finite startTime <= stopTime but found startTime = %.16g, stopTime = %.16g.",
                  startTime, stopTime);
        return fmi2Error;
    }
    inst->s.start_time = startTime;
    inst->s.time = startTime;
    inst->s.stop_time_defined = stopTimeDefined ? 1 : 0;
    inst->s.stop_time = stopTime;
    log_call(inst, "fmi2SetupExperiment: startTime = %.16g", startTime);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2EnterInitializationMode", MODE_INSTANTIATED)) return fmi2Error;
    inst->s.mode = MODE_INITIALIZATION;
    log_call(inst, "fmi2EnterInitializationMode");
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2ExitInitializationMode", MODE_INITIALIZATION)) return fmi2Error;
    inst->message[0] = '\0';
    if (model_initialize(inst) != 0) {
        log_error(inst, "fmi2ExitInitializationMode: %s", inst->message);
        return fmi2Error;
    }
    update_outputs(inst);
    inst->s.mode = MODE_STEP_COMPLETE;
    log_call(inst, "fmi2ExitInitializationMode");
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2Terminate", MODE_STEP_COMPLETE | MODE_ERROR)) return fmi2Error;
    inst->s.mode = MODE_TERMINATED;
    log_call(inst, "fmi2Terminate");
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2Reset", ANY_MODE)) return fmi2Error;
    set_defaults(inst);
    log_call(inst, "fmi2Reset");
    return fmi2OK;
}

/* ---- getting and setting values ---- */

#define GET_MODES (MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_TERMINATED | MODE_ERROR)
#define SET_MODES (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE)

static int check_arrays(Instance *inst, const char *function, size_t nvr, const void *vr, const void *value) {
    if (nvr > 0 && (!vr || !value)) {
        log_error(inst, "%s: the value reference and value arrays must not be NULL.", function);
        return 0;
    }
    return 1;
}

/* In Initialization Mode the outputs are initial unknowns (initial = "calculated", FMI 2.0 section 4.2.4):
 * a master may read them before fmi2ExitInitializationMode, so compute them from the start values set
 * so far, as fmi2ExitInitializationMode will. */
static int initial_outputs(Instance *inst, const char *function, const fmi2ValueReference vr[], size_t nvr) {
    if (inst->s.mode != MODE_INITIALIZATION) return 1;
    int wanted = 0;
    for (size_t i = 0; i < nvr; i++)
        if (vr[i] < N_VARS && VARS[vr[i]].causality == CAUSALITY_OUTPUT) wanted = 1;
    if (!wanted) return 1;
    inst->message[0] = '\0';
    if (model_initialize(inst) != 0) {
        log_error(inst, "%s: the outputs cannot be computed from the start values: %s", function, inst->message);
        return 0;
    }
    update_outputs(inst);
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2GetReal", GET_MODES) || !check_arrays(inst, "fmi2GetReal", nvr, vr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (!variable(inst, "fmi2GetReal", vr[i], TYPE_REAL)) return fmi2Error;
    if (!initial_outputs(inst, "fmi2GetReal", vr, nvr)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) value[i] = inst->s.real[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2GetInteger", GET_MODES) || !check_arrays(inst, "fmi2GetInteger", nvr, vr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (!variable(inst, "fmi2GetInteger", vr[i], TYPE_INTEGER)) return fmi2Error;
        value[i] = inst->s.integer[vr[i] - N_REAL];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *inst = (Instance *)c;
    (void)value;
    if (!allowed(inst, "fmi2GetBoolean", GET_MODES)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    log_error(inst, "fmi2GetBoolean: " MODEL_IDENTIFIER " has no Boolean variables (value reference %u).", vr ? vr[0] : 0);
    return fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *inst = (Instance *)c;
    (void)value;
    if (!allowed(inst, "fmi2GetString", GET_MODES)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    log_error(inst, "fmi2GetString: " MODEL_IDENTIFIER " has no String variables (value reference %u).", vr ? vr[0] : 0);
    return fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2SetReal", SET_MODES) || !check_arrays(inst, "fmi2SetReal", nvr, vr, value)) return fmi2Error;
    /* Check every value before changing any, so a refused call leaves the instance unchanged. */
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *info = variable(inst, "fmi2SetReal", vr[i], TYPE_REAL);
        if (!info || !settable(inst, "fmi2SetReal", vr[i], info) || !check_range(inst, "fmi2SetReal", info, value[i]))
            return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++) inst->s.real[vr[i]] = value[i];
    if (inst->s.mode == MODE_STEP_COMPLETE) update_outputs(inst); /* direct feedthrough, e.g. applied fin angle */
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2SetInteger", SET_MODES) || !check_arrays(inst, "fmi2SetInteger", nvr, vr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *info = variable(inst, "fmi2SetInteger", vr[i], TYPE_INTEGER);
        if (!info || !settable(inst, "fmi2SetInteger", vr[i], info) || !check_range(inst, "fmi2SetInteger", info, value[i]))
            return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++) inst->s.integer[vr[i] - N_REAL] = value[i];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *inst = (Instance *)c;
    (void)value;
    if (!allowed(inst, "fmi2SetBoolean", SET_MODES)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    log_error(inst, "fmi2SetBoolean: " MODEL_IDENTIFIER " has no Boolean variables (value reference %u).", vr ? vr[0] : 0);
    return fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *inst = (Instance *)c;
    (void)value;
    if (!allowed(inst, "fmi2SetString", SET_MODES)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    log_error(inst, "fmi2SetString: " MODEL_IDENTIFIER " has no String variables (value reference %u).", vr ? vr[0] : 0);
    return fmi2Error;
}

/* ---- FMU state ---- */

typedef struct {
    unsigned long long magic;
    char guid[64];
    size_t size;
} SerializationHeader;

#define STATE_MODES (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_TERMINATED | MODE_ERROR)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2GetFMUstate", STATE_MODES)) return fmi2Error;
    if (!FMUstate) {
        log_error(inst, "fmi2GetFMUstate: FMUstate must not be NULL.");
        return fmi2Error;
    }
    ModelState *saved = (ModelState *)*FMUstate;
    if (!saved) {
        saved = (ModelState *)inst->callbacks.allocateMemory(1, sizeof(ModelState));
        if (!saved) {
            log_error(inst, "fmi2GetFMUstate: out of memory.");
            return fmi2Error;
        }
    }
    memcpy(saved, &inst->s, sizeof(ModelState));
    *FMUstate = saved;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2SetFMUstate", STATE_MODES)) return fmi2Error;
    if (!FMUstate) {
        log_error(inst, "fmi2SetFMUstate: FMUstate must not be NULL.");
        return fmi2Error;
    }
    memcpy(&inst->s, FMUstate, sizeof(ModelState));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2FreeFMUstate", STATE_MODES)) return fmi2Error;
    if (FMUstate && *FMUstate) {
        inst->callbacks.freeMemory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Instance *inst = (Instance *)c;
    (void)FMUstate;
    if (!allowed(inst, "fmi2SerializedFMUstateSize", STATE_MODES)) return fmi2Error;
    *size = sizeof(SerializationHeader) + sizeof(ModelState);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2SerializeFMUstate", STATE_MODES)) return fmi2Error;
    size_t expected = sizeof(SerializationHeader) + sizeof(ModelState);
    if (!FMUstate || !serializedState || size != expected) {
        log_error(inst, "fmi2SerializeFMUstate: expected a state and a buffer of %zu bytes but found %zu.", expected, size);
        return fmi2Error;
    }
    SerializationHeader header;
    memset(&header, 0, sizeof header);
    header.magic = SERIALIZATION_MAGIC;
    strncpy(header.guid, MODEL_GUID, sizeof header.guid - 1);
    header.size = sizeof(ModelState);
    memcpy(serializedState, &header, sizeof header);
    memcpy(serializedState + sizeof header, FMUstate, sizeof(ModelState));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2DeSerializeFMUstate", STATE_MODES)) return fmi2Error;
    size_t expected = sizeof(SerializationHeader) + sizeof(ModelState);
    SerializationHeader header;
    if (!serializedState || !FMUstate || size != expected) {
        log_error(inst, "fmi2DeSerializeFMUstate: expected %zu bytes but found %zu.", expected, size);
        return fmi2Error;
    }
    memcpy(&header, serializedState, sizeof header);
    if (header.magic != SERIALIZATION_MAGIC || strncmp(header.guid, MODEL_GUID, sizeof header.guid) != 0 ||
        header.size != sizeof(ModelState)) {
        log_error(inst, "fmi2DeSerializeFMUstate: the bytes are not a serialized state of " MODEL_IDENTIFIER " %s.", MODEL_GUID);
        return fmi2Error;
    }
    ModelState *state = (ModelState *)*FMUstate;
    if (!state) state = (ModelState *)inst->callbacks.allocateMemory(1, sizeof(ModelState));
    if (!state) {
        log_error(inst, "fmi2DeSerializeFMUstate: out of memory.");
        return fmi2Error;
    }
    memcpy(state, serializedState + sizeof header, sizeof(ModelState));
    *FMUstate = state;
    return fmi2OK;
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
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2SetRealInputDerivatives", SET_MODES)) return fmi2Error;
    if (!CAN_INTERPOLATE_INPUTS) {
        log_error(inst, "fmi2SetRealInputDerivatives: " MODEL_IDENTIFIER " cannot interpolate inputs.");
        return fmi2Error;
    }
    if (!check_arrays(inst, "fmi2SetRealInputDerivatives", nvr, vr, value) || (nvr > 0 && !order)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *info = variable(inst, "fmi2SetRealInputDerivatives", vr[i], TYPE_REAL);
        if (!info) return fmi2Error;
        if (info->causality != CAUSALITY_INPUT) {
            log_error(inst, "fmi2SetRealInputDerivatives: variable '%s' is not an input.", info->name);
            return fmi2Error;
        }
        if (order[i] != 1) {
            log_error(inst, "fmi2SetRealInputDerivatives: expected order 1 for '%s' but found %d.", info->name, order[i]);
            return fmi2Error;
        }
        if (!isfinite(value[i])) {
            log_error(inst, "fmi2SetRealInputDerivatives: the derivative of '%s' must be finite, but was %.16g.", info->name, value[i]);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < nvr; i++) inst->s.real_derivative[vr[i]] = value[i];
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2GetRealOutputDerivatives", MODE_STEP_COMPLETE | MODE_TERMINATED | MODE_ERROR)) return fmi2Error;
    if (!check_arrays(inst, "fmi2GetRealOutputDerivatives", nvr, vr, value) || (nvr > 0 && !order)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *info = variable(inst, "fmi2GetRealOutputDerivatives", vr[i], TYPE_REAL);
        if (!info) return fmi2Error;
        if (info->causality != CAUSALITY_OUTPUT || order[i] < 1 || order[i] > MAX_OUTPUT_DERIVATIVE_ORDER) {
            log_error(inst, "fmi2GetRealOutputDerivatives: expected an output and an order in [1, %d] but found '%s' and order %d.",
                      MAX_OUTPUT_DERIVATIVE_ORDER, info->name, order[i]);
            return fmi2Error;
        }
#if MAX_OUTPUT_DERIVATIVE_ORDER > 0
        if (model_output_derivative(inst, vr[i], order[i], &value[i]) != 0) {
            log_error(inst, "fmi2GetRealOutputDerivatives: output '%s' has no derivative of order %d.", info->name, order[i]);
            return fmi2Error;
        }
#endif
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *inst = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(inst, "fmi2DoStep", MODE_STEP_COMPLETE)) return fmi2Error;
    /* The master computes t_k from an integer step count, the FMU adds steps: allow for the
     * rounding of that sum, nothing more. */
    double tolerance = 1e-12 * fmax(1.0, fabs(inst->s.time)) + 1e-9 * fabs(communicationStepSize);
    if (!isfinite(currentCommunicationPoint) || fabs(currentCommunicationPoint - inst->s.time) > tolerance) {
        log_error(inst, "fmi2DoStep: expected currentCommunicationPoint = %.16g but was %.16g.", inst->s.time,
                  currentCommunicationPoint);
        return fmi2Error;
    }
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        log_error(inst, "fmi2DoStep: expected communicationStepSize > 0 but was %.16g.", communicationStepSize);
        return fmi2Error;
    }
    double end = currentCommunicationPoint + communicationStepSize;
    if (inst->s.stop_time_defined && end > inst->s.stop_time + tolerance) {
        log_error(inst, "fmi2DoStep: the step to t = %.16g goes past the stop time %.16g.", end, inst->s.stop_time);
        return fmi2Error;
    }
    inst->s.time = currentCommunicationPoint;
    inst->message[0] = '\0';
    if (cosim_advance(inst, communicationStepSize) != 0) {
        /* A model that refuses the step says why (a discrete model's step size); else it diverged. */
        if (inst->message[0]) log_error(inst, "fmi2DoStep: %s", inst->message);
        else log_error(inst, "fmi2DoStep: the state is no longer finite at t = %.16g; the model diverged.", end);
        inst->s.mode = MODE_ERROR;
        return fmi2Error;
    }
    inst->s.time = end;
    /* Input derivatives describe one communication interval: the next step holds the inputs
     * constant unless the master sets new derivatives. */
    for (int i = 0; i < N_INPUTS; i++) {
        fmi2ValueReference vr = INPUT_VRS[i];
        inst->s.real[vr] += inst->s.real_derivative[vr] * communicationStepSize;
        inst->s.real_derivative[vr] = 0.0;
    }
    update_outputs(inst);
    return fmi2OK;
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
