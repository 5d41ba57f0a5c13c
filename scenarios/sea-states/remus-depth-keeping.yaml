# REMUS (AuvNonlinear, 1.54 m/s, fin limit 13.6 deg) keeping depth at 5, 10 and 20 m in JONSWAP
# seas Hs = 1, 2, 3 m, Tp = 8 s, five wave seeds per cell, by six controllers: clipped LQR, the
# ODRC (Kalman observer), the ODRC whose feedforward yields when the fin saturates (anti_windup),
# the output regulator, and the constrained MPC with wave preview predicting with the linear and
# with the nonlinear REMUS model. 6 x 3 x 3 x 5 = 270 runs of 120 s.
description: REMUS depth keeping, JONSWAP Tp 8 s, depth x Hs x 5 seeds x controller
base: remus-jonswap-odrc.yaml
cases:
  lqr: {controller.type: lqr}
  odrc: {}
  odrc-anti-windup: {controller.anti_windup: true}
  regulator: {controller.type: regulator}
  mpc-linear: {controller.type: mpc, controller.mpc: {prediction: linear}}
  mpc-nonlinear: {controller.type: mpc, controller.mpc: {prediction: nonlinear}}
sweep:
  disturbance.depth: [5.0, 10.0, 20.0]
  disturbance.spectrum.Hs: [1.0, 2.0, 3.0]
  disturbance.spectrum.seed: [1, 2, 3, 4, 5]
output: {dir: ../../results/sea-states/remus-depth-keeping}
