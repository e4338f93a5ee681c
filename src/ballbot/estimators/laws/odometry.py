"""The ball's velocity and position from the wheel encoders and the estimated attitude.

The drive kinematics of :mod:`ballbot.sensors` with the body rate from the gyro in place of the
Euler-angle rates (law subset). Over the last IMU period the encoders turned by ``d_enc``
(whole counts), so the ball turned relative to the body by ``d_rel = J d_enc`` (``J =
pinv(W)``, Pham's eq. 5: ``p.J``, the drive's matrix as data). With ``w_b = R Omega`` the
body's rate in world axes (``Omega``: the gyro less its bias, body axes):

* the ball's turn over the period in world axes, ``d_ball = R_mid d_rel + dt (w_b +
  w_b_prev) / 2`` (the midpoint rule, ``R_mid`` at the mean of the last two attitude
  estimates; the planar model's kinematics with ``p.planar``: ``R = I`` and ``w_b`` the
  Euler-angle rates), so the velocity at the middle of the period is
  ``v = r [d_ball_y, -d_ball_x] / dt`` (:func:`odometry_velocity`); it lags the instant by
  dt / 2. The body's turn is the gyro's, not the difference of the attitude estimates, whose
  corrections by the accelerometer are no rotation of the body;
* the velocity estimate: ``v`` low-passed with time constant ``p.velocity_time_constant``
  (0: none); the position: ``v dt`` summed from ``p.position0`` (:func:`odometry_position`);
* the ball's acceleration, which the attitude filters may remove from the accelerometer: the
  change of ``v`` over the last period (about one period late).

At the first sample after a reset the encoders' increment is unknown and taken as zero (and the
ball acceleration too, until two increments are known).
"""

from __future__ import annotations

from ballbot.estimators.laws.kinematics import rotate
from ballbot.law.types import Command, Measurement, Params, State, Work

I_ENC = 6


def estimator_reset(p: Params, s: State) -> None:
    """Start over (every estimator's reset): the next sample initialises the attitude, the
    filter and the odometry."""
    s.started[0] = 0
    s.odo_started[0] = 0


def odometry_velocity(p: Params, s: State, w: Work, y: Measurement) -> None:
    """The ball's turn over the last period and its velocity, at the attitude ``s.att``.

    Writes ``w.rel`` (the turn relative to the body), ``w.wb`` (the body rate in world axes
    now), ``w.dball`` (the ball's turn in world axes), ``w.vraw`` (the ball velocity, at the
    middle of the period) and ``w.acc_c`` (its change per second; zero until two encoder
    increments are known).
    """
    n = p.J.shape[1]
    dt = p.dt
    first = s.odo_started[0] == 0
    for i in range(3):
        acc = 0.0
        if not first:
            for j in range(n):
                acc += p.J[i, j] * (y[I_ENC + j] - s.enc_prev[j])
        w.rel[i] = acc
    if p.planar != 0:
        for i in range(3):
            w.wb[i] = w.rates[i]
    else:
        c0, c1, c2 = rotate(s.att[0], s.att[1], s.att[2], w.omega[0], w.omega[1], w.omega[2])
        w.wb[0] = c0
        w.wb[1] = c1
        w.wb[2] = c2
    if first:
        for i in range(3):
            w.dball[i] = dt * w.wb[i]
    else:
        for i in range(3):
            w.dball[i] = 0.5 * dt * (w.wb[i] + s.wb_prev[i])
    if p.planar != 0:
        for i in range(3):
            w.dball[i] = w.dball[i] + w.rel[i]
    else:
        ax, ay, az = rotate(0.5 * (s.att[0] + s.att_prev[0]), 0.5 * (s.att[1] + s.att_prev[1]),
                            0.5 * (s.att[2] + s.att_prev[2]), w.rel[0], w.rel[1], w.rel[2])
        w.dball[0] = w.dball[0] + ax
        w.dball[1] = w.dball[1] + ay
        w.dball[2] = w.dball[2] + az
    w.vraw[0] = p.ball_radius * w.dball[1] / dt
    w.vraw[1] = -p.ball_radius * w.dball[0] / dt
    for i in range(2):
        w.acc_c[i] = (w.vraw[i] - s.vraw_prev[i]) / dt if s.odo_started[0] > 1 else 0.0


def odometry_position(p: Params, s: State, w: Work, y: Measurement) -> None:
    """Update ``s.velocity`` and ``s.position`` and keep this sample for the next one."""
    n = p.J.shape[1]
    if s.odo_started[0] == 0:
        s.position[0] = p.position0[0]
        s.position[1] = p.position0[1]
        s.velocity[0] = w.vraw[0]
        s.velocity[1] = w.vraw[1]
    else:
        a = p.velocity_time_constant / (p.velocity_time_constant + p.dt)
        for i in range(2):
            s.velocity[i] = a * s.velocity[i] + (1.0 - a) * w.vraw[i]
            s.position[i] = s.position[i] + p.dt * w.vraw[i]
    s.odo_started[0] = min(s.odo_started[0] + 1, 2)
    for j in range(n):
        s.enc_prev[j] = y[I_ENC + j]
    for i in range(3):
        s.att_prev[i] = s.att[i]
        s.wb_prev[i] = w.wb[i]
        s.omega_prev[i] = w.omega[i]
    for i in range(2):
        s.vraw_prev[i] = w.vraw[i]


def write_estimate(s: State, w: Work, u: Command) -> None:
    """The 10-state estimate (:mod:`ballbot.models.states` order) into the command."""
    u[0] = s.position[0]
    u[1] = s.position[1]
    u[5] = s.velocity[0]
    u[6] = s.velocity[1]
    for i in range(3):
        u[2 + i] = s.att[i]
        u[7 + i] = w.rates[i]
