/* The linear blocks of linear_block.h, exported for the Python master's controller, observer and gain. */
#include "linear_block.h"

void cosim_linear_output(const double *M, size_t rows, size_t cols, const double *v, double *out, double limit) {
    cosim_matvec(M, rows, cols, v, out);
    cosim_saturate(out, rows, limit);
}

/* One step of the depth law of depth_law.h, for the Python master's controller block. */
#include "depth_law.h"

double cosim_depth_law_step(const CosimDepthLaw *law, CosimDepthLawState *state, const double *v) { return cosim_depth_law(law, state, v); }
