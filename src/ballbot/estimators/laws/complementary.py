"""The complementary filter of tilt with gyro yaw, and the ball from the encoders.

Per IMU sample: the attitude propagated by the gyro (less a fixed bias ``p.gyro_bias``), roll
and pitch blended towards the accelerometer's gravity direction with weight ``dt / (tau + dt)``
(a first-order complementary filter of time constant ``tau = p.time_constant``) where the
specific force's magnitude passes the gate, yaw from the gyro alone; the ball's velocity and
position by :mod:`ballbot.estimators.laws.odometry` (its velocity before the correction gives
the ball acceleration the accelerometer may be compensated for, its velocity after it the
estimate). See ``docs/estimation.md``.
"""

from __future__ import annotations

from ballbot.estimators.laws.attitude import (
    accel_measurement,
    body_rate,
    complementary_correct,
    propagate,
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
    bx = p.gyro_bias[0]
    by = p.gyro_bias[1]
    bz = p.gyro_bias[2]
    if s.started[0] == 0:
        start_attitude(p, s, y)
        s.started[0] = 1
    else:
        propagate(p, s, y, bx, by, bz)
    body_rate(s, w, y, bx, by, bz)
    odometry_velocity(p, s, w, y)
    used = accel_measurement(p, s, w, y)
    if used != 0:
        complementary_correct(p, s, w, o)
    o.accel_used[0] = used
    body_rate(s, w, y, bx, by, bz)
    odometry_velocity(p, s, w, y)
    remember_gyro(s, y)
    odometry_position(p, s, w, y)
    write_estimate(s, w, u)
