# REMUS (AuvNonlinear, 1.54 m/s, fin limit 13.6 deg) keeping depth in a JONSWAP sea Hs = 2 m,
# Tp = 8 s, 8 components, at 10 m, with a controller of one's own: the depth autopilot by
# successive loop closure of autopilot.py (a pitch loop inside a depth loop), designed from the
# same REMUS linearisation the LQR and ODRC of scenarios/sea-states/ use.
name: remus-jonswap-autopilot
time: {start: 0.0, stop: 60.0, step: 0.01}
plant:
  fmu: AuvNonlinear
  parameters: {u: 1.54}
disturbance:
  spectrum:
    type: jonswap
    Hs: 2.0
    Tp: 8.0
    gamma: 3.3
    components: 8
    omega: [0.3, 2.5]
    bins: equal_energy
    seed: 1
    force_model: long_wave
  depth: 10.0
controller:
  type: python
  factory: autopilot.py:make
  parameters: {omega: 1.5, zeta: 0.8, separation: 3.0, integral_time: 20.0}
  design_model: {model: remus, u: 1.54}
  fin_limit: 0.2374
output: {csv: ../../results/controllers/remus-jonswap-autopilot.csv}
