"""The URDF of a robot: its links' masses and inertias on a joint tree in the derived model's
coordinates (pure text; no URDF library needed to write it).

What URDF can and cannot say
----------------------------
URDF describes a tree of rigid links joined by one-degree-of-freedom joints (plus fixed,
floating and planar ones); it has no contact, no rolling constraint and no ball joint. A
ballbot's two contacts, ball on floor and omniwheels on ball, are exactly what it cannot
express, so the file states the robot in the derived model's own generalised coordinates
(:mod:`ballbot.models.threed`) and says in its comment what a simulator must add:

* ``world`` (fixed frame, z up) -> prismatic ``x`` -> prismatic ``y`` -> ``ball_centre``, a
  massless frame at height r_k that carries the ball centre over the floor: the floor contact
  as the derived model holds it, a ball that never leaves the floor (no vertical motion);
* the ball's rotation: continuous ``ball_roll_x`` (about world x, ``<mimic joint="y"
  multiplier="-1/r_k">``) -> continuous ``ball_roll_y`` (about the turned y, ``<mimic
  joint="x" multiplier="1/r_k">``) -> the ``ball`` link. Rolling without slip and without spin
  about the vertical, omega_ball = [-y_dot / r_k, x_dot / r_k, 0], is non-holonomic: no joint
  tree gives it exactly. The two mimic joints give the ball's rotational kinetic energy
  exactly (two orthogonal hinges, |omega|^2 = y_dot^2 / r_k^2 + x_dot^2 / r_k^2, and the ball's
  inertia is isotropic) but not its orientation, which for a uniform sphere changes nothing
  else. A tool that ignores ``<mimic>`` sees two free hinges that a floor contact would have
  to drive;
* the body's attitude: continuous ``psi`` (yaw, about z) -> ``theta`` (pitch, about y) ->
  ``phi`` (roll, about x) -> the ``body`` link, R = Rz(psi) Ry(theta) Rx(phi) as the package's
  state (:mod:`ballbot.params`); the three intermediate frames are massless. The body frame's
  origin is the ball centre, its centre of mass at height l on its z axis;
* the drive: wheel (or roller) i is a link on a continuous joint ``wheel_i`` (``roller_i``)
  of the body, at the wheel's centre P_i + r_w n_i (P_i the contact point, n_i the outward
  normal of the ball there), about the axle u_i x n_i, so that a positive joint rate is a
  positive actuator speed of :func:`ballbot.drives.wheel_speed_matrix` (the rim drives the
  ball's surface along u_i). The omniwheel-ball contact (its rollers, r_w psi_dot_i =
  (omega_rel x P_i) . u_i) is not expressed: a simulator must add it as a constraint or a
  contact; the joint is free in the file. A direct drive has no wheel links.

Masses and inertias are the robot file's: the ball (m_k, I_k isotropic), the body (m_a, its
tensor about its centre of mass, products included), each wheel (``drive.wheel_mass``, its
axle inertia I_a; the robot file gives no transverse inertia, so a thin disc's, I_a / 2, is
assumed). The robot file counts the wheels' mass and locked inertia within the body's
(``wheel_mass`` is informational, :class:`ballbot.params.OmniwheelDrive`), and the derived model
adds only the wheels' spin relative to the body: a tool that sums the links counts the
wheels' mass (zero in most built-in robots) twice. Friction (:class:`ballbot.params.Friction`),
the motor and the sensors are not in the file.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

from ballbot.drives import contact_geometry
from ballbot.params import DirectDrive, MouseBallDrive, RobotParams

BALL_JOINTS = ("ball_roll_x", "ball_roll_y")
"""The two mimic joints of the ball's rotation, in tree order."""

ATTITUDE_JOINTS = ("psi", "theta", "phi")
"""The body's attitude joints, in tree order (yaw, pitch, roll)."""

POSITION_LIMIT_M = 1000.0
"""Stands for an unbounded travel on the prismatic ``x`` and ``y`` (URDF requires a limit)."""


def _num(v: float) -> str:
    return repr(float(v))


def _vec(v: np.ndarray) -> str:
    return " ".join(_num(c) for c in v)


def _inertial(mass: float, com: np.ndarray, tensor: np.ndarray, indent: str) -> str:
    t = tensor
    return (f'{indent}<inertial>\n'
            f'{indent}  <origin xyz="{_vec(com)}" rpy="0 0 0"/>\n'
            f'{indent}  <mass value="{_num(mass)}"/>\n'
            f'{indent}  <inertia ixx="{_num(t[0, 0])}" ixy="{_num(t[0, 1])}" '
            f'ixz="{_num(t[0, 2])}" iyy="{_num(t[1, 1])}" iyz="{_num(t[1, 2])}" '
            f'izz="{_num(t[2, 2])}"/>\n'
            f'{indent}</inertial>')


def _joint(name: str, kind: str, parent: str, child: str, axis: str, xyz: str = "0 0 0",
           extra: str = "") -> str:
    return (f'  <joint name="{name}" type="{kind}">\n'
            f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
            f'    <origin xyz="{xyz}" rpy="0 0 0"/>\n    <axis xyz="{axis}"/>\n{extra}'
            f'  </joint>')


def drive_links(robot: RobotParams) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The wheels (or rollers) of the URDF: name, centre and unit axle, body axes.

    Returns
    -------
    list of (str, ndarray (3,), ndarray (3,))
        ``wheel_i`` or ``roller_i`` (i from 1), the centre P_i + r_a n_i [m] and the axle
        u_i x n_i; empty for a direct drive.
    """
    drive = robot.drive
    if isinstance(drive, DirectDrive):
        return []
    points, directions = contact_geometry(drive, robot.ball.radius)
    kind = "roller" if isinstance(drive, MouseBallDrive) else "wheel"
    out = []
    for i, (p, u) in enumerate(zip(points, directions, strict=True)):
        n = p / np.linalg.norm(p)
        out.append((f"{kind}_{i + 1}", p + drive.actuator_radius * n, np.cross(u, n)))
    return out


def wheel_tensor(robot: RobotParams, axle: np.ndarray) -> np.ndarray:
    """A wheel's inertia tensor about its centre, body axes: I_a along the axle, I_a / 2 across
    (a thin disc: the robot file gives the axle inertia only) [kg m^2]."""
    ia = robot.drive.actuator_inertia
    a = np.outer(axle, axle)
    return ia * a + 0.5 * ia * (np.eye(3) - a)


def urdf(robot: RobotParams) -> str:
    """URDF text of ``robot``: ball, body and wheels with their masses and inertias.

    See the module docstring for the joint tree and what URDF cannot express (the floor's
    rolling contact and the omniwheels' contact with the ball).

    Parameters
    ----------
    robot : RobotParams
        Any robot (friction, motor and sensors are not written).

    Returns
    -------
    str
        The URDF document (SI units: m, kg, kg m^2, rad).
    """
    ball, body = robot.ball, robot.body
    r = ball.radius
    wheel_mass = float(getattr(robot.drive, "wheel_mass", 0.0))
    zero = np.zeros(3)
    links = [
        '  <link name="world"/>', '  <link name="ball_x"/>', '  <link name="ball_centre"/>',
        '  <link name="ball_roll_x_link"/>',
        '  <link name="ball">\n'
        + _inertial(ball.mass, zero, ball.inertia * np.eye(3), "    ") + "\n"
        f'    <visual><geometry><sphere radius="{_num(r)}"/></geometry></visual>\n'
        f'    <collision><geometry><sphere radius="{_num(r)}"/></geometry></collision>\n'
        '  </link>',
        '  <link name="psi_link"/>', '  <link name="theta_link"/>',
        '  <link name="body">\n'
        + _inertial(body.mass, np.array([0.0, 0.0, body.com_height]), body.inertia_tensor,
                    "    ") + "\n  </link>",
    ]
    span = f'    <limit lower="{_num(-POSITION_LIMIT_M)}" upper="{_num(POSITION_LIMIT_M)}" ' \
           'effort="0" velocity="1000.0"/>\n'
    joints = [
        _joint("x", "prismatic", "world", "ball_x", "1 0 0", f"0 0 {_num(r)}", span),
        _joint("y", "prismatic", "ball_x", "ball_centre", "0 1 0", extra=span),
        _joint(BALL_JOINTS[0], "continuous", "ball_centre", "ball_roll_x_link", "1 0 0",
               extra=f'    <mimic joint="y" multiplier="{_num(-1.0 / r)}" offset="0"/>\n'),
        _joint(BALL_JOINTS[1], "continuous", "ball_roll_x_link", "ball", "0 1 0",
               extra=f'    <mimic joint="x" multiplier="{_num(1.0 / r)}" offset="0"/>\n'),
        _joint("psi", "continuous", "ball_centre", "psi_link", "0 0 1"),
        _joint("theta", "continuous", "psi_link", "theta_link", "0 1 0"),
        _joint("phi", "continuous", "theta_link", "body", "1 0 0"),
    ]
    for name, centre, axle in drive_links(robot):
        links.append(f'  <link name="{name}">\n'
                     + _inertial(wheel_mass, zero, wheel_tensor(robot, axle), "    ")
                     + "\n  </link>")
        joints.append(_joint(name, "continuous", "body", name, _vec(axle), _vec(centre)))
    drive_note = ("no wheel links (a direct drive)" if isinstance(robot.drive, DirectDrive)
                  else "wheel or roller i on the continuous joint of its name, at its centre, "
                       "about its axle u_i x n_i (positive rate = positive actuator speed)")
    name = quoteattr(robot.name)
    comment = f"""<!-- ballbot robot {robot.name.replace("--", "- -")} (ballbot.modelexport.urdf,
     docs/model-export.md). SI units: m, kg, kg m^2, rad. World z up.
     Joint tree in the derived model's coordinates: world -> x, y (prismatic; the ball centre
     at height r_k = {_num(r)} m, never leaving the floor) -> ball_roll_x, ball_roll_y (the
     ball's rotation, mimic of y and x with multipliers -1/r_k and 1/r_k: rolling without
     slip or spin, whose kinetic energy they give exactly, is non-holonomic and has no exact
     URDF form) and psi, theta, phi (the body attitude R = Rz(psi) Ry(theta) Rx(phi)); then
     {drive_note}.
     NOT expressible in URDF, to be added by a simulator: the ball-floor rolling contact (here
     the prismatic joints and the mimics) and the omniwheel-ball contact (the wheel joints are
     free here; in the derived model wheel speeds = W omega_rel, ballbot.drives).
     Masses and inertias are the robot file's; the body's include the wheels' mass and locked
     inertia (drive.wheel_mass is informational), wheel transverse inertia = axle / 2 (thin
     disc, assumed). Friction, motor and sensors are not in this file. -->"""
    return ('<?xml version="1.0"?>\n' + comment + f"\n<robot name={name}>\n"
            + "\n".join(links) + "\n" + "\n".join(joints) + "\n</robot>\n")
