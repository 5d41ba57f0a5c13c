/*
 * The version-independent operations of the FMI layer (core.c), called by fmi2_glue.c and
 * fmi3_glue.c. Each takes the name of the entry point it serves, for its messages, and returns
 * a Status that the glue returns as its version's status.
 */
#ifndef COSIM_CORE_H
#define COSIM_CORE_H

#include <stdint.h>

#include "cosim_fmu.h"

#define ANY_MODE (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_TERMINATED | MODE_ERROR)
/* The modes in which values may be read, and written (FMI 2.0 and 3.0 alike). */
#define GET_MODES (MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_TERMINATED | MODE_ERROR)
#define SET_MODES (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE)

/* Logging. */
COSIM_INTERNAL void log_call(Instance *inst, const char *format, ...);
COSIM_INTERNAL int allowed(Instance *inst, const char *function, int modes);

/* Creation: the instance, or NULL (the caller has logged why). */
COSIM_INTERNAL Instance *core_instantiate(const char *name, int logging_on, void *(*allocate)(size_t, size_t),
                                          void (*release)(void *), MessageSink emit, void *environment,
                                          void (*logger)(void));
COSIM_INTERNAL void core_free(Instance *inst);
COSIM_INTERNAL Status core_set_debug_logging(Instance *inst, const char *function, int logging_on, size_t n,
                                             const char *const categories[]);

/* Initialisation, termination, reset. */
COSIM_INTERNAL Status core_setup(Instance *inst, const char *function, double start, int stop_defined, double stop);
COSIM_INTERNAL Status core_enter_initialization(Instance *inst, const char *function);
COSIM_INTERNAL Status core_exit_initialization(Instance *inst, const char *function);
COSIM_INTERNAL Status core_terminate(Instance *inst, const char *function);
COSIM_INTERNAL Status core_reset(Instance *inst, const char *function);

/* Values. */
COSIM_INTERNAL Status core_get_real(Instance *inst, const char *function, const ValueReference vr[], size_t n,
                                    double value[]);
COSIM_INTERNAL Status core_set_real(Instance *inst, const char *function, const ValueReference vr[], size_t n,
                                    const double value[]);
COSIM_INTERNAL Status core_get_integer(Instance *inst, const char *function, const ValueReference vr[], size_t n,
                                       int32_t value[]);
COSIM_INTERNAL Status core_set_integer(Instance *inst, const char *function, const ValueReference vr[], size_t n,
                                       const int32_t value[]);
/* A type the models do not have (Boolean, String, ...): refused unless n = 0. */
COSIM_INTERNAL Status core_no_such_type(Instance *inst, const char *function, int modes, const char *type,
                                        const ValueReference vr[], size_t n);

/* FMU states. */
COSIM_INTERNAL Status core_get_state(Instance *inst, const char *function, void **state);
COSIM_INTERNAL Status core_set_state(Instance *inst, const char *function, const void *state);
COSIM_INTERNAL Status core_free_state(Instance *inst, const char *function, void **state);
COSIM_INTERNAL size_t core_serialized_size(void);
COSIM_INTERNAL Status core_serialized_state_size(Instance *inst, const char *function, size_t *size);
COSIM_INTERNAL Status core_serialize(Instance *inst, const char *function, const void *state, unsigned char bytes[],
                                     size_t size);
COSIM_INTERNAL Status core_deserialize(Instance *inst, const char *function, const unsigned char bytes[], size_t size,
                                       void **state);

/* Co-Simulation. */
COSIM_INTERNAL Status core_set_input_derivatives(Instance *inst, const char *function, const ValueReference vr[],
                                                 size_t n, const int32_t order[], const double value[]);
COSIM_INTERNAL Status core_get_output_derivatives(Instance *inst, const char *function, const ValueReference vr[],
                                                  size_t n, const int32_t order[], double value[]);
COSIM_INTERNAL Status core_do_step(Instance *inst, const char *function, double t, double h);

#endif
