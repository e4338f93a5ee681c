"""Sensor models and encoder odometry (ballbot.sensors) and the simulator's use of them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ballbot.controllers.lti import ZeroController
from ballbot.controllers.registry import make_controller
from ballbot.drives import wheel_speed_matrix
from ballbot.errors import BallbotInputError
from ballbot.models.planar import PlanarPlant
from ballbot.models.states import STATE_NAMES
from ballbot.models.threed import Ballbot3D
from ballbot.robotfile import load_robot
from ballbot.sensors import (
    SensorModel,
    ball_velocity,
    count_resolution,
    make_rng,
    measurement_signal_names,
    quantize_angle,
    relative_angular_velocity,
    wheel_speed_function,
)
from ballbot.simulation import simulate
from ballbot.simulation.references import Ramp

PHAM = load_robot("pham-ball-segway")
NOISY = SensorModel(imu_angle_noise=math.radians(0.05), imu_rate_noise=math.radians(0.2),
                    encoder_counts_per_rev=4000)


@pytest.fixture(scope="module")
def plants():
    return {"planar": PlanarPlant(PHAM), "3d": Ballbot3D(PHAM)}


def _controller(model: str = "planar"):
    return make_controller(PHAM, "pham-double-loop", model="planar", dt=0.015)


def _x0(**values: float) -> np.ndarray:
    x = np.zeros(10)
    for k, v in values.items():
        x[STATE_NAMES.index(k)] = v
    return x


def _run(plant, sensors, *, t_final=3.0, seed=1, reference=None, x0=None, **kw):
    x0 = _x0(phi=math.radians(2.0), theta=math.radians(-1.5)) if x0 is None else x0
    return simulate(plant, _controller(), x0=x0, t_final=t_final, reference=reference,
                    sensors=sensors, seed=seed, **kw)


# --------------------------------------------------------------------------- kinematics
@pytest.mark.parametrize("kinematics", ["3d", "planar"])
def test_ball_velocity_inverts_the_relative_angular_velocity(kinematics):
    rng = np.random.default_rng(3)
    r = PHAM.ball.radius
    for _ in range(20):
        x = rng.normal(size=10) * np.array([1, 1, 0.3, 0.3, 3, 1, 1, 1, 1, 1])
        w = relative_angular_velocity(x, r, kinematics)
        v = ball_velocity(w, x[2:5], x[7:10], r, kinematics)
        np.testing.assert_allclose(v, x[5:7], rtol=0, atol=1e-12)


def test_kinematics_match_the_plants(plants):
    rng = np.random.default_rng(4)
    r = PHAM.ball.radius
    W = wheel_speed_matrix(PHAM.drive, r)
    for _ in range(10):
        x = rng.normal(size=10) * 0.4
        np.testing.assert_allclose(relative_angular_velocity(x, r, "3d"),
                                   plants["3d"].relative_angular_velocity(x), atol=1e-13)
        np.testing.assert_allclose(wheel_speed_function(plants["planar"])(x),
                                   W @ relative_angular_velocity(x, r, "planar"), atol=1e-13)


def test_pham_eq5_is_the_pseudo_inverse():
    # Pham eq. (6): J(alpha) for r_w, r_k, alpha of Table 1 maps wheel speeds to the ball's
    # angular velocity (relative to the body); pinv(W) is its generalisation.
    a, rw, rk = PHAM.drive.zenith_angle, PHAM.drive.wheel_radius, PHAM.ball.radius
    c, s = rw / (3 * rk * math.cos(a)), rw / (3 * rk * math.sin(a))
    J = np.array([[-2 * c, c, c], [0, -math.sqrt(3) * c, math.sqrt(3) * c], [s, s, s]])
    Jp = np.linalg.pinv(wheel_speed_matrix(PHAM.drive, rk))
    # same magnitudes; the printed signs follow Pham's wheel and virtual-torque conventions
    np.testing.assert_allclose(np.abs(Jp), np.abs(J), atol=1e-12)


# --------------------------------------------------------------------------- quantization
@settings(max_examples=200, deadline=None)
@given(st.floats(-1e3, 1e3, allow_nan=False), st.sampled_from([64, 4000, 6533]))
def test_quantization_error_is_below_one_count(angle, counts):
    q = 2 * math.pi / counts
    err = angle - float(quantize_angle(angle, counts))
    assert -1e-9 * max(1.0, abs(angle)) <= err < q * (1 + 1e-9)


def test_ideal_encoder_and_resolution():
    assert quantize_angle(1.234, 0) == 1.234
    assert count_resolution(0) == math.inf
    assert count_resolution(4000) == pytest.approx(2 * math.pi / 4000)


def test_encoder_readings_in_a_run_are_within_one_count(plants):
    res = _run(plants["3d"], SensorModel(encoder_counts_per_rev=4000), t_final=3.0)
    q = 2 * math.pi / 4000
    for i in (1, 2, 3):
        err = res.signals[f"wheel_angle_{i}"] - res.signals[f"encoder_angle_{i}"]
        assert np.all(err[:-1] >= -1e-12) and np.all(err[:-1] < q)
    # the wheels did turn by many counts
    assert np.ptp(res.signals["wheel_angle_1"]) > 10 * q


# --------------------------------------------------------------------------- estimation
@pytest.mark.parametrize("model", ["planar", "3d"])
def test_exact_sensors_reproduce_the_state(plants, model):
    """Unquantized, noiseless encoders with exact wheel speeds give the true velocity (1e-9)."""
    plant = plants[model]
    ideal = simulate(plant, _controller(), x0=_x0(phi=0.03, theta=-0.02), t_final=4.0,
                     reference=Ramp(target=(0.4, -0.3), speed=0.2))
    res = simulate(plant, _controller(), x0=_x0(phi=0.03, theta=-0.02), t_final=4.0,
                   reference=Ramp(target=(0.4, -0.3), speed=0.2),
                   sensors=SensorModel(wheel_speed="exact"), seed=0)
    rows = slice(0, -1)  # the last row repeats the last sample's measurement
    for name in ("x_dot", "y_dot"):
        err = np.abs(res.signal(name + "_meas")[rows] - res.state(name)[rows])
        assert err.max() < 1e-9, name
    for name in ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot"):
        assert np.array_equal(res.signal(name + "_meas")[rows], res.state(name)[rows])
    # odometry: exact for the planar kinematics (to the integration tolerance of the wheel
    # angles), second order in dt (midpoint rule) for the 3D kinematics
    tol = 1e-7 if model == "planar" else 1e-6
    for name in ("x", "y"):
        assert np.abs(res.signal(name + "_meas")[rows] - res.state(name)[rows]).max() < tol
    # the controller saw the same state: the run is the ideal run (to integration tolerance)
    np.testing.assert_allclose(res.states, ideal.states, atol=1e-6)


def test_difference_speeds_lag_but_track(plants):
    res = _run(plants["planar"], SensorModel(), t_final=3.0)
    err = np.abs(res.signal("x_dot_meas") - res.state("x_dot"))[1:-1]
    # backward difference: error of order dt * acceleration (a few mm/s here)
    assert err.max() < 0.02
    assert res.signal("x_dot_meas")[0] == 0.0  # no previous encoder reading at t = 0


def test_quantized_odometry_error_is_small(plants):
    res = _run(plants["3d"], NOISY, t_final=5.0,
               reference=Ramp(target=(1.0, 0.5), speed=0.3))
    p_err = np.hypot(res.signal("x_meas") - res.state("x"), res.signal("y_meas") - res.state("y"))
    # a count is 1.6e-3 rad at the wheel; the IMU angle noise enters through r * delta(angle)
    assert p_err.max() < 5e-3
    assert res.ok


def test_noise_statistics_and_bias(plants):
    bias = (math.radians(0.3), math.radians(-0.2), 0.0)
    model = SensorModel(imu_angle_noise=math.radians(0.1), imu_angle_bias=bias)
    res = _run(plants["planar"], model, t_final=6.0, x0=np.zeros(10))
    e = res.signal("phi_meas")[:-1] - res.state("phi")[:-1]
    assert np.mean(e) == pytest.approx(bias[0], abs=3 * math.radians(0.1) / math.sqrt(e.size))
    assert np.std(e) == pytest.approx(math.radians(0.1), rel=0.1)


# --------------------------------------------------------------------------- determinism
def test_same_seed_same_run_different_seed_different_run(plants):
    a = _run(plants["planar"], NOISY, seed=7)
    b = _run(plants["planar"], NOISY, seed=7)
    c = _run(plants["planar"], NOISY, seed=8)
    assert np.array_equal(a.states, b.states)
    for name in measurement_signal_names():
        assert np.array_equal(a.signal(name), b.signal(name))
    assert not np.array_equal(a.signal("phi_meas"), c.signal("phi_meas"))
    assert a.settings["seed"] == 7


def test_generator_seed_is_used_as_is():
    g = np.random.default_rng(5)
    assert make_rng(g) is g
    with pytest.raises(BallbotInputError):
        make_rng(1.5)


# --------------------------------------------------------------------------- delays
def test_measurement_delay(plants):
    # Open loop, so the trajectory does not depend on what the controller receives: the delayed
    # measurement at sample k is the undelayed one of sample k - 2 (the first one before that).
    def run(delay):
        model = SensorModel(imu_angle_noise=NOISY.imu_angle_noise, encoder_counts_per_rev=4000,
                            delay_steps=delay)
        return simulate(plants["planar"], ZeroController(3, 0.015), x0=_x0(phi=0.01),
                        t_final=0.3, sensors=model, seed=3, fall_tilt=None)

    base, delayed = run(0), run(2)
    np.testing.assert_array_equal(base.states, delayed.states)
    for name in ("phi_meas", "x_meas", "x_dot_meas"):
        b, d = base.signal(name)[:-1], delayed.signal(name)[:-1]
        np.testing.assert_array_equal(d[2:], b[:-2])
        assert d[0] == d[1] == b[0]


class _RampController:
    """Torques that identify the sample they were computed at: u_k = k * [1, 2, 3] / 100."""

    n_outputs = 3
    dt = 0.01

    def reset(self):
        self.k = 0

    def step(self, t, measurement, reference):
        u = self.k * np.array([1.0, 2.0, 3.0]) / 100.0
        self.k += 1
        return u

    def signals(self):
        return {}

    def signal_units(self):
        return {}


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_command_delay(plants, delay):
    res = simulate(plants["planar"], _RampController(), x0=np.zeros(10), t_final=0.1,
                   delay_steps=delay, fall_tilt=None)
    k = np.arange(res.n_samples - 1)
    expected = np.maximum(k - delay, 0)[:, None] * np.array([1.0, 2.0, 3.0]) / 100.0
    np.testing.assert_allclose(res.inputs[:-1], expected, atol=0)
    np.testing.assert_allclose(res.commanded_inputs[:-1], k[:, None] * [0.01, 0.02, 0.03])
    assert res.settings.get("delay_steps", 0) == delay


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("kwargs", [
    {"imu_angle_noise": -1.0}, {"imu_rate_noise": math.nan}, {"encoder_counts_per_rev": -1},
    {"encoder_counts_per_rev": 1.5}, {"wheel_speed": "tacho"}, {"kinematics": "2d"},
    {"delay_steps": -1}, {"imu_angle_bias": (0.0, 0.0)},
])
def test_bad_sensor_model(kwargs):
    with pytest.raises(BallbotInputError):
        SensorModel(**kwargs)


def test_from_robot_takes_the_robot_file():
    s = SensorModel.from_robot(load_robot("bonci-ballbot"), delay_steps=1)
    assert s.encoder_counts_per_rev == 6533 and s.delay_steps == 1
    assert SensorModel(wheel_speed="exact").is_ideal
    assert not NOISY.is_ideal


def test_bad_simulate_arguments(plants):
    with pytest.raises(BallbotInputError, match="delay_steps"):
        simulate(plants["planar"], _controller(), x0=np.zeros(10), t_final=0.1, delay_steps=-1)
    with pytest.raises(BallbotInputError, match="sensors"):
        simulate(plants["planar"], _controller(), x0=np.zeros(10), t_final=0.1, sensors="imu")


# --------------------------------------------------------------------------- scenario files
def _scenario(tmp_path, extra: str):
    text = ("name: s\nrobot: pham-ball-segway\ncontroller:\n  kind: none\nduration: 0.1\n"
            + extra)
    path = tmp_path / "s.yaml"
    path.write_text(text)
    from ballbot.scenarios import load_scenario

    return load_scenario(str(path))


def test_scenario_sensors_section(tmp_path):
    sc = _scenario(tmp_path, "sensors:\n  imu_angle_noise_deg: 0.1\n  imu_angle_bias_deg: "
                             "[0.2, 0, 0]\n  delay_steps: 1\n  seed: 4\n"
                             "simulation:\n  delay_steps: 2\n")
    s = sc.sensors
    assert s.imu_angle_noise == pytest.approx(math.radians(0.1))
    assert s.imu_angle_bias[0] == pytest.approx(math.radians(0.2))
    assert s.encoder_counts_per_rev == 4000  # from the robot file
    assert s.delay_steps == 1 and sc.seed == 4 and sc.delay_steps == 2
    assert _scenario(tmp_path, "sensors:\n  seed: null\n").seed is None
    assert _scenario(tmp_path, "sensors: {}\n").seed == 0
    assert _scenario(tmp_path, "").sensors is None


@pytest.mark.parametrize("extra, field", [
    ("sensors:\n  imu_noise_deg: 0.1\n", "sensors.imu_noise_deg"),
    ("sensors:\n  wheel_speed: tacho\n", "sensors.wheel_speed"),
    ("sensors:\n  encoder_counts_per_rev: -3\n", "sensors.encoder_counts_per_rev"),
    ("sensors:\n  seed: 1.5\n", "sensors.seed"),
])
def test_scenario_sensors_errors(tmp_path, extra, field):
    with pytest.raises(BallbotInputError, match=field.replace(".", r"\.")):
        _scenario(tmp_path, extra)
