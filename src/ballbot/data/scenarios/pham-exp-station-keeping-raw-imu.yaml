# The same run with raw sensors: the IMU's gyro and accelerometer and the encoder counts
# turned into the state by an EKF in the loop, instead of the controller seeing the true
# state (docs/estimation.md, 'In the loop'). Everything else as in pham-exp-station-keeping.yaml.
# The sensors: section (filtered-angle noise) is replaced by imu: + estimator:.
# Pham et al. 2018, experiment "Balancing Control with an Initial Zero Tilt Angle" (Fig. 12),
# re-run in simulation with the sensor and motor models of docs/sensors-actuators.md.
# Fig. 12 plots what the robot measured: IMU angles and rates, and the ball position from the
# encoder odometry; the *_measured metrics are the ones to compare. The noise levels are
# assumptions (the paper gives sensor resolutions only), chosen before any run.
name: pham-exp-station-keeping-raw-imu
description: "Ball segway holding its position from upright, raw IMU and an EKF in the loop, motor drivers"
source: "Pham et al. 2018, experiment section, Fig. 12"
robot: pham-ball-segway
model: 3d
controller:
  kind: pham-double-loop
  params:
    pi_gains: published
sample_time: 0.015            # the paper's control interval
actuators:                    # assumed 48 V drive (the paper gives no motor constants)
  motor:
    torque_constant: 0.1      # N m/A
    back_emf_constant: 0.1    # V s/rad
    resistance: 0.4           # ohm
    inductance: 0.0           # H: neglected, as in the paper's eq. (23)
    viscous_friction: 1.0e-4  # N m s/rad at the motor shaft
    gear_ratio: 20
    voltage_limit: 48         # V: the robot's two 48 V battery packs
    current_limit: 30         # A: driver limit (assumption); 60 N m at the wheel
duration: 60.0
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
  position: [0.0, 0.0]
paper_results:
  - quantity: "major axis of the ellipse holding most ball positions"
    value: 0.0866
    unit: m
    metric: position_ellipse_major_measured_m
    note: "Fig. 12(c): 'most trajectories within a rough ellipse' of 8.66 x 4.81 cm. Ours: the 95 % ellipse of the odometry positions. Our motion comes from sensor noise alone (no floor friction, no rider, no unevenness): report only"
  - quantity: "minor axis of that ellipse"
    value: 0.0481
    unit: m
    metric: position_ellipse_minor_measured_m
    note: "Fig. 12(c); same caveat"
  - quantity: "largest body tilt"
    value: 0.4
    unit: deg
    metric: peak_tilt_measured_deg
    note: "Fig. 12(a): tilt deviation 'at the most 0.4 deg' (an upper bound: ours should not exceed it; the EKF's angles from the raw IMU)"
  - quantity: "largest body angular rate (roll)"
    value: 2.0
    unit: deg/s
    metric: peak_roll_rate_measured_deg_s
    note: "Fig. 12(b): rates between -2 and 2 deg/s (an upper bound; the EKF's rates)"
  - quantity: "largest body angular rate (pitch)"
    value: 2.0
    unit: deg/s
    metric: peak_pitch_rate_measured_deg_s
    note: "Fig. 12(b), as above"
