# Pham et al. 2018, "Balancing Control with an Initial Nonzero Tilt Angle" (simulation, Fig. 8).
name: pham-balance
description: "Ball segway balancing from a 2 deg roll and 2 deg pitch tilt, double-loop control"
source: "Pham et al. 2018, Numerical Simulation, Fig. 8"
robot: pham-ball-segway
model: planar
controller:
  kind: pham-double-loop
  params:
    pi_gains: published
sample_time: 0.015      # the paper's control interval
duration: 20.0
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
