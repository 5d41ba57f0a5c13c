# Monte Carlo over the wave phase (paper eq. 3-4): v = L cos(-omega t + eps) with eps uniform
# in [0, 2 pi), so xi(0) = [L cos eps, L omega sin eps] lies on a circle (omega = 1, paper case 1).
# The draws are common random numbers: the LQR and ODRC runs with the same mc index meet the
# same wave, so their metrics compare pairwise.
description: paper case 1, LQR vs ODRC over 50 random wave phases
base: ../paper/paper-case1-odrc.yaml
sweep:
  controller.type: [lqr, odrc]
monte_carlo:
  runs: 50
  seed: 2015
  draw:
    disturbance.xi0: {phase: {amplitude: 1.0, omega: 1.0}}
output: {dir: ../../results/batch/wave-phase-monte-carlo}
