/* WaveExosystem: xi' = G xi, F = H xi (seed paper eq. 5-7), n states of at most NX_MAX. */
#include <string.h>

#include "cosim_fmu.h"

#define G(i, j) (inst->s.real[VR_G + NX_MAX * (i) + (j)])
#define H(i, j) (inst->s.real[VR_H + NX_MAX * (i) + (j)])

int model_initialize(Instance *inst) {
    int n = INTEGER(VR_n);
    for (int i = 0; i < NX_MAX; i++) inst->s.x[i] = i < n ? REAL(VR_xi0 + i) : 0.0;
    return 0;
}

int model_state_count(const Instance *inst) { return inst->s.integer[VR_n - N_REAL]; }

/* y = H G^order xi for the forces (rows 0..3) or G^order xi for the states. */
static void derivative_of_state(const Instance *inst, int order, double *out) {
    int n = model_state_count(inst);
    double v[NX_MAX], next[NX_MAX];
    memcpy(v, inst->s.x, sizeof v);
    for (int k = 0; k < order; k++) {
        for (int i = 0; i < n; i++) {
            double sum = 0.0;
            for (int j = 0; j < n; j++) sum += G(i, j) * v[j];
            next[i] = sum;
        }
        memcpy(v, next, sizeof(double) * n);
    }
    memcpy(out, v, sizeof(double) * NX_MAX);
}

static double force(const Instance *inst, int channel, const double *v) {
    int n = model_state_count(inst);
    double sum = 0.0;
    for (int j = 0; j < n; j++) sum += H(channel, j) * v[j];
    return sum;
}

void model_outputs(Instance *inst, const double *u) {
    (void)u;
    int n = model_state_count(inst);
    REAL(VR_F_w) = force(inst, 0, inst->s.x);
    REAL(VR_F_q) = force(inst, 1, inst->s.x);
    REAL(VR_F_theta) = force(inst, 2, inst->s.x);
    REAL(VR_F_z) = force(inst, 3, inst->s.x);
    for (int i = 0; i < NX_MAX; i++) REAL(VR_xi + i) = i < n ? inst->s.x[i] : 0.0;
}

void model_linear_system(const Instance *inst, double *a, double *b) {
    (void)b;
    int n = model_state_count(inst);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) a[i * LIN_DIM_MAX + j] = G(i, j);
}

int model_output_derivative(const Instance *inst, ValueReference vr, int order, double *value) {
    double v[NX_MAX];
    derivative_of_state(inst, order, v);
    if (vr >= VR_F_w && vr <= VR_F_z) {
        *value = force(inst, (int)(vr - VR_F_w), v);
        return 0;
    }
    if (vr >= VR_xi && vr < VR_xi + NX_MAX) {
        *value = v[vr - VR_xi];
        return 0;
    }
    return 1;
}
