"""The MJCF (MuJoCo) model of a robot: its text, and the text compiled into a MuJoCo model.

:func:`mjcf` writes the model that the MuJoCo cross-check (:mod:`ballbot.crosscheck`) runs and
``ballbot export-model ROBOT --format mjcf`` exports (pure text; no MuJoCo needed);
:func:`load_mjcf` compiles such a text or file with what MJCF cannot say applied (needs
``mujoco``: ``pip install "ballbot[crosscheck]"``).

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
  on the ball, as in the derived model). The model's motors say the same: motor i (named as
  the plant's input, ``tau_i``, or ``T_x``, ``T_y``, ``T_z`` for a direct drive) acts on the
  ball joint with ``gear`` -V^T w_i (w_i row i of W; V below), so ``data.ctrl`` = tau;
* the wheels' kinetic energy 1/2 omega_rel^T K omega_rel, K = I_a W^T W, is the joint's
  *armature* when K is diagonal in the joint's axes: MuJoCo adds a dof's armature to the
  diagonal of the mass matrix, which is the derived model's rotor term (each wheel a scalar
  inertia about its axle driven at W omega_rel relative to the body; the wheels' gyroscopic
  coupling with the body's rotation is neglected in both). K is symmetric, so its eigenvectors
  V are an orthonormal frame in which it is diagonal: the MuJoCo body frame is turned by V
  (``quat`` of the body) when K is not already diagonal, its inertia, centre of mass and the
  applied torque are written in that frame, and :func:`ballbot.crosscheck.state_from_mujoco`
  turns it back. For Pham's symmetric three-wheel drive K = diag(a, a, b) and V = I. MJCF
  gives a joint one armature for all its dofs, so the three per-dof values are in the
  ``<numeric name="ballbot_tilt_armature">`` element and :func:`load_mjcf` sets them after
  compiling; a model compiled from the text by other means lacks the wheels' inertia unless it
  does the same (``model.dof_armature[adr:adr + 3] = numeric``).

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
  :class:`ballbot.crosscheck.MujocoBallbot` starts the ball at its static depth (measured
  once, at rest), not touching at zero depth, which would let it drop into the ground until
  the contact carries the weight, a transient of a few ms that the derived model does not have
  (it would make the open-loop rate differences ~20 x larger).
* The omniwheels (or rollers) are not bodies: their contact with the ball is the drive torque
  on the ball joint and their inertia the joint's armature, as in the derived model.
* No friction laws. The derived model's viscous plus tanh-smoothed Coulomb friction at both
  contacts (:class:`ballbot.params.Friction`) has no term here: :func:`mjcf` accepts only
  frictionless robots (Pham's as published).
* The ball's orientation is integrated (a quaternion) though the derived model never needs it
  (isotropic ball); its spin about the vertical is free up to torsional friction.
* MuJoCo checks that an inertia is physical (positive definite, triangle inequality); the
  derived model takes any tensor.
* Integration: MuJoCo's fixed-step RK4 (``integrator``) at ``timestep`` on the contact-
  constrained system; the package's RK4 or RK45 on the ODE.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from ballbot.drives import wheel_speed_matrix
from ballbot.errors import BallbotInputError
from ballbot.modelexport.rotations import matrix_to_quat
from ballbot.params import DirectDrive, RobotParams

INSTALL_HINT = 'the MuJoCo cross-check needs mujoco: pip install "ballbot[crosscheck]"'

BALL_JOINT = "tilt"
"""Name of the ball joint between ball and body in the MJCF model."""

ARMATURE_NUMERIC = "ballbot_tilt_armature"
"""Name of the MJCF ``<numeric>`` holding the ball joint's per-dof armature (see :func:`mjcf`)."""

INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")
"""MuJoCo integrators :func:`mjcf` accepts."""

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


def _motors(robot: RobotParams, frame: np.ndarray) -> str:
    """The ``<actuator>`` lines: motor i on the ball joint, gear -V^T w_i (see the module)."""
    from ballbot.models.states import actuator_signals

    w = wheel_speed_matrix(robot.drive, robot.ball.radius)
    gears = -(frame.T @ w.T).T  # row i: -V^T w_i, the torque on the body per N m of tau_i
    names = actuator_signals(w.shape[0], direct=isinstance(robot.drive, DirectDrive))
    return "\n".join(
        f'    <motor name="{s.name}" joint="{BALL_JOINT}" '
        f'gear="{" ".join(_num(g) for g in gear)} 0 0 0"/>'
        for s, gear in zip(names, gears, strict=True))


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
        one per dof); :func:`load_mjcf` applies it after compiling. A model compiled from the
        text by other means lacks the wheels' inertia unless it does the same.

    Raises
    ------
    BallbotInputError
        If the robot has friction, or a setting is out of range.
    """
    _check_frictionless(robot)
    if not (math.isfinite(timestep) and timestep > 0.0):
        raise BallbotInputError(f"timestep must be finite and > 0 [s], got {timestep!r}")
    if integrator not in INTEGRATORS:
        raise BallbotInputError(
            f"integrator must be one of {', '.join(INTEGRATORS)}, not {integrator!r}")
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
  <!-- Equivalent of ballbot.models.threed for robot '{robot.name}' (ballbot.modelexport.mjcf,
       docs/model-export.md). SI units (m, kg, kg m^2, s, N m, rad). World z up, gravity -z.
       Bodies: 'ball' (free joint 'ball', sphere on the plane 'ground': the rolling contact is
       a soft frictional contact) and its child 'body' (ball joint '{BALL_JOINT}' at the ball
       centre; the body frame, turned by the wheels' inertia frame V where that is not the
       identity, has its centre of mass on its axis). The omniwheels are not bodies: motor i
       (ctrl = its torque at the axle) acts on '{BALL_JOINT}', and the wheels' inertia is the
       ball joint's per-dof armature, the numeric '{ARMATURE_NUMERIC}', which MJCF cannot
       give per dof: set model.dof_armature of '{BALL_JOINT}' from it after compiling
       (ballbot.modelexport.mjcf.load_mjcf does), else the wheels' inertia is missing. -->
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
  <actuator>
{_motors(robot, frame)}
  </actuator>
</mujoco>
"""


def load_mjcf(source: str | Path, *, name: str = "the MJCF model") -> Any:
    """Compile an MJCF text or file of :func:`mjcf` and set the ball joint's per-dof armature.

    Parameters
    ----------
    source : str or Path
        The MJCF text, or a :class:`~pathlib.Path` to a file of it (as ``ballbot export-model
        --format mjcf`` writes).
    name : str
        What the model is, for the error message.

    Returns
    -------
    mujoco.MjModel
        With ``dof_armature`` of the ball joint set from the ``ballbot_tilt_armature`` numeric.

    Raises
    ------
    MujocoUnavailable
        Without ``mujoco``.
    BallbotInputError
        If MuJoCo rejects the model (e.g. a non-physical inertia) or it is not one of
        :func:`mjcf` (no ball joint ``tilt`` or no armature numeric).
    """
    mujoco = require_mujoco()
    text = source.read_text(encoding="utf-8") if isinstance(source, Path) else source
    try:
        model = mujoco.MjModel.from_xml_string(text)
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BallbotInputError(f"MuJoCo rejected {name}: {first}") from None
    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, BALL_JOINT)
    numeric = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, ARMATURE_NUMERIC)
    if joint < 0 or numeric < 0 or int(model.numeric_size[numeric]) != 3:
        raise BallbotInputError(f"{name} is not a ballbot MJCF model: it needs the ball joint "
                                f"'{BALL_JOINT}' and the 3-value numeric '{ARMATURE_NUMERIC}'")
    dof = int(model.jnt_dofadr[joint])
    adr = int(model.numeric_adr[numeric])
    model.dof_armature[dof:dof + 3] = model.numeric_data[adr:adr + 3]
    return model
