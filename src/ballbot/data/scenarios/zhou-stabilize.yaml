# Zhou & Hong 2012, section 4.1 "stability control" (Simulink simulation, Fig. 4).
# The text says only "from an initial tilt" (Fig. 4 is missing from the text we have): the
# 5 deg roll, 5 deg pitch and 5 deg yaw error below are our choice, so that all three loops
# (x, y, z) act. Zhou's phi_x, phi_y, phi_z are the package's phi, theta, psi.
name: zhou-stabilize
description: "Zhou-Hong ballbot balancing from a 5 deg roll, 5 deg pitch and 5 deg yaw error, multi-loop LQR + PI"
source: "Zhou & Hong 2012, section 4.1, Fig. 4"
robot: zhou-hong-ballbot
model: 3d
controller:
  kind: zhou-multiloop
  params:
    design_model: ours      # subsystems from Ballbot3D(robot).linearize() in Zhou's coordinates
sample_time: 0.01
duration: 8.0
initial_state:
  phi_deg: 5.0
  theta_deg: 5.0
  psi_deg: 5.0
reference:
  kind: hold
  position: [0.0, 0.0]
paper_results:
  - quantity: "tilt settling time (paper: stable within 0.4 s)"
    value: 0.4
    unit: s
    metric: settling_time_tilt_s
    tolerance: 0.25
    note: "Section 4.1: the tilt 'reaches a stable state within 0.4 s' (Fig. 4, missing). The claim is a bound; the 25 % band only frames the verdict. Ours is the 2 % settling time of the tilt; not reproducible with the published weights on either model (errata B13; docs/controller-zhou.md), the tilt crosses zero after 0.15 s and undershoots"
  - quantity: "peak tilt (initial tilt, our choice)"
    value: null
    unit: deg
    metric: peak_tilt_deg
    note: "the paper does not give the initial tilt; ours is 5 deg roll and 5 deg pitch (7.07 deg tilt)"
