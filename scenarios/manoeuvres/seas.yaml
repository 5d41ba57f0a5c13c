# Depth manoeuvres in waves: the 10 to 15 m step of remus-step.yaml and a 0.5 m/s ramp over the
# same 5 m (interpolation: linear), in JONSWAP seas Hs = 1 and 2 m, five wave seeds each, by six
# controllers: LQR, ODRC
# (Kalman observer), the output regulator, the ODRC with the estimate of the constant force and
# moment (bias_estimate), the LQR with integral action, and the autopilot of
# scenarios/controllers/autopilot.py. 6 x 2 x 2 x 5 = 120 runs of 60 s.
description: REMUS depth manoeuvres, step and ramp, Hs 1 and 2 m, six controllers, 5 seeds
base: remus-step.yaml
cases:
  lqr: {controller.type: lqr}
  odrc: {}
  regulator: {controller.type: regulator}
  odrc-bias: {controller.bias_estimate: true}
  lqr-integral: {controller.type: lqr, controller.integral: {weight: 0.05}}
  autopilot:
    controller:
      type: python
      factory: ../controllers/autopilot.py:make
      parameters: {omega: 1.5, zeta: 0.8, separation: 3.0, integral_time: 20.0}
      design_model: {model: remus, u: 1.54}
      fin_limit: 0.2374
sweep:
  reference.interpolation: [step, linear]
  disturbance.spectrum.Hs: [1.0, 2.0]
  disturbance.spectrum.seed: [1, 2, 3, 4, 5]
output: {dir: ../../results/manoeuvres/seas}
