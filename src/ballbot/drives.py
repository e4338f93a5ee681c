"""Drive kinematics and torque conversion: omniwheels, inverse mouse-ball, direct torques.

One matrix describes every drive. With omega_rel the ball's angular velocity relative to the
body, in body axes [rad/s], and the actuator speeds psi_dot [rad/s] of the wheels (or rollers)
relative to the body,

    psi_dot = W @ omega_rel,            W : shape (n_actuators, 3)

and, by the power balance sum_i psi_dot_i tau_i = omega_rel . T for massless actuators, the torque
T that the drive exerts on the ball (body axes) from the actuator torques tau [N m] is

    T = W.T @ tau.

For an actuator of radius r_a touching the ball at P_i and driving its surface along the unit
tangent u_i, no slip at the contact gives r_a psi_dot_i = (omega_rel x P_i) . u_i (Pham et al.
2018, eq. 1-2), so row i of W is (P_i x u_i) / r_a.

Sign convention for actuator torque: tau_i is the torque that motor i applies to its wheel about
the wheel's axle, positive in the sense of positive psi_dot_i. Pham's virtual torques
tau_v = [tau_x, tau_y, tau_z] (eq. 14-20) relate to the physical ball torque by
T = (r_k / r_w) diag(-1, -1, 1) tau_v (errata D20); :func:`pham_virtual_to_ball_torque` gives
that matrix.
"""

from __future__ import annotations

import numpy as np

from ballbot.params import DirectDrive, Drive, MouseBallDrive, OmniwheelDrive, RobotParams


def contact_geometry(drive: Drive, ball_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Contact points and drive directions of each actuator, in body axes.

    Parameters
    ----------
    drive : OmniwheelDrive or MouseBallDrive
        The drive.
    ball_radius : float
        Ball radius r_k [m].

    Returns
    -------
    points : ndarray, shape (n, 3)
        Contact points P_i relative to the ball centre [m].
    directions : ndarray, shape (n, 3)
        Unit tangents u_i along which each actuator drives the ball's surface.
    """
    az = np.asarray(getattr(drive, "azimuths", ()), dtype=float)
    if isinstance(drive, OmniwheelDrive):
        a = drive.zenith_angle
        points = ball_radius * np.column_stack(
            [np.sin(a) * np.cos(az), np.sin(a) * np.sin(az), np.full_like(az, np.cos(a))]
        )
        directions = np.column_stack([-np.sin(az), np.cos(az), np.zeros_like(az)])
        return points, directions
    if isinstance(drive, MouseBallDrive):
        # Rollers touch the equator and drive the surface downwards along the meridian: the
        # ball then turns about the horizontal axis [-sin b, cos b, 0] (positive roller speed).
        points = ball_radius * np.column_stack([np.cos(az), np.sin(az), np.zeros_like(az)])
        directions = np.column_stack([np.zeros_like(az), np.zeros_like(az), -np.ones_like(az)])
        return points, directions
    raise TypeError(f"drive kind '{drive.kind}' has no contact geometry")


def wheel_speed_matrix(drive: Drive, ball_radius: float) -> np.ndarray:
    """W such that actuator speeds are ``W @ omega_rel``.

    Parameters
    ----------
    drive : Drive
        The drive.
    ball_radius : float
        Ball radius r_k [m].

    Returns
    -------
    ndarray, shape (n_actuators, 3)
        [rad/s per rad/s]. For a direct drive, the identity: its "actuator speeds" are the
        components of omega_rel.
    """
    if isinstance(drive, DirectDrive):
        return np.eye(3)
    points, directions = contact_geometry(drive, ball_radius)
    return np.cross(points, directions) / drive.actuator_radius


def ball_torque_matrix(drive: Drive, ball_radius: float) -> np.ndarray:
    """G = W^T such that the torque on the ball is ``G @ tau`` (body axes), shape (3, n)."""
    return wheel_speed_matrix(drive, ball_radius).T


def actuator_torques_from_ball_torque(
    drive: Drive, ball_radius: float, torque: np.ndarray
) -> np.ndarray:
    """Actuator torques that produce a desired ball torque (body axes).

    For three omniwheels G is square and this is its inverse. With more actuators it is the
    least-squares (minimum-norm) solution; a drive that cannot produce some component (the
    mouse-ball drive about z) returns the least-squares fit to the achievable part.

    Parameters
    ----------
    drive : Drive
    ball_radius : float
        [m]
    torque : ndarray, shape (3,) or (3, k)
        Desired torque(s) on the ball [N m].

    Returns
    -------
    ndarray, shape (n,) or (n, k)
        Actuator torques [N m].
    """
    return np.linalg.pinv(ball_torque_matrix(drive, ball_radius)) @ np.asarray(torque)


def ball_angular_velocity_from_wheel_speeds(
    drive: Drive, ball_radius: float, speeds: np.ndarray
) -> np.ndarray:
    """omega_rel from measured actuator speeds (Pham eq. 5 generalised): ``pinv(W) @ speeds``.

    For three omniwheels this is Pham's J(alpha). A mouse-ball drive cannot observe the spin
    about body z; the least-squares estimate sets it to zero.
    """
    return np.linalg.pinv(wheel_speed_matrix(drive, ball_radius)) @ np.asarray(speeds)


def pham_virtual_to_ball_torque(robot: RobotParams) -> np.ndarray:
    """Matrix from Pham's virtual torques [tau_x, tau_y, tau_z] to the ball torque, shape (3, 3).

    T = (r_k / r_w) diag(-1, -1, 1) tau_v (errata D20). For drives without a wheel radius the
    ratio r_k / r_w is taken as 1 (the virtual torques are then the ball torques up to sign).
    """
    ratio = robot.ball.radius / getattr(robot.drive, "actuator_radius", robot.ball.radius)
    return ratio * np.diag([-1.0, -1.0, 1.0])


def pham_motor_torque_matrix(robot: RobotParams) -> np.ndarray:
    """Actuator torques from Pham's virtual torques: eq. (20) for three wheels, generalised.

    Returns
    -------
    ndarray, shape (n_actuators, 3)
        tau = T @ [tau_x, tau_y, tau_z].
    """
    g_pinv = np.linalg.pinv(ball_torque_matrix(robot.drive, robot.ball.radius))
    return g_pinv @ pham_virtual_to_ball_torque(robot)
