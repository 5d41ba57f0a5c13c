/*
 * The FMI layer's version-independent half: the legal call sequence, argument checks, values,
 * FMU states and the step, for fmi2_glue.c and fmi3_glue.c alike.
 *
 * Each operation first checks, in one helper (allowed), that it is called in a mode where the
 * state machine permits it, then checks its arguments. Every refusal returns STATUS_ERROR and
 * logs a message that says what was wrong, with expected and found values, under the name of the
 * entry point the host called.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "core.h"
#include "integrator.h"

#define SERIALIZATION_MAGIC 0x434f53494d464d55ull /* "COSIMFMU" */

/* ---- logging ---- */

static void log_message(Instance *inst, Status status, const char *category, const char *format, va_list args) {
    char buffer[1024];
    vsnprintf(buffer, sizeof buffer, format, args);
    if (inst->emit) inst->emit(inst, status, category, buffer);
}

void log_error(Instance *inst, const char *format, ...) {
    va_list args;
    va_start(args, format);
    /* Errors are always reported: a refusal without a reason helps nobody. */
    log_message(inst, STATUS_ERROR, "logStatusError", format, args);
    va_end(args);
}

void log_call(Instance *inst, const char *format, ...) {
    if (!inst->logging_on || !inst->log_calls) return;
    va_list args;
    va_start(args, format);
    log_message(inst, STATUS_OK, "logCalls", format, args);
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
int allowed(Instance *inst, const char *function, int modes) {
    if (!inst) return 0;
    if (inst->s.mode & modes) return 1;
    log_error(inst, "%s must not be called in state '%s'.", function, mode_name(inst->s.mode));
    return 0;
}

/* ---- variables ---- */

static const VarInfo *variable(Instance *inst, const char *function, ValueReference vr, VarType type) {
    if (vr >= N_VARS || VARS[vr].type != type) {
        log_error(inst, "%s: unknown value reference %u for a variable of type %s.", function, vr,
                  type == TYPE_REAL ? "Real" : "Integer");
        return NULL;
    }
    return &VARS[vr];
}

/* May the variable be set now? (FMI 2.0 section 3.2.3 and 4.2.4; FMI 3.0 section 2.2.6.) */
static int settable(Instance *inst, const char *function, ValueReference vr, const VarInfo *info) {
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

static int check_arrays(Instance *inst, const char *function, size_t n, const void *vr, const void *value) {
    if (n > 0 && (!vr || !value)) {
        log_error(inst, "%s: the value reference and value arrays must not be NULL.", function);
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

/* ---- creation and destruction ---- */

Instance *core_instantiate(const char *name, int logging_on, void *(*allocate)(size_t, size_t), void (*release)(void *),
                           MessageSink emit, void *environment, void (*logger)(void)) {
    Instance *inst = (Instance *)allocate(1, sizeof(Instance));
    if (!inst) return NULL;
    memset(inst, 0, sizeof *inst);
    inst->allocate = allocate;
    inst->release = release;
    inst->emit = emit;
    inst->host_environment = environment;
    inst->host_logger = logger;
    inst->instance_name = (char *)allocate(strlen(name) + 1, 1);
    if (!inst->instance_name) {
        release(inst);
        return NULL;
    }
    strcpy(inst->instance_name, name);
    inst->logging_on = logging_on ? 1 : 0;
    inst->log_calls = inst->logging_on;
    set_defaults(inst);
    return inst;
}

void core_free(Instance *inst) {
    void (*release)(void *) = inst->release;
    release(inst->instance_name);
    release(inst);
}

Status core_set_debug_logging(Instance *inst, const char *function, int logging_on, size_t n, const char *const categories[]) {
    if (!allowed(inst, function, ANY_MODE)) return STATUS_ERROR;
    inst->logging_on = logging_on ? 1 : 0;
    inst->log_calls = logging_on && n == 0; /* no categories listed: all categories */
    for (size_t i = 0; i < n; i++) {
        if (!categories || !categories[i]) continue;
        if (strcmp(categories[i], "logCalls") == 0 || strcmp(categories[i], "logAll") == 0) {
            inst->log_calls = logging_on ? 1 : 0;
        } else if (strcmp(categories[i], "logStatusError") != 0) {
            log_error(inst, "%s: unknown log category '%s' (known: logAll, logCalls, logStatusError).", function,
                      categories[i]);
            return STATUS_ERROR;
        }
    }
    return STATUS_OK;
}

/* ---- initialisation, termination, reset ---- */

Status core_setup(Instance *inst, const char *function, double start, int stop_defined, double stop) {
    if (!allowed(inst, function, MODE_INSTANTIATED)) return STATUS_ERROR;
    if (!isfinite(start) || (stop_defined && !(stop >= start))) {
        log_error(inst, "%s: expected a finite startTime <= stopTime but found startTime = %.16g, stopTime = %.16g.",
                  function, start, stop);
        return STATUS_ERROR;
    }
    inst->s.start_time = start;
    inst->s.time = start;
    inst->s.stop_time_defined = stop_defined ? 1 : 0;
    inst->s.stop_time = stop;
    log_call(inst, "%s: startTime = %.16g", function, start);
    return STATUS_OK;
}

Status core_enter_initialization(Instance *inst, const char *function) {
    if (!allowed(inst, function, MODE_INSTANTIATED)) return STATUS_ERROR;
    inst->s.mode = MODE_INITIALIZATION;
    log_call(inst, "%s", function);
    return STATUS_OK;
}

/* Initialise the model from the values set so far and compute its outputs; 0 (logged, the
 * message after ``context``) if the model refuses them. */
static int initialize_outputs(Instance *inst, const char *function, const char *context) {
    inst->message[0] = '\0';
    if (model_initialize(inst) != 0) {
        log_error(inst, "%s: %s%s", function, context, inst->message);
        return 0;
    }
    update_outputs(inst);
    return 1;
}

Status core_exit_initialization(Instance *inst, const char *function) {
    if (!allowed(inst, function, MODE_INITIALIZATION)) return STATUS_ERROR;
    if (!initialize_outputs(inst, function, "")) return STATUS_ERROR;
    inst->s.mode = MODE_STEP_COMPLETE;
    log_call(inst, "%s", function);
    return STATUS_OK;
}

Status core_terminate(Instance *inst, const char *function) {
    if (!allowed(inst, function, MODE_STEP_COMPLETE | MODE_ERROR)) return STATUS_ERROR;
    inst->s.mode = MODE_TERMINATED;
    log_call(inst, "%s", function);
    return STATUS_OK;
}

Status core_reset(Instance *inst, const char *function) {
    if (!allowed(inst, function, ANY_MODE)) return STATUS_ERROR;
    set_defaults(inst);
    log_call(inst, "%s", function);
    return STATUS_OK;
}

/* ---- getting and setting values ---- */


/* In Initialization Mode the outputs are initial unknowns (initial = "calculated"): a master may
 * read them before initialisation ends, so compute them from the start values set so far, as
 * leaving Initialization Mode will. */
static int initial_outputs(Instance *inst, const char *function, const ValueReference vr[], size_t n) {
    if (inst->s.mode != MODE_INITIALIZATION) return 1;
    int wanted = 0;
    for (size_t i = 0; i < n; i++)
        if (vr[i] < N_VARS && VARS[vr[i]].causality == CAUSALITY_OUTPUT) wanted = 1;
    if (!wanted) return 1;
    return initialize_outputs(inst, function, "the outputs cannot be computed from the start values: ");
}

Status core_get_real(Instance *inst, const char *function, const ValueReference vr[], size_t n, double value[]) {
    if (!allowed(inst, function, GET_MODES) || !check_arrays(inst, function, n, vr, value)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++)
        if (!variable(inst, function, vr[i], TYPE_REAL)) return STATUS_ERROR;
    if (!initial_outputs(inst, function, vr, n)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) value[i] = inst->s.real[vr[i]];
    return STATUS_OK;
}

Status core_get_integer(Instance *inst, const char *function, const ValueReference vr[], size_t n, int32_t value[]) {
    if (!allowed(inst, function, GET_MODES) || !check_arrays(inst, function, n, vr, value)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) {
        if (!variable(inst, function, vr[i], TYPE_INTEGER)) return STATUS_ERROR;
        value[i] = inst->s.integer[vr[i] - N_REAL];
    }
    return STATUS_OK;
}

Status core_set_real(Instance *inst, const char *function, const ValueReference vr[], size_t n, const double value[]) {
    if (!allowed(inst, function, SET_MODES) || !check_arrays(inst, function, n, vr, value)) return STATUS_ERROR;
    /* Check every value before changing any, so a refused call leaves the instance unchanged. */
    for (size_t i = 0; i < n; i++) {
        const VarInfo *info = variable(inst, function, vr[i], TYPE_REAL);
        if (!info || !settable(inst, function, vr[i], info) || !check_range(inst, function, info, value[i]))
            return STATUS_ERROR;
    }
    for (size_t i = 0; i < n; i++) inst->s.real[vr[i]] = value[i];
    if (inst->s.mode == MODE_STEP_COMPLETE) update_outputs(inst); /* direct feedthrough, e.g. applied fin angle */
    return STATUS_OK;
}

Status core_set_integer(Instance *inst, const char *function, const ValueReference vr[], size_t n, const int32_t value[]) {
    if (!allowed(inst, function, SET_MODES) || !check_arrays(inst, function, n, vr, value)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) {
        const VarInfo *info = variable(inst, function, vr[i], TYPE_INTEGER);
        if (!info || !settable(inst, function, vr[i], info) || !check_range(inst, function, info, value[i]))
            return STATUS_ERROR;
    }
    for (size_t i = 0; i < n; i++) inst->s.integer[vr[i] - N_REAL] = value[i];
    return STATUS_OK;
}

Status core_no_such_type(Instance *inst, const char *function, int modes, const char *type, const ValueReference vr[], size_t n) {
    if (!allowed(inst, function, modes)) return STATUS_ERROR;
    if (n == 0) return STATUS_OK;
    log_error(inst, "%s: " MODEL_IDENTIFIER " has no %s variables (value reference %u).", function, type, vr ? vr[0] : 0);
    return STATUS_ERROR;
}

/* ---- FMU states ---- */

typedef struct {
    unsigned long long magic;
    char guid[64];
    size_t size;
} SerializationHeader;

Status core_get_state(Instance *inst, const char *function, void **state) {
    if (!allowed(inst, function, ANY_MODE)) return STATUS_ERROR;
    if (!state) {
        log_error(inst, "%s: FMUstate must not be NULL.", function);
        return STATUS_ERROR;
    }
    ModelState *saved = (ModelState *)*state;
    if (!saved) {
        saved = (ModelState *)inst->allocate(1, sizeof(ModelState));
        if (!saved) {
            log_error(inst, "%s: out of memory.", function);
            return STATUS_ERROR;
        }
    }
    memcpy(saved, &inst->s, sizeof(ModelState));
    *state = saved;
    return STATUS_OK;
}

Status core_set_state(Instance *inst, const char *function, const void *state) {
    if (!allowed(inst, function, ANY_MODE)) return STATUS_ERROR;
    if (!state) {
        log_error(inst, "%s: FMUstate must not be NULL.", function);
        return STATUS_ERROR;
    }
    memcpy(&inst->s, state, sizeof(ModelState));
    return STATUS_OK;
}

Status core_free_state(Instance *inst, const char *function, void **state) {
    if (!allowed(inst, function, ANY_MODE)) return STATUS_ERROR;
    if (state && *state) {
        inst->release(*state);
        *state = NULL;
    }
    return STATUS_OK;
}

size_t core_serialized_size(void) { return sizeof(SerializationHeader) + sizeof(ModelState); }

Status core_serialized_state_size(Instance *inst, const char *function, size_t *size) {
    if (!allowed(inst, function, ANY_MODE)) return STATUS_ERROR;
    *size = core_serialized_size();
    return STATUS_OK;
}

Status core_serialize(Instance *inst, const char *function, const void *state, unsigned char bytes[], size_t size) {
    if (!allowed(inst, function, ANY_MODE)) return STATUS_ERROR;
    size_t expected = core_serialized_size();
    if (!state || !bytes || size != expected) {
        log_error(inst, "%s: expected a state and a buffer of %zu bytes but found %zu.", function, expected, size);
        return STATUS_ERROR;
    }
    SerializationHeader header;
    memset(&header, 0, sizeof header);
    header.magic = SERIALIZATION_MAGIC;
    strncpy(header.guid, MODEL_GUID, sizeof header.guid - 1);
    header.size = sizeof(ModelState);
    memcpy(bytes, &header, sizeof header);
    memcpy(bytes + sizeof header, state, sizeof(ModelState));
    return STATUS_OK;
}

Status core_deserialize(Instance *inst, const char *function, const unsigned char bytes[], size_t size, void **state) {
    if (!allowed(inst, function, ANY_MODE)) return STATUS_ERROR;
    size_t expected = core_serialized_size();
    SerializationHeader header;
    if (!bytes || !state || size != expected) {
        log_error(inst, "%s: expected %zu bytes but found %zu.", function, expected, size);
        return STATUS_ERROR;
    }
    memcpy(&header, bytes, sizeof header);
    if (header.magic != SERIALIZATION_MAGIC || strncmp(header.guid, MODEL_GUID, sizeof header.guid) != 0 ||
        header.size != sizeof(ModelState)) {
        log_error(inst, "%s: the bytes are not a serialized state of " MODEL_IDENTIFIER " %s.", function, MODEL_GUID);
        return STATUS_ERROR;
    }
    ModelState *copy = (ModelState *)*state;
    if (!copy) copy = (ModelState *)inst->allocate(1, sizeof(ModelState));
    if (!copy) {
        log_error(inst, "%s: out of memory.", function);
        return STATUS_ERROR;
    }
    memcpy(copy, bytes + sizeof header, sizeof(ModelState));
    *state = copy;
    return STATUS_OK;
}

/* ---- Co-Simulation ---- */

Status core_set_input_derivatives(Instance *inst, const char *function, const ValueReference vr[], size_t n,
                                  const int32_t order[], const double value[]) {
    if (!allowed(inst, function, SET_MODES)) return STATUS_ERROR;
    if (!CAN_INTERPOLATE_INPUTS) {
        log_error(inst, "%s: " MODEL_IDENTIFIER " cannot interpolate inputs.", function);
        return STATUS_ERROR;
    }
    if (!check_arrays(inst, function, n, vr, value) || (n > 0 && !order)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) {
        const VarInfo *info = variable(inst, function, vr[i], TYPE_REAL);
        if (!info) return STATUS_ERROR;
        if (info->causality != CAUSALITY_INPUT) {
            log_error(inst, "%s: variable '%s' is not an input.", function, info->name);
            return STATUS_ERROR;
        }
        if (order[i] != 1) {
            log_error(inst, "%s: expected order 1 for '%s' but found %d.", function, info->name, (int)order[i]);
            return STATUS_ERROR;
        }
        if (!isfinite(value[i])) {
            log_error(inst, "%s: the derivative of '%s' must be finite, but was %.16g.", function, info->name, value[i]);
            return STATUS_ERROR;
        }
    }
    for (size_t i = 0; i < n; i++) inst->s.real_derivative[vr[i]] = value[i];
    return STATUS_OK;
}

Status core_get_output_derivatives(Instance *inst, const char *function, const ValueReference vr[], size_t n,
                                   const int32_t order[], double value[]) {
    if (!allowed(inst, function, MODE_STEP_COMPLETE | MODE_TERMINATED | MODE_ERROR)) return STATUS_ERROR;
    if (!check_arrays(inst, function, n, vr, value) || (n > 0 && !order)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) {
        const VarInfo *info = variable(inst, function, vr[i], TYPE_REAL);
        if (!info) return STATUS_ERROR;
        if (info->causality != CAUSALITY_OUTPUT || order[i] < 1 || order[i] > MAX_OUTPUT_DERIVATIVE_ORDER) {
            log_error(inst, "%s: expected an output and an order in [1, %d] but found '%s' and order %d.", function,
                      MAX_OUTPUT_DERIVATIVE_ORDER, info->name, (int)order[i]);
            return STATUS_ERROR;
        }
#if MAX_OUTPUT_DERIVATIVE_ORDER > 0
        if (model_output_derivative(inst, vr[i], order[i], &value[i]) != 0) {
            log_error(inst, "%s: output '%s' has no derivative of order %d.", function, info->name, (int)order[i]);
            return STATUS_ERROR;
        }
#endif
    }
    return STATUS_OK;
}

Status core_do_step(Instance *inst, const char *function, double t, double h) {
    if (!allowed(inst, function, MODE_STEP_COMPLETE)) return STATUS_ERROR;
    /* The master computes t_k from an integer step count, the FMU adds steps: allow for the
     * rounding of that sum, nothing more. */
    double tolerance = 1e-12 * fmax(1.0, fabs(inst->s.time)) + 1e-9 * fabs(h);
    if (!isfinite(t) || fabs(t - inst->s.time) > tolerance) {
        log_error(inst, "%s: expected currentCommunicationPoint = %.16g but was %.16g.", function, inst->s.time, t);
        return STATUS_ERROR;
    }
    if (!(h > 0.0) || !isfinite(h)) {
        log_error(inst, "%s: expected communicationStepSize > 0 but was %.16g.", function, h);
        return STATUS_ERROR;
    }
    double end = t + h;
    if (inst->s.stop_time_defined && end > inst->s.stop_time + tolerance) {
        log_error(inst, "%s: the step to t = %.16g goes past the stop time %.16g.", function, end, inst->s.stop_time);
        return STATUS_ERROR;
    }
    inst->s.time = t;
    inst->message[0] = '\0';
    if (cosim_advance(inst, h) != 0) {
        /* A model that refuses the step says why (a discrete model's step size); else it diverged. */
        if (inst->message[0]) log_error(inst, "%s: %s", function, inst->message);
        else log_error(inst, "%s: the state is no longer finite at t = %.16g; the model diverged.", function, end);
        inst->s.mode = MODE_ERROR;
        return STATUS_ERROR;
    }
    inst->s.time = end;
    /* Input derivatives describe one communication interval: the next step holds the inputs
     * constant unless the master sets new derivatives. */
    for (int i = 0; i < N_INPUTS; i++) {
        ValueReference vr = INPUT_VRS[i];
        inst->s.real[vr] += inst->s.real_derivative[vr] * h;
        inst->s.real_derivative[vr] = 0.0;
    }
    update_outputs(inst);
    return STATUS_OK;
}
