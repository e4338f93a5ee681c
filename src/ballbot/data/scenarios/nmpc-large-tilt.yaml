# Recovery from a 25 deg pitch with the torques limited to 40 N m: the nonlinear MPC (real-time
# iteration on the 3D model) beside the linear one (mpc-large-tilt, same weights and horizon).
name: nmpc-large-tilt
description: "Ball segway released at 25 deg pitch, 40 N m torque limit: nonlinear MPC, real-time iteration, 0.5 s horizon (compare with mpc-large-tilt)"
source: "ballbot MPC (docs/controller-mpc.md)"
robot: pham-ball-segway
model: 3d
controller:
  kind: nmpc
  params:
    horizon: 25
    variant: rti
sample_time: 0.02
duration: 4.0
initial_state:
  theta_deg: 25.0
simulation:
  torque_limit: 40.0
  fall_tilt_deg: 60.0
paper_results:
  - quantity: "largest excursion of the ball while righting the body"
    value: null
    unit: m
    metric: peak_position_excursion_m
    note: "compare with mpc-large-tilt (docs/controller-mpc.md, NMPC and MPC)"
