/* The linear blocks of linear_block.h, exported for the Python master's controller, observer and gain. */
#include "linear_block.h"

void cosim_linear_output(const double *M, size_t rows, size_t cols, const double *v, double *out, double limit) {
    cosim_matvec(M, rows, cols, v, out);
    cosim_saturate(out, rows, limit);
}
