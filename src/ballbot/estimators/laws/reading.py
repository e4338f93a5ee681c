"""The raw IMU's measurement model as a law (law subset): what the gyro, accelerometer and
encoders read at one sample.

Not an estimator: it lives beside the kinematics it shares (:mod:`.kinematics`). It is the one
definition of the reading, run by the reference loop through its Python target
(:class:`ballbot.imu.RawSensors`, :func:`ballbot.imu.raw_reading`) and printed into the
compiled loop (:mod:`ballbot.fastsim`) by :mod:`ballbot.targets.numba_source`; the definition
(records, ports) is :func:`ballbot.imu.reading_definition`. The equations are
:mod:`ballbot.imu`'s module docstring (``docs/estimation.md``):

* ``Omega = R^T E q_dot`` (body rate), ``alpha = E q_ddot + E_dot q_dot``;
* ``a_p = [x_ddot, y_ddot, 0] + alpha x rho + omega x (omega x rho)``, ``rho = R r_b``;
* gyro ``M_g Omega + b_g (+ sigma_g n_g)``, accelerometer ``M_a R^T (a_p - g_vec) + b_a
  (+ sigma_a n_a)`` with ``M = (I + diag(s)) C^T`` (:func:`ballbot.imu.sensor_matrix`);
* encoders ``floor(angle / q) q`` (:func:`ballbot.sensors.quantize_angle`);
* then the biases walk by ``walk * n_walk``.

Ports: the measurement is ``[x (10), x_dot (10), wheel angles (n)]``, the reference the 12
standard normal draws of the sample (gyro white x, y, z, accelerometer white x, y, z, gyro walk
x, y, z, accelerometer walk x, y, z; read only where ``p.white`` / ``p.walk``), the command the
raw reading ``[gyro (3), acc (3), enc (n)]``.
"""

from __future__ import annotations

import math

from ballbot.estimators.laws.kinematics import cross, euler_rate_times, rotate, rotate_back
from ballbot.law.types import Command, Measurement, Params, Reference, Signals, State, Work

I_DOT = 10
I_WHEEL = 20
N_INERTIAL = 6


def reset(p: Params, s: State) -> None:
    """The biases at their constant values."""
    for i in range(3):
        s.gyro_bias[i] = p.gyro_bias[i]
        s.accel_bias[i] = p.accel_bias[i]


def step(p: Params, s: State, w: Work, y: Measurement, r: Reference, u: Command,
         o: Signals) -> None:
    """One sample: ``u`` = the raw reading at state ``y[:10]`` and derivative ``y[10:20]``."""
    phi = y[2]
    theta = y[3]
    psi = y[4]
    pd = y[7]
    td = y[8]
    sd = y[9]
    ox, oy, oz = euler_rate_times(theta, psi, pd, td, sd)
    ex, ey, ez = euler_rate_times(theta, psi, y[I_DOT + 7], y[I_DOT + 8], y[I_DOT + 9])
    ct = math.cos(theta)
    st = math.sin(theta)
    cp = math.cos(psi)
    sp = math.sin(psi)
    # E_dot q_dot (ballbot.models.newton_euler.euler_rate_bias)
    ax = ex + (pd * (-sp * ct * sd - cp * st * td) + td * (-cp * sd))
    ay = ey + (pd * (cp * ct * sd - sp * st * td) + td * (-sp * sd))
    az = ez + (pd * (-ct * td) + td * (0.0 * sd))
    rx, ry, rz = rotate(phi, theta, psi, p.position[0], p.position[1], p.position[2])
    c1x, c1y, c1z = cross(ax, ay, az, rx, ry, rz)
    vx, vy, vz = cross(ox, oy, oz, rx, ry, rz)
    c2x, c2y, c2z = cross(ox, oy, oz, vx, vy, vz)
    px = y[I_DOT + 5] + c1x + c2x
    py = y[I_DOT + 6] + c1y + c2y
    pz = 0.0 + c1z + c2z
    fx, fy, fz = rotate_back(phi, theta, psi, px, py, pz + p.gravity)
    gx, gy, gz = rotate_back(phi, theta, psi, ox, oy, oz)
    for i in range(3):
        u[i] = (p.gyro_matrix[i, 0] * gx + p.gyro_matrix[i, 1] * gy
                + p.gyro_matrix[i, 2] * gz) + s.gyro_bias[i]
        u[3 + i] = (p.accel_matrix[i, 0] * fx + p.accel_matrix[i, 1] * fy
                    + p.accel_matrix[i, 2] * fz) + s.accel_bias[i]
    if p.white != 0:
        for i in range(3):
            u[i] = u[i] + p.gyro_sigma * r[i]
            u[3 + i] = u[3 + i] + p.accel_sigma * r[3 + i]
    for i in range(len(u) - N_INERTIAL):
        a = y[I_WHEEL + i]
        u[N_INERTIAL + i] = math.floor(a / p.count) * p.count if p.quantise != 0 else a
    if p.walk != 0:
        for i in range(3):
            s.gyro_bias[i] = s.gyro_bias[i] + p.gyro_walk * r[6 + i]
            s.accel_bias[i] = s.accel_bias[i] + p.accel_walk * r[9 + i]
