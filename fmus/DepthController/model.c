/*
 * DepthController: a scenario's designed controller and disturbance observer as a discrete-time
 * Co-Simulation FMU (docs/ssp.md). `cosim export-controller` generates this model's model.yaml from
 * the design (the gains and matrices are its parameters' start values) and builds it with this file.
 *
 * Sampled-data law, with u_k the control held over [t_k, t_k + h] and y_k, F_k the inputs at t_k:
 *
 *     u_k           = law(x_hat_k, xi_hat_k)                                 (the output delta_s)
 *                   = sat(-K x_hat_k - K_xi xi_hat_k)                       (the plain law)
 *     xi_hat_{k+1}  = [Phi_e, L] [xi_hat_k; F_k]                            (observer, Phi_e = Phi - L H)
 *                   = Phi xi_k  or  xi_k                                    (ideal: predicted or measured)
 *     x_hat_{k+1}   = [A_d, B_d, E_d] [y_k; u_k; F_k]   if predict = 1      (the design model's prediction)
 *                   = y_k                               if predict = 0      (the last measurement)
 *
 * The outputs depend on the discrete state only, never directly on the inputs: a master that reads
 * the outputs at t_k before it sets the inputs (libcosim, FMPy, the workbench's master) and one that
 * reads them after get the same values. In such a master the measurement y_k reaches the plant with
 * u_{k+1}, one step late; predict = 1 compensates that delay with the design model's one-step
 * prediction, exact when the plant is the design model with the inputs held over the step.
 *
 * The law is cosim_depth_law of depth_law.h, the workbench's own: with anti-windup (the feedforward
 * K_xi xi_hat yielding to a saturated fin, ff_mode), a fin rate limit and integral action on the
 * depth x_hat[4] (k_i, integral_mode), its memory (eta, backcalc, previous) advanced once per
 * step. Every product goes through cosim_matvec of linear_block.h, the function the workbench's
 * Python controller and observer blocks use, so given the same inputs all of them give the same bits.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cosim_fmu.h"
#include "depth_law.h"
#include "linear_block.h"

#define NX 4      /* the plant state [w, q, theta, z] */
#define NXI_MAX 32 /* the most exosystem states it holds (CONTROLLER_EXOSYSTEM_STATES of cosim/ssp/controller_fmu.py) */

/* The law reads the measurements and the forces as vectors: model.yaml lists each group in
 * state order, so their value references are consecutive. */
#if VR_q != VR_w + 1 || VR_theta != VR_w + 2 || VR_z != VR_w + 3
#error "w, q, theta, z must have consecutive value references"
#endif
#if VR_F_q != VR_F_w + 1 || VR_F_theta != VR_F_w + 2 || VR_F_z != VR_F_w + 3
#error "F_w, F_q, F_theta, F_z must have consecutive value references"
#endif

enum { FEEDFORWARD_NONE = 0, FEEDFORWARD_OBSERVER = 1, FEEDFORWARD_IDEAL = 2 };

static int exosystem_states(const Instance *inst) { return inst->s.integer[VR_nxi - N_REAL]; }
static int feedforward(const Instance *inst) { return inst->s.integer[VR_feedforward - N_REAL]; }

int model_state_count(const Instance *inst) {
    (void)inst;
    return 0; /* no continuous state: everything lives in the discrete variables */
}

int model_initialize(Instance *inst) {
    int nxi = exosystem_states(inst);
    if (nxi > NXI_MAX) {
        snprintf(inst->message, sizeof inst->message, "nxi = %d exceeds the %d exosystem states this model holds.", nxi, NXI_MAX);
        return 1;
    }
    if (!(REAL(VR_h) > 0.0)) {
        snprintf(inst->message, sizeof inst->message, "h must be > 0 (the step the design is discretised for) but was %.17g.", REAL(VR_h));
        return 1;
    }
    for (int i = 0; i < NX; i++) REAL(VR_x_hat + i) = REAL(VR_x_hat0 + i);
    REAL(VR_eta) = REAL(VR_backcalc) = REAL(VR_previous) = 0.0; /* the fin starts at 0 */
#ifdef VR_xi_hat
    for (int i = 0; i < nxi; i++) REAL(VR_xi_hat + i) = REAL(VR_xi_hat0 + i);
#endif
    return 0;
}

/* The law over v = [x_hat; xi_hat] with the gain row g = -[K, K_xi], and its memory. */
typedef struct {
    CosimDepthLaw law;
    CosimDepthLawState state;
    double gains[NX + NXI_MAX];
    double v[NX + NXI_MAX];
} Law;

static void law_of(const Instance *inst, Law *law) {
    int nxi = exosystem_states(inst);
    for (int j = 0; j < NX; j++) {
        law->gains[j] = -REAL(VR_K + j);
        law->v[j] = REAL(VR_x_hat + j);
    }
#ifdef VR_xi_hat
    for (int j = 0; j < nxi; j++) {
        law->gains[NX + j] = -REAL(VR_K_xi + j);
        law->v[NX + j] = REAL(VR_xi_hat + j);
    }
#endif
    double limit = REAL(VR_fin_limit), rate = REAL(VR_fin_rate_limit);
    law->law = (CosimDepthLaw){
        .n_x = NX,
        .n_ff = nxi,
        .n_track = 0,
        .depth_index = 3, /* z in [w, q, theta, z] */
        .reference_index = -1,
        .ff_mode = INTEGER(VR_ff_mode),
        .integral_mode = INTEGER(VR_integral_mode),
        .gains = law->gains,
        .k_i = REAL(VR_k_i),
        .limit = limit > 0.0 ? limit : NAN,
        .rate_step = rate > 0.0 ? rate * REAL(VR_h) : NAN,
        .h = REAL(VR_h),
        .tracking_time = REAL(VR_tracking_time),
    };
    law->state = (CosimDepthLawState){REAL(VR_eta), REAL(VR_backcalc), REAL(VR_previous), 0.0};
}

/* delta_s from the discrete state; the law's memory moves on only in the step, once. */
void model_outputs(Instance *inst, const double *u) {
    (void)u;
    Law law;
    law_of(inst, &law);
    REAL(VR_delta_s) = cosim_depth_law(&law.law, &law.state, law.v);
}

#ifdef VR_xi_hat
/* xi_hat_{k+1}: the observer update, or the ideal feedforward's measured (or predicted) xi. */
static void next_estimate(Instance *inst, const double *forces, double *next) {
    int nxi = exosystem_states(inst);
    if (feedforward(inst) == FEEDFORWARD_OBSERVER) {
#ifdef VR_Phi_e
        double matrix[NXI_MAX * (NXI_MAX + NX)], v[NXI_MAX + NX];
        /* [Phi_e, L] row by row, as the Python observer block stacks it. */
        for (int i = 0; i < nxi; i++) {
            for (int j = 0; j < nxi; j++) matrix[i * (nxi + NX) + j] = REAL(VR_Phi_e + i * nxi + j);
            for (int j = 0; j < NX; j++) matrix[i * (nxi + NX) + nxi + j] = REAL(VR_L + i * NX + j);
        }
        for (int j = 0; j < nxi; j++) v[j] = REAL(VR_xi_hat + j);
        for (int j = 0; j < NX; j++) v[nxi + j] = forces[j];
        cosim_matvec(matrix, (size_t)nxi, (size_t)(nxi + NX), v, next);
#endif
        return;
    }
#ifdef VR_xi
    /* Phi (row-major, nxi x nxi) and xi lie in the real array as the product reads them. */
    if (INTEGER(VR_predict))
        cosim_matvec(&REAL(VR_Phi), (size_t)nxi, (size_t)nxi, &REAL(VR_xi), next);
    else
        memcpy(next, &REAL(VR_xi), sizeof(double) * (size_t)nxi);
#endif
}
#endif

/* x_hat_{k+1} = [A_d, B_d, E_d] [y_k; u_k; F_k] with u_k the control applied over this step. */
static void predicted_state(const Instance *inst, const double *measured, const double *forces, double *next) {
    double matrix[NX * (2 * NX + 1)], v[2 * NX + 1];
    for (int i = 0; i < NX; i++) {
        for (int j = 0; j < NX; j++) matrix[i * (2 * NX + 1) + j] = inst->s.real[VR_A_d + i * NX + j];
        matrix[i * (2 * NX + 1) + NX] = inst->s.real[VR_B_d + i];
        for (int j = 0; j < NX; j++) matrix[i * (2 * NX + 1) + NX + 1 + j] = inst->s.real[VR_E_d + i * NX + j];
    }
    memcpy(v, measured, sizeof(double) * NX);
    v[NX] = inst->s.real[VR_delta_s];
    memcpy(v + NX + 1, forces, sizeof(double) * NX);
    cosim_matvec(matrix, NX, 2 * NX + 1, v, next);
}

int model_discrete_step(Instance *inst, double h) {
    /* The observer and the prediction are discretised for one step size: any other would make
     * them wrong without a sign, so it is refused. */
    double design_h = REAL(VR_h);
    if (fabs(h - design_h) > 1e-9 * design_h) {
        snprintf(inst->message, sizeof inst->message,
                 "the controller is discretised for communicationStepSize = %.17g s but the step was %.17g s; export it again for that step.",
                 design_h, h);
        return 1;
    }
    /* The law's memory after u_k: the same call that gave delta_s, on the state it keeps (a law
     * without integral, rate limit or back-calculation has none to keep). */
    if (REAL(VR_k_i) != 0.0 || REAL(VR_fin_rate_limit) > 0.0 || INTEGER(VR_ff_mode) == DEPTH_LAW_FF_BACK_CALCULATION) {
        Law law;
        law_of(inst, &law);
        cosim_depth_law(&law.law, &law.state, law.v);
        REAL(VR_eta) = law.state.eta;
        REAL(VR_backcalc) = law.state.c;
        REAL(VR_previous) = law.state.previous;
    }
    double measured[NX], forces[NX], x_next[NX];
    memcpy(measured, &inst->s.real[VR_w], sizeof measured);
    memcpy(forces, &inst->s.real[VR_F_w], sizeof forces);
    if (INTEGER(VR_predict)) {
        predicted_state(inst, measured, forces, x_next);
    } else {
        memcpy(x_next, measured, sizeof x_next);
    }
#ifdef VR_xi_hat
    int nxi = exosystem_states(inst);
    double xi_next[NXI_MAX];
    next_estimate(inst, forces, xi_next);
    for (int i = 0; i < nxi; i++) {
        if (!isfinite(xi_next[i])) {
            snprintf(inst->message, sizeof inst->message, "xi_hat[%d] is no longer finite; the loop diverged.", i + 1);
            return 1;
        }
        REAL(VR_xi_hat + i) = xi_next[i];
    }
#endif
    for (int i = 0; i < NX; i++) {
        if (!isfinite(x_next[i])) {
            snprintf(inst->message, sizeof inst->message, "x_hat[%d] is no longer finite; the loop diverged.", i + 1);
            return 1;
        }
        REAL(VR_x_hat + i) = x_next[i];
    }
    return 0;
}
