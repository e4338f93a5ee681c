"""The attitude of the body from the gyro and the accelerometer (law subset).

Shared by the estimator laws (:mod:`ballbot.estimators`; equations in ``docs/estimation.md``):

* :func:`start_attitude`: the first sample after a reset: roll and pitch from the
  accelerometer's gravity direction (or given), yaw given;
* :func:`propagate`: the attitude from the last sample to this one by the gyro, Heun's rule on
  the Euler-angle kinematics with the gyro samples at both ends (second order in dt);
* :func:`accel_measurement`: the specific force the filters compare with gravity (with the
  acceleration of the mounting point removed, as far as asked) and the gate on its magnitude;
* :func:`complementary_correct`: the complementary filter's blend of the tilt towards the
  accelerometer's;
* :func:`ekf_start`, :func:`ekf_predict`, :func:`ekf_update`: the extended Kalman filter of
  ``[phi, theta, psi, b_x, b_y, b_z]`` (attitude and gyro bias).

The records' fields read here are listed in :mod:`ballbot.estimators.definition`.
"""

from __future__ import annotations

import math

from ballbot.controllers.laws.common import wrap
from ballbot.estimators.laws.kinematics import (
    cross,
    euler_rates,
    gravity_in_body,
    gravity_tilt,
    rotate_back,
)
from ballbot.law.types import Measurement, Params, Signals, State, Work

I_GYRO = 0
I_ACC = 3
N_EKF = 6
N_H = 2


def start_attitude(p: Params, s: State, y: Measurement) -> None:
    """Initial attitude: tilt from the accelerometer (``p.init_from_accel``) or given."""
    if p.init_from_accel != 0:
        phi, theta = gravity_tilt(y[I_ACC], y[I_ACC + 1], y[I_ACC + 2])
        s.att[0] = phi
        s.att[1] = theta
    else:
        s.att[0] = p.attitude0[0]
        s.att[1] = p.attitude0[1]
    s.att[2] = p.attitude0[2]
    for i in range(3):
        s.gyro_prev[i] = y[I_GYRO + i]


def propagate(p: Params, s: State, y: Measurement, bx: float, by: float, bz: float) -> None:
    """``s.att`` from the last sample to this one by the gyro less the bias ``b`` (Heun)."""
    phi = s.att[0]
    theta = s.att[1]
    psi = s.att[2]
    d0, d1, d2 = euler_rates(phi, theta, s.gyro_prev[0] - bx, s.gyro_prev[1] - by,
                             s.gyro_prev[2] - bz)
    e0, e1, e2 = euler_rates(phi + p.dt * d0, theta + p.dt * d1, y[I_GYRO] - bx,
                             y[I_GYRO + 1] - by, y[I_GYRO + 2] - bz)
    h = 0.5 * p.dt
    s.att[0] = phi + h * (d0 + e0)
    s.att[1] = theta + h * (d1 + e1)
    s.att[2] = psi + h * (d2 + e2)


def body_rate(s: State, w: Work, y: Measurement, bx: float, by: float, bz: float) -> None:
    """``w.omega``: the body rate now (gyro less bias); ``w.rates``: its Euler-angle rates."""
    w.omega[0] = y[I_GYRO] - bx
    w.omega[1] = y[I_GYRO + 1] - by
    w.omega[2] = y[I_GYRO + 2] - bz
    r0, r1, r2 = euler_rates(s.att[0], s.att[1], w.omega[0], w.omega[1], w.omega[2])
    w.rates[0] = r0
    w.rates[1] = r1
    w.rates[2] = r2


def accel_measurement(p: Params, s: State, w: Work, y: Measurement) -> int:
    """``w.f``: the specific force taken for gravity; 1 if its magnitude passes the gate.

    With ``p.compensate_rotation`` the acceleration of the mounting point ``r_b``
    (``p.imu_position``) about the ball centre, ``alpha x r_b + Omega x (Omega x r_b)``, is
    removed first (``Omega``: ``w.omega``; ``alpha``: its difference over the last period);
    with ``p.compensate_ball`` the ball centre's, ``R^T [a_x, a_y, 0]`` (``w.acc_c``, from the
    odometry).
    """
    fx = y[I_ACC]
    fy = y[I_ACC + 1]
    fz = y[I_ACC + 2]
    if p.compensate_rotation != 0:
        ox = w.omega[0]
        oy = w.omega[1]
        oz = w.omega[2]
        rx = p.imu_position[0]
        ry = p.imu_position[1]
        rz = p.imu_position[2]
        vx, vy, vz = cross(ox, oy, oz, rx, ry, rz)
        cx, cy, cz = cross(ox, oy, oz, vx, vy, vz)
        if s.odo_started[0] != 0:
            k = 1.0 / p.dt
            tx, ty, tz = cross(k * (ox - s.omega_prev[0]), k * (oy - s.omega_prev[1]),
                               k * (oz - s.omega_prev[2]), rx, ry, rz)
            cx += tx
            cy += ty
            cz += tz
        fx = fx - cx
        fy = fy - cy
        fz = fz - cz
    if p.compensate_ball != 0:
        bx, by, bz = rotate_back(s.att[0], s.att[1], s.att[2], w.acc_c[0], w.acc_c[1], 0.0)
        fx = fx - bx
        fy = fy - by
        fz = fz - bz
    w.f[0] = fx
    w.f[1] = fy
    w.f[2] = fz
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if abs(norm - p.gravity) <= p.accel_gate:
        return 1
    return 0


def complementary_correct(p: Params, s: State, w: Work, o: Signals) -> None:
    """Blend roll and pitch towards the accelerometer's: weight ``dt / (tau + dt)``."""
    phi_a, theta_a = gravity_tilt(w.f[0], w.f[1], w.f[2])
    k = p.dt / (p.time_constant + p.dt)
    s.att[0] = s.att[0] + k * wrap(phi_a - s.att[0])
    s.att[1] = s.att[1] + k * (theta_a - s.att[1])
    o.tilt_acc[0] = phi_a
    o.tilt_acc[1] = theta_a


# --------------------------------------------------------------------------- the EKF
def ekf_start(p: Params, s: State) -> None:
    """Initial bias and covariance: ``p.gyro_bias`` and ``diag(p.initial_std ** 2)``."""
    for i in range(3):
        s.bias[i] = p.gyro_bias[i]
    for i in range(N_EKF):
        for j in range(N_EKF):
            s.P[i, j] = 0.0
        s.P[i, i] = p.initial_std[i] * p.initial_std[i]


def ekf_predict(p: Params, s: State, w: Work, y: Measurement) -> None:
    """``P <- F P F^T + Q`` at the last estimate, then the attitude by :func:`propagate`.

    ``F = I + dt A``, ``A`` the Jacobian of ``[T(phi, theta) (w - b); 0]`` with ``w`` the last
    gyro sample; ``Q = dt diag(N_g^2 T T^T, N_b^2 I)`` (gyro noise density ``N_g``, bias walk
    ``N_b``). The bias rows of ``F`` are those of the identity, so only the attitude rows of
    ``F P`` are formed.
    """
    dt = p.dt
    phi = s.att[0]
    theta = s.att[1]
    wy = s.gyro_prev[1] - s.bias[1]
    wz = s.gyro_prev[2] - s.bias[2]
    sf = math.sin(phi)
    cf = math.cos(phi)
    ct = math.cos(theta)
    tt = math.tan(theta)
    sec = 1.0 / ct
    u = sf * wy + cf * wz
    v = cf * wy - sf * wz
    # T, the Euler-rate map of the body rate, and F's attitude rows: [I + dt d(T w)/d att, -dt T]
    w.T[0, 0] = 1.0
    w.T[0, 1] = sf * tt
    w.T[0, 2] = cf * tt
    w.T[1, 0] = 0.0
    w.T[1, 1] = cf
    w.T[1, 2] = -sf
    w.T[2, 0] = 0.0
    w.T[2, 1] = sf * sec
    w.T[2, 2] = cf * sec
    for i in range(3):
        for j in range(3):
            w.F[i, j] = 1.0 if i == j else 0.0
            w.F[i, 3 + j] = -dt * w.T[i, j]
    w.F[0, 0] = 1.0 + dt * tt * v
    w.F[0, 1] = dt * sec * sec * u
    w.F[1, 0] = -dt * u
    w.F[2, 0] = dt * sec * v
    w.F[2, 1] = dt * sec * tt * u
    for i in range(3):
        for j in range(N_EKF):
            acc = 0.0
            for k in range(N_EKF):
                acc += w.F[i, k] * s.P[k, j]
            w.FP[i, j] = acc
    qg = dt * p.gyro_noise * p.gyro_noise
    qb = dt * p.bias_walk * p.bias_walk
    # P <- (F P) F^T + Q: attitude block, attitude-bias blocks, bias block (+ Q only)
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(N_EKF):
                acc += w.FP[i, k] * w.F[j, k]
            for k in range(3):
                acc += qg * w.T[i, k] * w.T[j, k]
            w.Paa[i, j] = acc
    for i in range(3):
        for j in range(3):
            s.P[i, 3 + j] = w.FP[i, 3 + j]
            s.P[3 + j, i] = w.FP[i, 3 + j]
            s.P[i, j] = w.Paa[i, j]
        s.P[3 + i, 3 + i] = s.P[3 + i, 3 + i] + qb
    propagate(p, s, y, s.bias[0], s.bias[1], s.bias[2])


def ekf_update(p: Params, s: State, w: Work, o: Signals) -> None:
    """The accelerometer as a measurement of gravity: ``h = R^T [0, 0, g]``, noise ``sigma_a``.

    ``K = P H^T (H P H^T + sigma_a^2 I)^-1``, ``x <- x + K (f - h)``,
    ``P <- P - K (P H^T)^T``, symmetrised. ``h`` depends on roll and pitch only, so ``H`` has
    two nonzero columns (:data:`N_H`).
    """
    g = p.gravity
    phi = s.att[0]
    theta = s.att[1]
    hx, hy, hz = gravity_in_body(phi, theta, g)
    o.innovation[0] = w.f[0] - hx
    o.innovation[1] = w.f[1] - hy
    o.innovation[2] = w.f[2] - hz
    sf = math.sin(phi)
    cf = math.cos(phi)
    st = math.sin(theta)
    ct = math.cos(theta)
    w.H[0, 0] = 0.0
    w.H[0, 1] = -g * ct
    w.H[1, 0] = g * cf * ct
    w.H[1, 1] = -g * sf * st
    w.H[2, 0] = -g * sf * ct
    w.H[2, 1] = -g * cf * st
    r = p.accel_noise * p.accel_noise
    for i in range(N_EKF):
        for j in range(3):
            acc = 0.0
            for k in range(N_H):
                acc += s.P[i, k] * w.H[j, k]
            w.PHt[i, j] = acc
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(N_H):
                acc += w.H[i, k] * w.PHt[k, j]
            w.S[i, j] = acc
        w.S[i, i] = w.S[i, i] + r
    invert3(w)
    for i in range(N_EKF):
        dx = 0.0
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += w.PHt[i, k] * w.Si[k, j]
            w.K[i, j] = acc
            dx += acc * o.innovation[j]
        if i < 3:
            s.att[i] = s.att[i] + dx
        else:
            s.bias[i - 3] = s.bias[i - 3] + dx
    # the lower triangle, then mirrored (P stays symmetric to the last bit)
    for i in range(N_EKF):
        for j in range(i + 1):
            acc = s.P[i, j]
            for k in range(3):
                acc -= w.K[i, k] * w.PHt[j, k]
            w.FP[i, j] = acc
    for i in range(N_EKF):
        for j in range(i):
            s.P[i, j] = w.FP[i, j]
            s.P[j, i] = w.FP[i, j]
        s.P[i, i] = w.FP[i, i]


def invert3(w: Work) -> None:
    """``w.Si = w.S^-1`` for a 3 x 3 matrix (adjugate over determinant; S is positive definite)."""
    a = w.S[0, 0]
    b = w.S[0, 1]
    c = w.S[0, 2]
    d = w.S[1, 0]
    e = w.S[1, 1]
    f = w.S[1, 2]
    g = w.S[2, 0]
    h = w.S[2, 1]
    k = w.S[2, 2]
    c00 = e * k - f * h
    c01 = f * g - d * k
    c02 = d * h - e * g
    det = a * c00 + b * c01 + c * c02
    w.Si[0, 0] = c00 / det
    w.Si[1, 0] = c01 / det
    w.Si[2, 0] = c02 / det
    w.Si[0, 1] = (c * h - b * k) / det
    w.Si[1, 1] = (a * k - c * g) / det
    w.Si[2, 1] = (b * g - a * h) / det
    w.Si[0, 2] = (b * f - c * e) / det
    w.Si[1, 2] = (c * d - a * f) / det
    w.Si[2, 2] = (a * e - b * d) / det


def remember_gyro(s: State, y: Measurement) -> None:
    """Keep this sample's gyro reading for the next prediction."""
    for i in range(3):
        s.gyro_prev[i] = y[I_GYRO + i]
