# The steady depth offset the net buoyancy and moment leave (no linear design models them), and
# its two remedies: the ODRC designed on eq. 31 on AuvNonlinear at 2 m/s in the regular wave of
# remus-nonlinear-u20-odrc-design-paper.yaml, plain, with the constant-force estimate, with
# integral action. The wave is deterministic: one run per case.
description: steady depth offset, regular wave, plain vs bias estimate vs integral
base: remus-nonlinear-u20-odrc-design-paper.yaml
cases:
  plain: {}
  bias-estimate: {controller.bias_estimate: true}
  integral: {controller.integral: {weight: 1.0}}
output: {dir: ../../results/remus/offset-regular}
