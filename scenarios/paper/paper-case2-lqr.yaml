# Seed paper section 4: decaying wave force (paper section 4, case 2); LQR baseline: the same K, no feedforward.
# Design model: paper eq. 31 as printed; Q = I4, R = 1, alpha = 0.5; x(0) = [0, 0, 5, 0].
name: paper-case2-lqr
time: {start: 0.0, stop: 30.0, step: 0.01}
plant:
  fmu: AuvLinear
  parameters: {theta0: 5.0}
disturbance:
  fmu: WaveExosystem
  G: [[-0.2, 2.3], [-2.1, -0.4]]
  H: [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]]
  xi0: [1, 0]
controller:
  type: lqr
  design_model: {model: paper}
  Q: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  R: [[1]]
  alpha: 0.5
output: {csv: ../../results/paper/paper-case2-lqr.csv}
