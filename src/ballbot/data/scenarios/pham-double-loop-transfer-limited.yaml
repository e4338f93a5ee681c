# The counterpart of mpc-pham-transfer: Pham's double loop (published PI gains) on the same move
# with the same 2 N m torque limit (its torques clipped, anti-windup on).
name: pham-double-loop-transfer-limited
description: "Ball segway transfer to (-0.13, 0.37) m, step reference, 2 N m torque limit: Pham's double loop (compare with mpc-pham-transfer)"
source: "Pham et al. 2018, Numerical Simulation, Fig. 10, with a torque limit (docs/controller-mpc.md)"
robot: pham-ball-segway
model: planar
controller:
  kind: pham-double-loop
  params:
    pi_gains: published
sample_time: 0.015
duration: 15.0
reference:
  kind: step
  target: [-0.13, 0.37]
  time: 0.0
simulation:
  torque_limit: 2.0
paper_results:
  - quantity: "reaches the goal"
    value: 0.0
    unit: m
    metric: final_position_error_m
    note: "the paper's controller under the limit of mpc-pham-transfer"
