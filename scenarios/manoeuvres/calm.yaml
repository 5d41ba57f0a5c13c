# The manoeuvres of seas.yaml in calm water (remus-calm.yaml): the 10 to 15 m step and the
# 0.5 m/s ramp, by the same six controllers. 6 x 2 = 12 runs of 60 s.
description: REMUS depth manoeuvres in calm water, step and ramp, six controllers
base: remus-calm.yaml
cases:
  lqr: {controller.type: lqr, controller.design_disturbance: null}
  odrc: {}
  regulator: {controller.type: regulator}
  odrc-bias: {controller.bias_estimate: true}
  lqr-integral: {controller.type: lqr, controller.design_disturbance: null, controller.integral: {weight: 0.05}}
  autopilot:
    controller:
      type: python
      factory: ../controllers/autopilot.py:make
      parameters: {omega: 1.5, zeta: 0.8, separation: 3.0, integral_time: 20.0}
      design_model: {model: remus, u: 1.54}
      fin_limit: 0.2374
sweep:
  reference.interpolation: [step, linear]
output: {dir: ../../results/manoeuvres/calm}
