# The setting of the saturation study (docs/results.md): REMUS (AuvNonlinear at 1.54 m/s, which
# clips its fin at delta_max = 0.2374 rad) keeping 10 m in a JONSWAP sea Hs = 2 m, Tp = 8 s,
# 8 equal-energy components, seed 1; Q = I, R = 1, alpha = 0.1, the REMUS design at the same
# speed, a Kalman observer, 60 s. Here the ODRC's feedforward yields when the fin saturates
# (anti_windup: true, the scale variant).
name: remus-saturation
time: {start: 0.0, stop: 60.0, step: 0.01}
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
    seed: 1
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
  anti_windup: true
output: {csv: ../../results/saturation/remus-saturation.csv}
