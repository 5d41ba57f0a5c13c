# The manoeuvre of remus-step.yaml in calm water: the sea's forces are zero (H = 0, xi0 = 0), and
# the ODRC and the regulator are designed for the JONSWAP Hs = 1 m sea of remus-step.yaml
# (design_disturbance), as a controller tuned for a sea meets a still day.
name: remus-calm
time: {start: 0.0, stop: 60.0, step: 0.01}
plant:
  fmu: AuvNonlinear
  parameters: {u: 1.54, z0: 10.0}
  map: {z: {name: z, offset: 10.0}}
disturbance:
  G: [[0, 1], [-1, 0]]
  H: [[0, 0], [0, 0], [0, 0], [0, 0]]
  xi0: [0, 0]
reference:
  z: [[10.0, 0.0], [20.0, 5.0]]
  interpolation: step
  prefilter: {omega: 0.3}
controller:
  type: odrc
  design_model: {model: remus, u: 1.54}
  design_disturbance:
    spectrum:
      type: jonswap
      Hs: 1.0
      Tp: 8.0
      gamma: 3.3
      components: 8
      omega: [0.3, 2.5]
      bins: equal_energy
      seed: 1
      force_model: long_wave
    depth: 10.0
  Q: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  R: [[1]]
  alpha: 0.1
  observer: {kalman: {process_noise: 1.0e-6, measurement_noise: 1.0e-10}}
  fin_limit: 0.2374
output: {csv: ../../results/manoeuvres/remus-calm.csv}
