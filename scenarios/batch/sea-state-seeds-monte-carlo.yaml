# Monte Carlo over irregular seas: one JONSWAP sea state (docs/sea-states.md), 8 components, with
# the component phases drawn from 40 spectrum seeds. The ODRC knows the sea state (its G and H)
# but not the phases: a Kalman observer estimates the 16 exosystem states.
description: JONSWAP Hs 2 m, Tp 9 s, LQR vs ODRC over 40 random phase sets
base: ../paper/paper-case1-odrc.yaml
set:
  disturbance:
    fmu: WaveExosystem
    spectrum: {type: jonswap, Hs: 2.0, Tp: 9.0, gamma: 3.3, components: 8, omega: [0.3, 2.5],
               gains: [1.1, 0.8, 1.3, 1.5], seed: 0}
  controller.observer: {kalman: {process_noise: 1.0e-3, measurement_noise: 1.0e-4}}
  time.stop: 60.0
sweep:
  controller.type: [lqr, odrc]
monte_carlo:
  runs: 40
  seed: 9
  draw:
    disturbance.spectrum.seed: {integers: [0, 1000000]}
output: {dir: ../../results/batch/sea-state-seeds-monte-carlo}
