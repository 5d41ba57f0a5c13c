/*
 * AuvNonlinear: seed paper eq. (1) with x_G = x_B = z_B = 0 and REMUS coefficients:
 *   (m - Z_wdot) w' - Z_qdot q' = m u q + m z_G q^2 + Z_uq u q + Z_uw u w + Z_ww w|w| + Z_qq q|q|
 *                                 + (W - B) cos(theta) + Z_uu_delta u^2 delta
 *   (Iyy - M_qdot) q' - M_wdot w' = -m z_G w q + M_uq u q + M_uw u w + M_ww w|w| + M_qq q|q|
 *                                 - z_G W sin(theta) + M_uu_delta u^2 delta
 *   theta' = q,  z' = w cos(theta) - u sin(theta)
 * with delta the commanded fin angle saturated at delta_max, and F added to each derivative.
 *
 * A fin servo (delta_rate_max > 0 or fin_time_constant > 0) makes the applied fin a fifth state,
 *   delta' = clamp((sat(delta_s) - delta) / T, -delta_rate_max, delta_rate_max),
 * T = fin_time_constant, or max_internal_step for a pure rate limit (the fastest lag the RK4 step
 * integrates); without one the fin is sat(delta_s) at once and the model has four states.
 */
#include <math.h>
#include <stdio.h>

#include "cosim_fmu.h"

static double saturate(double value, double limit) { return fmax(-limit, fmin(limit, value)); }

static int has_servo(const Instance *inst) { return REAL(VR_delta_rate_max) > 0.0 || REAL(VR_fin_time_constant) > 0.0; }

int model_initialize(Instance *inst) {
    double m11 = REAL(VR_m) - REAL(VR_Z_wdot), m22 = REAL(VR_Iyy) - REAL(VR_M_qdot);
    double det = m11 * m22 - REAL(VR_Z_qdot) * REAL(VR_M_wdot);
    if (!(m11 > 0.0 && m22 > 0.0 && det > 0.0)) {
        snprintf(inst->message, sizeof inst->message,
                 "the mass matrix [[m - Z_wdot, -Z_qdot], [-M_wdot, Iyy - M_qdot]] must be positive definite, "
                 "but its diagonal is (%.6g, %.6g) and its determinant %.6g.", m11, m22, det);
        return 1;
    }
    inst->s.x[0] = REAL(VR_w0);
    inst->s.x[1] = REAL(VR_q0);
    inst->s.x[2] = REAL(VR_theta0);
    inst->s.x[3] = REAL(VR_z0);
    inst->s.x[4] = 0.0; /* the servo's fin starts at 0 */
    return 0;
}

int model_state_count(const Instance *inst) { return has_servo(inst) ? 5 : 4; }

void model_outputs(Instance *inst, const double *u) {
    REAL(VR_w) = inst->s.x[0];
    REAL(VR_q) = inst->s.x[1];
    REAL(VR_theta) = inst->s.x[2];
    REAL(VR_z) = inst->s.x[3];
    REAL(VR_delta_s_applied) = has_servo(inst) ? inst->s.x[4] : saturate(u[INPUT_delta_s], REAL(VR_delta_max));
}

void model_derivatives(const Instance *inst, const double *x, const double *in, double *dx) {
    const double w = x[0], q = x[1], theta = x[2];
    const double u = REAL(VR_u), m = REAL(VR_m), zg = REAL(VR_z_G), W = REAL(VR_W);
    const double command = saturate(in[INPUT_delta_s], REAL(VR_delta_max));
    const int servo = has_servo(inst);
    const double delta = servo ? x[4] : command;
    const double heave = m * u * q + m * zg * q * q + REAL(VR_Z_uq) * u * q + REAL(VR_Z_uw) * u * w +
                         REAL(VR_Z_ww) * w * fabs(w) + REAL(VR_Z_qq) * q * fabs(q) + (W - REAL(VR_B)) * cos(theta) +
                         REAL(VR_Z_uu_delta) * u * u * delta;
    const double pitch = -m * zg * w * q + REAL(VR_M_uq) * u * q + REAL(VR_M_uw) * u * w + REAL(VR_M_ww) * w * fabs(w) +
                         REAL(VR_M_qq) * q * fabs(q) - zg * W * sin(theta) + REAL(VR_M_uu_delta) * u * u * delta;
    /* Solve [[m - Z_wdot, -Z_qdot], [-M_wdot, Iyy - M_qdot]] [w'; q'] = [heave; pitch]. */
    const double m11 = m - REAL(VR_Z_wdot), m12 = -REAL(VR_Z_qdot);
    const double m21 = -REAL(VR_M_wdot), m22 = REAL(VR_Iyy) - REAL(VR_M_qdot);
    const double det = m11 * m22 - m12 * m21;
    dx[0] = (m22 * heave - m12 * pitch) / det + in[INPUT_F_w];
    dx[1] = (m11 * pitch - m21 * heave) / det + in[INPUT_F_q];
    dx[2] = q + in[INPUT_F_theta];
    dx[3] = w * cos(theta) - u * sin(theta) + in[INPUT_F_z];
    if (servo) {
        double T = REAL(VR_fin_time_constant) > 0.0 ? REAL(VR_fin_time_constant) : REAL(VR_max_internal_step);
        double rate = (command - x[4]) / T, limit = REAL(VR_delta_rate_max);
        dx[4] = limit > 0.0 ? fmax(-limit, fmin(limit, rate)) : rate;
    }
}
