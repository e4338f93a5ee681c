"""The MuJoCo cross-check: an equivalent MuJoCo model of the 3D ballbot, stepped from Python.

Three things, all for comparing the package's derived 3D model (:mod:`ballbot.models.threed`)
with an independent physics engine:

* :func:`mjcf`: the MJCF text of a MuJoCo model of a robot (pure text; no MuJoCo needed;
  defined in :mod:`ballbot.modelexport.mjcf` and re-exported here);
* :func:`state_from_mujoco` and :func:`mujoco_from_state`: MuJoCo's ``qpos``/``qvel`` to the
  package's 10-element state and back (pure NumPy);
* :class:`MujocoBallbot` (the compiled model with those maps) and :func:`simulate_mujoco`
  (MuJoCo stepped from Python under one of the package's controllers, by default the compiled
  controller sample of the fast path), which need ``mujoco`` (``pip install
  "ballbot[crosscheck]"``; without it they raise :class:`MujocoUnavailable`).

The MuJoCo model
----------------
The model and where it is (not) equivalent to the derived one are in
:mod:`ballbot.modelexport.mjcf`, which writes its MJCF text (:func:`mjcf`, also ``ballbot
export-model ROBOT --format mjcf``) and compiles it (:func:`ballbot.modelexport.mjcf.load_mjcf`);
:class:`MujocoBallbot` runs that text, built from the robot or given (an exported file's). In
short: a sphere on a free joint on a plane (a soft frictional contact, where the derived model
rolls exactly), the body its child on a ball joint, the drive torque a generalised force on
that joint and the wheels' inertia its per-dof armature; frictionless robots only.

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
from typing import TYPE_CHECKING, Any

import numpy as np

from ballbot.drives import wheel_speed_matrix
from ballbot.errors import BallbotInputError
from ballbot.modelexport.mjcf import (
    ARMATURE_NUMERIC,
    BALL_JOINT,
    INSTALL_HINT,
    MujocoUnavailable,
    armature_frame,
    load_mjcf,
    mjcf,
    require_mujoco,
    wheel_inertia,
)
from ballbot.modelexport.rotations import (
    attitude_matrix,
    euler_rate_matrix,
    matrix_to_quat,
    quat_to_matrix,
)
from ballbot.params import RobotParams

if TYPE_CHECKING:
    from ballbot.simulation.result import SimResult

__all__ = [
    "ARMATURE_NUMERIC", "BALL_JOINT", "INSTALL_HINT", "MujocoBallbot", "MujocoUnavailable",
    "armature_frame", "attitude_matrix", "matrix_to_quat", "mjcf", "mujoco_from_state",
    "quat_to_matrix", "require_mujoco", "simulate_mujoco", "state_from_mujoco", "wheel_inertia",
]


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
    # omega = E [phi_dot, theta_dot, psi_dot] (euler_rate_matrix) solved by hand: E is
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
    omega_body = euler_rate_matrix(x[3], x[4]) @ x[7:10]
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
    xml : str, optional
        The MJCF text to run, e.g. a file that ``ballbot export-model ROBOT --format mjcf``
        wrote for this robot (default: :func:`mjcf` of the robot with ``settings``).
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

    def __init__(self, robot: Any, *, xml: str | None = None, **settings: Any) -> None:
        from ballbot.robotfile import load_robot

        mujoco = require_mujoco()
        self._mj = mujoco
        self.robot: RobotParams = load_robot(robot)
        if xml is not None and settings:
            raise BallbotInputError("give MJCF text or settings for mjcf(), not both")
        self.xml = mjcf(self.robot, **settings) if xml is None else xml
        self.model = load_mjcf(self.xml, name=f"the model of robot '{self.robot.name}'")
        joint = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, BALL_JOINT)
        self._dof = int(self.model.jnt_dofadr[joint])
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
