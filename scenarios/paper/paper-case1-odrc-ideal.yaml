# Seed paper section 4: sinusoidal wave force (paper section 4, case 1); ODRC with the true exosystem state (ideal feedforward).
# Design model: paper eq. 31 as printed; Q = I4, R = 1, alpha = 0.5; x(0) = [0, 0, 5, 0].
name: paper-case1-odrc-ideal
time: {start: 0.0, stop: 30.0, step: 0.01}
plant:
  fmu: AuvLinear
  parameters: {theta0: 5.0}
disturbance:
  fmu: WaveExosystem
  G: [[0, 1], [-1, 0]]
  H: [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]]
  xi0: [1, 0]
controller:
  type: odrc
  design_model: {model: paper}
  Q: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  R: [[1]]
  alpha: 0.5
  observer: ideal
output: {csv: ../../results/paper/paper-case1-odrc-ideal.csv}
