# The steady depth offset in an irregular sea: AuvNonlinear at 2 m/s, 10 m deep, JONSWAP Hs = 1 m,
# Tp = 8 s (8 equal-energy components), the ODRC designed on eq. 31 with a Kalman observer, 600 s
# so that the steady error (a mean over the last fifth) is not the slowest wave's.
name: remus-jonswap-offset
time: {start: 0.0, stop: 600.0, step: 0.01}
plant:
  fmu: AuvNonlinear
  parameters: {u: 2.0}
disturbance:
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
controller:
  type: odrc
  design_model: {model: paper}
  Q: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  R: [[1]]
  alpha: 0.5
  observer: {kalman: {process_noise: 1.0e-6, measurement_noise: 1.0e-10}}
  fin_limit: 0.2374
output: {csv: ../../results/sea-states/remus-jonswap-offset.csv, every: 10}
