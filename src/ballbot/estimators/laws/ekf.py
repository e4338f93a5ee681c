"""The extended Kalman filter of attitude and gyro bias, and the ball from the encoders.

Filter state ``[phi, theta, psi, b_x, b_y, b_z]``: Euler angles (the package's state, fine
away from the pitch singularity, far beyond a ballbot's fall) and the gyro bias. Per IMU
sample: predict with the gyro (:func:`~ballbot.estimators.laws.attitude.ekf_predict`), update
with the accelerometer as a measurement of gravity where its magnitude passes the gate
(:func:`~ballbot.estimators.laws.attitude.ekf_update`); the ball's velocity and position by
:mod:`ballbot.estimators.laws.odometry`, as in the complementary filter. See
``docs/estimation.md``.
"""

from __future__ import annotations

from ballbot.estimators.laws.attitude import (
    N_EKF,
    accel_measurement,
    body_rate,
    ekf_predict,
    ekf_start,
    ekf_update,
    remember_gyro,
    start_attitude,
)
from ballbot.estimators.laws.odometry import (
    odometry_position,
    odometry_velocity,
    write_estimate,
)
from ballbot.law.types import Command, Measurement, Params, Reference, Signals, State, Work


def step(p: Params, s: State, w: Work, y: Measurement, r: Reference, u: Command,
         o: Signals) -> None:
    """One IMU sample (module docstring); ``r``, the last command, is not used."""
    if s.started[0] == 0:
        start_attitude(p, s, y)
        ekf_start(p, s)
        s.started[0] = 1
    else:
        ekf_predict(p, s, w, y)
    body_rate(s, w, y, s.bias[0], s.bias[1], s.bias[2])
    odometry_velocity(p, s, w, y)
    used = accel_measurement(p, s, w, y)
    if used != 0:
        ekf_update(p, s, w, o)
    else:
        for i in range(3):
            o.innovation[i] = 0.0
    o.accel_used[0] = used
    body_rate(s, w, y, s.bias[0], s.bias[1], s.bias[2])
    odometry_velocity(p, s, w, y)
    remember_gyro(s, y)
    for i in range(3):
        o.bias[i] = s.bias[i]
    for i in range(N_EKF):
        o.P_diag[i] = s.P[i, i]
    odometry_position(p, s, w, y)
    write_estimate(s, w, u)
