/*
 * The compiled stepping loop: the master's sampled-data loop (cosim/sim/master.py) over FMUs and
 * the project's linear blocks, with the same arithmetic and the same order of every operation,
 * so that both give the same bits.
 *
 * At t_k = start + k h (from the integer k) every stateful component's outputs are read, the
 * feedthrough blocks are evaluated in dependency order, the row is recorded (and checked for
 * divergence), then every stateful component steps over [t_k, t_k+1] with h_k = t_k+1 - t_k:
 * Jacobi gathers every input first, Gauss-Seidel gathers, steps and reads one component at a
 * time. The loop fills a caller's buffer of rows and returns when it is full, so the caller can
 * write the rows out and call again: memory stays bounded however long the run. It also returns
 * every pause_every points, so that Python handles a signal (Ctrl-C, a batch's time limit)
 * within milliseconds however few rows are recorded.
 *
 * FMU calls go straight to the FMUs' own exported functions. A status above Warning stops the
 * loop and is reported with the component and the call, for the caller to explain with the FMU's
 * own messages. An FMU that ends the simulation itself (FMI 3.0 terminateSimulation, FMI 2.0
 * fmi2Discard with fmi2Terminated) is no failure: the other components finish the step, the
 * point it led to is the last one if the FMU got there (else the point before), and the loop
 * ends as done with the FMU and its last successful time reported.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "depth_law.h"
#include "linear_block.h"

/* The codes shared with Python, whose one table is cosim/native/codes.py: the loader compares
 * it with cosim_engine_codes() below, so that a change here alone is a build error. */
enum { KIND_FMI2 = 0, KIND_FMI3 = 1, KIND_OUTPUT_BLOCK = 2, KIND_STATE_BLOCK = 3, KIND_DEPTH_LAW = 4, KIND_SCHEDULE = 5 };
enum { CALL_GET = 0, CALL_SET = 1, CALL_STEP = 2 };
enum { RUN_DONE = 0, RUN_BUFFER_FULL = 1, RUN_FAILED = 2, RUN_DIVERGED = 3, RUN_PAUSED = 4 };
#define TERMINATE_REQUESTED 9

const char *cosim_engine_codes(void) {
    static char codes[512];
    snprintf(codes, sizeof codes,
             "kind.FMI2=%d kind.FMI3=%d kind.OUTPUT_BLOCK=%d kind.STATE_BLOCK=%d kind.DEPTH_LAW=%d kind.SCHEDULE=%d "
             "phase.GET=%d phase.SET=%d phase.STEP=%d "
             "run.DONE=%d run.BUFFER_FULL=%d run.FAILED=%d run.DIVERGED=%d run.PAUSED=%d "
             "status.TERMINATE_REQUESTED=%d",
             KIND_FMI2, KIND_FMI3, KIND_OUTPUT_BLOCK, KIND_STATE_BLOCK, KIND_DEPTH_LAW, KIND_SCHEDULE, CALL_GET, CALL_SET, CALL_STEP, RUN_DONE,
             RUN_BUFFER_FULL, RUN_FAILED, RUN_DIVERGED, RUN_PAUSED, TERMINATE_REQUESTED);
    return codes;
}

typedef int (*fmi2_values)(void *, const unsigned int *, size_t, double *);
typedef int (*fmi2_set_values)(void *, const unsigned int *, size_t, const double *);
typedef int (*fmi2_step)(void *, double, double, int);
typedef int (*fmi3_values)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*fmi3_set_values)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*fmi3_step)(void *, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *);
typedef int (*fmi2_boolean_status)(void *, int, int *);
typedef int (*fmi2_real_status)(void *, int, double *);
enum { FMI2_LAST_SUCCESSFUL_TIME = 2, FMI2_TERMINATED = 3 }; /* fmi2StatusKind */

/* One component. The layout is mirrored by ctypes in cosim/native/engine.py. */
typedef struct {
    int32_t kind;
    int32_t n_in;
    int32_t n_out;
    int32_t out_offset;     /* its outputs are vector[out_offset .. out_offset + n_out) */
    const int64_t *in_index; /* its inputs are gathered from vector[in_index[i]] */
    double *in_buffer;      /* n_in: the gathered inputs (an FMU's scaled); a state block's are in stacked */
    const double *in_scale; /* FMU: FMU value = scale * master value; NULL: all 1 */
    const double *out_scale; /* FMU: master value = FMU value * out_scale; NULL: all 1 */
    void *instance;         /* FMU: the fmi2Component / fmi3Instance */
    void *get_values;       /* FMU: fmi2GetReal / fmi3GetFloat64 */
    void *set_values;       /* FMU: fmi2SetReal / fmi3SetFloat64 */
    void *do_step;          /* FMU: fmi2DoStep / fmi3DoStep */
    const unsigned int *in_vrs;
    const unsigned int *out_vrs;
    const double *matrix;   /* block: rows = n_out, cols = n_in (output) or n_out + n_in (state) */
    double limit;           /* output block: |y| <= limit when limit > 0 */
    const double *offset;   /* output block: y = M u + offset; NULL: none */
    double *stacked;        /* state block: n_out + n_in scratch for [x; u], u gathered into it */
    void *get_boolean_status; /* FMI 2.0: fmi2GetBooleanStatus, asked after fmi2Discard */
    void *get_real_status;    /* FMI 2.0: fmi2GetRealStatus */
    /* FMU: its value where the master's is zero (plant.map offset): FMU value = scale * master
     * value + in_operating_point, master value = (FMU value - out_operating_point) * out_scale;
     * NULL: none (then in_scale is given whenever in_operating_point is). */
    const double *in_operating_point;
    const double *out_operating_point;
    const CosimDepthLaw *law;     /* depth law: its constants (depth_law.h) */
    CosimDepthLawState *law_state; /* depth law: what it remembers, advanced once per point */
    int32_t n_breaks;             /* schedule: matrix = [times; depths; slopes], 3 x n_breaks */
    int32_t cursor;               /* schedule: the breakpoint at or before the last point (-1: before all) */
} EngineComponent;

typedef struct {
    int32_t n_components;
    int32_t n_stateful;
    int32_t n_feedthrough;
    int32_t n_recorded;      /* columns of a row: time and every output */
    EngineComponent *components;
    const int32_t *stateful;     /* component indices in Gauss-Seidel order */
    const int32_t *feedthrough;  /* component indices in dependency order */
    double *vector;              /* [t, outputs..., constants...] */
    double start;
    double h;
    int64_t n;                   /* steps */
    int64_t every;               /* record every m-th point and the last */
    int64_t pause_every;         /* return after this many points, so the caller sees signals */
    int32_t gauss_seidel;
    double divergence_limit;     /* inf: only non-finite values stop the run */
    /* progress, kept between calls */
    int64_t k;                   /* the next point to process */
    int32_t failed_component;
    int32_t failed_call;
    int32_t failed_status;
    int32_t diverged_column;     /* recorded column (1-based) that diverged */
    int32_t ended_component;     /* the FMU that ended the simulation (-1: none); n is then its last point */
    double ended_time;           /* how far it got: its last successful time */
    /* Where the loop is, for a process that watches it (cosim run's parent): [k, component,
     * call] written before every FMU call, and [3] the rows written into the buffer by this
     * call; NULL: not watched. A crash leaves it naming the component, the call and the rows. */
    double *progress;
} EnginePlan;

static inline void mark(double *progress, int64_t k, int component, int call) {
    if (progress) {
        progress[0] = (double)k;
        progress[1] = (double)component;
        progress[2] = (double)call;
    }
}

static inline int is_fmu(const EngineComponent *c) { return c->kind == KIND_FMI2 || c->kind == KIND_FMI3; }

/* Get an FMU's outputs into its slice of the vector, in master units: 0 or the failing status. */
static inline int read_outputs(const EngineComponent *c, double *vector) {
    double *out = vector + c->out_offset;
    size_t n = (size_t)c->n_out;
    int status;
    if (n == 0) return 0;
    switch (c->kind) {
    case KIND_FMI2:
        status = ((fmi2_values)c->get_values)(c->instance, c->out_vrs, n, out);
        break;
    case KIND_FMI3:
        status = ((fmi3_values)c->get_values)(c->instance, c->out_vrs, n, out, n);
        break;
    default:
        return 0; /* a block's outputs are in the vector already */
    }
    if (status > 1) return status;
    if (c->out_operating_point)
        for (size_t i = 0; i < n; i++) out[i] = (out[i] - c->out_operating_point[i]) * c->out_scale[i];
    else if (c->out_scale)
        for (size_t i = 0; i < n; i++) out[i] = out[i] * c->out_scale[i];
    return 0;
}

/* Where a component's inputs are gathered: a state block's right after its state in the
 * scratch [x; u] it multiplies, so that they are copied once; any other's in its buffer. */
static inline double *inputs_of(const EngineComponent *c) {
    return c->kind == KIND_STATE_BLOCK ? c->stacked + c->n_out : c->in_buffer;
}

/* Gather a component's inputs from the vector, an FMU's scaled to its units (FMU value = scale *
 * master value + operating point: the arithmetic the Python loop does, so the same bits). */
static inline void gather(const EngineComponent *c, const double *vector) {
    double *in = inputs_of(c);
    const int64_t *index = c->in_index;
    int n = c->n_in;
    if (c->in_operating_point && is_fmu(c))
        for (int i = 0; i < n; i++) in[i] = vector[index[i]] * c->in_scale[i] + c->in_operating_point[i];
    else if (c->in_scale && is_fmu(c))
        for (int i = 0; i < n; i++) in[i] = vector[index[i]] * c->in_scale[i];
    else
        for (int i = 0; i < n; i++) in[i] = vector[index[i]];
}

/* The depth command at t: [z_ref, z_ref'] = [z_i + s_i (t - t_i), s_i] for the breakpoint i at
 * or before t, [0, 0] before the first (cosim/control/reference.py ScheduleBlock, the same
 * arithmetic). Points come in order, so the breakpoint is searched from the last one. */
static inline void schedule(EngineComponent *c, double *y, double t) {
    const double *times = c->matrix, *depths = c->matrix + c->n_breaks, *slopes = c->matrix + 2 * c->n_breaks;
    int i = c->cursor;
    while (i < c->n_breaks - 1 && t >= times[i + 1]) i++;
    c->cursor = i;
    if (i < 0) {
        y[0] = y[1] = 0.0;
    } else {
        y[0] = depths[i] + slopes[i] * (t - times[i]);
        y[1] = slopes[i];
    }
}

/* Evaluate a feedthrough block at t from its gathered inputs into its outputs. */
static inline void evaluate(EngineComponent *c, double *vector, double t) {
    double *y = vector + c->out_offset;
    switch (c->kind) {
    case KIND_OUTPUT_BLOCK:
        cosim_matvec(c->matrix, (size_t)c->n_out, (size_t)c->n_in, c->in_buffer, y);
        if (c->offset)
            for (int i = 0; i < c->n_out; i++) y[i] += c->offset[i];
        cosim_saturate(y, (size_t)c->n_out, c->limit);
        break;
    case KIND_DEPTH_LAW:
        /* [delta_s, delta_s_wanted]: the command and what the law wanted before the limits. */
        y[0] = cosim_depth_law(c->law, c->law_state, c->in_buffer);
        y[1] = c->law_state->wanted;
        break;
    case KIND_SCHEDULE:
        schedule(c, y, t);
        break;
    default:
        break;
    }
}

/* Step a gathered component over [t, t + h]: 0, TERMINATE_REQUESTED with *last the FMU's last
 * successful time, or the failing status with *call the call that failed. */
static inline int step_component(const EngineComponent *c, double *vector, double t, double h, int *call, double *progress,
                                 double *last) {
    int status = 0;
    switch (c->kind) {
    case KIND_FMI2:
        if (c->n_in > 0) {
            *call = CALL_SET;
            if (progress) progress[2] = CALL_SET;
            status = ((fmi2_set_values)c->set_values)(c->instance, c->in_vrs, (size_t)c->n_in, c->in_buffer);
            if (status > 1) return status;
        }
        *call = CALL_STEP;
        if (progress) progress[2] = CALL_STEP;
        status = ((fmi2_step)c->do_step)(c->instance, t, h, 1);
        if (status == 2 && c->get_boolean_status) {
            int terminated = 0;
            if (((fmi2_boolean_status)c->get_boolean_status)(c->instance, FMI2_TERMINATED, &terminated) <= 1 && terminated) {
                /* An FMU that does not say how far it got: only the step's start is certain. */
                if (((fmi2_real_status)c->get_real_status)(c->instance, FMI2_LAST_SUCCESSFUL_TIME, last) > 1) *last = t;
                return TERMINATE_REQUESTED;
            }
        }
        return status > 1 ? status : 0;
    case KIND_FMI3: {
        if (c->n_in > 0) {
            *call = CALL_SET;
            if (progress) progress[2] = CALL_SET;
            status = ((fmi3_set_values)c->set_values)(c->instance, c->in_vrs, (size_t)c->n_in, c->in_buffer, (size_t)c->n_in);
            if (status > 1) return status;
        }
        *call = CALL_STEP;
        if (progress) progress[2] = CALL_STEP;
        _Bool event = 0, terminate = 0, early = 0;
        status = ((fmi3_step)c->do_step)(c->instance, t, h, 1, &event, &terminate, &early, last);
        if (status <= 1 && terminate) return TERMINATE_REQUESTED;
        return status > 1 ? status : 0;
    }
    case KIND_STATE_BLOCK: {
        /* x[k+1] = M [x[k]; u[k]]: the state is the block's outputs, u is gathered behind x. */
        double *x = vector + c->out_offset;
        for (int i = 0; i < c->n_out; i++) c->stacked[i] = x[i];
        cosim_matvec(c->matrix, (size_t)c->n_out, (size_t)(c->n_out + c->n_in), c->stacked, x);
        return 0;
    }
    default:
        return 0;
    }
}

/* Whether an FMU that got to `time` reached the point t_next of a step h (cosim/sim/master.py reached). */
static int reached(double time, double t_next, double h) {
    return time >= t_next - (1e-12 * fmax(1.0, fabs(t_next)) + 1e-9 * h);
}

/* A step's outcome for the loop: 0 to go on, else the failing status. An FMU that ends the
 * simulation is noted (the first one) and the others go on with their steps. */
static inline int stepped(EnginePlan *plan, int index, int status, double last) {
    if (status != TERMINATE_REQUESTED) return status;
    if (plan->ended_component < 0) {
        plan->ended_component = index;
        plan->ended_time = last;
    }
    return 0;
}

static int fail(EnginePlan *plan, int component, int call, int status) {
    plan->failed_component = component;
    plan->failed_call = call;
    plan->failed_status = status;
    return RUN_FAILED;
}

/* The recorded row's first column (1-based) that is not finite, else the first too large; 0: none. */
static int diverged(const EnginePlan *plan, const double *row) {
    for (int j = 1; j < plan->n_recorded; j++)
        if (!isfinite(row[j])) return j;
    for (int j = 1; j < plan->n_recorded; j++)
        if (fabs(row[j]) > plan->divergence_limit) return j;
    return 0;
}

/* The magnitude bits of a double: for every double, NaN and infinities included, they order
 * as |v| does, with NaN above infinity. */
static inline uint64_t magnitude_bits(double v) {
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    return bits & 0x7fffffffffffffffULL;
}

/* Record the vector as the row of time t and check it in the same pass, without a branch or a
 * floating-point comparison per value: bound - magnitude_bits(v) (both below 2^63) is negative
 * exactly when |v| exceeds the bound or v is NaN, so only a row where one is found is searched
 * for its column, by the rule of diverged(). */
static inline int record(const EnginePlan *plan, const double *vector, double *row, double t, uint64_t bound) {
    uint64_t bad = 0;
    row[0] = t;
    for (int j = 1; j < plan->n_recorded; j++) {
        double v = vector[j];
        row[j] = v;
        bad |= bound - magnitude_bits(v);
    }
    return bad >> 63 ? diverged(plan, row) : 0;
}

/*
 * Run from plan->k until the end, a failure, a divergence or a full buffer. Rows go to
 * rows[0 .. capacity) (n_recorded doubles each); *written tells how many this call wrote.
 *
 * Gauss-Seidel reads each FMU's outputs right after its step, for the components after it and
 * for the next point: those are the outputs at t_k+1, so the point reads no FMU again (only the
 * first point reads them all). Jacobi reads them all at each point.
 */
int cosim_engine_run(EnginePlan *plan, double *rows, int64_t capacity, int64_t *written) {
    double *vector = plan->vector;
    EngineComponent *components = plan->components;
    double *progress = plan->progress;
    const int32_t *stateful = plan->stateful, *feedthrough = plan->feedthrough;
    const int n_stateful = plan->n_stateful, n_feedthrough = plan->n_feedthrough, gauss_seidel = plan->gauss_seidel;
    const int64_t every = plan->every;
    /* The largest magnitude a recorded value may have: the limit, or the largest finite double
     * (inf or NaN: only non-finite values diverge); a negative limit makes every value diverge. */
    const uint64_t bound = plan->divergence_limit < 0.0 ? UINT64_MAX : magnitude_bits(fmin(plan->divergence_limit, DBL_MAX));
    int64_t count = 0;
    int64_t first = plan->k;
    *written = 0;
    for (int64_t k = plan->k; k <= plan->n; k++) {
        int recorded = every == 1 || k % every == 0 || k == plan->n;
        if ((recorded && count == capacity) || k - first == plan->pause_every) {
            plan->k = k; /* resume here: nothing of point k is done yet */
            *written = count;
            return recorded && count == capacity ? RUN_BUFFER_FULL : RUN_PAUSED;
        }
        double t = plan->start + (double)k * plan->h;
        if (!gauss_seidel || k == 0) {
            for (int s = 0; s < n_stateful; s++) {
                const EngineComponent *c = &components[stateful[s]];
                if (!is_fmu(c)) continue;
                mark(progress, k, stateful[s], CALL_GET);
                int status = read_outputs(c, vector);
                if (status) {
                    plan->k = k;
                    *written = count;
                    return fail(plan, stateful[s], CALL_GET, status);
                }
            }
        }
        for (int f = 0; f < n_feedthrough; f++) {
            EngineComponent *c = &components[feedthrough[f]];
            gather(c, vector);
            evaluate(c, vector, t);
        }
        if (recorded) {
            int column = record(plan, vector, rows + count * plan->n_recorded, t, bound);
            count++;
            if (progress) progress[3] = (double)count;
            if (column) {
                plan->k = k;
                plan->diverged_column = column;
                *written = count;
                return RUN_DIVERGED;
            }
        }
        if (k == plan->n) break;
        /* The step to the next grid point: the last one ends exactly at the stop time. */
        double t_next = plan->start + (double)(k + 1) * plan->h;
        double h_k = t_next - t;
        int ended_before = plan->ended_component >= 0;
        if (gauss_seidel) {
            for (int s = 0; s < n_stateful; s++) {
                int index = stateful[s];
                const EngineComponent *c = &components[index];
                int call = CALL_STEP;
                double last = t_next;
                gather(c, vector);
                if (is_fmu(c)) mark(progress, k, index, CALL_STEP);
                /* Two statements: the step writes `last`, which stepped() reads after it. */
                int status = step_component(c, vector, t, h_k, &call, progress, &last);
                status = stepped(plan, index, status, last);
                if (status == 0 && is_fmu(c)) {
                    call = CALL_GET;
                    mark(progress, k + 1, index, CALL_GET);
                    status = read_outputs(c, vector);
                }
                if (status) {
                    plan->k = k;
                    *written = count;
                    return fail(plan, index, call, status);
                }
            }
        } else {
            for (int s = 0; s < n_stateful; s++) gather(&components[stateful[s]], vector);
            for (int s = 0; s < n_stateful; s++) {
                const EngineComponent *c = &components[stateful[s]];
                int call = CALL_STEP;
                double last = t_next;
                if (is_fmu(c)) mark(progress, k, stateful[s], CALL_STEP);
                int status = step_component(c, vector, t, h_k, &call, progress, &last);
                status = stepped(plan, stateful[s], status, last);
                if (status) {
                    plan->k = k;
                    *written = count;
                    return fail(plan, stateful[s], call, status);
                }
            }
        }
        if (!ended_before && plan->ended_component >= 0) {
            /* Its point t_k+1 is the last row if the FMU got there, else t_k was. */
            plan->n = reached(plan->ended_time, t_next, h_k) ? k + 1 : k;
            if (plan->n == k) break;
        }
    }
    plan->k = plan->n + 1;
    *written = count;
    return RUN_DONE;
}
