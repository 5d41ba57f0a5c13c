# WaveBlocks: the wave exosystem xi' = G xi, F = H xi (seed paper eq. 5-7) of a large sea, with G
# block diagonal in 2x2 blocks (one per wave component, docs/contract.md): up to 512 blocks, 1024
# states. G is given by its blocks only, G_block[k, i, j] = G[2k - 2 + i, 2k - 2 + j], so a sea of
# 512 components has 2048 numbers of G instead of a million. Defaults are the paper's case (1), as
# WaveExosystem's: G = [[0, 1], [-1, 0]], H = [1.1, 0.8, 1.3, 1.5]^T [1, 0], xi0 = [1, 0].
modelIdentifier: WaveBlocks
description: "Wave exosystem xi' = G xi, F = H xi with G block diagonal in 2x2 blocks, up to 512 blocks (1024 states) (Yang & Gao 2015, eq. 5-7)"
integrator: exact_blocks        # xi_k(t + h) = expm(G_k h) xi_k(t) for each block k
states: 1024
canInterpolateInputs: false
maxOutputDerivativeOrder: 2     # d^k F / dt^k = H G^k xi, d^k xi / dt^k = G^k xi
defaultExperiment: {startTime: 0.0, stopTime: 30.0, stepSize: 0.01}
variables:
  - {name: F_w, causality: output, unit: m/s2, description: "wave disturbance on w'"}
  - {name: F_q, causality: output, unit: rad/s2, description: "wave disturbance on q'"}
  - {name: F_theta, causality: output, unit: rad/s, description: "wave disturbance on theta'"}
  - {name: F_z, causality: output, unit: m/s, description: "wave disturbance on z'"}
  - {name: xi, shape: [1024], causality: output, description: "exosystem state (zero beyond n)"}
  - {name: n, type: Integer, causality: parameter, variability: fixed, start: 2, min: 0, max: 1024, description: "number of states in use, even: n / 2 blocks"}
  - name: G_block
    shape: [512, 2, 2]
    causality: parameter
    variability: fixed
    description: "diagonal 2x2 blocks of the exosystem matrix: G_block[k,i,j] = G[2k-2+i, 2k-2+j] (the first n / 2 are used)"
    start: {sparse: {"1,1,2": 1.0, "1,2,1": -1.0}}
  - name: H
    shape: [4, 1024]
    causality: parameter
    variability: fixed
    description: "output matrix onto [F_w, F_q, F_theta, F_z] (only the first n columns are used)"
    start: {sparse: {"1,1": 1.1, "2,1": 0.8, "3,1": 1.3, "4,1": 1.5}}
  - name: xi0
    shape: [1024]
    causality: parameter
    variability: fixed
    description: "initial exosystem state"
    start: {sparse: {"1": 1.0}}
