# A long move under a ball-speed limit: what MPC is for (CMU ballbot notebooks: LQR exceeds a
# speed limit on long moves, MPC keeps it). Pham's robot on the 3D model, 1 m step at 0.5 s.
# The LQR counterpart of mpc-speed-limit: the same Q and (default) R, no constraints.
name: lqr-speed-limit
description: "Ball segway, 1 m step, the LQR with the weights of mpc-speed-limit: no constraint, the ball speed exceeds 0.3 m/s"
source: "ballbot MPC (docs/controller-mpc.md); after the CMU ballbot notebooks' speed-limit example"
robot: pham-ball-segway
model: 3d
controller:
  kind: lqr
  params:
    Q: [4.0, 4.0, 131.3, 131.3, 32.8, 4.0, 4.0, 4.0, 4.0, 4.0]   # Bryson, as the lqr kind
sample_time: 0.02
duration: 8.0
reference:
  kind: step
  target: [1.0, 0.0]
  time: 0.5
paper_results:
  - quantity: "peak ball speed: the unconstrained LQR exceeds the 0.3 m/s limit"
    value: null
    unit: m/s
    metric: peak_ball_speed_m_s
    note: "mpc-speed-limit keeps 0.3 m/s with the same weights"
  - quantity: "reaches the goal"
    value: 0.0
    unit: m
    metric: final_position_error_m
    note: "1 m in x"
