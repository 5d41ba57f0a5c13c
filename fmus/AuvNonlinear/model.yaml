# AuvNonlinear: the nonlinear vertical-plane AUV of the seed paper eq. (1), REMUS coefficients
# (Prestero 2001; the values of cosim/plant/remus_prestero2001.yaml, checked by a test), quadratic
# crossflow drag, hydrostatics and fin saturation at delta_max. State x = [w, q, theta, z], and the
# fin angle as a fifth state when a servo is set (delta_rate_max or fin_time_constant > 0).
modelIdentifier: AuvNonlinear
description: "Nonlinear vertical-plane REMUS AUV (Yang & Gao 2015 eq. 1, Prestero 2001 coefficients) with fin saturation"
integrator: rk4
states: 5
canInterpolateInputs: true
maxOutputDerivativeOrder: 0
defaultExperiment: {startTime: 0.0, stopTime: 30.0, stepSize: 0.01}
variables:
  - {name: delta_s, causality: input, unit: rad, start: 0.0, description: "commanded stern-plane (fin) angle"}
  - {name: F_w, causality: input, unit: m/s2, start: 0.0, description: "disturbance added to w'"}
  - {name: F_q, causality: input, unit: rad/s2, start: 0.0, description: "disturbance added to q'"}
  - {name: F_theta, causality: input, unit: rad/s, start: 0.0, description: "disturbance added to theta'"}
  - {name: F_z, causality: input, unit: m/s, start: 0.0, description: "disturbance added to z'"}
  - {name: w, causality: output, unit: m/s, description: "heave velocity"}
  - {name: q, causality: output, unit: rad/s, description: "pitch rate"}
  - {name: theta, causality: output, unit: rad, description: "pitch angle"}
  - {name: z, causality: output, unit: m, description: "depth (positive down)"}
  - {name: delta_s_applied, causality: output, unit: rad, description: "fin angle after saturation at delta_max"}
  - {name: u, causality: parameter, variability: fixed, unit: m/s, start: 2.0, min: 0.0, description: "constant forward speed"}
  - {name: m, causality: parameter, variability: fixed, unit: kg, start: 30.48, min: 0.0, description: "mass"}
  - {name: W, causality: parameter, variability: fixed, unit: N, start: 299.0, description: "weight"}
  - {name: B, causality: parameter, variability: fixed, unit: N, start: 306.0, description: "buoyancy"}
  - {name: Iyy, causality: parameter, variability: fixed, unit: kg.m2, start: 3.45, min: 0.0, description: "pitch moment of inertia"}
  - {name: z_G, causality: parameter, variability: fixed, unit: m, start: 0.0196, description: "centre of gravity below the centre of buoyancy"}
  - {name: Z_wdot, causality: parameter, variability: fixed, unit: kg, start: -35.5, description: "added mass"}
  - {name: Z_qdot, causality: parameter, variability: fixed, unit: kg.m, start: -1.93, description: "added mass"}
  - {name: M_wdot, causality: parameter, variability: fixed, unit: kg.m, start: -1.93, description: "added mass"}
  - {name: M_qdot, causality: parameter, variability: fixed, unit: kg.m2, start: -4.88, description: "added inertia"}
  - {name: Z_uq, causality: parameter, variability: fixed, start: -5.22, description: "lift, times u q [kg/rad]"}
  - {name: Z_uw, causality: parameter, variability: fixed, start: -28.6, description: "lift, times u w [kg/m]"}
  - {name: M_uq, causality: parameter, variability: fixed, start: -2.0, description: "moment, times u q [kg m/rad]"}
  - {name: M_uw, causality: parameter, variability: fixed, start: 24.0, description: "moment, times u w [kg]"}
  - {name: Z_ww, causality: parameter, variability: fixed, start: -131.0, description: "crossflow drag, times w|w| [kg/m]"}
  - {name: Z_qq, causality: parameter, variability: fixed, start: -0.632, description: "crossflow drag, times q|q| [kg m/rad^2]"}
  - {name: M_ww, causality: parameter, variability: fixed, start: 3.18, description: "crossflow moment, times w|w| [kg]"}
  - {name: M_qq, causality: parameter, variability: fixed, start: -188.0, description: "crossflow moment, times q|q| [kg m^2/rad^2]"}
  - {name: Z_uu_delta, causality: parameter, variability: fixed, start: -9.64, description: "fin lift, times u^2 delta_s [kg/(m rad)]"}
  - {name: M_uu_delta, causality: parameter, variability: fixed, start: -6.15, description: "fin moment, times u^2 delta_s [kg/rad]"}
  - {name: delta_max, causality: parameter, variability: fixed, unit: rad, start: 0.2374, min: 0.0, description: "fin limit (13.6 deg)"}
  - {name: delta_rate_max, causality: parameter, variability: fixed, unit: rad/s, start: 0.0, min: 0.0, description: "fastest fin rate of the servo; 0: the fin follows the command at once"}
  - {name: fin_time_constant, causality: parameter, variability: fixed, unit: s, start: 0.0, min: 0.0, description: "time constant of the fin servo's first-order lag; 0: none"}
  - {name: w0, causality: parameter, variability: fixed, unit: m/s, start: 0.0, description: "initial heave velocity"}
  - {name: q0, causality: parameter, variability: fixed, unit: rad/s, start: 0.0, description: "initial pitch rate"}
  - {name: theta0, causality: parameter, variability: fixed, unit: rad, start: 0.0, description: "initial pitch angle"}
  - {name: z0, causality: parameter, variability: fixed, unit: m, start: 0.0, description: "initial depth"}
  - {name: max_internal_step, causality: parameter, variability: fixed, unit: s, start: 0.001, min: 1.0e-9, description: "largest RK4 step inside one communication step"}
