# REMUS depth keeping in an irregular sea: the nonlinear plant (AuvNonlinear at the cruise speed
# 1.54 m/s, fin limit 13.6 deg) at 10 m depth in a JONSWAP sea Hs = 2 m, Tp = 8 s, 8 components
# (equal energy), wave forces from the long-wave heave model attenuated by e^{-k d}. The ODRC is
# designed on the REMUS coefficients at the same speed and on the same sea, with a Kalman observer.
name: remus-jonswap-odrc
time: {start: 0.0, stop: 120.0, step: 0.01}
plant:
  fmu: AuvNonlinear
  parameters: {u: 1.54}
disturbance:
  spectrum:
    type: jonswap
    Hs: 2.0
    Tp: 8.0
    gamma: 3.3
    components: 8
    omega: [0.3, 2.5]
    bins: equal_energy
    seed: 7
    force_model: long_wave
  depth: 10.0
controller:
  type: odrc
  design_model: {model: remus, u: 1.54}
  Q: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  R: [[1]]
  alpha: 0.1
  observer: {kalman: {process_noise: 1.0e-6, measurement_noise: 1.0e-10}}
  fin_limit: 0.2374
output: {csv: ../../results/sea-states/remus-jonswap-odrc.csv}
