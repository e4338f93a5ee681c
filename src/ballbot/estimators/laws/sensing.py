"""The sensor model of :mod:`ballbot.sensors` as a law (law subset): what the controller
receives at one sample from the filtered IMU, the encoders and the odometry.

Not an estimator of the raw path: like the raw reading (:mod:`.reading`) it lives beside the
kinematics it shares (:mod:`.kinematics`). It is the one definition of the sensor model, run
by the reference loop through its Python target (:class:`ballbot.sensors.SensorSuite`) and
printed into the compiled loop (:mod:`ballbot.fastsim`, ``kernel/hardware.py`` calls
``_sens_reset`` / ``_sens_step``) by :mod:`ballbot.targets.numba_source`; the definition
(records, ports) is :func:`ballbot.sensors.sensing_definition`. The equations are
:mod:`ballbot.sensors`' module docstring (``docs/sensors-actuators.md``), in this order:

* IMU: angles and Euler-angle rates plus their constant biases, then the white noise
  ``sigma * n`` (angles, then rates, each only where its sigma is positive);
* encoders: ``floor(angle / q) q`` (:func:`encoder_reading`);
* wheel speeds: the true ones (``p.exact``) or the backward difference of the readings over
  the last sample (zero at the first);
* ball velocity: ``omega_b = R J psi_dot + E rates`` with ``J = pinv(W)`` (``p.J``, Pham's
  eq. 5), ``x_dot = r omega_b[1]``, ``y_dot = -r omega_b[0]`` (:func:`ball_velocity`; the
  planar kinematics ``p.planar``: R = E = I);
* ball position: odometry from ``p.position0``, ``Delta omega_b = R_mid J Delta psi + E_mid
  Delta angles`` at the mean of the last two IMU attitudes (the midpoint rule);
* delay: the measurement of ``p.delay`` samples ago (the first until that many have passed),
  from a ring of the last ``p.delay + 1`` measurements in the state.

Ports: the measurement is ``[x (10), wheel angles (n), true wheel speeds (n)]``, the reference
the 6 standard normal draws of the sample (angles phi, theta, psi, then rates; read only where
the sigma is positive), the command what the controller receives (10, state order). Signals:
this sample's measurement before the delay, the encoder readings and the wheel-speed estimates.
"""

from __future__ import annotations

import math

from ballbot.estimators.laws.kinematics import euler_rate_times, rotate
from ballbot.law.types import Command, Measurement, Params, Reference, Signals, State, Work

N_Y = 10
I_WHEEL = 10


def encoder_reading(angle: float, quantise: int, count: float) -> float:
    """An encoder's reading of ``angle``: whole counts ``floor(angle / count) count``, or the
    angle itself where the encoder is ideal (``quantise`` 0) [rad]."""
    return math.floor(angle / count) * count if quantise != 0 else angle


def ball_velocity(planar: int, phi: float, theta: float, psi: float, wx: float, wy: float,
                  wz: float, pd: float, td: float, sd: float,
                  radius: float) -> tuple[float, float]:
    """Ball centre velocity ``(x_dot, y_dot)`` [m/s] from the ball's angular velocity relative
    to the body ``w`` (body axes), the attitude and the Euler-angle rates.

    ``omega_b = R w + E [pd, td, sd]`` (``planar`` nonzero: ``w + [pd, td, sd]``), then
    ``x_dot = r omega_b[1]``, ``y_dot = -r omega_b[0]``. Applied to increments instead of rates
    (``w``: the relative turn, ``pd, td, sd``: the angles' change), ``dt`` times it is the
    ball's displacement.
    """
    if planar != 0:
        b0 = wx + pd
        b1 = wy + td
    else:
        r0, r1, r2 = rotate(phi, theta, psi, wx, wy, wz)
        e0, e1, e2 = euler_rate_times(theta, psi, pd, td, sd)
        b0 = r0 + e0
        b1 = r1 + e1
    return radius * b1, radius * (-b0)


def reset(p: Params, s: State) -> None:
    """Start a run: the next sample is the first (odometry at ``p.position0``, no history)."""
    s.samples[0] = 0


def step(p: Params, s: State, w: Work, y: Measurement, r: Reference, u: Command,
         o: Signals) -> None:
    """One controller sample: ``u`` = what the controller receives (module docstring)."""
    n = p.J.shape[1]
    k = s.samples[0]
    first = k == 0
    ph = y[2] + p.angle_bias[0]
    th = y[3] + p.angle_bias[1]
    ps = y[4] + p.angle_bias[2]
    pd = y[7] + p.rate_bias[0]
    td = y[8] + p.rate_bias[1]
    sd = y[9] + p.rate_bias[2]
    if p.angle_sigma > 0.0:
        ph = ph + p.angle_sigma * r[0]
        th = th + p.angle_sigma * r[1]
        ps = ps + p.angle_sigma * r[2]
    if p.rate_sigma > 0.0:
        pd = pd + p.rate_sigma * r[3]
        td = td + p.rate_sigma * r[4]
        sd = sd + p.rate_sigma * r[5]
    # encoders and wheel speeds; J times the speeds and times the encoders' increments
    o0 = 0.0
    o1 = 0.0
    o2 = 0.0
    j0 = 0.0
    j1 = 0.0
    j2 = 0.0
    for i in range(n):
        e = encoder_reading(y[I_WHEEL + i], p.quantise, p.count)
        d = 0.0 if first else e - s.encoder[i]
        if p.exact != 0:
            v = y[I_WHEEL + n + i]
        else:
            v = 0.0 if first else d / p.dt
        o.encoder[i] = e
        o.speeds[i] = v
        o0 += p.J[0, i] * v
        o1 += p.J[1, i] * v
        o2 += p.J[2, i] * v
        j0 += p.J[0, i] * d
        j1 += p.J[1, i] * d
        j2 += p.J[2, i] * d
    vx, vy = ball_velocity(p.planar, ph, th, ps, o0, o1, o2, pd, td, sd, p.ball_radius)
    if first:
        s.position[0] = p.position0[0]
        s.position[1] = p.position0[1]
    else:
        dx, dy = ball_velocity(p.planar, 0.5 * (ph + s.angles[0]), 0.5 * (th + s.angles[1]),
                               0.5 * (ps + s.angles[2]), j0, j1, j2, ph - s.angles[0],
                               th - s.angles[1], ps - s.angles[2], p.ball_radius)
        s.position[0] = s.position[0] + dx
        s.position[1] = s.position[1] + dy
    s.angles[0] = ph
    s.angles[1] = th
    s.angles[2] = ps
    for i in range(n):
        s.encoder[i] = o.encoder[i]
    o.measurement[0] = s.position[0]
    o.measurement[1] = s.position[1]
    o.measurement[2] = ph
    o.measurement[3] = th
    o.measurement[4] = ps
    o.measurement[5] = vx
    o.measurement[6] = vy
    o.measurement[7] = pd
    o.measurement[8] = td
    o.measurement[9] = sd
    slot = k % (p.delay + 1)
    for i in range(N_Y):
        s.ring[slot, i] = o.measurement[i]
    src = max(0, k - p.delay) % (p.delay + 1)
    for i in range(N_Y):
        u[i] = s.ring[src, i]
    s.samples[0] = k + 1
