# Integral action and the constant-force estimate where the fin saturates 50-70 % of the time
# (remus-saturation.yaml, Hs 2 and 3 m, five seeds): the LQR and the ODRC with anti-windup, each
# without either, with integral action at two weights (its own anti-windup conditional or
# back-calculated) and with bias_estimate. 10 x 2 x 5 = 100 runs.
description: integral action under fin saturation, Hs 2-3 m, 5 seeds
base: remus-saturation.yaml
cases:
  lqr: {controller.type: lqr, controller.anti_windup: false}
  lqr-integral-0.05: {controller.type: lqr, controller.anti_windup: false, controller.integral: {weight: 0.05}}
  lqr-integral-1: {controller.type: lqr, controller.anti_windup: false, controller.integral: {weight: 1.0}}
  lqr-integral-1-bc: {controller.type: lqr, controller.anti_windup: false, controller.integral: {weight: 1.0, anti_windup: back_calculation}}
  lqr-bias-estimate: {controller.type: lqr, controller.anti_windup: false, controller.bias_estimate: true}
  odrc: {}
  odrc-integral-0.05: {controller.integral: {weight: 0.05}}
  odrc-integral-1: {controller.integral: {weight: 1.0}}
  odrc-integral-1-bc: {controller.integral: {weight: 1.0, anti_windup: back_calculation}}
  odrc-bias-estimate: {controller.bias_estimate: true}
sweep:
  disturbance.spectrum.Hs: [2.0, 3.0]
  disturbance.spectrum.seed: [1, 2, 3, 4, 5]
output: {dir: ../../results/saturation/integral}
