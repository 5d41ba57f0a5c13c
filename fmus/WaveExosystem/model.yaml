# WaveExosystem: xi' = G xi, F = H xi (seed paper eq. 5-7), with n <= 32 states in use.
# Defaults are the paper's case (1): G = [[0, 1], [-1, 0]], H = [1.1, 0.8, 1.3, 1.5]^T [1, 0], xi0 = [1, 0].
modelIdentifier: WaveExosystem
description: "Wave exosystem xi' = G xi, F = H xi with up to 32 states (Yang & Gao 2015, eq. 5-7)"
integrator: exact_linear        # xi(t + h) = expm(G h) xi(t)
states: 32
canInterpolateInputs: false
maxOutputDerivativeOrder: 2     # d^k F / dt^k = H G^k xi, d^k xi / dt^k = G^k xi
defaultExperiment: {startTime: 0.0, stopTime: 30.0, stepSize: 0.01}
variables:
  - {name: F_w, causality: output, unit: m/s2, description: "wave disturbance on w'"}
  - {name: F_q, causality: output, unit: rad/s2, description: "wave disturbance on q'"}
  - {name: F_theta, causality: output, unit: rad/s, description: "wave disturbance on theta'"}
  - {name: F_z, causality: output, unit: m/s, description: "wave disturbance on z'"}
  - {name: xi, shape: [32], causality: output, description: "exosystem state (zero beyond n)"}
  - {name: n, type: Integer, causality: parameter, variability: fixed, start: 2, min: 0, max: 32, description: "number of states in use"}
  - name: G
    shape: [32, 32]
    causality: parameter
    variability: fixed
    description: "exosystem matrix (only the leading n x n block is used)"
    start: {sparse: {"1,2": 1.0, "2,1": -1.0}}
  - name: H
    shape: [4, 32]
    causality: parameter
    variability: fixed
    description: "output matrix onto [F_w, F_q, F_theta, F_z] (only the first n columns are used)"
    start: {sparse: {"1,1": 1.1, "2,1": 0.8, "3,1": 1.3, "4,1": 1.5}}
  - name: xi0
    shape: [32]
    causality: parameter
    variability: fixed
    description: "initial exosystem state"
    start: {sparse: {"1": 1.0}}
