"""The estimators (ballbot.estimators) offline on truth trajectories, and their C builds.

Truths:

* ``rotation``: the body turning about the ball centre with the ball at rest (roll, pitch and yaw
  sinusoids plus a steady turn), the IMU at the ball centre: the accelerometer reads gravity
  alone, so the filters' measurement model is exact and an ideal IMU must give the true
  attitude up to the integration of the gyro (Heun's rule, second order in dt); the wheel
  angles are the integral of ``W omega_rel = -W Omega`` (the ball does not turn), by
  ``solve_ivp`` to 1e-12;
* ``closed_loop``: the 3D plant under the LQR at 100 Hz, from rest: a 1.1 m ramp of the
  reference and a push on the body, the IMU 0.4 m up the body; wheel angles integrated with the
  plant (``simulate``'s ``wheel_angle_i``), accelerations from ``plant.dynamics`` with the
  torques and the push acting at each sample.

Readings come from ``ballbot.imu`` (ideal, or noisy with a seeded generator); each estimator's
Python target runs over them; its C build is compared with it on the same readings.
"""

from __future__ import annotations

import functools
import math
import shutil

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.stats import chi2

import ballbot as bb
from ballbot.drives import wheel_speed_matrix
from ballbot.errors import BallbotInputError
from ballbot.estimators import ESTIMATOR_KINDS, EstimatorSpec, LawEstimator, estimator_law
from ballbot.estimators.laws import kinematics as kin
from ballbot.estimators.spec import parse_estimator
from ballbot.imu import ImuModel, RawSensors, body_rate, raw_reading, raw_reading_names
from ballbot.law.definition import LawDefinition, Port
from ballbot.law.layout import Layout
from ballbot.models.factory import make_plant
from ballbot.models.newton_euler import euler_rate_matrix, rotation
from ballbot.models.states import STATE_NAMES
from ballbot.params import Imu, InertialSensor
from ballbot.robotfile import load_robot
from ballbot.sensors import SensorModel
from ballbot.simulation import simulate
from ballbot.simulation.disturbances import ForceImpulse
from ballbot.simulation.references import Ramp
from ballbot.targets.c import C_FLAGS, c_library
from ballbot.targets.sil import CLaw
from ballbot.yamlfields import Fields

HAS_CC = shutil.which("cc") is not None or shutil.which("gcc") is not None
needs_cc = pytest.mark.skipif(not HAS_CC, reason="no C compiler on this machine (the C target "
                                                  "is tested where one is)")
DT = 0.01
ROBOT = load_robot("pham-ball-segway")
DEG = math.pi / 180.0


# --------------------------------------------------------------------------- truths
def _rotation_q(t):
    amp, freq, phase = (0.08, 0.06, 0.3), (1.3, 0.9, 0.4), (0.0, 0.7, 0.2)
    q, qd, qdd = (np.zeros((t.size, 5)) for _ in range(3))
    for i in range(3):
        arg = freq[i] * t + phase[i]
        q[:, 2 + i] = amp[i] * np.sin(arg)
        qd[:, 2 + i] = amp[i] * freq[i] * np.cos(arg)
        qdd[:, 2 + i] = -amp[i] * freq[i] ** 2 * np.sin(arg)
    q[:, 4] += 0.2 * t
    qd[:, 4] += 0.2
    return q, qd, qdd


@functools.lru_cache(maxsize=4)
def rotation_truth(n: int = 3000):
    """(states, derivatives, wheel angles) at the IMU samples k dt, k < n."""
    t = np.arange(n) * DT
    q, qd, qdd = _rotation_q(t)
    w = wheel_speed_matrix(ROBOT.drive, ROBOT.ball.radius)

    def rhs(tt, _z):
        a, b, _ = _rotation_q(np.array([tt]))
        return -w @ body_rate(np.concatenate([a[0], b[0]]))

    sol = solve_ivp(rhs, (0.0, t[-1]), np.zeros(3), t_eval=t, rtol=1e-12, atol=1e-14)
    return np.hstack([q, qd]), np.hstack([qd, qdd]), sol.y.T


CLOSED_LOOP_IMU = Imu(position=(0.0, 0.0, 0.4))


@functools.lru_cache(maxsize=1)
def closed_loop_truth():
    plant = make_plant(ROBOT, "3d")
    ctrl = bb.make_controller(ROBOT, "lqr", model="3d", dt=DT)
    x0 = np.zeros(10)
    x0[4] = 0.5
    push = ForceImpulse(start=4.0, duration=0.1, force=(20.0, -10.0, 0.0), height=0.5)
    res = simulate(plant, ctrl, x0=x0, t_final=10.0, disturbances=(push,),
                   reference=Ramp(target=(1.0, 0.5), speed=0.5, t0=0.5, yaw=0.5),
                   sensors=SensorModel(wheel_speed="exact"))  # records the wheel angles
    assert res.status == "ok"
    xs = res.states
    wheels = np.column_stack([res.signals[f"wheel_angle_{i + 1}"] for i in range(3)])
    xds = []
    for t, x, u in zip(res.time, xs, res.inputs, strict=True):
        q_ext = push.generalized_force(plant, x) if push.active(t) else None
        xds.append(plant.dynamics(t, x, u, q_ext))
    return xs, np.array(xds), wheels, res.inputs


def _readings(model, xs, xds, wheels, seed=None):
    model = model.resolved(DT)
    if seed is None:
        return np.array([raw_reading(model, x, xd, a, gravity=ROBOT.gravity)
                         for x, xd, a in zip(xs, xds, wheels, strict=True)])
    sensors = RawSensors(model, ROBOT.gravity, np.random.default_rng(seed))
    return np.array([sensors.sample(x, xd, a) for x, xd, a in zip(xs, xds, wheels, strict=True)])


def _estimator(kind, imu=None, x0=None, **tuning):
    return LawEstimator.build(EstimatorSpec(kind=kind, **tuning), ROBOT, DT, imu=imu, x0=x0)


# --------------------------------------------------------------------------- the law pieces
def test_law_kinematics_equal_the_models_matrices():
    rng = np.random.default_rng(0)
    for _ in range(20):
        phi, theta, psi = rng.uniform(-1.2, 1.2, 3)
        v = rng.normal(size=3)
        rot = rotation(phi, theta, psi)
        e = euler_rate_matrix(theta, psi)
        assert np.allclose(kin.rotate(phi, theta, psi, *v), rot @ v, atol=1e-14)
        assert np.allclose(kin.rotate_back(phi, theta, psi, *v), rot.T @ v, atol=1e-14)
        assert np.allclose(kin.euler_rate_times(theta, psi, *v), e @ v, atol=1e-14)
        # euler_rates inverts Omega = R^T E q_dot
        assert np.allclose(kin.euler_rates(phi, theta, *(rot.T @ e @ v)), v, atol=1e-12)
        g = kin.gravity_in_body(phi, theta, 9.81)
        assert np.allclose(g, rot.T @ [0.0, 0.0, 9.81], atol=1e-14)
        assert np.allclose(kin.gravity_tilt(*g), (phi, theta), atol=1e-14)
        assert np.allclose(kin.cross(*v, *g), np.cross(v, g), atol=1e-14)


def test_ports_are_the_raw_reading_the_last_torques_and_the_state():
    for kind in ESTIMATOR_KINDS:
        d, _ = estimator_law(EstimatorSpec(kind=kind), ROBOT, DT)
        assert tuple(p.name for p in d.measurement) == raw_reading_names(3)
        assert tuple(p.name for p in d.reference) == ("tau_1", "tau_2", "tau_3")
        assert tuple(p.name for p in d.command) == STATE_NAMES
        assert d.dt == DT


# --------------------------------------------------------------------------- ideal sensors
@pytest.mark.parametrize("kind", ESTIMATOR_KINDS)
def test_ideal_sensors_rotation_gives_the_true_state(kind):
    """Exact measurement model: errors are the gyro integration's (Heun, O(dt^2) per unit
    time) and, for the velocity, the encoder difference's lag: the estimate is the mean
    velocity over the last period, off the instant's by up to ``max|a_ball| dt / 2`` (zero
    here: the ball is at rest) plus the midpoint rule's O(dt^2)."""
    xs, xds, wheels = rotation_truth()
    est = _estimator(kind, x0=xs[0])
    e = est.run(_readings(ImuModel(), xs, xds, wheels)) - xs
    assert np.max(np.abs(e[:, 2:4])) <= 5e-6  # tilt [rad]; measured 1.0e-6, 1.6e-6
    # yaw: the EKF's z bias, seen only through the tilt, absorbs some of the integration error
    # (measured 1e-6 rad/s: 3.4e-5 rad over 30 s; the complementary filter: 9e-7 rad)
    assert np.max(np.abs(e[:, 4])) <= (1e-4 if kind == "ekf" else 5e-6)
    assert np.max(np.abs(e[:, 7:10])) <= 1e-5  # Euler rates [rad/s]; measured 1.3e-6
    assert np.max(np.abs(e[:, 0:2])) <= 5e-6  # position [m]; measured 6e-7
    lag = 0.55 * DT * np.max(np.abs(xds[:, 5:7]))
    assert np.max(np.abs(e[1:, 5:7])) <= lag + 1e-6  # velocity after the first sample
    if kind == "ekf":
        assert max(abs(v) for k, v in est.signals().items() if k.startswith("gyro_bias")) < 1e-4


@pytest.mark.parametrize("kind", ESTIMATOR_KINDS)
def test_ideal_sensors_closed_loop_converge_as_the_robot_comes_to_rest(kind):
    """While the robot accelerates, the compensation of the mounting point's acceleration lags
    by about one period (the ball's from the odometry's velocity difference, the rotation's from
    the gyro's), and the accelerometer's gravity direction is off by what it misses: the tilt
    error is bounded by a small fraction of the tilt (measured below). At rest (the last
    second: after the 1.1 m ramp and the push) every error but the position's vanishes; the
    position keeps what the odometry integrated during the transients (attitude error times
    distance)."""
    xs, xds, wheels, _ = closed_loop_truth()
    est = _estimator(kind, imu=CLOSED_LOOP_IMU, x0=xs[0])
    y = _readings(ImuModel(imu=CLOSED_LOOP_IMU), xs, xds, wheels)
    e = est.run(y) - xs
    tilt = np.max(np.abs(xs[:, 2:4]))
    assert tilt > 0.05  # the push tilts the body by 6 deg
    # [rad]; measured 3.6e-3 (complementary), 7.9e-3 (EKF) for a 0.11 rad tilt
    assert np.max(np.abs(e[:, 2:4])) <= 0.15 * tilt
    end = e[-100:]
    assert np.max(np.abs(end[:, 2:4])) <= 5e-5  # tilt [rad]; measured 7e-6 (both)
    assert np.max(np.abs(end[:, 4])) <= 2e-4  # yaw [rad]; measured 5e-6, 5.9e-5 (EKF: z bias)
    assert np.max(np.abs(end[:, 5:10])) <= 2e-4  # [m/s, rad/s]; measured 4.8e-5 (both)
    assert np.max(np.abs(end[:, 0:2])) <= 1e-3  # [m] after 1.2 m; measured 1.3e-7, 1.6e-4
    # without compensating the mounting point's acceleration, the tilt error is far larger
    plain = _estimator(kind, imu=CLOSED_LOOP_IMU, x0=xs[0], compensate_ball=False,
                       compensate_rotation=False)
    e_plain = plain.run(y) - xs
    assert np.max(np.abs(e_plain[:, 3])) > 2.0 * np.max(np.abs(e[:, 3]))


# --------------------------------------------------------------------------- noise
N_G, N_B, N_A = 1e-3, 1e-4, 0.02  # rad/s/sqrt(Hz), rad/s/sqrt(s), m/s^2/sqrt(Hz)
ATT_STD, BIAS_STD = (0.05, 0.05, 0.01), 0.01  # rad, rad/s


def _nees_runs(n_runs, n_samples, *, overconfident=1.0, first_seed=100):
    """NEES of the EKF state [attitude, bias] per run and sample, the truth's initial attitude
    and constant bias drawn from the filter's own prior (so that they are consistent)."""
    xs, xds, wheels = rotation_truth(n_samples)
    out = np.zeros((n_runs, n_samples))
    for m in range(n_runs):
        rng = np.random.default_rng(first_seed + m)
        bias = rng.normal(0.0, BIAS_STD, 3)
        att0 = xs[0, 2:5] + rng.normal(size=3) * np.array(ATT_STD)
        model = ImuModel(imu=Imu(sample_time=DT, accelerometer=InertialSensor(noise_density=N_A),
                                 gyro=InertialSensor(noise_density=N_G, bias=tuple(bias),
                                                     bias_walk=N_B)))
        sensors = RawSensors(model, ROBOT.gravity, rng)
        est = _estimator("ekf", x0=xs[0], gyro_noise=N_G * overconfident, bias_walk=N_B,
                         accel_noise=N_A / math.sqrt(DT) * overconfident, attitude_std=ATT_STD,
                         bias_std=BIAS_STD, initial_attitude=tuple(att0))
        est.reset()
        law = est.runner
        for k in range(n_samples):
            true_bias = sensors.gyro_bias.copy()
            u = est.step(sensors.sample(xs[k], xds[k], wheels[k]))
            err = np.concatenate([u[2:5] - xs[k, 2:5], law.state.bias - true_bias])
            p = np.array(law.state.P)
            assert np.allclose(p, p.T, rtol=0, atol=0)  # symmetric to the bit
            out[m, k] = err @ np.linalg.solve(p, err)
        assert np.all(np.linalg.eigvalsh(p) > 0.0)
    return out


def _nees_checks(nees):
    """Consistency (Bar-Shalom et al. 2001, 5.4.2): with M runs the average NEES at a time is
    chi-square with 6 M degrees of freedom over M. The fraction of times (after the first
    second) inside its 95 % interval must be >= 90 % (95 % expected), and the average over
    all runs and times inside the same interval (the time average varies less: conservative)."""
    m = nees.shape[0]
    lo, hi = chi2.ppf([0.025, 0.975], 6 * m) / m
    avg = nees[:, 100:].mean(axis=0)
    inside = np.mean((avg >= lo) & (avg <= hi))
    return inside, float(nees[:, 100:].mean()), (lo, hi)


def test_ekf_error_matches_its_covariance_nees():
    inside, mean, (lo, hi) = _nees_checks(_nees_runs(4, 1500))
    assert inside >= 0.90  # measured 0.99
    assert lo <= mean <= hi  # [3.1, 9.8]; measured 6.07 for 6 states


@pytest.mark.slow
def test_ekf_nees_long_run_and_an_overconfident_filter_fails():
    inside, mean, (lo, hi) = _nees_checks(_nees_runs(20, 3000))
    assert inside >= 0.90 and lo <= mean <= hi
    # the same test fails a filter that trusts its sensors 3 times too much
    inside, mean, (lo, hi) = _nees_checks(_nees_runs(20, 1000, overconfident=1.0 / 3.0))
    assert mean > hi and inside < 0.5


# --------------------------------------------------------------------------- initial attitude
@pytest.mark.parametrize("kind, tuning, settle", [
    ("complementary", {"time_constant": 0.5}, 3.0),
    ("ekf", {"attitude_std": (10 * DEG, 10 * DEG, 0.1 * DEG), "accel_noise": 0.1}, 0.5),
])
def test_convergence_from_a_wrong_initial_attitude(kind, tuning, settle):
    """Started 10 deg off in roll and pitch (the yaw, unobservable without a heading sensor, is
    started right): the complementary filter's tilt error decays as exp(-t / tau) (first
    order: 10 deg e^-6 = 0.025 deg at 3 s = 6 tau), the EKF's within a few samples, given an
    initial standard deviation that covers the error. Noisy IMU (gyro 0.01 deg/s/sqrt(Hz),
    accelerometer 0.002 m/s^2/sqrt(Hz)); 'converged': below 0.1 deg from ``settle`` on."""
    xs, xds, wheels = rotation_truth(600)
    model = ImuModel(imu=Imu(gyro=InertialSensor(noise_density=0.01 * DEG),
                             accelerometer=InertialSensor(noise_density=0.002)))
    y = _readings(model, xs, xds, wheels, seed=4)
    wrong = tuple(xs[0, 2:5] + np.array([10 * DEG, -10 * DEG, 0.0]))
    est = _estimator(kind, x0=xs[0], initial_attitude=wrong, **tuning)
    e = est.run(y)[:, 2:4] - xs[:, 2:4]
    t = np.arange(len(xs)) * DT
    assert np.max(np.abs(e[t >= settle])) <= 0.1 * DEG
    if kind == "complementary":
        # a first-order filter: the error decays at the rate 1 / tau; the gyro integrated at
        # the wrong attitude couples roll and pitch errors while the body turns, which slows
        # it a little (measured: 1.83 / s over the first 2 s, for 2 / s)
        size = np.abs(e).max(axis=1)
        rate = -math.log(size[t >= 2.0][0] / size[0]) / 2.0
        assert 0.85 / 0.5 <= rate <= 1.05 / 0.5
    else:  # the first update, with a gain for an initial error of 10 deg, removes almost all
        assert np.max(np.abs(e[0])) <= 1 * DEG


# --------------------------------------------------------------------------- C targets
FLOAT_BOUND = {"attitude": 1e-5, "position": 2e-5, "rates": 3e-5}
"""Largest |float build - Python| over the noisy closed-loop run: attitude [rad], position [m],
velocities and rates [m/s, rad/s]; measured 1.2e-6, 1.6e-6, 2.7e-6 (docs/estimation.md)."""


def _noisy_closed_loop_readings():
    xs, xds, wheels, inputs = closed_loop_truth()
    model = ImuModel(imu=Imu(position=CLOSED_LOOP_IMU.position,
                             gyro=InertialSensor(noise_density=0.01 * DEG, bias_walk=1e-4),
                             accelerometer=InertialSensor(noise_density=0.002)),
                     encoder_counts_per_rev=4000)
    return _readings(model, xs, xds, wheels, seed=9), inputs


@needs_cc
@pytest.mark.parametrize("kind", ESTIMATOR_KINDS)
def test_c_build_equals_the_python_target(kind):
    y, inputs = _noisy_closed_loop_readings()
    est = _estimator(kind, imu=CLOSED_LOOP_IMU, velocity_time_constant=0.02,
                     accel_gate=3.0)
    builds = {real: CLaw.from_library(c_library(est.definition, est.params, real=real,
                                                prefix="ballbot_estimator"))
              for real in ("double", "float")}
    est.reset()
    worst = {"attitude": 0.0, "position": 0.0, "rates": 0.0}
    for yk, uk in zip(y, inputs, strict=True):
        py = est.step(yk, uk)
        c = builds["double"].step(yk, uk)
        f = builds["float"].step(yk, uk)
        assert np.all(np.abs(c - py) <= 1e-12 * np.maximum(1.0, np.abs(py)))
        sp, sc = est.signals(), builds["double"].signal_values()
        assert sp.keys() == sc.keys()
        assert all(abs(sp[k] - sc[k]) <= 1e-12 * max(1.0, abs(sp[k])) for k in sp)
        d = np.abs(f - py)
        worst["attitude"] = max(worst["attitude"], float(np.max(d[2:5])))
        worst["position"] = max(worst["position"], float(np.max(d[0:2])))
        worst["rates"] = max(worst["rates"], float(np.max(d[5:10])))
    assert all(worst[k] <= FLOAT_BOUND[k] for k in worst), worst


@needs_cc
def test_perturbing_one_coefficient_changes_both_targets():
    y, inputs = _noisy_closed_loop_readings()
    y, inputs = y[:200], inputs[:200]
    for kind, field, index in (("complementary", "time_constant", None),
                               ("ekf", "J", (0, 1))):
        est = _estimator(kind, imu=CLOSED_LOOP_IMU)
        layout = est.definition.params
        values = layout.as_dict(est.params)
        if index is None:
            values[field] *= 1.001
        else:
            values[field][index] *= 1.001
        perturbed = layout.make(values)
        runs = {}
        for name, params in (("base", est.params), ("perturbed", perturbed)):
            c = CLaw.from_library(c_library(est.definition, params, prefix="ballbot_estimator"))
            py = est.definition.instance(params)
            runs[name] = (np.array([py.step(a, b) for a, b in zip(y, inputs, strict=True)]),
                          np.array([c.step(a, b) for a, b in zip(y, inputs, strict=True)]))
        for name in runs:
            assert np.array_equal(*runs[name])
        assert not np.array_equal(runs["base"][0], runs["perturbed"][0])


@needs_cc
def test_a_local_only_assigned_compiles_clean(module_from_text):
    """Law core: C compilers warn of a variable set but not used (an entry of a returned tuple
    the law does not need); the printer casts such locals to void."""
    module = module_from_text(
        "law_unused",
        "from ballbot.law.types import Command, Measurement, Params, Reference, Signals, "
        "State, Work\n\n\n"
        "def pair(a: float) -> tuple[float, float]:\n    return a, 2.0 * a\n\n\n"
        "def reset(p: Params, s: State) -> None:\n    pass\n\n\n"
        "def step(p: Params, s: State, w: Work, y: Measurement, r: Reference, u: Command,\n"
        "         o: Signals) -> None:\n    x, unused = pair(y[0])\n    u[0] = x\n")
    d = LawDefinition(name="unused", modules=(module,), params=Layout("P", "params", []),
                      state=Layout("S", "state", []), work=Layout("W", "work", []),
                      signals=Layout("O", "signals", []), measurement=(Port("a", "1"),),
                      reference=(Port("b", "1"),), command=(Port("c", "1"),), dt=0.1)
    lib = c_library(d, d.params.make())
    assert "(void)unused;" in lib.source
    assert "-Werror" in C_FLAGS
    assert CLaw.from_library(lib).step(np.array([1.5]), np.zeros(1))[0] == 1.5


# --------------------------------------------------------------------------- tuning as data
def test_estimator_section_reads_si_with_kind_specific_keys():
    spec = parse_estimator(Fields("s.yaml", {
        "kind": "ekf", "gyro_noise_density_deg_per_s_per_sqrt_hz": 0.02, "accel_noise": 0.3,
        "attitude_std_deg": [2, 2, 1], "initial_attitude": {"phi_deg": 10},
        "accel_gate": 2.0, "compensate_ball": False}, "estimator"))
    assert spec.gyro_noise == pytest.approx(0.02 * DEG, rel=1e-15)
    assert spec.initial_attitude == pytest.approx((10 * DEG, 0.0, 0.0), rel=1e-15)
    assert spec.attitude_std[0] == pytest.approx(2 * DEG) and spec.accel_gate == 2.0
    assert not spec.compensate_ball and spec.compensate_rotation
    assert parse_estimator(Fields("s.yaml", {}, "estimator")) == EstimatorSpec()
    c = parse_estimator(Fields("s.yaml", {"kind": "complementary", "time_constant": 0.4},
                               "estimator"))
    assert c.time_constant == 0.4 and "time_constant_s" in c.describe()


@pytest.mark.parametrize("data, field, allowed", [
    ({"kind": "complementary", "accel_noise": 0.3}, "estimator.accel_noise", "unknown field"),
    ({"kind": "ekf", "time_constant": 1.0}, "estimator.time_constant", "unknown field"),
    ({"kind": "ekf", "accel_noise": 0}, "estimator.accel_noise", "> 0"),
    ({"initial_attitude": "level"}, "estimator.initial_attitude", "accelerometer"),
    ({"initial_attitude": {"theta_deg": 95}}, "estimator.initial_attitude.theta_deg", "<= 89"),
    ({"compensate_ball": "yes"}, "estimator.compensate_ball", "true or false"),
])
def test_estimator_section_errors_are_one_line(data, field, allowed):
    with pytest.raises(BallbotInputError) as info:
        parse_estimator(Fields("s.yaml", data, "estimator"))
    msg = str(info.value)
    assert "\n" not in msg and f"field '{field}'" in msg and allowed in msg


def test_planar_kinematics_give_the_planar_plants_velocity():
    """On the planar model the encoders turn with its own kinematics (omega_ball = omega_rel +
    Euler rates); the odometry with ``kinematics='planar'`` reads them back."""
    plant = make_plant(ROBOT, "planar")
    ctrl = bb.make_controller(ROBOT, "lqr", model="planar", dt=DT)
    x0 = np.zeros(10)
    x0[2], x0[3] = 0.02, -0.03
    res = simulate(plant, ctrl, x0=x0, t_final=3.0, sensors=SensorModel(wheel_speed="exact"))
    xs = res.states
    xds = np.array([plant.dynamics(t, x, u) for t, x, u in zip(res.time, xs, res.inputs,
                                                               strict=True)])
    wheels = np.column_stack([res.signals[f"wheel_angle_{i + 1}"] for i in range(3)])
    y = _readings(ImuModel(), xs, xds, wheels)
    errs = {}
    for kinematics in ("planar", "3d"):
        spec = EstimatorSpec(kind="complementary", initial_attitude=tuple(x0[2:5]))
        est = LawEstimator.build(spec, ROBOT, DT, x0=x0, kinematics=kinematics)
        errs[kinematics] = np.max(np.abs(est.run(y)[-50:, 5:7] - xs[-50:, 5:7]))
    assert errs["planar"] <= 1e-4 and errs["planar"] < errs["3d"]
