"""The MuJoCo cross-check: an equivalent MuJoCo model of the 3D ballbot, stepped from Python.

Three things, all for comparing the package's derived 3D model (:mod:`ballbot.models.threed`)
with an independent physics engine:

* :func:`mjcf`: the MJCF text of a MuJoCo model of a robot (pure text; no MuJoCo needed);
* :func:`state_from_mujoco` and :func:`mujoco_from_state`: MuJoCo's ``qpos``/``qvel`` to the
  package's 10-element state and back (pure NumPy);
* :class:`MujocoBallbot` (the compiled model with those maps) and :func:`simulate_mujoco`
  (MuJoCo stepped from Python under one of the package's controllers, by default the compiled
  controller sample of the fast path), which need ``mujoco`` (``pip install
  "ballbot[crosscheck]"``; without it they raise :class:`MujocoUnavailable`).

The MuJoCo model
----------------
A sphere (the ball: mass m_k, isotropic inertia I_k) on a free joint, resting on a plane; the
body (mass m_a, inertia tensor J about its centre of mass at height l on body z) is its child on
a ball joint at the ball centre. Gravity is -g along world z. Why this tree: a ball joint's
velocity is the child's angular velocity relative to its parent in the child's frame, here the
body's angular velocity relative to the ball in body axes, -omega_rel; so

* the drive torque T = W^T tau on the ball (body axes, :mod:`ballbot.drives`) is a generalised
  force on that joint, ``qfrc_applied[ball joint] = -T`` (MuJoCo applies a joint's generalised
  force to the child, the body, and its reaction to the parent, the ball: -T on the body, +T
  on the ball, as in the derived model);
* the wheels' kinetic energy 1/2 omega_rel^T K omega_rel, K = I_a W^T W, is the joint's
  *armature* when K is diagonal in the joint's axes: MuJoCo adds a dof's armature to the
  diagonal of the mass matrix, which is the derived model's rotor term (each wheel a scalar
  inertia about its axle driven at W omega_rel relative to the body; the wheels' gyroscopic
  coupling with the body's rotation is neglected in both). K is symmetric, so its eigenvectors
  V are an orthonormal frame in which it is diagonal: the MuJoCo body frame is turned by V
  (``quat`` of the body) when K is not already diagonal, its inertia, centre of mass and the
  applied torque are written in that frame, and :func:`state_from_mujoco` turns it back. For
  Pham's symmetric three-wheel drive K = diag(a, a, b) and V = I.

Where it is equivalent (to the integration error of each) and where it is not:

* Rolling without slip and no spin of the ball about the vertical are exact constraints in the
  derived model (5 DOF); in MuJoCo they are a soft frictional contact (``condim=4``: sliding
  and torsional friction, no rolling friction, elliptic cone, large coefficients so that the
  cone is never left in a balancing run). The contact is a stiff spring-damper along the
  normal and a stiff damper along the tangents (``solref`` time constant ``contact_timeconst``,
  5 ms by default, and ``solimp`` 0.99-0.999, on both geoms since MuJoCo mixes them): the ball
  sinks by ~3.4 um under the robot's weight (so it rolls on a radius smaller by ~1e-5
  relative), and it creeps a little where the derived model holds it exactly. This is the
  dominant difference at 1 ms RK4; it grows with ``contact_timeconst`` (x 6 at 20 ms).
  :class:`MujocoBallbot` starts the ball at its static depth (measured once, at rest), not
  touching at zero depth, which would let it drop into the ground until the contact carries
  the weight, a transient of a few ms that the derived model does not have (it would make the
  open-loop rate differences ~20 x larger).
* No friction laws. The derived model's viscous plus tanh-smoothed Coulomb friction at both
  contacts (:class:`ballbot.params.Friction`) has no term here: :func:`mjcf` accepts only
  frictionless robots (Pham's as published).
* The ball's orientation is integrated (a quaternion) though the derived model never needs it
  (isotropic ball); its spin about the vertical is free up to torsional friction.
* MuJoCo checks that an inertia is physical (positive definite, triangle inequality); the
  derived model takes any tensor.
* Integration: MuJoCo's fixed-step RK4 (``integrator``) at ``timestep`` on the contact-
  constrained system; the package's RK4 or RK45 on the ODE. Both hold the torque between
  control samples (zero-order hold).

Observed agreement (``tests/test_crosscheck_mujoco.py``, Pham's robot, 1 ms RK4 on both sides,
mujoco 4.0.1): 0.5 s of open-loop fall from 2 deg roll and pitch, within 1.5e-7 m, 3.1e-7 rad
and 1.5e-6 rad/s of the derived model; 0.5 s under constant wheel torques from a moving, yawed
state (also with an asymmetric drive, V != I), 3.5e-7 m, 6.4e-7 rad, 2.2e-6 rad/s; 3 s (and
10 s) of closed loop under Pham's double-loop controller from 2 deg, 4.5e-7 m, 4.2e-7 rad,
4.9e-6 rad/s, torques within 2.6e-4 N m (of 11 N m): relative differences of ~1e-5. With
MuJoCo's default semi-implicit Euler at 1 ms the closed loop differs by 1.5e-4 m, 6e-5 rad
and 3e-4 rad/s (its integration error).

Conventions (verified in the tests, not assumed): the body attitude R = Rz(psi) Ry(theta)
Rx(phi) is MuJoCo's ``mju_euler2Quat(q, [phi, theta, psi], "XYZ")`` (upper case: extrinsic
rotations about world X, then Y, then Z); quaternions are (w, x, y, z); a free joint's
``qvel`` is the linear velocity in world axes then the angular velocity in the body's own axes;
a ball joint's ``qvel`` is in the child body's axes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ballbot.drives import wheel_speed_matrix
from ballbot.errors import BallbotInputError
from ballbot.params import RobotParams

if TYPE_CHECKING:
    from ballbot.simulation.result import SimResult

INSTALL_HINT = 'the MuJoCo cross-check needs mujoco: pip install "ballbot[crosscheck]"'

BALL_JOINT = "tilt"
"""Name of the ball joint between ball and body in the MJCF model."""

ARMATURE_NUMERIC = "ballbot_tilt_armature"
"""Name of the MJCF ``<numeric>`` holding the ball joint's per-dof armature (see :func:`mjcf`)."""

_DIAGONAL_REL = 1e-12  # off-diagonal K below this (relative to its largest entry) is zero


class MujocoUnavailable(BallbotInputError, ImportError):
    """``mujoco`` is not installed; the message (one line) says how to install it."""


def require_mujoco() -> ModuleType:
    """Import ``mujoco``, or raise :class:`MujocoUnavailable` with the install command."""
    try:
        import mujoco
    except ImportError:
        raise MujocoUnavailable(INSTALL_HINT) from None
    return mujoco


# --------------------------------------------------------------------------- rotations
def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def attitude_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """R = Rz(psi) Ry(theta) Rx(phi), body to world, shape (3, 3)."""
    return _rot_z(psi) @ _rot_y(theta) @ _rot_x(phi)


def quat_to_matrix(q: Sequence[float] | np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z), MuJoCo's order, shape (3, 3)."""
    w, x, y, z = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix, shape (4,).

    Shepperd's method: the largest of the four squared components is taken from the trace, the
    others from off-diagonal sums, so no division by a small number occurs.
    """
    r = np.asarray(r, dtype=float)
    t = (r[0, 0] + r[1, 1] + r[2, 2], r[0, 0], r[1, 1], r[2, 2])
    k = int(np.argmax(t))
    if k == 0:
        w = 0.5 * math.sqrt(max(0.0, 1.0 + t[0]))
        q = [w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w),
             (r[1, 0] - r[0, 1]) / (4 * w)]
    elif k == 1:
        x = 0.5 * math.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2]))
        q = [(r[2, 1] - r[1, 2]) / (4 * x), x, (r[0, 1] + r[1, 0]) / (4 * x),
             (r[0, 2] + r[2, 0]) / (4 * x)]
    elif k == 2:
        y = 0.5 * math.sqrt(max(0.0, 1.0 - r[0, 0] + r[1, 1] - r[2, 2]))
        q = [(r[0, 2] - r[2, 0]) / (4 * y), (r[0, 1] + r[1, 0]) / (4 * y), y,
             (r[1, 2] + r[2, 1]) / (4 * y)]
    else:
        z = 0.5 * math.sqrt(max(0.0, 1.0 - r[0, 0] - r[1, 1] + r[2, 2]))
        q = [(r[1, 0] - r[0, 1]) / (4 * z), (r[0, 2] + r[2, 0]) / (4 * z),
             (r[1, 2] + r[2, 1]) / (4 * z), z]
    q_arr = np.array(q)
    q_arr /= np.linalg.norm(q_arr)
    return -q_arr if q_arr[0] < 0.0 else q_arr


def _euler_rate_matrix(theta: float, psi: float) -> np.ndarray:
    """E with omega_world = E [phi_dot, theta_dot, psi_dot] for R = Rz(psi) Ry(theta) Rx(phi).

    omega = psi_dot z + theta_dot Rz(psi) y + phi_dot Rz(psi) Ry(theta) x.
    """
    ct, st, cp, sp = math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    return np.array([[ct * cp, -sp, 0.0], [ct * sp, cp, 0.0], [-st, 0.0, 1.0]])


# --------------------------------------------------------------------------- the model
def wheel_inertia(robot: RobotParams) -> np.ndarray:
    """K = I_a W^T W, the wheels' inertia seen by omega_rel (body axes), shape (3, 3) [kg m^2]."""
    w = wheel_speed_matrix(robot.drive, robot.ball.radius)
    return robot.drive.actuator_inertia * (w.T @ w)


def armature_frame(robot: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """The ball joint's armature and the frame in which K is diagonal.

    Returns
    -------
    armature : ndarray, shape (3,)
        Per-dof armature of the ball joint [kg m^2]: the diagonal of K, or its eigenvalues.
    frame : ndarray, shape (3, 3)
        V, a rotation whose columns are the joint axes in body axes (K = V diag(armature) V^T):
        the identity when K is diagonal.
    """
    k = wheel_inertia(robot)
    scale = float(np.max(np.abs(k)))
    off = k - np.diag(np.diag(k))
    if scale == 0.0 or float(np.max(np.abs(off))) <= _DIAGONAL_REL * scale:
        return np.diag(k).copy(), np.eye(3)
    values, vectors = np.linalg.eigh(k)
    if np.linalg.det(vectors) < 0.0:  # a rotation, not a reflection
        vectors[:, 2] = -vectors[:, 2]
    return np.clip(values, 0.0, None), vectors


def _check_frictionless(robot: RobotParams) -> None:
    if not robot.friction.is_frictionless:
        raise BallbotInputError(
            f"robot '{robot.name}' has friction: the MuJoCo model has no friction laws and "
            "models the frictionless robot only (set every friction coefficient to 0)"
        )


def _num(v: float) -> str:
    return repr(float(v))


def mjcf(
    robot: RobotParams,
    *,
    timestep: float = 1e-3,
    integrator: str = "RK4",
    contact_timeconst: float = 5e-3,
    sliding_friction: float = 2.0,
    torsional_friction: float = 1.0,
) -> str:
    """MJCF text of the MuJoCo model equivalent to the derived 3D model of ``robot``.

    See the module docstring for the model and where it is (not) equivalent.

    Parameters
    ----------
    robot : RobotParams
        A frictionless robot.
    timestep : float
        MuJoCo's integration step [s].
    integrator : {"RK4", "Euler", "implicit", "implicitfast"}
        MuJoCo's integrator.
    contact_timeconst : float
        Time constant of the ball-ground contact (``solref``, critically damped) [s]; MuJoCo
        needs at least two steps. Smaller is stiffer: less sinking and creep.
    sliding_friction : float
        Friction coefficient against slip (dimensionless); large, as no slip is intended.
    torsional_friction : float
        Torsional friction coefficient [m] (largest spin torque per newton of normal force);
        large, as no spin about the vertical is intended.

    Returns
    -------
    str
        The MJCF document. The ball joint's armature, which MJCF can only give as one number
        per joint, is in the ``<numeric name="ballbot_tilt_armature">`` element (three values,
        one per dof); :class:`MujocoBallbot` applies it after compiling. A model compiled from
        the text by other means lacks the wheels' inertia unless it does the same.

    Raises
    ------
    BallbotInputError
        If the robot has friction, or a setting is out of range.
    """
    _check_frictionless(robot)
    if not (math.isfinite(timestep) and timestep > 0.0):
        raise BallbotInputError(f"timestep must be finite and > 0 [s], got {timestep!r}")
    if integrator not in ("RK4", "Euler", "implicit", "implicitfast"):
        raise BallbotInputError(
            f"integrator must be one of RK4, Euler, implicit, implicitfast, not {integrator!r}")
    if not contact_timeconst >= 2.0 * timestep:
        raise BallbotInputError(
            f"contact_timeconst must be >= 2 timesteps ({2 * timestep:g} s), "
            f"got {contact_timeconst!r}")
    for name, value in (("sliding_friction", sliding_friction),
                        ("torsional_friction", torsional_friction)):
        if not (math.isfinite(value) and value > 0.0):
            raise BallbotInputError(f"{name} must be finite and > 0, got {value!r}")
    armature, frame = armature_frame(robot)
    ball, body = robot.ball, robot.body
    # The body's inertia and centre of mass in the joint frame V (the identity in general).
    j = frame.T @ body.inertia_tensor @ frame
    com = frame.T @ np.array([0.0, 0.0, body.com_height])
    body_quat = "" if np.array_equal(frame, np.eye(3)) else (
        ' quat="' + " ".join(_num(v) for v in matrix_to_quat(frame)) + '"')
    friction = f"{_num(sliding_friction)} {_num(torsional_friction)} 0"
    # MuJoCo's order: Ixx Iyy Izz Ixy Ixz Iyz, entries of the tensor (Body.inertia_tensor)
    full_inertia = " ".join(_num(j[a, b]) for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2),
                                                         (1, 2)))
    return f"""<mujoco model="ballbot {robot.name}">
  <!-- Equivalent of ballbot.models.threed for robot '{robot.name}': see ballbot.crosscheck.
       The ball joint's per-dof armature (the wheels' inertia) is the numeric
       '{ARMATURE_NUMERIC}'. -->
  <option timestep="{_num(timestep)}" integrator="{integrator}"
          gravity="0 0 {_num(-robot.gravity)}" cone="elliptic"/>
  <custom>
    <numeric name="{ARMATURE_NUMERIC}" data="{' '.join(_num(a) for a in armature)}"/>
  </custom>
  <default>
    <!-- On both geoms: MuJoCo mixes the two geoms' solref and solimp of a contact -->
    <geom condim="4" friction="{friction}" solref="{_num(contact_timeconst)} 1"
          solimp="0.99 0.999 0.001"/>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1"/>
    <body name="ball" pos="0 0 {_num(ball.radius)}">
      <freejoint name="ball"/>
      <inertial pos="0 0 0" mass="{_num(ball.mass)}"
                diaginertia="{_num(ball.inertia)} {_num(ball.inertia)} {_num(ball.inertia)}"/>
      <geom name="ball" type="sphere" size="{_num(ball.radius)}"/>
      <body name="body"{body_quat}>
        <joint name="{BALL_JOINT}" type="ball"/>
        <inertial pos="{' '.join(_num(v) for v in com)}" mass="{_num(body.mass)}"
                  fullinertia="{full_inertia}"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


# --------------------------------------------------------------------------- state maps
def state_from_mujoco(
    qpos: np.ndarray, qvel: np.ndarray, frame: np.ndarray | None = None
) -> np.ndarray:
    """The package's state from MuJoCo's ``qpos`` (11) and ``qvel`` (9) of :func:`mjcf`.

    Parameters
    ----------
    qpos : ndarray, shape (11,)
        Ball centre (3), ball quaternion (4), ball joint quaternion (4).
    qvel : ndarray, shape (9,)
        Ball centre velocity (world axes), ball angular velocity (ball axes), body angular
        velocity relative to the ball (joint axes).
    frame : ndarray, shape (3, 3), optional
        V of :func:`armature_frame` (identity by default).

    Returns
    -------
    ndarray, shape (10,)
        [x, y, phi, theta, psi, x_dot, y_dot, phi_dot, theta_dot, psi_dot]; theta in
        [-pi/2, pi/2], phi and psi in (-pi, pi].
    """
    v = np.eye(3) if frame is None else np.asarray(frame, dtype=float)
    r_ball = quat_to_matrix(qpos[3:7])
    r_joint = r_ball @ v @ quat_to_matrix(qpos[7:11])  # the joint frame in world axes
    r = r_joint @ v.T                                   # the body frame in world axes
    theta = -math.asin(max(-1.0, min(1.0, r[2, 0])))
    phi = math.atan2(r[2, 1], r[2, 2])
    psi = math.atan2(r[1, 0], r[0, 0])
    wx, wy, wz = r_ball @ np.asarray(qvel[3:6]) + r_joint @ np.asarray(qvel[6:9])
    # omega = E [phi_dot, theta_dot, psi_dot] (_euler_rate_matrix) solved by hand: E is
    # triangular up to a rotation about z, and this runs once per controller sample.
    cp, sp = math.cos(psi), math.sin(psi)
    phi_dot = (cp * wx + sp * wy) / math.cos(theta)
    theta_dot = -sp * wx + cp * wy
    psi_dot = wz + math.sin(theta) * phi_dot
    return np.array([qpos[0], qpos[1], phi, theta, psi, qvel[0], qvel[1], phi_dot, theta_dot,
                     psi_dot])


def mujoco_from_state(
    x: np.ndarray, radius: float, frame: np.ndarray | None = None, depth: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's ``qpos`` and ``qvel`` of :func:`mjcf` for one of the package's states.

    The ball centre is put at height ``radius - depth``, with the ball's orientation the
    identity and its angular velocity that of rolling without slip or spin,
    [-y_dot / r, x_dot / r, 0] (world axes), as in the derived model.

    Parameters
    ----------
    x : ndarray, shape (10,)
    radius : float
        Ball radius [m].
    frame : ndarray, shape (3, 3), optional
        V of :func:`armature_frame` (identity by default).
    depth : float
        How far the ball is sunk into the ground [m] (:attr:`MujocoBallbot.contact_depth`).

    Returns
    -------
    qpos : ndarray, shape (11,)
    qvel : ndarray, shape (9,)
    """
    x = np.asarray(x, dtype=float)
    v = np.eye(3) if frame is None else np.asarray(frame, dtype=float)
    r = attitude_matrix(x[2], x[3], x[4])
    qpos = np.zeros(11)
    qpos[0:3] = (x[0], x[1], radius - depth)
    qpos[3] = 1.0
    qpos[7:11] = matrix_to_quat(v.T @ r @ v)  # ball orientation I: joint = V^T R V
    omega_ball = np.array([-x[6] / radius, x[5] / radius, 0.0])
    omega_body = _euler_rate_matrix(x[3], x[4]) @ x[7:10]
    qvel = np.zeros(9)
    qvel[0:2] = x[5:7]
    qvel[3:6] = omega_ball
    qvel[6:9] = (r @ v).T @ (omega_body - omega_ball)
    return qpos, qvel


# --------------------------------------------------------------------------- compiled model
class MujocoBallbot:
    """The MuJoCo model of a robot (:func:`mjcf`), compiled, with the state maps.

    Parameters
    ----------
    robot : RobotParams, str or Path
        A frictionless robot (a loaded robot, a built-in name or a robot file).
    **settings
        Passed to :func:`mjcf` (``timestep``, ``integrator``, ``contact_timeconst``, ...).

    Attributes
    ----------
    robot : RobotParams
    xml : str
        The MJCF text.
    model, data : mujoco.MjModel, mujoco.MjData
    frame : ndarray, shape (3, 3)
        V of :func:`armature_frame`.
    wheel_speed_matrix : ndarray, shape (n_actuators, 3)
        W of :func:`ballbot.drives.wheel_speed_matrix`.
    contact_depth : float
        How far the ball sinks into the ground under the robot's weight at rest [m] (3.4 um
        for Pham's robot with the default contact), measured once; :meth:`reset` starts the
        ball there.

    Raises
    ------
    MujocoUnavailable
        Without ``mujoco``.
    BallbotInputError
        If the robot has friction or MuJoCo rejects the model (e.g. a non-physical inertia).
    """

    def __init__(self, robot: Any, **settings: Any) -> None:
        from ballbot.robotfile import load_robot

        mujoco = require_mujoco()
        self._mj = mujoco
        self.robot: RobotParams = load_robot(robot)
        self.xml = mjcf(self.robot, **settings)
        try:
            self.model = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise BallbotInputError(
                f"MuJoCo rejected the model of robot '{self.robot.name}': {first}") from None
        joint = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, BALL_JOINT)
        self._dof = int(self.model.jnt_dofadr[joint])
        numeric = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_NUMERIC, ARMATURE_NUMERIC)
        adr = int(self.model.numeric_adr[numeric])
        self.model.dof_armature[self._dof:self._dof + 3] = self.model.numeric_data[adr:adr + 3]
        _, self.frame = armature_frame(self.robot)
        self.wheel_speed_matrix = wheel_speed_matrix(self.robot.drive, self.robot.ball.radius)
        self._wt = np.ascontiguousarray(self.wheel_speed_matrix.T)
        self._torque_to_qfrc = -self.frame.T  # joint axes; -T on the child (the body)
        self.data = mujoco.MjData(self.model)
        self.contact_depth = self._static_depth()

    def _static_depth(self) -> float:
        # Started at zero depth, the ball drops into the soft contact until it carries the
        # weight, a transient of a few contact time constants that the derived model lacks.
        # The depth under the robot's weight at rest, once settled (critically damped: 40
        # time constants are ample), is where reset() puts the ball instead.
        mj = self._mj
        mj.mj_resetData(self.model, self.data)
        self.data.qpos[:], self.data.qvel[:] = mujoco_from_state(
            np.zeros(10), self.robot.ball.radius, self.frame)
        tc = float(self.model.geom_solref[
            mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_GEOM, "ball"), 0])
        mj.mj_step(self.model, self.data, math.ceil(40.0 * tc / self.timestep))
        depth = self.robot.ball.radius - float(self.data.qpos[2])
        mj.mj_resetData(self.model, self.data)
        return depth

    @property
    def timestep(self) -> float:
        """MuJoCo's step [s]."""
        return float(self.model.opt.timestep)

    def reset(self, x0: np.ndarray) -> None:
        """Reset the simulation to the package's state ``x0`` (shape (10,)), no torque."""
        mj = self._mj
        mj.mj_resetData(self.model, self.data)
        qpos, qvel = mujoco_from_state(x0, self.robot.ball.radius, self.frame,
                                       self.contact_depth)
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mj.mj_forward(self.model, self.data)

    def state(self) -> np.ndarray:
        """The package's state now, shape (10,)."""
        return state_from_mujoco(self.data.qpos, self.data.qvel, self.frame)

    def set_ball_torque(self, torque: np.ndarray) -> None:
        """Hold the drive torque on the ball, body axes [N m], until changed."""
        self.data.qfrc_applied[self._dof:self._dof + 3] = self._torque_to_qfrc @ torque

    def set_actuator_torques(self, tau: np.ndarray) -> None:
        """Hold the actuator torques [N m] (T = W^T tau on the ball) until changed."""
        self.set_ball_torque(self._wt @ np.asarray(tau, dtype=float))

    def step(self, n: int = 1) -> None:
        """Advance ``n`` MuJoCo steps."""
        self._mj.mj_step(self.model, self.data, n)

    @property
    def unstable(self) -> bool:
        """Whether MuJoCo reported a bad acceleration (it then resets the state itself)."""
        return bool(self.data.warning[self._mj.mjtWarning.mjWARN_BADQACC].number > 0)


# --------------------------------------------------------------------------- closed loop
@dataclass
class _Loop:
    """One controller sample: ``step(t, y, r) -> (u_cmd, u)``."""

    step: Any
    name: str


def _compiled_loop(form: Any, options: Any) -> _Loop:
    """The controller sample of the compiled loop: the law printed into its kernel module.

    ``form``: a linear form or a Lotfiani form (:func:`ballbot.fastsim.batch.fast_controller`).
    """
    from ballbot.fastsim.batch import controller_law
    from ballbot.fastsim.compiled import law_records, load_kernel

    law, params, definition = controller_law(form)
    kernel = load_kernel(options, law)
    u = np.zeros(definition.n_u)
    # One sample on scratch records now, so that the JIT compile (or the load of numba's
    # cache) is not timed as part of the first sample.
    scratch = law_records(kernel, law, [params])
    kernel.law_reset(scratch.params, scratch.state, 0)
    kernel.law_step(scratch.params, scratch.state, scratch.work, np.zeros(definition.n_y),
                    np.zeros(definition.n_r), u.copy(), scratch.signals, 0)
    rec = law_records(kernel, law, [params])
    kernel.law_reset(rec.params, rec.state, 0)

    def step(t: float, y: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        kernel.law_step(rec.params, rec.state, rec.work, y, r, u, rec.signals, 0)
        return u.copy(), u.copy()

    return _Loop(step, f"{form.name} (compiled)")


def _python_loop(controller: Any) -> _Loop:
    from ballbot.controllers.base import ReferenceSample

    controller.reset()

    def step(t: float, y: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ref = ReferenceSample(position=(r[0], r[1]), velocity=(r[2], r[3]), yaw=r[4],
                              yaw_rate=r[5])
        u = np.asarray(controller.step(t, y.copy(), ref), dtype=float)
        return u, u.copy()

    return _Loop(step, str(getattr(controller, "name", type(controller).__name__)))


def simulate_mujoco(
    robot: Any,
    controller: Any,
    *,
    x0: np.ndarray | Sequence[float],
    t_final: float,
    reference: Any = None,
    torque_limit: float | None = None,
    fall_tilt: float | None = math.radians(30),
    compiled: bool | None = None,
    sim: MujocoBallbot | None = None,
    **settings: Any,
) -> SimResult:
    """MuJoCo's model of the robot stepped from Python under one of the package's controllers.

    The controller runs every ``controller.dt`` (a whole number of MuJoCo steps) on the state
    read from MuJoCo (:func:`state_from_mujoco`, exact, no sensor model); its torques are held
    until the next sample, as in :func:`ballbot.simulation.simulate`.

    Parameters
    ----------
    robot : RobotParams, str or Path
        A frictionless robot.
    controller : controller
        A controller of the package (``step(t, x, reference)`` and ``dt``).
    x0 : array_like, shape (10,)
        Initial state.
    t_final : float
        End time [s]; rounded to a whole number of MuJoCo steps.
    reference : Reference, optional
        Sampled at the controller instants (default: hold the origin).
    torque_limit : float, optional
        Actuator saturation [N m] after the controller's own limit.
    fall_tilt : float or None
        Tilt that stops the run as fallen [rad], checked at the controller samples.
    compiled : bool, optional
        Run the controller sample in the fast path's compiled code (the law printed into the
        kernel module; needs numba and a controller the compiled loop runs,
        :func:`ballbot.fastsim.batch.fast_controller`): True, False (the controller's Python
        ``step``), or None (compiled when possible).
    sim : MujocoBallbot, optional
        A compiled model to reuse (``settings`` are then ignored); built otherwise.
    **settings
        Passed to :func:`mjcf`.

    Returns
    -------
    SimResult
        Rows at every controller sample and at the end, as the package's simulators; the
        settings hold ``engine = "mujoco"``, MuJoCo's version and ``wall_s``, the wall time of
        the stepping loop alone.
    """
    from ballbot.controllers.base import reference_vector
    from ballbot.models.states import STATE, actuator_signals
    from ballbot.params import DirectDrive
    from ballbot.simulation import Hold, SimResult

    sim = MujocoBallbot(robot, **settings) if sim is None else sim
    robot = sim.robot
    reference = Hold() if reference is None else reference
    h = sim.timestep
    dt = float(controller.dt)
    per_sample = round(dt / h)
    if per_sample < 1 or abs(per_sample * h - dt) > 1e-9 * dt:
        raise BallbotInputError(
            f"the controller's sample time {dt:g} s must be a whole number of MuJoCo steps "
            f"({h:g} s)")
    n_steps = round(t_final / h)
    if n_steps < 1:
        raise BallbotInputError(f"t_final must be at least one MuJoCo step ({h:g} s), "
                                f"got {t_final!r}")
    loop = _controller_loop(controller, compiled)
    limit = math.inf if torque_limit is None else float(torque_limit)
    cos_fall = -2.0 if fall_tilt is None else math.cos(fall_tilt)

    times, states, inputs, commanded, refs = [], [], [], [], []
    status, reason = "ok", "reached t_final"
    sim.reset(np.asarray(x0, dtype=float))
    u = np.zeros(sim.wheel_speed_matrix.shape[0])
    t0 = time.perf_counter()
    k = 0
    while k < n_steps:
        t = len(times) * dt  # t_k = k dt, the grid of ballbot.simulation.simulate
        y = sim.state()
        r = reference_vector(reference.sample(t))
        u_cmd, u = loop.step(t, y, r)
        u = np.clip(u, -limit, limit)
        times.append(t)
        states.append(y)
        commanded.append(u_cmd)
        inputs.append(u)
        refs.append(r)
        if math.cos(y[2]) * math.cos(y[3]) < cos_fall:
            status, reason = "fell", f"tilt beyond {math.degrees(fall_tilt):g} deg at t = {t:g} s"
            break
        if not np.all(np.isfinite(u_cmd)):
            status, reason = "failed", f"controller returned non-finite torques at t = {t:g} s"
            break
        sim.set_actuator_torques(u)
        n = min(per_sample, n_steps - k)
        sim.step(n)
        k += n
        if sim.unstable:
            status, reason = "diverged", f"MuJoCo reported an unstable step before t = {k * h:g} s"
            break
    wall = time.perf_counter() - t0
    if status == "ok":
        times.append(n_steps * h)
        states.append(sim.state())
        commanded.append(commanded[-1])
        inputs.append(inputs[-1])
        refs.append(reference_vector(reference.sample(n_steps * h)))
    inputs_sig = actuator_signals(len(u), direct=isinstance(robot.drive, DirectDrive))
    mj = sim._mj
    return SimResult(
        time=np.array(times), states=np.array(states), inputs=np.array(inputs),
        commanded_inputs=np.array(commanded), references=np.array(refs), status=status,
        t_end=times[-1], reason=reason, plant_name="mujoco", robot_name=robot.name,
        input_names=tuple(s.name for s in inputs_sig),
        input_units=tuple(s.unit for s in inputs_sig),
        controller_name=loop.name, reference_name=str(getattr(reference, "name", "")),
        state_names=tuple(s.name for s in STATE), state_units=tuple(s.unit for s in STATE),
        settings={"engine": "mujoco", "mujoco_version": mj.__version__, "dt": dt,
                  "timestep": h, "integrator": mj.mjtIntegrator(sim.model.opt.integrator).name,
                  "torque_limit": torque_limit, "wall_s": wall},
    )


def _controller_loop(controller: Any, compiled: bool | None) -> _Loop:
    """The compiled controller sample if asked (or possible), else the Python ``step``."""
    if compiled is False:
        return _python_loop(controller)
    try:
        from ballbot.fastsim import require_numba
        from ballbot.fastsim.batch import fast_controller
        from ballbot.models.threed import ModelOptions

        form = fast_controller(controller)
        require_numba()
    except ImportError:
        if compiled:
            raise
        return _python_loop(controller)
    except BallbotInputError:  # no compiled form (NotLinearError, a prescribed body reference)
        if compiled:
            raise
        return _python_loop(controller)
    return _compiled_loop(form, ModelOptions(friction=False))
