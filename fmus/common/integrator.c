/*
 * Integration over one communication step.
 *
 * Linear models (MODEL_LINEAR) are propagated exactly: with the inputs u(t) = u_k + du_k (t - t_k)
 * the augmented system z = [x; u; du], z' = [[A, B, 0], [0, 0, I], [0, 0, 0]] z is autonomous,
 * so x(t_k + h) is the first rows of expm(M h) z_k, which is cached per step size. Block-diagonal
 * autonomous models (MODEL_BLOCKS, x' = blockdiag(G_k) x with 2x2 blocks) are propagated exactly
 * block by block, x_k(t + h) = expm(G_k h) x_k(t) in closed form, so a step costs 4 multiply-adds
 * per block however many blocks there are. Discrete-time models (MODEL_DISCRETE) update their own
 * state. Other models use classical RK4 with an internal step bounded by max_internal_step.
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

#elif defined(MODEL_BLOCKS)

/* sin(r) / r and sinh(r) / r, accurate at r -> 0 (the next term of the series is r^6 / 5040). */
static double sinc(double r) { return fabs(r) < 1e-4 ? 1.0 - r * r / 6.0 * (1.0 - r * r / 20.0) : sin(r) / r; }
static double sinhc(double r) { return fabs(r) < 1e-4 ? 1.0 + r * r / 6.0 * (1.0 + r * r / 20.0) : sinh(r) / r; }

/* expm(M) of a 2x2 matrix M = s I + N with s = tr(M) / 2 and N traceless, for which N^2 = d I
 * with d = -det(N) (Cayley-Hamilton), so that expm(M) = e^s (c I + q N) with
 *   d < 0:  c = cos(r),  q = sin(r) / r,   r = sqrt(-d)   (an oscillator: complex eigenvalues),
 *   d >= 0: c = cosh(r), q = sinh(r) / r,  r = sqrt(d)    (real eigenvalues s -+ r).
 * For r > 1 the real case is written with the eigenvalues' exponentials,
 *   expm(M) = (e^(s+r) (N + r I) + e^(s-r) (r I - N)) / (2 r),
 * which overflows only when the larger of them does (e^s cosh(r) would overflow sooner). */
static void exponential_2x2(const double *m, double *out) {
    double s = 0.5 * (m[0] + m[3]);
    double n0 = m[0] - s, n1 = m[1], n2 = m[2], n3 = m[3] - s;
    double d = n0 * n0 + n1 * n2; /* -det(N) = n0^2 + n1 n2, as n3 = -n0 */
    if (d >= 0.0 && sqrt(d) > 1.0) {
        double r = sqrt(d), up = exp(s + r) / (2.0 * r), down = exp(s - r) / (2.0 * r);
        out[0] = up * (n0 + r) + down * (r - n0);
        out[1] = (up - down) * n1;
        out[2] = (up - down) * n2;
        out[3] = up * (n3 + r) + down * (r - n3);
        return;
    }
    double r = sqrt(fabs(d));
    double c = d < 0.0 ? cos(r) : cosh(r), q = d < 0.0 ? sinc(r) : sinhc(r), e = exp(s);
    out[0] = e * (c + q * n0);
    out[1] = e * q * n1;
    out[2] = e * q * n2;
    out[3] = e * (c + q * n3);
}

int cosim_advance(Instance *inst, double h) {
    const double *g;
    int blocks = model_blocks(inst, &g);
    double *x = inst->s.x, *phi = inst->s.phi;
    /* The same tolerance on the step size as the linear models' cache (see above). */
    if (fabs(inst->s.cached_h - h) > 4.0 * DBL_EPSILON * (fabs(inst->s.time) + h)) {
        for (int k = 0; k < blocks; k++) {
            double m[4] = {g[4 * k] * h, g[4 * k + 1] * h, g[4 * k + 2] * h, g[4 * k + 3] * h};
            exponential_2x2(m, phi + 4 * k);
        }
        inst->s.cached_h = h;
    }
    for (int k = 0; k < blocks; k++) {
        const double *p = phi + 4 * k;
        double a = x[2 * k], b = x[2 * k + 1];
        x[2 * k] = p[0] * a + p[1] * b;
        x[2 * k + 1] = p[2] * a + p[3] * b;
    }
    return !all_finite(x, 2 * blocks);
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
