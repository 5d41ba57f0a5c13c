/*
 * The workbench's discrete-time linear blocks, y = M v, in one fixed order of arithmetic.
 *
 * The controller (u = -[K, K_xi] [x; xi], optionally saturated), the disturbance observer
 * (xi_hat[k+1] = [Phi - L H, L] [xi_hat; F]) and a static gain are each one matrix-vector
 * product. The same function computes them in the Python master (through the native library),
 * in the compiled stepping loop and in an exported controller FMU, so all three give the same
 * bits: sums run over j in ascending order from 0.0, and the build turns off contraction into
 * fused multiply-adds (-ffp-contract=off).
 */
#ifndef COSIM_LINEAR_BLOCK_H
#define COSIM_LINEAR_BLOCK_H

#include <stddef.h>

/* out[i] = sum_j M[i * cols + j] v[j] for i < rows (M row-major). out must not alias v. */
static inline void cosim_matvec(const double *M, size_t rows, size_t cols, const double *v, double *out) {
    for (size_t i = 0; i < rows; i++) {
        double sum = 0.0;
        const double *row = M + i * cols;
        for (size_t j = 0; j < cols; j++) sum += row[j] * v[j];
        out[i] = sum;
    }
}

/* |y| <= limit elementwise, for a limit > 0; no limit when limit is not > 0 (0 or NaN). */
static inline void cosim_saturate(double *y, size_t n, double limit) {
    if (!(limit > 0.0)) return;
    for (size_t i = 0; i < n; i++) {
        if (y[i] > limit) y[i] = limit;
        else if (y[i] < -limit) y[i] = -limit;
    }
}

#endif
