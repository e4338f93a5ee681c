"""The MuJoCo model of ballbot.crosscheck against the derived 3D model (issue 6).

Tolerances. MuJoCo's ball-ground contact is soft (a stiff spring-damper along the normal, a
stiff damper along the tangents), so the ball sinks ~3 um and creeps a little where the derived
model rolls exactly: the agreement is approximate, ~1e-5 relative, as measured below on Pham's
robot with 1 ms RK4 on both sides (mujoco 4.0.1). Each tolerance leaves a margin of ~10 over
it, for other MuJoCo versions and machines, and is still far below what a wrong model gives,
which the tests show: flipped drive torques (errors of 0.07-0.3 in positions and angles, 1 in
rates), no wheel armature (0.01 rad in the angles, 0.08 rad/s in the rates), the initial tilt
set with intrinsic instead of extrinsic Euler angles (6e-4 rad) or with roll and pitch swapped
(0.06 rad). (MuJoCo's semi-implicit Euler at 1 ms would not pass: its integration error,
~1e-4, is larger than the contact's.)

The dynamics tests run the exported MJCF: the file that ``ballbot export-model ROBOT --format
mjcf`` writes (through the command for Pham's robot, through :func:`export_model` for the
asymmetric one, which has no robot file), read back and compiled.

Test functions that need MuJoCo skip without it (``pytest.importorskip("mujoco")``); the pure
parts (MJCF text, state maps, the missing-mujoco error) run anyway.
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
import pytest

from ballbot.cli import main
from ballbot.controllers.lti import ZeroController
from ballbot.crosscheck import (
    INSTALL_HINT,
    MujocoBallbot,
    MujocoUnavailable,
    armature_frame,
    attitude_matrix,
    matrix_to_quat,
    mjcf,
    mujoco_from_state,
    quat_to_matrix,
    require_mujoco,
    simulate_mujoco,
    state_from_mujoco,
    wheel_inertia,
)
from ballbot.errors import BallbotInputError
from ballbot.modelexport import export_model
from ballbot.modelexport.mjcf import load_mjcf
from ballbot.models.factory import make_plant
from ballbot.params import Friction
from ballbot.robotfile import load_robot
from ballbot.scenarios import load_scenario, scenario_controller
from ballbot.simulation import simulate

# Open loop, 0.5 s (observed, free fall from 2 deg roll and pitch: positions 1.5e-7 m, angles
# 3.1e-7 rad, rates 1.5e-6 rad/s and m/s; under torques from a moving, yawed state, with
# Pham's drive or an asymmetric one: 3.5e-7 m, 6.4e-7 rad, 2.2e-6 rad/s, on motions of
# 0.07 m, 0.17 rad, 0.9 rad/s). Margin 8-14.
OPEN_POS_M, OPEN_ANGLE_RAD, OPEN_RATE = 5e-6, 5e-6, 2.5e-5
# Closed loop, 3 s of pham-balance (observed: 4.5e-7 m, 4.2e-7 rad, 4.9e-6 rad/s and m/s, on a
# motion of 0.065 m, 0.035 rad, 0.11 rad/s; torques 2.6e-4 N m of 11 N m). Margin 10-12.
CLOSED_POS_M, CLOSED_ANGLE_RAD, CLOSED_RATE, CLOSED_TORQUE_NM = 5e-6, 5e-6, 5e-5, 3e-3

POS, ANGLES, RATES = [0, 1], [2, 3, 4], [5, 6, 7, 8, 9]


def _max_errors(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    d = np.abs(np.asarray(a) - np.asarray(b))
    return float(d[:, POS].max()), float(d[:, ANGLES].max()), float(d[:, RATES].max())


@pytest.fixture(scope="module")
def pham():
    return load_robot("pham-ball-segway")


@pytest.fixture(scope="module")
def asymmetric(pham):
    """Pham's robot with wheels at uneven azimuths (K not diagonal) and products of inertia."""
    drive = dataclasses.replace(pham.drive, azimuths=tuple(np.radians([10.0, 100.0, 230.0])))
    body = dataclasses.replace(pham.body, products_of_inertia=(0.2, -0.1, 0.05))
    return dataclasses.replace(pham, name="pham-asymmetric", drive=drive, body=body)


@pytest.fixture(scope="module")
def exported(pham, asymmetric, tmp_path_factory):
    """The exported MJCF files: Pham's through the command, the asymmetric robot's through
    :func:`export_model` (the command's library call; that robot has no file)."""
    folder = tmp_path_factory.mktemp("export")
    pham_file = folder / "pham.xml"
    assert main(["export-model", "pham-ball-segway", "--format", "mjcf", "--out",
                 str(pham_file)]) == 0
    return {"pham": pham_file,
            "asymmetric": export_model(asymmetric, "mjcf", folder / "asymmetric.xml")}


def _exported_sim(exported, robot_name, robot):
    """MuJoCo running the exported file of ``robot``."""
    return MujocoBallbot(robot, xml=exported[robot_name].read_text(encoding="utf-8"))


def _tilt(phi_deg: float = 2.0, theta_deg: float = 2.0) -> np.ndarray:
    x0 = np.zeros(10)
    x0[2], x0[3] = math.radians(phi_deg), math.radians(theta_deg)
    return x0


def _random_state(rng: np.random.Generator) -> np.ndarray:
    x = rng.normal(size=10)
    x[2] = rng.uniform(-3.0, 3.0)
    x[3] = rng.uniform(-1.4, 1.4)
    x[4] = rng.uniform(-3.0, 3.0)
    return x


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


# --------------------------------------------------------------------------- without MuJoCo
@pytest.mark.parametrize("frame", ["identity", "rotated"])
def test_state_maps_round_trip(frame):
    """state -> qpos, qvel -> state is the identity, with and without a joint frame V."""
    rng = np.random.default_rng(3)
    v = np.eye(3) if frame == "identity" else _random_rotation(rng)
    for _ in range(20):
        x = _random_state(rng)
        qpos, qvel = mujoco_from_state(x, 0.22, v)
        assert qpos.shape == (11,) and qvel.shape == (9,)
        np.testing.assert_allclose(state_from_mujoco(qpos, qvel, v), x, rtol=0, atol=1e-12)


def test_quaternion_helpers():
    rng = np.random.default_rng(4)
    for _ in range(20):
        r = _random_rotation(rng)
        q = matrix_to_quat(r)
        assert q[0] >= 0.0 and abs(np.linalg.norm(q) - 1.0) < 1e-15
        np.testing.assert_allclose(quat_to_matrix(q), r, atol=1e-14)


def test_armature_frame_diagonalises_k(pham, asymmetric):
    a, v = armature_frame(pham)
    np.testing.assert_array_equal(v, np.eye(3))  # Pham's symmetric drive: K = diag(a, a, b)
    np.testing.assert_allclose(a, np.diag(wheel_inertia(pham)), rtol=1e-15)
    a, v = armature_frame(asymmetric)
    k = wheel_inertia(asymmetric)
    assert np.max(np.abs(k - np.diag(np.diag(k)))) > 0.05  # really not diagonal
    assert np.linalg.det(v) == pytest.approx(1.0)
    np.testing.assert_allclose(v @ np.diag(a) @ v.T, k, atol=1e-14)


def test_mjcf_needs_a_frictionless_robot(pham):
    rough = dataclasses.replace(pham, friction=Friction(ball_ground_viscous=0.5))
    with pytest.raises(BallbotInputError, match="frictionless"):
        mjcf(rough)
    with pytest.raises(BallbotInputError, match="contact_timeconst"):
        mjcf(pham, contact_timeconst=1e-3)  # under two steps of 1 ms
    text = mjcf(pham)
    assert 'type="ball"' in text and "ballbot_tilt_armature" in text


def test_missing_mujoco_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco -> ImportError
    with pytest.raises(MujocoUnavailable) as err:
        require_mujoco()
    msg = str(err.value)
    assert msg == INSTALL_HINT and "\n" not in msg
    assert 'pip install "ballbot[crosscheck]"' in msg
    assert isinstance(err.value, ImportError) and isinstance(err.value, BallbotInputError)
    with pytest.raises(MujocoUnavailable):
        MujocoBallbot("pham-ball-segway")


# --------------------------------------------------------------------------- conventions
def test_euler_convention_is_mujoco_xyz():
    """R = Rz(psi) Ry(theta) Rx(phi) is mju_euler2Quat's "XYZ" (extrinsic), not "xyz"."""
    mujoco = pytest.importorskip("mujoco")
    if not hasattr(mujoco, "mju_euler2Quat"):
        pytest.skip("this mujoco has no mju_euler2Quat")
    rng = np.random.default_rng(5)
    for _ in range(10):
        phi, theta, psi = rng.uniform(-1.2, 1.2, 3)
        r = attitude_matrix(phi, theta, psi)
        q = np.zeros(4)
        mujoco.mju_euler2Quat(q, np.array([phi, theta, psi]), "XYZ")
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q)
        np.testing.assert_allclose(m.reshape(3, 3), r, atol=1e-14)
        np.testing.assert_allclose(quat_to_matrix(q), r, atol=1e-14)
        mujoco.mju_euler2Quat(q, np.array([phi, theta, psi]), "xyz")
        assert np.max(np.abs(quat_to_matrix(q) - r)) > 1e-3  # the intrinsic order differs
    # phi > 0 tilts the top towards -y, theta > 0 towards +x (ballbot.params)
    assert attitude_matrix(0.1, 0.0, 0.0)[1, 2] < 0.0
    assert attitude_matrix(0.0, 0.1, 0.0)[0, 2] > 0.0


@pytest.mark.parametrize("robot_name", ["pham", "asymmetric"])
def test_state_map_matches_mujoco_kinematics(robot_name, request):
    """The state read back after mj_forward, and MuJoCo's own body pose and velocities."""
    mujoco = pytest.importorskip("mujoco")
    robot = request.getfixturevalue(robot_name)
    sim = MujocoBallbot(robot)
    rng = np.random.default_rng(6)
    body = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "body")
    ball = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "ball")
    for _ in range(5):
        x = _random_state(rng)
        sim.reset(x)
        np.testing.assert_allclose(sim.state(), x, atol=1e-12)
        r = attitude_matrix(*x[2:5])
        # MuJoCo's body frame is the joint frame V in body axes
        np.testing.assert_allclose(sim.data.xmat[body].reshape(3, 3), r @ sim.frame,
                                   atol=1e-12)
        # the ball starts at its static depth in the soft contact (~0.1 mm)
        assert 0.0 < sim.contact_depth < 1e-3
        np.testing.assert_allclose(
            sim.data.xpos[body], [x[0], x[1], robot.ball.radius - sim.contact_depth], atol=1e-12)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(sim.model, sim.data, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)
        dr = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # d Rz / d psi
        # the body's world angular velocity from the Euler rates: R_dot R^T = [omega]x
        r_dot = (x[9] * dr @ r + _drot(x, 3) * x[8] + _drot(x, 2) * x[7])
        w = r_dot @ r.T
        np.testing.assert_allclose(vel[:3], [w[2, 1], w[0, 2], w[1, 0]], atol=1e-10)
        mujoco.mj_objectVelocity(sim.model, sim.data, mujoco.mjtObj.mjOBJ_BODY, ball, vel, 0)
        # the ball rolls without slip or spin: omega_ball = [-y_dot / r, x_dot / r, 0]
        rk = robot.ball.radius
        np.testing.assert_allclose(vel[:3], [-x[6] / rk, x[5] / rk, 0.0], atol=1e-12)
        np.testing.assert_allclose(vel[3:], [x[5], x[6], 0.0], atol=1e-12)


def _drot(x: np.ndarray, i: int) -> np.ndarray:
    """d R / d x[i] for i = 2 (phi) or 3 (theta), by central differences."""
    h = 1e-6
    xp, xm = x.copy(), x.copy()
    xp[i] += h
    xm[i] -= h
    return (attitude_matrix(*xp[2:5]) - attitude_matrix(*xm[2:5])) / (2 * h)


def test_mujoco_rejects_a_non_physical_inertia(pham):
    """The derived model takes any tensor; MuJoCo's check (I_y + I_z >= I_x) gives one line."""
    pytest.importorskip("mujoco")
    bad = dataclasses.replace(pham, body=dataclasses.replace(pham.body, inertia=(12.1, 1.0, 1.0)))
    with pytest.raises(BallbotInputError, match="MuJoCo rejected the model") as err:
        MujocoBallbot(bad)
    assert "\n" not in str(err.value)


def test_model_carries_masses_inertias_and_armature(pham):
    pytest.importorskip("mujoco")
    sim = MujocoBallbot(pham)
    m = sim.model
    np.testing.assert_allclose(m.body_mass[1:], [pham.ball.mass, pham.body.mass])
    np.testing.assert_allclose(m.body_inertia[1], [pham.ball.inertia] * 3)
    np.testing.assert_allclose(np.sort(m.body_inertia[2]), np.sort(pham.body.inertia))
    np.testing.assert_allclose(m.body_ipos[2], [0.0, 0.0, pham.body.com_height])
    np.testing.assert_allclose(m.dof_armature, [0.0] * 6 + list(np.diag(wheel_inertia(pham))))


def test_exported_file_is_the_cross_check_model(pham, asymmetric, exported):
    """What the command writes is the text the cross-check builds (default settings)."""
    assert exported["pham"].read_text(encoding="utf-8") == mjcf(pham)
    assert exported["asymmetric"].read_text(encoding="utf-8") == mjcf(asymmetric)


@pytest.mark.parametrize("robot_name", ["pham", "asymmetric"])
def test_exported_motors_are_the_drive_torque(robot_name, request, exported):
    """The file's motors (ctrl = wheel torques) put on the ball joint exactly the generalised
    force that the cross-check applies for the same torques (-V^T W^T tau, to rounding)."""
    mujoco = pytest.importorskip("mujoco")
    robot = request.getfixturevalue(robot_name)
    sim = _exported_sim(exported, robot_name, robot)
    assert sim.model.nu == 3
    tau = np.array([1.5, -0.7, 2.2])
    sim.reset(_tilt())
    sim.set_actuator_torques(tau)
    applied = sim.data.qfrc_applied.copy()
    sim.data.qfrc_applied[:] = 0.0
    sim.data.ctrl[:] = tau
    mujoco.mj_forward(sim.model, sim.data)
    assert np.max(np.abs(applied)) > 1.0
    np.testing.assert_allclose(sim.data.qfrc_actuator, applied, rtol=0, atol=1e-12)


def test_load_mjcf_sets_the_armature_and_refuses_other_models(pham, exported):
    pytest.importorskip("mujoco")
    model = load_mjcf(exported["pham"])  # a Path: the file
    np.testing.assert_allclose(model.dof_armature, [0.0] * 6 + list(np.diag(wheel_inertia(pham))),
                               rtol=1e-15)
    with pytest.raises(BallbotInputError, match="not a ballbot MJCF model") as err:
        load_mjcf("<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body>"
                  "</worldbody></mujoco>")
    assert "\n" not in str(err.value)


# --------------------------------------------------------------------------- dynamics
def _derived_open_loop(robot, x0, tau, t_final=0.5, dt=0.01):
    plant = make_plant(robot, "3d")
    ctrl = ZeroController(len(plant.inputs), dt, tau)
    return simulate(plant, ctrl, x0=x0, t_final=t_final, integrator="rk45", rtol=1e-10,
                    atol=1e-12, fall_tilt=None)


def _mujoco_open_loop(robot, x0, tau, t_final=0.5, dt=0.01, sim=None):
    ctrl = ZeroController(3, dt, tau)
    return simulate_mujoco(robot, ctrl, x0=x0, t_final=t_final, fall_tilt=None, sim=sim)


@pytest.mark.parametrize("case", ["free fall", "torques", "asymmetric drive"])
def test_open_loop_agrees(case, pham, asymmetric, exported):
    """(a) Open loop, 0.5 s: free fall from 2 deg roll and pitch; then under constant wheel
    torques from a moving, yawed state, on Pham's robot and on one with a non-diagonal K."""
    pytest.importorskip("mujoco")
    robot = asymmetric if case == "asymmetric drive" else pham
    x0 = _tilt()
    tau = np.zeros(3)
    if case != "free fall":
        x0 = _tilt(2.0, -1.5)
        x0[4], x0[5], x0[8], x0[9] = 0.7, 0.1, 0.05, 0.3
        tau = np.array([3.0, -2.0, 1.0])
    ours = _derived_open_loop(robot, x0, tau)
    sim = _exported_sim(exported, "asymmetric" if case == "asymmetric drive" else "pham", robot)
    theirs = _mujoco_open_loop(robot, x0, tau, sim=sim)
    assert theirs.status == "ok" and theirs.states.shape == ours.states.shape
    np.testing.assert_allclose(theirs.time, ours.time, atol=1e-12)
    assert np.max(np.abs(ours.states[-1] - x0)) > 0.1  # it did move
    pos, ang, rate = _max_errors(theirs.states, ours.states)
    assert pos < OPEN_POS_M and ang < OPEN_ANGLE_RAD and rate < OPEN_RATE, (pos, ang, rate)
    if case != "free fall":
        flipped = _mujoco_open_loop(robot, x0, -tau, sim=sim)
        pos, ang, rate = _max_errors(flipped.states, ours.states)
        assert ang > 100 * OPEN_ANGLE_RAD and rate > 100 * OPEN_RATE


def test_open_loop_catches_missing_armature_and_wrong_tilt(pham):
    """The tolerances above reject a model without the wheels' inertia, and an initial tilt
    set with intrinsic Euler angles ("xyz") or with roll and pitch swapped."""
    mujoco = pytest.importorskip("mujoco")
    if not hasattr(mujoco, "mju_euler2Quat"):
        pytest.skip("this mujoco has no mju_euler2Quat")
    x0 = _tilt(2.0, 1.0)
    ours = _derived_open_loop(pham, x0, np.zeros(3))
    sim = MujocoBallbot(pham)
    sim.model.dof_armature[:] = 0.0
    _, _, rate = _max_errors(_mujoco_open_loop(pham, x0, np.zeros(3), sim=sim).states,
                             ours.states)
    assert rate > 10 * OPEN_RATE
    for seq, euler in (("XYZ", [x0[2], x0[3], 0.0]), ("xyz", [x0[2], x0[3], 0.0]),
                       ("XYZ", [x0[3], x0[2], 0.0])):
        sim = MujocoBallbot(pham)
        q = np.zeros(4)
        mujoco.mju_euler2Quat(q, np.array(euler), seq)
        sim.reset(x0)
        sim.data.qpos[7:11] = q
        mujoco.mj_forward(sim.model, sim.data)
        rows = []
        for _ in range(51):
            rows.append(sim.state())
            sim.step(10)
        _, ang, _ = _max_errors(np.array(rows), ours.states)
        right = seq == "XYZ" and euler[0] == x0[2]
        assert ang < OPEN_ANGLE_RAD if right else ang > 5 * OPEN_ANGLE_RAD


@pytest.fixture(scope="module")
def balance(pham):
    scenario = load_scenario("pham-balance").with_model("3d")
    return scenario, scenario_controller(scenario)


def test_closed_loop_agrees(pham, balance, exported):
    """(b) 3 s of pham-balance (double-loop controller, 15 ms) from 2 deg: the MuJoCo loop and
    the derived model (package RK4, 1 ms) give the same trajectory; flipped torques fall."""
    pytest.importorskip("mujoco")
    scenario, ctrl = balance
    x0 = _tilt()
    plant = make_plant(pham, "3d")
    ours = simulate(plant, ctrl, x0=x0, t_final=3.0, integrator="rk4", rk4_substeps=15)
    sim = _exported_sim(exported, "pham", pham)
    theirs = simulate_mujoco(pham, ctrl, x0=x0, t_final=3.0, compiled=False, sim=sim)
    assert ours.ok and theirs.ok and theirs.states.shape == ours.states.shape
    pos, ang, rate = _max_errors(theirs.states, ours.states)
    assert pos < CLOSED_POS_M and ang < CLOSED_ANGLE_RAD and rate < CLOSED_RATE, (pos, ang, rate)
    np.testing.assert_allclose(theirs.inputs, ours.inputs, rtol=0, atol=CLOSED_TORQUE_NM)

    class Flipped:
        dt, n_outputs, name = ctrl.dt, 3, "flipped"

        def reset(self):
            ctrl.reset()

        def step(self, t, x, ref):
            return -np.asarray(ctrl.step(t, x, ref))

    fell = simulate_mujoco(pham, Flipped(), x0=x0, t_final=3.0, compiled=False, sim=sim)
    assert fell.status == "fell" and fell.t_end < 1.0


def test_compiled_controller_is_the_python_controller(pham, balance):
    """The compiled controller sample (the benchmark's) runs the same loop to rounding."""
    pytest.importorskip("mujoco")
    pytest.importorskip("numba")
    _, ctrl = balance
    x0 = _tilt()
    a = simulate_mujoco(pham, ctrl, x0=x0, t_final=1.0, compiled=False)
    b = simulate_mujoco(pham, ctrl, x0=x0, t_final=1.0, compiled=True)
    assert "compiled" in b.controller_name
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-12)
