# The paper's case (1) with the ODRC, run against a vehicle FMU from another exporter (PythonFMU):
# other variable names and the pitch in degrees. Only the path and the map differ from
# ../paper/paper-case1-odrc.yaml; the trajectories agree with it to 1e-6 (tests/test_swap_in.py).
# Build the FMU first: python tests/foreign_vehicle.py build   (needs the [test] extra: pythonfmu)
name: foreign-vehicle-paper-case1-odrc
time: {start: 0.0, stop: 30.0, step: 0.01}
plant:
  fmu: ../../build/ForeignVehicle.fmu
  parameters: {pitch_deg_0: 286.4788975654116}   # the FMU's own start value: 5 rad in degrees
  map:                                           # contract name -> the FMU's variable
    delta_s: fin_angle
    F_w: heave_force_acc
    F_q: pitch_moment_acc
    F_theta: pitch_rate_dist
    F_z: depth_rate_dist
    w: heave_velocity
    q: pitch_rate
    theta: {name: pitch_deg, unit: deg}          # converted to rad for the controller and the CSV
    z: depth
disturbance:
  G: [[0, 1], [-1, 0]]
  H: [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]]
  xi0: [1, 0]
controller:
  type: odrc
  design_model: {model: paper}
  Q: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  R: [[1]]
  alpha: 0.5
  observer: {poles: [-2, -3]}
output: {csv: ../../results/swap-in/foreign-vehicle-paper-case1-odrc.csv}
