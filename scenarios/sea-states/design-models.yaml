# Which design model the controllers should be designed on: the paper's eq. 31 or the REMUS
# coefficients linearised at the plant's speed, for the LQR and the ODRC on REMUS (AuvNonlinear)
# at 1.54 and 2.0 m/s, 10 m deep, in JONSWAP seas Hs = 1, 2, 3 m, five wave seeds per cell.
# 4 x 2 x 3 x 5 = 120 runs of 120 s.
description: eq. 31 against the REMUS design, LQR and ODRC, 2 speeds x Hs 1-3 m x 5 seeds
base: remus-jonswap-odrc.yaml
cases:
  lqr-paper: {controller.type: lqr, controller.design_model: {model: paper}}
  lqr-remus: {controller.type: lqr, controller.design_model: {model: remus}}
  odrc-paper: {controller.design_model: {model: paper}}
  odrc-remus: {controller.design_model: {model: remus}}
sweep:
  plant.parameters.u: [1.54, 2.0]
  disturbance.spectrum.Hs: [1.0, 2.0, 3.0]
  disturbance.spectrum.seed: [1, 2, 3, 4, 5]
output: {dir: ../../results/sea-states/design-models}
