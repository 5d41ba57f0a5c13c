# REMUS (AuvNonlinear, 1.54 m/s, fin limit 13.6 deg) keeping depth at 5, 10 and 20 m in JONSWAP
# seas Hs = 1, 2, 3 m, Tp = 8 s, LQR against ODRC (Kalman observer), 18 runs of 120 s.
description: REMUS depth keeping, JONSWAP Tp 8 s, depth x Hs x controller
base: remus-jonswap-odrc.yaml
sweep:
  disturbance.depth: [5.0, 10.0, 20.0]
  disturbance.spectrum.Hs: [1.0, 2.0, 3.0]
  controller.type: [lqr, odrc]
output: {dir: ../../results/sea-states/remus-depth-keeping}
