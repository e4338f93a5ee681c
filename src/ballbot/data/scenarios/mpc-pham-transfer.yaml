# Pham et al. 2018's step transfer (Fig. 10, pham-transfer-step) with a tight motor torque limit
# of 2 N m (the double loop asks for 6.7 N m without one): the linear MPC plans within the limit.
# Its counterpart with the paper's controller under the same limit: pham-double-loop-transfer-limited.
name: mpc-pham-transfer
description: "Ball segway transfer to (-0.13, 0.37) m with a step reference and a 2 N m torque limit: linear MPC (planar model, 1.5 s horizon)"
source: "Pham et al. 2018, Numerical Simulation, Fig. 10, with a torque limit (docs/controller-mpc.md)"
robot: pham-ball-segway
model: planar
controller:
  kind: mpc
  design_model: planar
  params:
    horizon: 75
sample_time: 0.02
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
    note: "Fig. 10's goal, here with every torque within 2 N m (metric max_motor_torque_Nm)"
  - quantity: "largest torque (the limit is 2 N m)"
    value: null
    unit: N m
    metric: max_motor_torque_Nm
    note: "hard constraint of the QP"
