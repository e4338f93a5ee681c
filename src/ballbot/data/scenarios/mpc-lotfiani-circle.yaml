# Lotfiani et al.'s circle (section VI.C, Fig. 12: radius 2 m at 0.05 rad/s from (0, 2.22) m,
# the torque pulse of eq. (21) at 20 s) tracked by the linear MPC with the reference previewed,
# beside the paper's computed-torque (lotfiani-circle-ctm) and sliding-mode (lotfiani-circle-smc)
# controllers. One lap. The mouse-ball drive has no yaw torque: yaw is left out of the model.
name: mpc-lotfiani-circle
description: "CMU ballbot: circle of radius 2 m at 0.05 rad/s from (0, 2.22) m, torque pulse at 20 s, linear MPC with preview and integral action (compare with lotfiani-circle-ctm, -smc)"
source: "Lotfiani et al., section VI.C, eq. (21), (29)-(30), Fig. 12 (docs/controller-mpc.md)"
robot: lotfiani-cmu-ballbot
model: 3d
controller:
  kind: mpc
  params:
    horizon: 50
    Q_integral: [1.0, 1.0, 0.0]
    tilt_max_deg: 10.0
sample_time: 0.02
duration: 126.0
initial_state:
  y: 2.22
reference:
  kind: circle
  radius: 2.0
  omega: 0.05
disturbances:
  - kind: torque-pulse
    start: 20.0
    duration: 0.01
    torque: [4.5, 5.5, 0.0]
paper_results:
  - quantity: "converges to and tracks the circle (RMS distance from the reference point)"
    value: null
    unit: m
    metric: rms_tracking_error_m
    note: "compare with lotfiani-circle-ctm and lotfiani-circle-smc"
  - quantity: "peak roll after the disturbance"
    value: null
    unit: deg
    metric: peak_roll_after_disturbance_deg
    note: "Fig. 12, qualitative"
