# The paper's section 4 as one batch: both wave cases, each with the LQR baseline, the ODRC with
# the disturbance observer (poles -2, -3) and the ODRC with the ideal feedforward.
# Runs are named paper_<case>. Figures: see the README section "The paper's section 4, reproduced".
description: paper section 4, cases (1) and (2), LQR vs ODRC
base: paper-case1-odrc.yaml
cases:
  case1-lqr: {name: paper, controller.type: lqr, controller.observer: null}
  case1-odrc: {name: paper}
  case1-odrc-ideal: {name: paper, controller.observer: ideal}
  case2-lqr: {name: paper, disturbance.G: [[-0.2, 2.3], [-2.1, -0.4]], controller.type: lqr, controller.observer: null}
  case2-odrc: {name: paper, disturbance.G: [[-0.2, 2.3], [-2.1, -0.4]]}
  case2-odrc-ideal: {name: paper, disturbance.G: [[-0.2, 2.3], [-2.1, -0.4]], controller.observer: ideal}
output: {dir: ../../results/paper/section4}
