# The linear-MPC counterpart of nmpc-large-tilt (same weights, horizon, limit).
name: mpc-large-tilt
description: "Ball segway released at 25 deg pitch, 40 N m torque limit: linear MPC, 0.5 s horizon (compare with nmpc-large-tilt)"
source: "ballbot MPC (docs/controller-mpc.md)"
robot: pham-ball-segway
model: 3d
controller:
  kind: mpc
  params:
    horizon: 25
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
    note: "compare with nmpc-large-tilt (docs/controller-mpc.md, NMPC and MPC)"
