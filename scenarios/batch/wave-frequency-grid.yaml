# LQR against ODRC over a grid of wave frequencies: the sinusoidal exosystem of paper case 1,
# G = [[0, 1], [-omega^2, 0]] (v = cos(omega t) with xi0 = [1, 0]), one named case per omega.
# The ODRC is designed for the G it meets (the Sylvester feedforward depends on omega); the
# observer keeps its poles [-2, -3], observable for every omega > 0.
description: LQR vs ODRC over wave frequencies omega = 0.25 ... 3 rad/s
base: ../paper/paper-case1-odrc.yaml
cases:
  omega-0.25: {disturbance.G: [[0, 1], [-0.0625, 0]]}
  omega-0.5: {disturbance.G: [[0, 1], [-0.25, 0]]}
  omega-0.75: {disturbance.G: [[0, 1], [-0.5625, 0]]}
  omega-1.0: {disturbance.G: [[0, 1], [-1.0, 0]]}
  omega-1.5: {disturbance.G: [[0, 1], [-2.25, 0]]}
  omega-2.0: {disturbance.G: [[0, 1], [-4.0, 0]]}
  omega-3.0: {disturbance.G: [[0, 1], [-9.0, 0]]}
sweep:
  controller.type: [lqr, odrc]
output: {dir: ../../results/batch/wave-frequency-grid}
