"""The finite-difference sizes of :mod:`cosim.plant.linearize`, apart so the command line can show
them without importing FMPy and numpy."""

__all__ = ["DEFAULT_EPSILON", "DEFAULT_TAU"]

# Step and perturbation sizes: truncation against round-off. The error of one entry of A or B:
#   truncation of the derivative   tau^2 |x'''| / 3, i.e. tau^2 |A^3| / 3 (|A^3| = 49 for eq. 31)
#   truncation of the difference   epsilon^2 |f'''| / 6 for a smooth f (zero for a linear one), but
#                                  c epsilon at a kink c w|w| (AuvNonlinear's crossflow drag at
#                                  w = q = 0): c = M_qq / (Iyy - M_qdot) = 22.6 there
#   round-off of the outputs       ~ eps |y_i| / (tau epsilon) in row i, |y_i| ~ |x*_i| + epsilon
# tau = 1e-5 s keeps the truncation at 1.6e-9 and the drift of w during the probe (tau |f_w(x*)|
# = 1.1e-6 m/s, from the net buoyancy) inside the kink's epsilon-neighbourhood; epsilon = 1e-6
# keeps the kink error at 2.2e-5 and the round-off at x* = 0 near 1e-10. Measured worst entry:
# AuvLinear 1.6e-9 about 0 and 4e-6 about z = 10 m, theta = 0.3 rad (that is round-off,
# |x*| / (tau epsilon)); AuvNonlinear against remus_model 2.2e-5 at u = 2 and 1.54 m/s. A larger
# epsilon fails at the kink (1e-5: 2.3e-4), a larger tau on the linear model (1e-3: 1.6e-5); far
# from zero on a smooth model, tau = 1e-4 and epsilon = 1e-5 do better (AuvLinear about z = 10: 4e-7).
DEFAULT_TAU = 1e-5
DEFAULT_EPSILON = 1e-6

# The horizon over which the linear model must predict the plant's responses (cosim.plant.responses):
# long against the time constants of a fin servo (0.05 .. 0.3 s) and of the depth loop's fastest
# closed-loop poles (~0.3 s), sampled every 10 ms. Steps of two amplitudes: 1e-4 (in the input's
# contract unit) is small enough for a nonlinear plant's responses to be linear, 1e-2 large
# enough that a fin rate limit of 0.1 rad/s shows (a ramp of 0.1 s). A model predicts a response
# when no state deviates by more than 1 % of its peak response.
DEFAULT_HORIZON = 1.0
DEFAULT_SAMPLES = 100
DEFAULT_AMPLITUDES = (1e-4, 1e-2)
DEFAULT_TOLERANCE = 1e-2
