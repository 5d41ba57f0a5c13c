/*
 * The depth control law of the workbench's designed controllers with tracking, integral action,
 * anti-windup and a rate limit: one step of it, in one fixed order of arithmetic.
 *
 * With v = [x; ff; track] (the measured state, the feedforward signals that yield to saturation,
 * such as the wave estimate, and those that do not, such as the reference state and the estimate of
 * a constant force), the gain row g = [-K, -K_ff, -K_track] (sign folded in) and L the fin limit:
 *
 *     u_fb  = g_x . x + g_track . track - k_i eta        (feedback, tracking, integral)
 *     u_ff  = g_ff . ff                                  (the feedforward that may yield)
 *     room  = L - |sat(u_fb)|                            (what the feedback leaves of the fin)
 *     c     = u_fb + u_ff                                (ff_mode SUM)
 *           = u_fb       if |u_fb + u_ff| > L, else u_fb + u_ff    (DROP: out when the sum saturates)
 *           = u_fb       if |u_fb| >= L, else u_fb + u_ff          (PRIORITY: out while the feedback
 *                                                                   alone saturates)
 *           = u_fb + clamp(u_ff, -room, room)                      (SCALE: the feedforward scaled
 *                                                                   into the room; continuous)
 *           = u_fb + u_ff - b,                                     (BACK_CALCULATION: PRIORITY
 *             b += h/T ((u_ff if |u_fb| >= L, else 0) - b)          over a time constant T: b
 *                                                                   follows what it drops)
 *     u     = clamp(sat(c), u_prev - rate_step, u_prev + rate_step)  (rate limit; the fin starts at 0)
 *     eta  += h e,  e = z - z_ref                        (PLAIN), skipped while u is held (u != c)
 *             in the direction e pushes (CONDITIONAL), or eta += h (e + (c - u) / (k_i T))
 *             (BACK_CALCULATION)
 *
 * DROP and PRIORITY switch the feedforward off and on at once, and so the fin between its limits
 * from one step to the next where the feedback sits at their threshold; SCALE and
 * BACK_CALCULATION move it continuously (docs/results.md compares them).
 *
 * Without integral, tracking or anti-windup, u is exactly cosim_matvec of linear_block.h over
 * [x; ff] then saturated: the bits of the plain state-feedback block. The Python master (through
 * the native library), the compiled loop and an exported controller FMU all call this function.
 */
#ifndef COSIM_DEPTH_LAW_H
#define COSIM_DEPTH_LAW_H

#include <math.h>
#include <stdint.h>

enum { DEPTH_LAW_FF_SUM = 0, DEPTH_LAW_FF_DROP = 1, DEPTH_LAW_FF_PRIORITY = 2, DEPTH_LAW_FF_BACK_CALCULATION = 3, DEPTH_LAW_FF_SCALE = 4 };
enum { DEPTH_LAW_INTEGRAL_PLAIN = 0, DEPTH_LAW_INTEGRAL_CONDITIONAL = 1, DEPTH_LAW_INTEGRAL_BACK_CALCULATION = 2 };

/* The law's constants. The layout is mirrored by ctypes in cosim/control/law.py. */
typedef struct {
    int32_t n_x;             /* the state measured: v[0 .. n_x) */
    int32_t n_ff;            /* then the feedforward that may yield: v[n_x .. n_x + n_ff) */
    int32_t n_track;         /* then the tracking signals: v[n_x + n_ff .. n_x + n_ff + n_track) */
    int32_t depth_index;     /* the depth's place in v (the integral's error is v[depth] - v[ref]) */
    int32_t reference_index; /* z_ref's place in v; -1: no reference (z_ref = 0) */
    int32_t ff_mode;
    int32_t integral_mode;
    int32_t pad;
    const double *gains;     /* n_x + n_ff + n_track, the row g */
    double k_i;              /* the integral gain: u includes -k_i eta; 0: no integral */
    double limit;            /* |u| <= limit when limit > 0 */
    double rate_step;        /* |u_k - u_k-1| <= rate_step when rate_step > 0 */
    double h;                /* the step [s] */
    double tracking_time;    /* T of the back-calculations [s] */
} CosimDepthLaw;

/* What the law remembers between steps. */
typedef struct {
    double eta;       /* the integral of the depth error */
    double c;         /* b of BACK_CALCULATION: the feedforward PRIORITY would drop, filtered */
    double previous;  /* the last command (the rate limit's start) */
    double wanted;    /* the last command before saturation and rate limit (for the record) */
} CosimDepthLawState;

static inline double cosim_depth_law_saturate(double u, double limit) {
    if (!(limit > 0.0)) return u;
    return u > limit ? limit : (u < -limit ? -limit : u);
}

/* One step: u_k from v_k, the state advanced to k + 1. */
static inline double cosim_depth_law_clamp(double u, double low, double high) { return u < low ? low : (u > high ? high : u); }

/* One step: u_k from v_k, the state advanced to k + 1. */
static inline double cosim_depth_law(const CosimDepthLaw *law, CosimDepthLawState *s, const double *v) {
    const double *g = law->gains;
    int32_t n_x = law->n_x, n_ff = law->n_ff, n_track = law->n_track;
    double limit = law->limit;
    double command, want; /* the command before the limits, the law's own before any yielding */
    if (law->ff_mode == DEPTH_LAW_FF_SUM) {
        /* One sum over [x; ff; track] in ascending order: cosim_matvec's arithmetic. */
        double sum = 0.0;
        for (int32_t j = 0; j < n_x + n_ff + n_track; j++) sum += g[j] * v[j];
        if (law->k_i != 0.0) sum -= law->k_i * s->eta;
        command = want = sum;
    } else {
        double fb = 0.0, ff = 0.0;
        for (int32_t j = 0; j < n_x; j++) fb += g[j] * v[j];
        for (int32_t j = n_x + n_ff; j < n_x + n_ff + n_track; j++) fb += g[j] * v[j];
        if (law->k_i != 0.0) fb -= law->k_i * s->eta;
        for (int32_t j = n_x; j < n_x + n_ff; j++) ff += g[j] * v[j];
        want = fb + ff;
        int limited = limit > 0.0;
        double fb_held = cosim_depth_law_saturate(fb, limit);
        double room = limited ? limit - fabs(fb_held) : INFINITY;
        switch (law->ff_mode) {
        case DEPTH_LAW_FF_DROP:
            command = (limited && fabs(want) > limit) ? fb : want;
            break;
        case DEPTH_LAW_FF_PRIORITY:
            command = (limited && fabs(fb) >= limit) ? fb : want;
            break;
        case DEPTH_LAW_FF_SCALE:
            /* u_fb itself, not sat(u_fb): the same u, and a command that shows the integral's
             * anti-windup when the feedback is beyond the limit. */
            command = limited ? fb + cosim_depth_law_clamp(ff, -room, room) : want;
            break;
        default: /* BACK_CALCULATION */
            command = want - s->c;
            s->c += law->h / law->tracking_time * ((limited && fabs(fb) >= limit ? ff : 0.0) - s->c);
            break;
        }
    }
    double u = cosim_depth_law_saturate(command, limit);
    if (law->rate_step > 0.0) u = cosim_depth_law_clamp(u, s->previous - law->rate_step, s->previous + law->rate_step);
    if (law->k_i != 0.0) {
        double error = v[law->depth_index] - (law->reference_index >= 0 ? v[law->reference_index] : 0.0);
        if (law->integral_mode == DEPTH_LAW_INTEGRAL_BACK_CALCULATION) {
            s->eta += law->h * (error + (command - u) / (law->k_i * law->tracking_time));
        } else if (law->integral_mode == DEPTH_LAW_INTEGRAL_CONDITIONAL) {
            /* -k_i e is the way the integral moves u: not further into a limit it is held at. */
            int held = u != command;
            int further = (command > u && -law->k_i * error > 0.0) || (command < u && -law->k_i * error < 0.0);
            if (!(held && further)) s->eta += law->h * error;
        } else {
            s->eta += law->h * error;
        }
    }
    s->previous = u;
    s->wanted = want;
    return u;
}

#endif
