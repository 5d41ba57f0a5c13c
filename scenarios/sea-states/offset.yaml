# remus-jonswap-offset.yaml plain, with the constant-force estimate and with integral action, five
# wave seeds: 15 runs of 600 s.
description: steady depth offset, JONSWAP Hs 1 m, plain vs bias estimate vs integral, 5 seeds
base: remus-jonswap-offset.yaml
cases:
  plain: {}
  bias-estimate: {controller.bias_estimate: true}
  integral: {controller.integral: {weight: 1.0}}
sweep:
  disturbance.spectrum.seed: [1, 2, 3, 4, 5]
output: {dir: ../../results/sea-states/offset}
