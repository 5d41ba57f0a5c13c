/*
 * Shared, model-independent FMI Co-Simulation layer, for FMI 2.0 and 3.0 alike.
 *
 * core.c holds everything that does not depend on the FMI version: the legal call sequence,
 * argument checks, values, FMU states, the step; integrator.c integrates. A thin glue per version
 * (fmi2_glue.c or fmi3_glue.c, one of them per build) maps the standard's entry points onto it.
 * A model supplies only:
 *   - model.yaml: its variable table, from which the build generates model_vars.h and
 *     modelDescription.xml (so value references and the GUID cannot drift between C and XML);
 *   - model.c: the functions declared at the end of this header.
 */
#ifndef COSIM_FMU_H
#define COSIM_FMU_H

#include <stddef.h>
#include "model_vars.h" /* generated: identifier, GUID, value references, variable table */

/* Only the fmi* entry points are exported: internal names must not clash with other libraries
 * loaded in the host process. */
#if defined(__GNUC__) && !defined(_WIN32)
#define COSIM_INTERNAL __attribute__((visibility("hidden")))
#else
#define COSIM_INTERNAL
#endif

typedef enum {
    CAUSALITY_PARAMETER,
    CAUSALITY_CALCULATED_PARAMETER,
    CAUSALITY_INPUT,
    CAUSALITY_OUTPUT,
    CAUSALITY_LOCAL
} Causality;

typedef enum {
    VARIABILITY_CONSTANT,
    VARIABILITY_FIXED,
    VARIABILITY_TUNABLE,
    VARIABILITY_DISCRETE,
    VARIABILITY_CONTINUOUS
} Variability;

typedef enum { TYPE_REAL, TYPE_INTEGER } VarType;

typedef unsigned int ValueReference;

/* The statuses of both FMI versions, which number them alike. */
typedef enum { STATUS_OK, STATUS_WARNING, STATUS_DISCARD, STATUS_ERROR, STATUS_FATAL } Status;

typedef struct {
    const char *name;
    VarType type;
    Causality causality;
    Variability variability;
    int has_start; /* a start value exists, so the variable may be set before initialisation */
    double min, max;
} VarInfo;

/* The states of the FMI 2.0 Co-Simulation state machine, as bits so that each entry point
 * states where it may be called with one mask. */
typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_STEP_COMPLETE = 1 << 2,
    MODE_TERMINATED = 1 << 3,
    MODE_ERROR = 1 << 4
} Mode;

/* Everything that an FMU state (fmi2GetFMUstate, fmi3GetFMUState) saves: plain data without pointers, so saving, restoring and
 * serialising are byte copies and replay is bit-identical. */
typedef struct {
    Mode mode;
    double time;             /* the current communication point */
    double start_time;
    double stop_time;
    int stop_time_defined;
    double real[N_REAL];
    int integer[N_INTEGER_ALLOC];
    double real_derivative[N_REAL]; /* first-order input derivatives for the next step */
    double x[NX_MAX];        /* continuous state */
#ifdef MODEL_LINEAR
    /* Exact propagation x(t+h) = Phi x + Gamma0 u + Gamma1 du, cached for one step size. */
    double cached_h;
    double phi[LIN_DIM_MAX * LIN_DIM_MAX];
#endif
#ifdef MODEL_BLOCKS
    /* Exact propagation of each 2x2 diagonal block, x_k(t+h) = Phi_k x_k (4 numbers per block,
     * row-major), cached for one step size. */
    double cached_h;
    double phi[2 * NX_MAX];
#endif
} ModelState;

struct Instance;
/* How a finished message reaches the host: the version's logger, called by the glue. */
typedef void (*MessageSink)(struct Instance *inst, Status status, const char *category, const char *text);

typedef struct Instance {
    ModelState s;
    MessageSink emit;
    void *host_environment;     /* the host's componentEnvironment / instanceEnvironment */
    void (*host_logger)(void);  /* the host's logger, cast back to its type by the glue */
    void *(*allocate)(size_t count, size_t size);
    void (*release)(void *memory);
    char *instance_name;
    int logging_on;
    int log_calls;
    char message[512]; /* the model's last error message */
} Instance;

/* Value access for model code. */
#define REAL(vr) (inst->s.real[(vr)])
#define INTEGER(vr) (inst->s.integer[(vr) - N_REAL])

/* The variable table, generated from model.yaml (model_table.c), indexed by value reference. */
COSIM_INTERNAL extern const VarInfo VARS[N_VARS];

/* ---- Supplied by each model (model.c) ---- */

/* Called when initialisation ends (fmi2/fmi3ExitInitializationMode): check parameters that cannot be checked one by one, set
 * the initial state. Return 0, or non-zero with a message written into inst->message. */
COSIM_INTERNAL int model_initialize(Instance *inst);

/* Number of continuous states in use (at most NX_MAX). */
COSIM_INTERNAL int model_state_count(const Instance *inst);

/* Write the outputs from the state x and the inputs u (indexed by INPUT_* of model_vars.h). */
COSIM_INTERNAL void model_outputs(Instance *inst, const double *u);

#if defined(MODEL_DISCRETE)
/* A discrete-time model (no continuous state): update the state over one communication step of
 * size h with the inputs held. Return 0, or non-zero with a message written into inst->message. */
COSIM_INTERNAL int model_discrete_step(Instance *inst, double h);
#elif defined(MODEL_LINEAR)
/* x' = A x + B u: A is nx x nx and B nx x N_INPUTS, both row-major with leading dimension
 * LIN_DIM_MAX. Called once per step size; parameters are fixed after initialisation. */
COSIM_INTERNAL void model_linear_system(const Instance *inst, double *A, double *B);
#elif defined(MODEL_BLOCKS)
/* x' = blockdiag(G_1, ..., G_m) x with 2x2 blocks and no inputs: point *blocks at the m blocks
 * (4 numbers each, row-major, consecutive) and return m, with 2 m = model_state_count() <= NX_MAX.
 * Called once per step size; parameters are fixed after initialisation. */
COSIM_INTERNAL int model_blocks(const Instance *inst, const double **blocks);
#else
/* dx = f(x, u) for the ODE right-hand side. */
COSIM_INTERNAL void model_derivatives(const Instance *inst, const double *x, const double *u, double *dx);
#endif

#if MAX_OUTPUT_DERIVATIVE_ORDER > 0
/* The order-th time derivative of output vr at the current time. Return 0, or non-zero when the
 * variable has no derivative. */
COSIM_INTERNAL int model_output_derivative(const Instance *inst, ValueReference vr, int order, double *value);
#endif

/* ---- Provided by the glue for model code ---- */
COSIM_INTERNAL void log_error(Instance *inst, const char *format, ...);

#endif
