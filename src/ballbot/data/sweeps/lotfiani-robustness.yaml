# Robustness of the CMU ballbot as used by Lotfiani, Keshmiri & Danesh (2013, Table 2) under
# +-30 % mass and inertia, with the paper's test conditions: cylinder tilted 0.2 rad in both
# planes (eq. 23) and torque disturbances of 4.5 N m about x and 5.5 N m about y for 0.01 s at
# t = 10 s (eq. 21). The paper's own uncertainty (eq. 20) is 0.7 x the masses and the idler
# friction c: the +-30 % band here includes it, and c is varied as well.
# Controllers, each designed for the nominal robot: the paper's fuzzy planner with computed-
# torque (CTM, eq. 24 gains) and with sliding-mode control (SMC, eq. 28 gains), both at 1 ms as
# in the lotfiani-* scenarios, and the full-state LQR baseline at 10 ms. The planner keeps the
# body oscillating by a few tenths of a degree (the paper: "the final motion is an oscillatory
# motion around the origin"), so success is status ok and within 1 deg of upright at the end.
# 24 samples: the 1 ms controllers make this the slowest built-in study (about 2 min on 2 cores
# with the reference simulator; the fast backend runs all three controllers compiled, the CTM
# and SMC in the Lotfiani kernel variant).
name: lotfiani-robustness
description: "CMU ballbot (Lotfiani), CTM, SMC and LQR, +-30 % mass, inertia and idler friction, 0.2 rad tilt, torque pulses"
source: "Lotfiani, Keshmiri & Danesh 2013, Table 2, eq. (20), (21), (23)"
scenario:
  name: lotfiani-stabilization
  description: "CMU ballbot from 0.2 rad roll and pitch, 4.5 / 5.5 N m torque pulses at 10 s"
  source: "Lotfiani et al. 2013, Section IV.A, eq. (21), (23)"
  robot: lotfiani-cmu-ballbot
  model: 3d
  controller:
    kind: lqr
  sample_time: 0.01
  duration: 15.0
  initial_state:
    phi: 0.2
    theta: 0.2
  reference:
    kind: hold
  disturbances:
    - kind: torque-pulse
      start: 10.0
      duration: 0.01
      torque: [4.5, 5.5, 0.0]
runs: 24
seed: 2013
design: nominal
controllers:
  - kind: lotfiani-ctm
    params: {k_p: 64.0, k_v: 16.0}
    sample_time: 0.001
  - kind: lotfiani-smc
    params: {lambda: 22.33, eta: 5.67, boundary_layer: 0.01}
    sample_time: 0.001
  - kind: lqr
vary:
  robot.body.mass: {percent: 30}
  robot.body.inertia: {percent: 30}
  robot.ball.mass: {percent: 30}
  robot.ball.inertia: {percent: 30}
  robot.friction.ball_body_viscous: {percent: 30}
metrics: [peak_tilt_deg, settling_time_tilt_s, peak_roll_after_disturbance_deg,
          peak_pitch_after_disturbance_deg, final_position_error_m, max_motor_torque_Nm,
          final_tilt_deg]
success:
  final_tilt_deg: 1.0
