/* The integrators of the shared layer: exact propagation for linear models, RK4 otherwise. */
#ifndef COSIM_INTEGRATOR_H
#define COSIM_INTEGRATOR_H

#include "cosim_fmu.h"

/* The inputs at time t within the current step (zero-order hold, or first-order interpolation
 * when the master has set input derivatives). */
COSIM_INTERNAL void cosim_inputs_at(const Instance *inst, double t, double *u);

/* Advance the state from inst->s.time over h. Returns non-zero if the state is not finite. */
COSIM_INTERNAL int cosim_advance(Instance *inst, double h);

#endif
