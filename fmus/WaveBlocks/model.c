/*
 * WaveBlocks: xi' = G xi, F = H xi (seed paper eq. 5-7) with G = blockdiag(G_1, ..., G_m), 2x2
 * blocks, n = 2 m states of at most NX_MAX. The shared layer propagates each block exactly
 * (MODEL_BLOCKS in integrator.c); this file supplies the blocks, the outputs and their derivatives,
 * each at a cost linear in n.
 */
#include <stdio.h>

#include "cosim_fmu.h"

#define BLOCK(k) (&inst->s.real[VR_G_block + 4 * (k)])
#define H(c, j) (inst->s.real[VR_H + NX_MAX * (c) + (j)])

int model_state_count(const Instance *inst) { return inst->s.integer[VR_n - N_REAL]; }

int model_initialize(Instance *inst) {
    int n = INTEGER(VR_n);
    if (n % 2 != 0) {
        snprintf(inst->message, sizeof inst->message, "n must be even (two states per 2x2 block of G), but was %d.", n);
        return 1;
    }
    for (int i = 0; i < NX_MAX; i++) {
        inst->s.x[i] = i < n ? REAL(VR_xi0 + i) : 0.0;
        REAL(VR_xi + i) = 0.0; /* beyond n the outputs stay zero; model_outputs writes the first n */
    }
    return 0;
}

int model_blocks(const Instance *inst, const double **blocks) {
    *blocks = &inst->s.real[VR_G_block];
    return model_state_count(inst) / 2;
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
    for (int i = 0; i < n; i++) REAL(VR_xi + i) = inst->s.x[i];
}

/* G_k^order applied to block k of the state. */
static void block_derivative(const Instance *inst, int k, int order, double *out) {
    const double *g = BLOCK(k);
    double a = inst->s.x[2 * k], b = inst->s.x[2 * k + 1];
    for (int i = 0; i < order; i++) {
        double next = g[0] * a + g[1] * b;
        b = g[2] * a + g[3] * b;
        a = next;
    }
    out[0] = a;
    out[1] = b;
}

int model_output_derivative(const Instance *inst, ValueReference vr, int order, double *value) {
    if (vr >= VR_F_w && vr <= VR_F_z) {
        double v[NX_MAX];
        int n = model_state_count(inst);
        for (int k = 0; k < n / 2; k++) block_derivative(inst, k, order, v + 2 * k);
        *value = force(inst, (int)(vr - VR_F_w), v);
        return 0;
    }
    if (vr >= VR_xi && vr < VR_xi + NX_MAX) {
        int i = (int)(vr - VR_xi);
        double v[2] = {0.0, 0.0};
        if (i < model_state_count(inst)) block_derivative(inst, i / 2, order, v);
        *value = v[i % 2];
        return 0;
    }
    return 1;
}
