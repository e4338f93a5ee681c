"""The ball's velocity and position from the wheel encoders and the estimated attitude.

The drive kinematics of :mod:`ballbot.sensors` with the body rate from the gyro in place of the
Euler-angle rates: over the last IMU period the encoders turned by ``d_enc`` (whole counts),
so the ball turned relative to the body by ``d_rel = J d_enc`` (``J = pinv(W)``, Pham's eq. 5,
``p.J``: the drive's matrix as data) and

* velocity: ``omega_ball = R (d_rel / dt + Omega)`` (3D kinematics; the planar model's
  ``d_rel / dt + [phi_dot, theta_dot, psi_dot]`` with ``p.planar``), ``[x_dot, y_dot] =
  r [omega_ball_y, -omega_ball_x]``, then low-passed with time constant ``p.velocity_time_
  constant`` (0: none);
* position: odometry by the midpoint rule, ``d_ball = R_mid d_rel + E_mid d_angles`` at the
  mean of the last two attitude estimates, ``[dx, dy] = r [d_ball_y, -d_ball_x]``, from
  ``p.position0``.

At the first sample after a reset the encoders' increment is unknown and taken as zero.
"""

from __future__ import annotations

from ballbot.estimators.laws.kinematics import euler_rate_times, rotate
from ballbot.law.types import Command, Measurement, Params, State, Work

I_ENC = 6


def odometry_reset(s: State) -> None:
    """Forget the last encoder reading."""
    s.odo_started[0] = 0


def odometry_step(p: Params, s: State, w: Work, y: Measurement) -> None:
    """Update ``s.position`` and ``s.velocity`` (reads ``s.att``, ``w.omega``, ``w.rates``)."""
    n = p.J.shape[1]
    dt = p.dt
    r = p.ball_radius
    phi = s.att[0]
    theta = s.att[1]
    psi = s.att[2]
    first = s.odo_started[0] == 0
    for i in range(3):
        acc = 0.0
        if not first:
            for j in range(n):
                acc += p.J[i, j] * (y[I_ENC + j] - s.enc_prev[j])
        w.rel[i] = acc
    if p.planar != 0:
        bx = w.rel[0] / dt + w.rates[0]
        by = w.rel[1] / dt + w.rates[1]
    else:
        bx, by, bz = rotate(phi, theta, psi, w.rel[0] / dt + w.omega[0],
                            w.rel[1] / dt + w.omega[1], w.rel[2] / dt + w.omega[2])
    vx = r * by
    vy = -r * bx
    if first:
        s.position[0] = p.position0[0]
        s.position[1] = p.position0[1]
        s.velocity[0] = vx
        s.velocity[1] = vy
        s.odo_started[0] = 1
    else:
        a = p.velocity_time_constant / (p.velocity_time_constant + dt)
        s.velocity[0] = a * s.velocity[0] + (1.0 - a) * vx
        s.velocity[1] = a * s.velocity[1] + (1.0 - a) * vy
        d0 = phi - s.att_prev[0]
        d1 = theta - s.att_prev[1]
        d2 = psi - s.att_prev[2]
        if p.planar != 0:
            dbx = w.rel[0] + d0
            dby = w.rel[1] + d1
        else:
            mphi = 0.5 * (phi + s.att_prev[0])
            mtheta = 0.5 * (theta + s.att_prev[1])
            mpsi = 0.5 * (psi + s.att_prev[2])
            ax, ay, az = rotate(mphi, mtheta, mpsi, w.rel[0], w.rel[1], w.rel[2])
            ex, ey, ez = euler_rate_times(mtheta, mpsi, d0, d1, d2)
            dbx = ax + ex
            dby = ay + ey
        s.position[0] = s.position[0] + r * dby
        s.position[1] = s.position[1] - r * dbx
    for j in range(n):
        s.enc_prev[j] = y[I_ENC + j]
    for i in range(3):
        s.att_prev[i] = s.att[i]


def write_estimate(s: State, w: Work, u: Command) -> None:
    """The 10-state estimate (:mod:`ballbot.models.states` order) into the command."""
    u[0] = s.position[0]
    u[1] = s.position[1]
    u[5] = s.velocity[0]
    u[6] = s.velocity[1]
    for i in range(3):
        u[2 + i] = s.att[i]
        u[7 + i] = w.rates[i]
