# The paper's ODRC against the nonlinear REMUS model (AuvNonlinear: quadratic drag, hydrostatics,
# net buoyancy, fin saturation at 13.6 deg), forward speed u = 1.54 m/s, designed on the
# REMUS coefficients linearised at the same speed.
# x(0): 5 degrees of pitch (the paper's 5 is taken as degrees here: 5 rad is no flight condition).
name: remus-nonlinear-u154-odrc-design-remus
time: {start: 0.0, stop: 60.0, step: 0.01}
plant:
  fmu: AuvNonlinear
  parameters: {u: 1.54, theta0: 0.0872664626}
disturbance:
  G: [[0, 1], [-1, 0]]
  H: [[0.11, 0], [0.08, 0], [0.13, 0], [0.15, 0]]   # the paper's T scaled by 1/10 so the fin is not always saturated
  xi0: [1, 0]
controller:
  type: odrc
  design_model: {model: remus, u: 1.54}
  Q: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  R: [[1]]
  alpha: 0.5
  observer: {poles: [-2, -3]}
  fin_limit: 0.2374
output: {csv: ../../results/remus/remus-nonlinear-u154-odrc-design-remus.csv}
