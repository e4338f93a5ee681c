"""The raw IMU (ballbot.imu) against physics, its error terms, and its file sections.

Expected values and where they come from:

* at rest the accelerometer reads gravity alone, ``R^T [0, 0, g]`` (the definition of specific
  force), the gyro zero;
* in a simulated fall the accelerometer is checked against a second route to the point's
  acceleration: ``ballbot.imu`` uses the rigid-body formula ``a_c + alpha x rho + omega x
  (omega x rho)`` with ``alpha = E q_ddot + E_dot q_dot``; the test differentiates the point's
  *velocity* ``v = [x_dot, y_dot, 0] + (E q_dot) x (R r_b)`` along the trajectory by the complex
  step, ``a = Im v(q + i h q_dot, q_dot + i h q_ddot) / h`` (exact to rounding: no
  subtraction), with ``q_ddot`` from ``plant.dynamics``. A third, physical route: at the
  body's centre of mass the specific force is the ball's force on the body over the body's mass
  (Newton-Euler's reaction R_v, an independent model);
* the gyro against ``skew(Omega) = R^T R_dot`` with ``R_dot`` by the complex step;
* noise statistics against their definitions, bounds from the sampling distributions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from ballbot.controllers.registry import make_controller
from ballbot.errors import BallbotInputError
from ballbot.imu import (
    N_DRAWS,
    ImuModel,
    RawSensors,
    body_rate,
    raw_reading,
    raw_reading_names,
    sensor_matrix,
    specific_force,
)
from ballbot.models.factory import make_plant
from ballbot.models.newton_euler import NewtonEulerBallbot, euler_rate_matrix, rotation
from ballbot.models.states import STATE_NAMES
from ballbot.params import Imu, InertialSensor
from ballbot.robotfile import load_robot, parse_robot, resolve_robot_path, robot_to_dict
from ballbot.scenarios import load_scenario, parse_scenario, run_scenario
from ballbot.sensors import quantize_angle
from ballbot.simulation import simulate

G = 9.81
H = 1e-30  # complex step


@pytest.fixture(scope="module")
def robot():
    return load_robot("pham-ball-segway")


@pytest.fixture(scope="module")
def fall(robot):
    """A fall of the 3D plant with no controller from a small tilt and spin: (plant, x, x_dot)."""
    plant = make_plant(robot, "3d")
    x0 = np.zeros(10)
    x0[2], x0[3], x0[4] = 0.03, -0.05, 0.4
    x0[5], x0[9] = 0.2, 0.5  # rolling and turning, so every term of a_p is there
    res = simulate(plant, make_controller(robot, "none", dt=0.01), x0=x0, t_final=1.0,
                   fall_tilt=math.radians(40.0), rtol=1e-10, atol=1e-12)
    xs = res.states
    xds = np.array([plant.dynamics(t, x, u) for t, x, u in zip(res.time, xs, res.inputs,
                                                               strict=True)])
    return plant, xs, xds


def _point_velocity(x, r_b):
    """v_p = v_c + omega x (R r_b), complex-safe."""
    omega = euler_rate_matrix(x[3], x[4]) @ x[7:10]
    rho = rotation(x[2], x[3], x[4]) @ r_b
    return np.array([x[5], x[6], 0.0]) + np.cross(omega, rho)


def _specific_force_by_complex_step(x, x_dot, r_b, g):
    z = x + 1j * H * x_dot  # along the trajectory: d/dt of (q, q_dot) is (q_dot, q_ddot)
    a = _point_velocity(z, np.asarray(r_b, dtype=complex)).imag / H
    return rotation(x[2], x[3], x[4]).T @ (a + np.array([0.0, 0.0, g]))


# --------------------------------------------------------------------------- physics
def test_at_rest_upright_reads_g_up_and_zero_rate():
    y = raw_reading(ImuModel(), np.zeros(10), np.zeros(10), np.zeros(3), gravity=G)
    assert np.allclose(y[:3], 0.0, atol=1e-12)
    assert np.allclose(y[3:6], [0.0, 0.0, G], atol=1e-12)


@pytest.mark.parametrize("angles", [(0.2, 0.0, 0.0), (0.0, -0.3, 1.0), (0.1, 0.25, -2.5)])
@pytest.mark.parametrize("r_b", [(0.0, 0.0, 0.0), (0.05, -0.02, 0.4)])
def test_tilted_at_rest_reads_gravity_in_body_axes(angles, r_b):
    x = np.zeros(10)
    x[2:5] = angles
    model = ImuModel(imu=Imu(position=r_b))
    y = raw_reading(model, x, np.zeros(10), np.zeros(3), gravity=G)
    expected = rotation(*angles).T @ np.array([0.0, 0.0, G])
    assert np.allclose(y[3:6], expected, atol=1e-12)
    assert np.allclose(y[:3], 0.0, atol=1e-12)


def test_fall_accelerometer_equals_complex_step_of_the_point_velocity(fall, robot):
    plant, xs, xds = fall
    assert xs.shape[0] > 50 and np.max(np.abs(xds[:, 7:9])) > 1.0  # a real fall: tilt accelerates
    r_b = np.array([0.04, -0.03, 0.35])
    worst = 0.0
    for x, xd in zip(xs, xds, strict=True):
        got = specific_force(x, xd, r_b, robot.gravity)
        want = _specific_force_by_complex_step(x, xd, r_b, robot.gravity)
        worst = max(worst, float(np.max(np.abs(got - want))))
    assert worst <= 1e-9  # [m/s^2]; measured ~1e-14


def test_fall_accelerometer_at_the_com_reads_the_ball_body_force(fall, robot):
    """Physics: m_p (a_com - g_vec) = R_v, the ball's force on the body (no other force acts on
    it), from Newton-Euler (a second model) at the same state and torques."""
    _, xs, xds = fall
    ne = NewtonEulerBallbot(robot)
    com = np.array([0.0, 0.0, robot.body.com_height])
    worst = 0.0
    for x, xd in zip(xs[::10], xds[::10], strict=True):
        reactions = ne.reactions(x, np.zeros(3))
        want = reactions["ball_body_force_body_axes"] / robot.body.mass
        # the two models' accelerations agree to ~1e-12 relative (test_newton_euler)
        assert np.allclose(reactions["q_ddot"], xd[5:], rtol=1e-9, atol=1e-9)
        worst = max(worst, float(np.max(np.abs(specific_force(x, xd, com, robot.gravity)
                                               - want))))
    assert worst <= 1e-9


def test_fall_gyro_equals_r_transpose_r_dot(fall):
    _, xs, _ = fall
    for x in xs[::5]:
        rot = rotation(x[2], x[3], x[4])
        z = x + 1j * H * np.concatenate([x[5:], np.zeros(5)])
        r_dot = rotation(z[2], z[3], z[4]).imag / H
        skew = rot.T @ r_dot
        want = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        assert np.allclose(body_rate(x), want, atol=1e-12)
        assert np.allclose(skew, -skew.T, atol=1e-12)


# --------------------------------------------------------------------------- error terms
def _noisy_model(dt=0.005, **kw):
    gyro = InertialSensor(noise_density=0.002, bias=(0.01, -0.02, 0.03), bias_walk=0.001)
    accel = InertialSensor(noise_density=0.01, bias=(0.1, 0.2, -0.1), bias_walk=0.004)
    return ImuModel(imu=Imu(sample_time=dt, gyro=gyro, accelerometer=accel, **kw))


def test_noise_mean_and_std_match_their_definitions():
    model = _noisy_model()
    model = ImuModel(imu=Imu(sample_time=0.005, gyro=InertialSensor(noise_density=0.002,
                                                                     bias=(0.01, -0.02, 0.03)),
                             accelerometer=InertialSensor(noise_density=0.01,
                                                          bias=(0.1, 0.2, -0.1))))
    sensors = RawSensors(model, G, np.random.default_rng(1))
    x = np.zeros(10)
    n = 4000
    ys = np.array([sensors.sample(x, np.zeros(10), np.zeros(3)) for _ in range(n)])
    sig_g = 0.002 / math.sqrt(0.005)
    sig_a = 0.01 / math.sqrt(0.005)
    truth = np.concatenate([model.imu.gyro.bias, np.array(model.imu.accelerometer.bias)
                            + [0.0, 0.0, G]])
    sig = np.repeat([sig_g, sig_a], 3)
    # mean within 4 standard errors; std within 4 standard errors of a std (sigma / sqrt(2n))
    assert np.all(np.abs(ys[:, :6].mean(axis=0) - truth) <= 4 * sig / math.sqrt(n))
    assert np.all(np.abs(ys[:, :6].std(axis=0, ddof=1) - sig) <= 4 * sig / math.sqrt(2 * n))


def test_bias_walk_increments_have_the_stated_std():
    model = _noisy_model()
    sensors = RawSensors(model, G, np.random.default_rng(2))
    n = 4000
    biases = []
    for _ in range(n):
        biases.append(np.concatenate([sensors.gyro_bias, sensors.accel_bias]))
        sensors.sample(np.zeros(10), np.zeros(10), np.zeros(3))
    steps = np.diff(np.array(biases), axis=0)
    sig = math.sqrt(0.005) * np.repeat([0.001, 0.004], 3)
    assert np.all(np.abs(steps.std(axis=0, ddof=1) - sig) <= 4 * sig / math.sqrt(2 * n))
    assert np.all(np.abs(steps.mean(axis=0)) <= 4 * sig / math.sqrt(n))
    assert np.allclose(biases[0], [0.01, -0.02, 0.03, 0.1, 0.2, -0.1])  # starts at the constant


def test_draw_order_is_the_documented_one():
    """K samples use rng.standard_normal((K, 12)) row by row: white gyro, white accel, walk gyro,
    walk accel; each reading with the biases before its walk."""
    model = _noisy_model()
    x = np.zeros(10)
    x[2:5] = (0.1, -0.05, 0.3)
    x[7:10] = (0.2, -0.1, 0.4)
    sensors = RawSensors(model, G, np.random.default_rng(7))
    z = np.random.default_rng(7).standard_normal((5, N_DRAWS))
    g_b = np.array(model.imu.gyro.bias)
    a_b = np.array(model.imu.accelerometer.bias)
    for k in range(5):
        got = sensors.sample(x, np.zeros(10), np.zeros(3))
        want = raw_reading(model, x, np.zeros(10), np.zeros(3), gravity=G, gyro_bias=g_b,
                           accel_bias=a_b, white=z[k, :6])
        assert np.array_equal(got, want)
        g_b = g_b + math.sqrt(0.005) * 0.001 * z[k, 6:9]
        a_b = a_b + math.sqrt(0.005) * 0.004 * z[k, 9:12]
    # a deterministic IMU draws nothing
    rng = np.random.default_rng(3)
    RawSensors(ImuModel(), G, rng).sample(x, np.zeros(10), np.zeros(3))
    assert rng.standard_normal() == np.random.default_rng(3).standard_normal()


def test_misalignment_and_scale_error():
    x = np.zeros(10)
    x[7] = 1.0  # phi_dot = 1 rad/s at zero attitude: Omega = e_x
    quarter = ImuModel(imu=Imu(gyro=InertialSensor(misalignment=(0.0, 0.0, math.pi / 2))))
    # the gyro's x axis is the body's y axis, its y axis the body's -x axis
    assert np.allclose(raw_reading(quarter, x, np.zeros(10), [], gravity=G)[:3], [0, -1, 0],
                       atol=1e-15)
    scaled = ImuModel(imu=Imu(gyro=InertialSensor(scale_error=(0.01, 0.0, 0.0)),
                              accelerometer=InertialSensor(scale_error=(0.0, 0.0, -0.002))))
    y = raw_reading(scaled, x, np.zeros(10), [], gravity=G)
    assert y[0] == pytest.approx(1.01, rel=1e-15)
    assert y[5] == pytest.approx(0.998 * G, rel=1e-15)
    # a small misalignment m turns a vector v into v - m x v to first order (error ~ |m|^2)
    m = np.array([2e-4, -1e-4, 3e-4])
    v = np.array([0.3, -1.2, 9.7])
    got = sensor_matrix((0.0, 0.0, 0.0), tuple(m)) @ v
    assert np.allclose(got, v - np.cross(m, v), atol=20 * (m @ m) * np.linalg.norm(v))
    assert np.linalg.norm(got) == pytest.approx(np.linalg.norm(v), rel=1e-15)


def test_encoders_are_quantised_as_ballbot_sensors():
    model = ImuModel(encoder_counts_per_rev=4000)
    angles = np.array([0.01, -0.3, 12.345])
    y = raw_reading(model, np.zeros(10), np.zeros(10), angles, gravity=G)
    assert np.array_equal(y[6:], quantize_angle(angles, 4000))
    assert raw_reading_names(3) == ("gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z",
                                    "enc_1", "enc_2", "enc_3")


def test_samples_per_period_and_resolution():
    assert ImuModel(imu=Imu(sample_time=0.005)).samples_per_period(0.015) == 3
    assert ImuModel().samples_per_period(0.015) == 1
    assert ImuModel().resolved(0.01).sample_time == 0.01
    with pytest.raises(BallbotInputError, match="whole multiple"):
        ImuModel(imu=Imu(sample_time=0.004)).samples_per_period(0.015)
    with pytest.raises(BallbotInputError, match="needs its sample period"):
        RawSensors(ImuModel(imu=Imu(gyro=InertialSensor(noise_density=1e-3))), G,
                   np.random.default_rng(0))
    with pytest.raises(BallbotInputError, match="10-state"):
        ImuModel().build(make_plant("pham-ball-segway", "3d", ball_spin="free"),
                         np.random.default_rng(0))


# --------------------------------------------------------------------------- files
IMU_SECTION = {
    "position": [0.0, 0.01, 0.3], "sample_time": 0.005,
    "gyro": {"noise_density_deg_per_s_per_sqrt_hz": 0.01, "bias_deg_per_s": [0.1, 0, 0],
             "bias_walk_deg_per_s2_per_sqrt_hz": 0.001, "scale_error": [0.001, 0, 0],
             "misalignment_deg": [0, 0.5, 0]},
    "accelerometer": {"noise_density": 0.002, "bias": [0.05, 0, 0], "bias_walk": 1e-4},
}


def _robot_data():
    return yaml.safe_load(resolve_robot_path("pham-ball-segway").read_text())


def test_robot_file_imu_section_in_si_and_round_trip():
    data = _robot_data()
    data["imu"] = IMU_SECTION
    r = parse_robot(data, "r.yaml")
    assert r.imu.gyro.noise_density == pytest.approx(math.radians(0.01), rel=1e-15)
    assert r.imu.gyro.bias[0] == pytest.approx(math.radians(0.1), rel=1e-15)
    assert r.imu.gyro.misalignment[1] == pytest.approx(math.radians(0.5), rel=1e-15)
    assert r.imu.accelerometer.bias_walk == 1e-4 and r.imu.position == (0.0, 0.01, 0.3)
    data = robot_to_dict(r)
    data.pop("motor")  # None: the robot has none (as ballbot.sweep.spec.check_robot does)
    back = parse_robot(data, "back.yaml")
    assert np.allclose(back.imu.gyro.bias, r.imu.gyro.bias, rtol=1e-14)
    assert back.imu.sample_time == 0.005 and back.imu.accelerometer == r.imu.accelerometer
    assert load_robot("pham-ball-segway").imu == Imu()  # absent: ideal


@pytest.mark.parametrize("mutate, field, allowed", [
    (lambda s: s["gyro"].update(colour=1), "imu.gyro.colour", "unknown field"),
    (lambda s: s.update(sample_time=-1), "imu.sample_time", "> 0"),
    (lambda s: s["accelerometer"].update(noise_density=-1), "imu.accelerometer.noise_density",
     ">= 0"),
    (lambda s: s["gyro"].update(scale_error=[0.9, 0, 0]), "imu.gyro.scale_error", "<= 0.5"),
    (lambda s: s.update(position=[0, 0]), "imu.position", "list of 3"),
])
def test_robot_file_imu_errors_are_one_line(mutate, field, allowed):
    data = _robot_data()
    section = yaml.safe_load(yaml.safe_dump(IMU_SECTION))
    mutate(section)
    data["imu"] = section
    with pytest.raises(BallbotInputError) as info:
        parse_robot(data, "r.yaml")
    msg = str(info.value)
    assert "\n" not in msg and f"field '{field}'" in msg and allowed in msg


def _scenario(**sections):
    data = {"name": "t", "robot": "pham-ball-segway", "model": "3d",
            "controller": {"kind": "lqr"}, "sample_time": 0.015, "duration": 1.0}
    data.update(sections)
    return data


def test_scenario_imu_section_defaults_from_the_robot_and_seed():
    sc = parse_scenario(_scenario(imu={"gyro": {"bias_deg_per_s": [0, 0.2, 0]}, "seed": 5},
                                  estimator={"kind": "complementary"}))
    assert sc.imu.encoder_counts_per_rev == 4000  # the robot's sensors section
    assert sc.imu.imu.gyro.bias[1] == pytest.approx(math.radians(0.2), rel=1e-15)
    assert sc.imu.sample_time is None and sc.seed == 5
    assert sc.estimator.kind == "complementary"
    assert load_scenario("pham-exp-line").imu is None


@pytest.mark.parametrize("sections, field, allowed", [
    ({"imu": {"sample_time": 0.004}, "estimator": {}}, "imu.sample_time", "whole fraction"),
    ({"imu": {}}, "estimator", "together"),
    ({"estimator": {"kind": "ekf"}}, "imu", "together"),
    ({"imu": {}, "estimator": {}, "sensors": {}}, "imu", "not both"),
    ({"imu": {"seed": -1}, "estimator": {}}, "imu.seed", ">= 0"),
    ({"imu": {}, "estimator": {"kind": "kalman"}}, "estimator.kind", "allowed"),
])
def test_scenario_imu_errors_are_one_line(sections, field, allowed):
    with pytest.raises(BallbotInputError) as info:
        parse_scenario(_scenario(**sections), "s.yaml")
    msg = str(info.value)
    assert "\n" not in msg and f"field '{field}'" in msg and allowed in msg


def test_the_loop_runs_the_raw_sensors_of_a_scenario():
    # the refusal of parts A and B is gone: the reference loop runs imu: + estimator:, and the
    # controller receives the estimate (the <state>_meas signals) instead of the true state
    sc = parse_scenario(_scenario(imu={}, estimator={}, duration=0.3))
    res = run_scenario(sc)
    assert res.status == "ok"
    est = np.column_stack([res.signals[f"{n}_meas"] for n in STATE_NAMES])
    assert np.array_equal(est - res.states, np.column_stack(
        [res.signals[f"{n}_est_err"] for n in STATE_NAMES]))
