# The same run with raw sensors: the IMU's gyro and accelerometer and the encoder counts
# turned into the state by an EKF in the loop, instead of the controller seeing the true
# state (docs/estimation.md, 'In the loop'). Everything else as in pham-balance.yaml.
# Pham et al. 2018, "Balancing Control with an Initial Nonzero Tilt Angle" (simulation, Fig. 8).
name: pham-balance-raw-imu
description: "Ball segway balancing from a 2 deg roll and pitch tilt, raw IMU and an EKF in the loop"
source: "Pham et al. 2018, Numerical Simulation, Fig. 8"
robot: pham-ball-segway
model: planar
controller:
  kind: pham-double-loop
  params:
    pi_gains: published
sample_time: 0.015      # the paper's control interval
duration: 20.0
imu:                          # raw IMU (docs/estimation.md); assumptions, chosen before any run:
  seed: 12                    # the paper gives no IMU noise figures
  position: [0.0, 0.0, 0.4]   # m, body axes from the ball centre (assumed: on the body, 0.4 m up)
  sample_time: 0.015          # s: the control interval (at 200 Hz one encoder count in the
                              # differenced ball acceleration is ~10 m/s^2, docs/estimation.md)
  encoder_counts_per_rev: 4000    # experiment section (from the robot file)
  gyro:                       # a consumer MEMS gyro
    noise_density_deg_per_s_per_sqrt_hz: 0.01
    bias_deg_per_s: [0.1, -0.1, 0.05]
    bias_walk_deg_per_s2_per_sqrt_hz: 0.0057   # 1e-4 rad/s/sqrt(s)
  accelerometer:
    noise_density: 0.002      # m/s^2/sqrt(Hz)
estimator:                    # attitude EKF with gyro bias, odometry from the encoders
  kind: ekf
  # sigma_a: the motion the compensation misses (one period late, differenced counts); the
  # smallest tilt error of five settings on a 10 s run of pham-balance-raw-imu (estimation.md)
  accel_noise: 2.0           # m/s^2
initial_state:
  phi_deg: 2.0
  theta_deg: 2.0
reference:
  kind: hold
  position: [0.0, 0.0]
paper_results:
  - quantity: "all states stabilised (final tilt)"
    value: null
    unit: deg
    metric: final_tilt_deg
    note: "Fig. 8 shows every state converging; the paper gives no number. Judged by status ok and the final tilt in the test suite"
