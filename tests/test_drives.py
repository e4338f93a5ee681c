"""Drive kinematics and torque conversion against the papers and the power balance."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ballbot import drives
from ballbot.params import DirectDrive, MouseBallDrive, OmniwheelDrive
from ballbot.robotfile import load_robot


def pham_jacobian(alpha: float, r_w: float, r_k: float) -> np.ndarray:
    """Pham et al. 2018, eq. (6), as printed."""
    c, s = math.cos(alpha), math.sin(alpha)
    k = r_w / (3 * r_k)
    return k * np.array([
        [-2 / c, 1 / c, 1 / c],
        [0.0, -math.sqrt(3) / c, math.sqrt(3) / c],
        [1 / s, 1 / s, 1 / s],
    ])


def pham_eq20(alpha: float) -> np.ndarray:
    """Pham et al. 2018, eq. (20), as printed."""
    c, s = math.cos(alpha), math.sin(alpha)
    r3 = math.sqrt(3)
    return np.array([
        [2 / (3 * c), 0.0, 1 / (3 * s)],
        [-1 / (3 * c), r3 / (3 * c), 1 / (3 * s)],
        [-1 / (3 * c), -r3 / (3 * c), 1 / (3 * s)],
    ])


def omni(alpha_deg: float, n: int = 3, r_w: float = 0.1) -> OmniwheelDrive:
    return OmniwheelDrive(
        zenith_angle=math.radians(alpha_deg),
        azimuths=tuple(2 * math.pi * i / n for i in range(n)),
        wheel_radius=r_w,
    )


@settings(max_examples=40, deadline=None)
@given(alpha=st.floats(5.0, 85.0), r_w=st.floats(0.02, 0.3), r_k=st.floats(0.05, 0.5))
def test_pham_jacobian_eq6_general_alpha(alpha, r_w, r_k):
    # Pham eq. (5)-(6): omega = J(alpha) psi_dot, i.e. J = W^-1; exact up to rounding (1e-12).
    w = drives.wheel_speed_matrix(omni(alpha, r_w=r_w), r_k)
    np.testing.assert_allclose(np.linalg.inv(w), pham_jacobian(math.radians(alpha), r_w, r_k),
                               rtol=1e-10, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(alpha=st.floats(5.0, 85.0))
def test_pham_torque_conversion_eq20_general_alpha(alpha):
    # Pham eq. (20) with the virtual-torque convention of errata D20; exact up to rounding.
    robot = replace(load_robot("pham-ball-segway"), drive=omni(alpha))
    np.testing.assert_allclose(drives.pham_motor_torque_matrix(robot),
                               pham_eq20(math.radians(alpha)), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("drive", [omni(65.5, 3), omni(45.0, 4), omni(30.0, 5),
                                   MouseBallDrive(azimuths=(0.0, math.pi / 2),
                                                  roller_radius=0.0064),
                                   DirectDrive()],
                         ids=["3 wheels", "4 wheels", "5 wheels", "mouse-ball", "direct"])
def test_power_balance_random(drive):
    # Massless drive: sum_i psi_dot_i tau_i = omega_rel . T, to rounding (1e-12 relative).
    rng = np.random.default_rng(1)
    w = drives.wheel_speed_matrix(drive, 0.2)
    g = drives.ball_torque_matrix(drive, 0.2)
    for _ in range(50):
        omega = rng.normal(size=3)
        tau = rng.normal(size=w.shape[0])
        assert (w @ omega) @ tau == pytest.approx(omega @ (g @ tau), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("n", [3, 4])
def test_torque_round_trip(n):
    # Any ball torque is reachable with >= 3 omniwheels: G pinv(G) T = T (1e-12).
    d = omni(50.0, n)
    torque = np.array([1.0, -2.0, 0.5])
    tau = drives.actuator_torques_from_ball_torque(d, 0.2, torque)
    np.testing.assert_allclose(drives.ball_torque_matrix(d, 0.2) @ tau, torque, atol=1e-12)
    speeds = drives.wheel_speed_matrix(d, 0.2) @ torque
    np.testing.assert_allclose(
        drives.ball_angular_velocity_from_wheel_speeds(d, 0.2, speeds), torque, atol=1e-12)


def test_mouse_ball_torque_ratio():
    # Lotfiani eq. (3) with errata C2: ball torque = (r / r_r) tau = 15.625 tau, none about z.
    robot = load_robot("lotfiani-cmu-ballbot")
    g = drives.ball_torque_matrix(robot.drive, robot.ball.radius)
    np.testing.assert_allclose(np.linalg.norm(g, axis=0), [0.1 / 0.0064] * 2, rtol=1e-12)
    np.testing.assert_allclose(g[2], 0.0, atol=1e-15)


def test_zhou_input_matrix_at_upright():
    # Zhou & Hong B(0) per errata B6 (verified there from the no-slip condition): rows for the
    # body angles are the reaction -T, rows for the ball angles the torque T (x, y components).
    robot = load_robot("zhou-hong-ballbot")
    r, r_r = robot.ball.radius, robot.drive.wheel_radius
    b0 = r / (math.sqrt(2) * r_r) * np.array([
        [1, -0.5, -0.5], [0, math.sqrt(3) / 2, -math.sqrt(3) / 2], [-1, -1, -1],
        [-1, 0.5, 0.5], [0, -math.sqrt(3) / 2, math.sqrt(3) / 2]])
    g = drives.ball_torque_matrix(robot.drive, r)
    np.testing.assert_allclose(np.vstack([-g, g[:2]]), b0, rtol=1e-12, atol=1e-12)


def test_bonci_torque_mapping():
    # Bonci eq. (3)-(5) with errata A1, A2, A5: torque on the ball = -(R_b/R_w) U_bar with
    # U_bar = [C_a(T1 - T2/2 - T3/2), C_a sqrt(3)/2 (T2 - T3), -S_a(T1 + T2 + T3)].
    robot = load_robot("bonci-ballbot")
    a = robot.drive.zenith_angle
    ca, sa = math.cos(a), math.sin(a)
    u_bar = np.array([[ca, -ca / 2, -ca / 2],
                      [0, ca * math.sqrt(3) / 2, -ca * math.sqrt(3) / 2],
                      [-sa, -sa, -sa]])
    k = robot.ball.radius / robot.drive.wheel_radius
    np.testing.assert_allclose(drives.ball_torque_matrix(robot.drive, robot.ball.radius),
                               -k * u_bar, rtol=1e-12, atol=1e-12)
