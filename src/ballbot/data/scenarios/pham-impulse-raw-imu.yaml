# The same run with raw sensors: the IMU's gyro and accelerometer and the encoder counts
# turned into the state by an EKF in the loop, instead of the controller seeing the true
# state (docs/estimation.md, 'In the loop'). Everything else as in pham-impulse.yaml.
# Pham et al. 2018, "Balancing Control with External Disturbances" (simulation, Fig. 9).
# The paper gives the amplitude (50 N) and time (15 s) of the impulse but not its duration or
# point of application: here 0.1 s at the body's centre of mass (0.38 m above the ball centre).
# The model is decoupled per plane, so one impulse in each plane at once gives the same per-plane
# responses as the paper's two separate runs.
name: pham-impulse-raw-imu
description: "Ball segway balancing, 50 N impulses at 15 s, raw IMU and an EKF in the loop"
source: "Pham et al. 2018, Numerical Simulation, Fig. 9"
robot: pham-ball-segway
model: planar
controller:
  kind: pham-double-loop
  params:
    pi_gains: published
sample_time: 0.015
duration: 30.0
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
initial_state: {}
reference:
  kind: hold
disturbances:
  - kind: force-impulse     # y-z plane
    start: 15.0
    duration: 0.1
    force: [0.0, 50.0, 0.0]
    height: 0.38
  - kind: force-impulse     # x-z plane
    start: 15.0
    duration: 0.1
    force: [50.0, 0.0, 0.0]
    height: 0.38
paper_results:
  - quantity: "peak roll after the y-z impulse"
    value: 1.1
    unit: deg
    metric: peak_roll_after_disturbance_deg
    tolerance: 0.15
    note: "Fig. 9(a): the tilt fluctuates at most about 1.1 deg. The impulse duration is not given; ours is 0.1 s (5 N s), chosen before any run, and the peak scales with it"
  - quantity: "peak pitch after the x-z impulse"
    value: 1.1
    unit: deg
    metric: peak_pitch_after_disturbance_deg
    tolerance: 0.15
    note: "Fig. 9(a), same caveat on the impulse duration"
  - quantity: "tilt settled after the kick"
    value: 3.0
    unit: s
    metric: settling_time_tilt_after_disturbance_s
    note: "Fig. 9(a): stabilised after 18 s, 3 s after the kick at 15 s (read off the figure; ours is a 2 % band of the peak)"
