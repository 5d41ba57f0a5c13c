# A depth change: REMUS (AuvNonlinear at 1.54 m/s, fin limit 13.6 deg) held at 10 m and told at
# t = 20 s to go to 15 m, through a second-order prefilter (omega 0.3 rad/s, critically damped;
# with interpolation: linear the command is a 0.5 m/s ramp from t = 10 to 20 s instead),
# in a JONSWAP sea Hs = 1 m, Tp = 8 s (8 equal-energy components, seed 1), ODRC with a Kalman
# observer designed on the REMUS coefficients at the same speed and on the same sea.
# The plant works in absolute depth: plant.map's offset puts the loop's z = 0 at 10 m, so the
# command and the recorded z and z_ref are depths below 10 m.
name: remus-step
time: {start: 0.0, stop: 60.0, step: 0.01}
plant:
  fmu: AuvNonlinear
  parameters: {u: 1.54, z0: 10.0}
  map: {z: {name: z, offset: 10.0}}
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
reference:
  z: [[10.0, 0.0], [20.0, 5.0]]
  interpolation: step
  prefilter: {omega: 0.3}
controller:
  type: odrc
  design_model: {model: remus, u: 1.54}
  Q: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  R: [[1]]
  alpha: 0.1
  observer: {kalman: {process_noise: 1.0e-6, measurement_noise: 1.0e-10}}
  fin_limit: 0.2374
output: {csv: ../../results/manoeuvres/remus-step.csv}
