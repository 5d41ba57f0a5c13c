# The paper's alpha sweep (section 4, case 1): LQR (no feedforward) against ODRC with the
# disturbance observer, for a list of stability degrees alpha. Q = I4, R = 1 as in the paper.
# The summary's cost_weighted is the paper's e^{2 alpha t}-weighted cost (eq. 9), which the
# ODRC minimises; cost_average is the steady average cost, which it does not for alpha > 0.
description: paper case 1, alpha sweep, LQR vs ODRC
base: ../paper/paper-case1-odrc.yaml
sweep:
  controller.type: [lqr, odrc]
  controller.alpha: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]
output: {dir: ../../results/batch/paper-alpha-sweep}
