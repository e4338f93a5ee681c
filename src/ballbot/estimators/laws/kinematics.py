"""Scalar kinematics of the body for the estimator laws (law subset).

The conventions of :mod:`ballbot.models.states`: ``R = Rz(psi) Ry(theta) Rx(phi)`` maps body to
world axes; ``E(theta, psi)`` maps the Euler-angle rates to the body's angular velocity in
world axes (:func:`ballbot.models.newton_euler.rotation` and ``euler_rate_matrix``, which
these functions equal entry for entry: tested). Every function returns its vector as a tuple.
"""

from __future__ import annotations

import math


def euler_rates(phi: float, theta: float, wx: float, wy: float,
                wz: float) -> tuple[float, float, float]:
    """``[phi_dot, theta_dot, psi_dot]`` of the body rate ``(wx, wy, wz)`` (body axes) [rad/s].

    The inverse of ``Omega = R^T E q_dot``; singular at ``cos(theta) = 0``.
    """
    sf = math.sin(phi)
    cf = math.cos(phi)
    ct = math.cos(theta)
    u = sf * wy + cf * wz
    return wx + math.tan(theta) * u, cf * wy - sf * wz, u / ct


def rotate(phi: float, theta: float, psi: float, vx: float, vy: float,
           vz: float) -> tuple[float, float, float]:
    """``R v``: a body-axes vector in world axes."""
    sf = math.sin(phi)
    cf = math.cos(phi)
    st = math.sin(theta)
    ct = math.cos(theta)
    sp = math.sin(psi)
    cp = math.cos(psi)
    return (cp * ct * vx + (cp * st * sf - sp * cf) * vy + (cp * st * cf + sp * sf) * vz,
            sp * ct * vx + (sp * st * sf + cp * cf) * vy + (sp * st * cf - cp * sf) * vz,
            -st * vx + ct * sf * vy + ct * cf * vz)


def rotate_back(phi: float, theta: float, psi: float, vx: float, vy: float,
                vz: float) -> tuple[float, float, float]:
    """``R^T v``: a world-axes vector in body axes."""
    sf = math.sin(phi)
    cf = math.cos(phi)
    st = math.sin(theta)
    ct = math.cos(theta)
    sp = math.sin(psi)
    cp = math.cos(psi)
    return (cp * ct * vx + sp * ct * vy - st * vz,
            (cp * st * sf - sp * cf) * vx + (sp * st * sf + cp * cf) * vy + ct * sf * vz,
            (cp * st * cf + sp * sf) * vx + (sp * st * cf - cp * sf) * vy + ct * cf * vz)


def euler_rate_times(theta: float, psi: float, a: float, b: float,
                     c: float) -> tuple[float, float, float]:
    """``E(theta, psi) [a, b, c]``: Euler-angle rates (or increments) as a world-axes rotation."""
    st = math.sin(theta)
    ct = math.cos(theta)
    sp = math.sin(psi)
    cp = math.cos(psi)
    return cp * ct * a - sp * b, sp * ct * a + cp * b, -st * a + c


def gravity_tilt(fx: float, fy: float, fz: float) -> tuple[float, float]:
    """Roll and pitch [rad] at which the specific force ``f`` (body axes) is gravity alone.

    At rest ``f = R^T [0, 0, g] = g [-sin(theta), sin(phi) cos(theta), cos(phi) cos(theta)]``.
    """
    return math.atan2(fy, fz), math.atan2(-fx, math.sqrt(fy * fy + fz * fz))


def gravity_in_body(phi: float, theta: float, g: float) -> tuple[float, float, float]:
    """``R^T [0, 0, g]``: what an accelerometer at rest reads at roll ``phi``, pitch ``theta``."""
    ct = math.cos(theta)
    return -g * math.sin(theta), g * math.sin(phi) * ct, g * math.cos(phi) * ct


def cross(ax: float, ay: float, az: float, bx: float, by: float,
          bz: float) -> tuple[float, float, float]:
    """``a x b``."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
