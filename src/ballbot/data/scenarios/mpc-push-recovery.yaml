# A push near the torque limit: a 40 N, 0.1 s push on the body (at its centre of mass, 0.38 m)
# with the motor torques limited to 4 N m. The linear MPC plans within the limit and keeps the
# tilt below its 8 deg soft bound; compare with lqr-push-recovery (same weights, clipped).
name: mpc-push-recovery
description: "Ball segway balancing, 40 N push for 0.1 s at 2 s, 4 N m torque limit: linear MPC with a soft 8 deg tilt bound and integral action"
source: "ballbot MPC (docs/controller-mpc.md)"
robot: pham-ball-segway
model: 3d
controller:
  kind: mpc
  params:
    horizon: 50
    tilt_max_deg: 8.0
    Q_integral: [1.0, 1.0, 0.0]
sample_time: 0.02
duration: 8.0
reference:
  kind: hold
disturbances:
  - kind: force-impulse
    start: 2.0
    duration: 0.1
    force: [40.0, 0.0, 0.0]
    height: 0.38
simulation:
  torque_limit: 4.0
paper_results:
  - quantity: "peak pitch after the push"
    value: null
    unit: deg
    metric: peak_pitch_after_disturbance_deg
    note: "soft bound 8 deg (slack reported as mpc_slack_max); compare with lqr-push-recovery"
  - quantity: "back at the held point"
    value: 0.0
    unit: m
    metric: final_position_error_m
    note: "integral action"
