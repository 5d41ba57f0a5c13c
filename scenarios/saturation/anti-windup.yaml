# How the ODRC's feedforward should yield when the fin saturates: clipped LQR, the plain ODRC and
# its four anti-windup variants, the regulator with and without, in JONSWAP seas Hs = 1, 2, 3 m,
# five wave seeds each, at REMUS's fin limit 0.2374 rad. 8 x 3 x 5 = 120 runs of 60 s.
description: anti-windup variants of the ODRC against clipped LQR, Hs 1-3 m, 5 seeds, fin limit 0.2374 rad
base: remus-saturation.yaml
cases:
  lqr: {controller.type: lqr, controller.anti_windup: false}
  odrc: {controller.anti_windup: false}
  drop: {controller.anti_windup: drop}
  priority: {controller.anti_windup: priority}
  scale: {controller.anti_windup: scale}
  back-calculation: {controller.anti_windup: back_calculation, controller.tracking_time: 0.2}
  regulator: {controller.type: regulator, controller.anti_windup: false}
  regulator-scale: {controller.type: regulator, controller.anti_windup: scale}
sweep:
  disturbance.spectrum.Hs: [1.0, 2.0, 3.0]
  disturbance.spectrum.seed: [1, 2, 3, 4, 5]
output: {dir: ../../results/saturation/anti-windup}
