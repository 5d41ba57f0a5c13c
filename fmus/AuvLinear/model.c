/* AuvLinear: x' = A x + B delta_s + F with x = [w, q, theta, z] (seed paper eq. 8). */
#include <string.h>

#include "cosim_fmu.h"

int model_initialize(Instance *inst) {
    inst->s.x[0] = REAL(VR_w0);
    inst->s.x[1] = REAL(VR_q0);
    inst->s.x[2] = REAL(VR_theta0);
    inst->s.x[3] = REAL(VR_z0);
    return 0;
}

int model_state_count(const Instance *inst) {
    (void)inst;
    return 4;
}

void model_outputs(Instance *inst, const double *u) {
    (void)u;
    REAL(VR_w) = inst->s.x[0];
    REAL(VR_q) = inst->s.x[1];
    REAL(VR_theta) = inst->s.x[2];
    REAL(VR_z) = inst->s.x[3];
}

/* The inputs are [delta_s, F_w, F_q, F_theta, F_z]: B for the fin, the identity for F. */
void model_linear_system(const Instance *inst, double *a, double *b) {
    for (int i = 0; i < 4; i++) {
        for (int j = 0; j < 4; j++) a[i * LIN_DIM_MAX + j] = inst->s.real[VR_A + 4 * i + j];
        b[i * LIN_DIM_MAX + INPUT_delta_s] = inst->s.real[VR_B + i];
    }
    b[0 * LIN_DIM_MAX + INPUT_F_w] = 1.0;
    b[1 * LIN_DIM_MAX + INPUT_F_q] = 1.0;
    b[2 * LIN_DIM_MAX + INPUT_F_theta] = 1.0;
    b[3 * LIN_DIM_MAX + INPUT_F_z] = 1.0;
}
