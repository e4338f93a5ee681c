"""Raw sensors and an estimator in the reference simulation loop (issue 11, part C).

The loop's order of operations and random draws is documented in
``ballbot.simulation.loop``'s docstring; these tests check it from outside: the readings are
what ``ballbot.imu`` gives at the recorded states with the accelerations just before each
sample, the noise is ``rng.standard_normal((K, 12))`` row by row, and the same seed gives the
same run bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import ballbot as bb
from ballbot.backends import choose_backend
from ballbot.errors import BallbotInputError
from ballbot.estimators import EstimatorSpec
from ballbot.imu import ImuModel, raw_reading, raw_reading_names, specific_force
from ballbot.metrics import estimation_error, estimation_metrics, estimator_convergence_time
from ballbot.models.factory import make_plant
from ballbot.models.states import STATE_NAMES
from ballbot.params import Imu, InertialSensor
from ballbot.robotfile import load_robot
from ballbot.scenarios import load_scenario, parse_scenario, run_scenario
from ballbot.simulation import simulate
from ballbot.simulation.disturbances import ForceImpulse
from ballbot.simulation.grid import time_grid

ROBOT = load_robot("pham-ball-segway")
DT = 0.01
IDEAL = ImuModel(imu=Imu(position=(0.0, 0.0, 0.4), sample_time=DT / 2))
NOISY = ImuModel(imu=Imu(position=(0.0, 0.0, 0.4), sample_time=DT / 2,
                         gyro=InertialSensor(noise_density=2e-4, bias=(1e-3, -2e-3, 5e-4),
                                             bias_walk=1e-4),
                         accelerometer=InertialSensor(noise_density=2e-3)),
                 encoder_counts_per_rev=4000)
PUSH = ForceImpulse(start=1.0025, duration=0.1, force=(15.0, -10.0, 0.0), height=0.5)


def _run(kind="ekf", imu=IDEAL, t_final=8.0, seed=0, model="3d", **kw):
    plant = make_plant(ROBOT, model)
    ctrl = bb.make_controller(ROBOT, "lqr", model="3d", dt=DT)
    x0 = np.zeros(10)
    x0[2], x0[3] = math.radians(3.0), math.radians(-2.0)
    return plant, simulate(plant, ctrl, x0=x0, t_final=t_final, imu=imu,
                           estimator=EstimatorSpec(kind=kind), seed=seed, **kw)


@pytest.mark.parametrize("kind", ["complementary", "ekf"])
def test_ideal_sensors_estimate_converges_to_the_truth_in_closed_loop(kind):
    # LQR on the 3D plant from 3 and -2 deg of tilt, ideal IMU 0.4 m up the body sampled twice
    # per controller period. Measured over the last 2 s (at rest): tilt 4e-5 / 2e-4 rad, rates
    # 1e-8 / 1e-4 rad/s, velocity 2e-5 / 1.5e-5 m/s (complementary / ekf); the position keeps
    # what the odometry integrated during the transient (6e-6 / 7e-4 m, docs/estimation.md)
    _, res = _run(kind)
    assert res.status == "ok"
    late = res.time[:-1] >= 6.0
    first = res.time[:-1] < 1.0
    tilt = estimation_error(res, "tilt")
    assert np.max(tilt[late]) < 5e-4
    assert np.max(tilt[late]) < 0.05 * np.max(tilt[first])  # it decays: it converges
    assert np.max(estimation_error(res, "rate")[late]) < 5e-4
    assert np.max(estimation_error(res, "velocity")[late]) < 1e-4
    assert np.max(estimation_error(res, "position")) < 2e-3
    # the controller received the estimate, not the truth
    assert not np.array_equal(res.signals["phi_meas"], res.state("phi"))


def test_accelerometer_in_the_loop_reads_the_models_accelerations():
    # every IMU sample (two per period, a push on the body that starts between two samples):
    # the ideal accelerometer against specific_force at the sample's true state with the
    # plant's derivative under the torque held before the sample and the push acting just
    # before it (start < t <= end). Same formula route, so the bound is round-off: 1e-9 m/s^2
    plant, res = _run("complementary", t_final=1.5, disturbances=(PUSH,))
    s = res.imu_samples
    n = len(res.input_names)
    xs = np.column_stack([s[name] for name in STATE_NAMES])
    tau = np.column_stack([s[f"tau_{i + 1}"] for i in range(n)])
    acc = np.column_stack([s[name] for name in ("acc_x", "acc_y", "acc_z")])
    worst = 0.0
    for k, t in enumerate(s["t"]):
        u = np.zeros(n) if k == 0 else tau[k - 1]
        q_ext = (PUSH.generalized_force(plant, xs[k]) if PUSH.start < t <= PUSH.end else None)
        x_dot = plant.dynamics(t, xs[k], u, q_ext)
        f = specific_force(xs[k], x_dot, IDEAL.imu.position, ROBOT.gravity)
        worst = max(worst, float(np.max(np.abs(acc[k] - f))))
    assert worst < 1e-9
    assert len(s["t"]) == 2 * 150  # two per period over 1.5 s
    assert np.allclose(np.diff(s["t"]), DT / 2, rtol=0, atol=1e-12)


def test_accelerometer_reads_g_at_rest_in_closed_loop():
    # upright at rest under the controller: nothing moves, the reading is [0, 0, g] (1e-12)
    plant = make_plant(ROBOT, "3d")
    ctrl = bb.make_controller(ROBOT, "lqr", model="3d", dt=DT)
    res = simulate(plant, ctrl, x0=np.zeros(10), t_final=0.5, imu=IDEAL,
                   estimator=EstimatorSpec(kind="ekf"), seed=0)
    acc = np.column_stack([res.imu_samples[n] for n in ("acc_x", "acc_y", "acc_z")])
    assert np.max(np.abs(acc - [0.0, 0.0, ROBOT.gravity])) < 1e-12


def test_noise_is_drawn_in_the_documented_order():
    # the loop's readings are raw_reading at each sample's true state and derivative with the
    # white noise of rng.standard_normal((K, 12)) row by row and the biases walked by its last
    # six columns (the loop's docstring): the compiled loop can draw the same numbers first
    plant, res = _run("ekf", imu=NOISY, t_final=0.6, seed=7)
    s = res.imu_samples
    k_n = s["t"].shape[0]
    n = len(res.input_names)
    z = np.random.default_rng(7).standard_normal((k_n, 12))
    model = NOISY.resolved(DT)
    xs = np.column_stack([s[name] for name in STATE_NAMES])
    tau = np.column_stack([s[f"tau_{i + 1}"] for i in range(n)])
    readings = np.column_stack([s[name] for name in raw_reading_names(n)])
    walk = math.sqrt(model.sample_time) * 1e-4
    g_b = np.array(model.imu.gyro.bias)
    for k in range(k_n):
        u = np.zeros(n) if k == 0 else tau[k - 1]
        x_dot = plant.dynamics(s["t"][k], xs[k], u, None)
        expect = raw_reading(model, xs[k], x_dot, readings[k, 6:], gravity=ROBOT.gravity,
                             gyro_bias=g_b, accel_bias=np.zeros(3), white=z[k, :6])
        # encoders: the recorded counts are themselves quantised (checked against the truth
        # in test_imu); here the gyro and accelerometer, to round-off
        assert np.max(np.abs(readings[k, :6] - expect[:6])) < 1e-9
        g_b = g_b + walk * z[k, 6:9]


def test_same_seed_same_run_bitwise_and_another_seed_differs():
    _, a = _run("ekf", imu=NOISY, t_final=1.0, seed=3)
    _, b = _run("ekf", imu=NOISY, t_final=1.0, seed=3)
    _, c = _run("ekf", imu=NOISY, t_final=1.0, seed=4)
    assert np.array_equal(a.states, b.states) and np.array_equal(a.inputs, b.inputs)
    assert a.signals.keys() == b.signals.keys()
    assert all(np.array_equal(a.signals[k], b.signals[k], equal_nan=True) for k in a.signals)
    assert all(np.array_equal(a.imu_samples[k], b.imu_samples[k]) for k in a.imu_samples)
    assert not np.array_equal(a.states, c.states)


def test_signals_metrics_and_units():
    _, res = _run("ekf", imu=NOISY, t_final=1.0)
    units = {"gyro_x": "rad/s", "acc_z": "m/s^2", "enc_3": "rad", "phi_meas": "rad",
             "phi_est_err": "rad", "x_est_err": "m", "x_dot_est_err": "m/s",
             "est_gyro_bias_x": "rad/s", "est_P_phi": "rad^2", "est_P_b_x": "rad^2/s^2",
             "est_innovation_x": "m/s^2", "est_accel_used": "1"}
    for name, unit in units.items():
        assert res.unit(name) == unit, name
    m = estimation_metrics(res)
    assert {u for _, u in m.values()} == {"deg", "deg/s", "m/s", "m", "s"}
    assert m["rms_tilt_estimate_error_deg"][0] <= m["peak_tilt_estimate_error_deg"][0]
    assert res.settings["imu_samples_per_period"] == 2
    assert res.settings["estimator"]["kind"] == "ekf"
    # without an estimator: no estimation metrics
    plant = make_plant(ROBOT, "3d")
    ideal = simulate(plant, bb.make_controller(ROBOT, "lqr", model="3d", dt=DT),
                     x0=np.zeros(10), t_final=0.1)
    assert estimation_metrics(ideal) == {} and ideal.imu_samples == {}


def test_convergence_time_from_a_wrong_initial_attitude():
    # the EKF started 10 deg off in roll and pitch on an ideal IMU; the convergence time is the
    # first row after which the tilt error stays <= 0.1 deg. Its definition, checked against
    # the error signal itself:
    plant = make_plant(ROBOT, "3d")
    ctrl = bb.make_controller(ROBOT, "lqr", model="3d", dt=DT)
    spec = EstimatorSpec(kind="ekf", initial_attitude=(math.radians(10), math.radians(10), 0.0),
                         attitude_std=(math.radians(10),) * 2 + (math.radians(1),),
                         accel_noise=0.1)
    res = simulate(plant, ctrl, x0=np.zeros(10), t_final=3.0, imu=IDEAL, estimator=spec, seed=0)
    assert res.status == "ok"
    t_c = estimator_convergence_time(res)
    e = estimation_error(res, "tilt")
    assert 0.0 < t_c < 3.0
    k = int(np.searchsorted(res.time, t_c))
    assert np.all(e[k:] <= math.radians(0.1)) and e[k - 1] > math.radians(0.1)
    assert estimator_convergence_time(res, threshold=1e-12) != estimator_convergence_time(res)


def test_grid_cuts_each_period_at_the_imu_samples():
    # a disturbance breakpoint at 0.022 s cuts the second IMU sub-interval of period 1
    g = time_grid(0.015, 0.03, [0.022], rk4_substeps=15, imu_samples=3)
    segs0 = [(round(a, 12), round(b, 12), n, s) for a, b, n, s in g.sampled_segments(0)]
    assert segs0 == [(0.0, 0.005, 5, True), (0.005, 0.01, 5, True), (0.01, 0.015, 5, True)]
    segs1 = [(round(a, 12), round(b, 12), s) for a, b, _, s in g.sampled_segments(1)]
    assert segs1 == [(0.015, 0.02, True), (0.02, 0.022, True), (0.022, 0.025, False),
                     (0.025, 0.03, True)]
    # one sample per period: the grid without raw sensors
    a, b = time_grid(0.015, 0.1, [0.02], 15), time_grid(0.015, 0.1, [0.02], 15, imu_samples=1)
    assert np.array_equal(a.st0, b.st0) and np.array_equal(a.sn, b.sn)


def test_scenario_backends_auto_runs_raw_sensors_compiled_and_falls_back_off_the_3d_model():
    # a 3D scenario with an LQR and raw sensors: the compiled loop runs it (issue 11's compiled
    # raw path, tests/test_fastsim_estimators.py); the same on the planar model falls back and
    # 'fast' says why in one line
    pytest.importorskip("numba")
    sc = parse_scenario({"name": "raw", "robot": "pham-ball-segway", "model": "3d",
                         "controller": {"kind": "lqr"}, "sample_time": 0.01, "duration": 0.1,
                         "imu": {}, "estimator": {}})
    assert choose_backend(sc, "auto").name == "fast"
    planar = replace(sc, model="planar")
    choice = choose_backend(planar, "auto")
    assert choice.name == "reference" and "3d model" in choice.note
    with pytest.raises(BallbotInputError) as info:
        choose_backend(planar, "fast")
    msg = str(info.value)
    assert "'fast' cannot run" in msg and "3d model" in msg and "\n" not in msg
    assert choose_backend(sc, "reference").name == "reference"


def test_simulate_refuses_half_a_raw_path():
    plant = make_plant(ROBOT, "3d")
    ctrl = bb.make_controller(ROBOT, "lqr", model="3d", dt=DT)
    with pytest.raises(BallbotInputError, match="together"):
        simulate(plant, ctrl, x0=np.zeros(10), t_final=0.1, imu=IDEAL)
    with pytest.raises(BallbotInputError, match="whole multiple"):
        simulate(plant, ctrl, x0=np.zeros(10), t_final=0.1, estimator=EstimatorSpec(),
                 imu=replace(IDEAL, imu=replace(IDEAL.imu, sample_time=0.003)))


@pytest.mark.parametrize("name", ["pham-balance-raw-imu", "pham-impulse-raw-imu"])
def test_pham_raw_imu_scenarios_end_ok_short(name):
    res = run_scenario(replace(load_scenario(name), duration=2.0))
    assert res.status == "ok" and "phi_est_err" in res.signals


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pham-balance-raw-imu", "pham-impulse-raw-imu",
                                  "pham-exp-station-keeping-raw-imu"])
def test_pham_raw_imu_scenarios_end_ok(name):
    res = run_scenario(load_scenario(name))
    assert res.status == "ok"
    # what docs/estimation.md reports: the EKF's tilt error stays below a degree RMS
    assert estimation_metrics(res)["rms_tilt_estimate_error_deg"][0] < 1.0


def test_simulate_command_writes_the_estimate_plot_and_metrics(tmp_path, capsys):
    # the normal plotting job (the plot processes of `ballbot simulate`) draws estimate.png for
    # a run with an estimator; summary.json has the estimation metrics with their units, and
    # the time series the raw readings and the errors with theirs
    from ballbot.cli import main
    from ballbot.resultfiles import read_summary, read_units

    out = tmp_path / "run"
    assert main(["simulate", "pham-balance-raw-imu", "--duration", "0.5", "--out",
                 str(out)]) == 0
    capsys.readouterr()
    assert (out / "estimate.png").stat().st_size > 0 and (out / "tilt.png").is_file()
    metrics = read_summary(out / "summary.json")["metrics"]
    assert metrics["rms_tilt_estimate_error_deg"]["unit"] == "deg"
    assert metrics["estimator_convergence_time_s"]["unit"] == "s"
    units = read_units(out / "timeseries.csv")
    assert units["gyro_x"] == "rad/s" and units["phi_est_err"] == "rad"
    assert units["est_innovation_x"] == "m/s^2"
