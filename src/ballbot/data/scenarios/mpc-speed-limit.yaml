# A long move under a ball-speed limit: what MPC is for (CMU ballbot notebooks: LQR exceeds a
# speed limit on long moves, MPC keeps it). Pham's robot on the 3D model, 1 m step at 0.5 s.
# The LQR counterpart with the same weights is lqr-speed-limit (compare: docs/controller-mpc.md).
name: mpc-speed-limit
description: "Ball segway, 1 m step under a 0.3 m/s speed limit: linear MPC (horizon 1.5 s) keeps the limit, the LQR with the same weights (lqr-speed-limit) does not"
source: "ballbot MPC (docs/controller-mpc.md); after the CMU ballbot notebooks' speed-limit example"
robot: pham-ball-segway
model: 3d
controller:
  kind: mpc
  params:
    horizon: 75                   # 1.5 s: shorter horizons see the limit too late (docs)
    Q: [4.0, 4.0, 131.3, 131.3, 32.8, 4.0, 4.0, 4.0, 4.0, 4.0]   # Bryson, as the lqr kind
    speed_max: 0.3
sample_time: 0.02
duration: 8.0
reference:
  kind: step
  target: [1.0, 0.0]
  time: 0.5
paper_results:
  - quantity: "peak ball speed within the 0.3 m/s limit"
    value: 0.3
    unit: m/s
    metric: peak_ball_speed_m_s
    tolerance: 0.01
    note: "the soft limit held (slack 0: metric mpc_slack_max); lqr-speed-limit peaks at 0.40 m/s"
  - quantity: "reaches the goal"
    value: 0.0
    unit: m
    metric: final_position_error_m
    note: "1 m in x"
