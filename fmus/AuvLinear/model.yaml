# AuvLinear: the linearised vertical-plane AUV, x' = A x + B delta_s + F (seed paper eq. 8).
# Defaults of A and B are the paper's eq. 31 exactly as printed (u = 2 m/s).
modelIdentifier: AuvLinear
description: "Linear vertical-plane AUV model x' = A x + B delta_s + F, x = [w, q, theta, z] (Yang & Gao 2015, eq. 8 and 31)"
integrator: exact_linear        # x(t + h) = expm(.) of the augmented system; inputs held or ramped
states: 4
canInterpolateInputs: true
maxOutputDerivativeOrder: 0
defaultExperiment: {startTime: 0.0, stopTime: 30.0, stepSize: 0.01}
variables:
  - {name: delta_s, causality: input, unit: rad, start: 0.0, description: "stern-plane (fin) angle"}
  - {name: F_w, causality: input, unit: m/s2, start: 0.0, description: "disturbance added to w'"}
  - {name: F_q, causality: input, unit: rad/s2, start: 0.0, description: "disturbance added to q'"}
  - {name: F_theta, causality: input, unit: rad/s, start: 0.0, description: "disturbance added to theta'"}
  - {name: F_z, causality: input, unit: m/s, start: 0.0, description: "disturbance added to z'"}
  - {name: w, causality: output, unit: m/s, description: "heave velocity"}
  - {name: q, causality: output, unit: rad/s, description: "pitch rate"}
  - {name: theta, causality: output, unit: rad, description: "pitch angle"}
  - {name: z, causality: output, unit: m, description: "depth (positive down)"}
  - name: A
    shape: [4, 4]
    causality: parameter
    variability: fixed
    description: "system matrix (paper eq. 31)"
    start: [[-1.040, 0.865, -0.020, 0.0], [6.000, -0.681, 0.708, 0.0], [0.0, 1.0, 0.0, 0.0], [1.0, 0.0, -2.0, 0.0]]
  - name: B
    shape: [4, 1]
    causality: parameter
    variability: fixed
    description: "input matrix of delta_s (paper eq. 31)"
    start: [[-0.072], [-0.722], [0.0], [0.0]]
  - {name: w0, causality: parameter, variability: fixed, unit: m/s, start: 0.0, description: "initial heave velocity"}
  - {name: q0, causality: parameter, variability: fixed, unit: rad/s, start: 0.0, description: "initial pitch rate"}
  - {name: theta0, causality: parameter, variability: fixed, unit: rad, start: 0.0, description: "initial pitch angle"}
  - {name: z0, causality: parameter, variability: fixed, unit: m, start: 0.0, description: "initial depth"}
