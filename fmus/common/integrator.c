/*
 * Integration over one communication step.
 *
 * Linear models (MODEL_LINEAR) are propagated exactly: with the inputs u(t) = u_k + du_k (t - t_k)
 * the augmented system z = [x; u; du], z' = [[A, B, 0], [0, 0, I], [0, 0, 0]] z is autonomous,
 * so x(t_k + h) is the first rows of expm(M h) z_k, which is cached per step size. Discrete-time
 * models (MODEL_DISCRETE) update their own state. Other models use classical RK4 with an internal
 * step bounded by max_internal_step.
 */
#include <float.h>
#include <math.h>
#include <string.h>

#include "integrator.h"

/* u(t) = u_k + du_k (t - t_k): first-order interpolation when the master has set input derivatives,
 * zero-order hold otherwise. The integrator evaluates it inside the step; the glue at its start. */
void cosim_inputs_at(const Instance *inst, double t, double *u) {
    for (int i = 0; i < N_INPUTS; i++) {
        ValueReference vr = INPUT_VRS[i];
        u[i] = inst->s.real[vr] + inst->s.real_derivative[vr] * (t - inst->s.time);
    }
}

static int all_finite(const double *x, int n) {
    for (int i = 0; i < n; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

#if defined(MODEL_DISCRETE)

int cosim_advance(Instance *inst, double h) { return model_discrete_step(inst, h); }

#elif defined(MODEL_LINEAR)

#define D LIN_DIM_MAX

static double norm1(const double *a, int n) {
    double best = 0.0;
    for (int j = 0; j < n; j++) {
        double sum = 0.0;
        for (int i = 0; i < n; i++) sum += fabs(a[i * D + j]);
        if (sum > best) best = sum;
    }
    return best;
}

static void multiply(const double *a, const double *b, double *out, int n) {
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double sum = 0.0;
            for (int k = 0; k < n; k++) sum += a[i * D + k] * b[k * D + j];
            out[i * D + j] = sum;
        }
}

/* expm(a) for an n x n matrix by scaling and squaring of the Taylor series. After scaling,
 * ||a||_1 <= 1/2, where the series converges to rounding error within about 20 terms. */
static void matrix_exponential(double *a, double *result, int n) {
    static const int max_terms = 40;
    double term[D * D], next[D * D];
    double norm = norm1(a, n);
    int squarings = 0;
    while (norm > 0.5) {
        norm *= 0.5;
        squarings++;
    }
    double scale = ldexp(1.0, -squarings);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) a[i * D + j] *= scale;
    memset(result, 0, sizeof(double) * D * D);
    memset(term, 0, sizeof term);
    for (int i = 0; i < n; i++) result[i * D + i] = term[i * D + i] = 1.0;
    for (int k = 1; k <= max_terms; k++) {
        multiply(term, a, next, n);
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                term[i * D + j] = next[i * D + j] / k;
                result[i * D + j] += term[i * D + j];
            }
        if (norm1(term, n) <= 1e-18 * norm1(result, n)) break;
    }
    for (int s = 0; s < squarings; s++) {
        multiply(result, result, next, n);
        memcpy(result, next, sizeof next);
    }
}

static int augmented_dimension(int nx) { return nx + (CAN_INTERPOLATE_INPUTS ? 2 : 1) * N_INPUTS; }

static void prepare(Instance *inst, double h, int nx) {
    double a[D * D], b[D * D]; /* row-major, leading dimension D */
    double m[D * D];
    int n = augmented_dimension(nx);
    memset(a, 0, sizeof a);
    memset(b, 0, sizeof b);
    memset(m, 0, sizeof m);
    model_linear_system(inst, a, b);
    for (int i = 0; i < nx; i++) {
        for (int j = 0; j < nx; j++) m[i * D + j] = a[i * D + j] * h;
        for (int j = 0; j < N_INPUTS; j++) m[i * D + nx + j] = b[i * D + j] * h;
    }
    if (CAN_INTERPOLATE_INPUTS)
        for (int j = 0; j < N_INPUTS; j++) m[(nx + j) * D + nx + N_INPUTS + j] = h;
    matrix_exponential(m, inst->s.phi, n);
    inst->s.cached_h = h;
}

int cosim_advance(Instance *inst, double h) {
    int nx = model_state_count(inst);
    int n = augmented_dimension(nx);
    double z[D], x[NX_MAX];
    /* Masters step with t_k+1 - t_k, which differs from the nominal step by the rounding of
     * t_k and t_k+1: up to a few ulps of t, i.e. 1e5 ulps of h at t = 1800 s, h = 0.01 s. The
     * propagator of a step that close is the cached one to that same rounding, so it is not
     * recomputed (recomputing the exponential of a 32-state sea cost 50 us a step). */
    if (fabs(inst->s.cached_h - h) > 4.0 * DBL_EPSILON * (fabs(inst->s.time) + h)) prepare(inst, h, nx);
    memcpy(z, inst->s.x, sizeof(double) * nx);
    for (int j = 0; j < N_INPUTS; j++) {
        z[nx + j] = inst->s.real[INPUT_VRS[j]];
        if (CAN_INTERPOLATE_INPUTS) z[nx + N_INPUTS + j] = inst->s.real_derivative[INPUT_VRS[j]];
    }
    for (int i = 0; i < nx; i++) {
        double sum = 0.0;
        for (int j = 0; j < n; j++) sum += inst->s.phi[i * D + j] * z[j];
        x[i] = sum;
    }
    memcpy(inst->s.x, x, sizeof(double) * nx);
    return !all_finite(inst->s.x, nx);
}

#else /* RK4 */

int cosim_advance(Instance *inst, double h) {
    int nx = model_state_count(inst);
    double max_step = REAL(VR_max_internal_step);
    int steps = (int)ceil(h / max_step - 1e-9); /* h = k * max_step takes exactly k steps */
    if (steps < 1) steps = 1;
    double dt = h / steps;
    double *x = inst->s.x;
    double k1[NX_MAX], k2[NX_MAX], k3[NX_MAX], k4[NX_MAX], tmp[NX_MAX];
    double u[N_INPUTS > 0 ? N_INPUTS : 1];
    for (int s = 0; s < steps; s++) {
        /* Times inside the step from the substep index, not by accumulation. */
        double t = inst->s.time + h * s / steps;
        cosim_inputs_at(inst, t, u);
        model_derivatives(inst, x, u, k1);
        for (int i = 0; i < nx; i++) tmp[i] = x[i] + 0.5 * dt * k1[i];
        cosim_inputs_at(inst, t + 0.5 * dt, u);
        model_derivatives(inst, tmp, u, k2);
        for (int i = 0; i < nx; i++) tmp[i] = x[i] + 0.5 * dt * k2[i];
        model_derivatives(inst, tmp, u, k3);
        for (int i = 0; i < nx; i++) tmp[i] = x[i] + dt * k3[i];
        cosim_inputs_at(inst, t + dt, u);
        model_derivatives(inst, tmp, u, k4);
        for (int i = 0; i < nx; i++) x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        if (!all_finite(x, nx)) return 1;
    }
    return 0;
}

#endif
