# The depth autopilot of autopilot.py against the workbench's LQR and ODRC (Kalman observer) on
# REMUS at 1.54 m/s in JONSWAP seas Hs = 1, 2, 3 m, five wave seeds each: 45 runs of 60 s.
# Each controller is a case: the built-ins and the plug-in are varied like any other key.
description: REMUS depth keeping, autopilot of one's own vs LQR vs ODRC, 5 seeds
base: remus-jonswap-autopilot.yaml
cases:
  autopilot: {}
  lqr:
    controller: {type: lqr, design_model: {model: remus, u: 1.54}, alpha: 0.1, fin_limit: 0.2374}
  odrc:
    controller:
      type: odrc
      design_model: {model: remus, u: 1.54}
      alpha: 0.1
      observer: {kalman: {process_noise: 1.0e-6, measurement_noise: 1.0e-10}}
      fin_limit: 0.2374
sweep:
  disturbance.spectrum.Hs: [1.0, 2.0, 3.0]
  disturbance.spectrum.seed: [1, 2, 3, 4, 5]
output: {dir: ../../results/controllers/remus-autopilot}
