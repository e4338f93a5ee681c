"""Sensor models and computation delay in the compiled loop (ballbot.fastsim) vs the reference.

The compiled loop integrates the wheel angles with the same RK4 stages (RK45: in the same
error-controlled state) as ``ballbot.simulation.simulate`` does, draws the IMU noise from the
same Generator in the same order and runs the estimator with the same operations, so the runs
agree to rounding: states 1e-12, torques 1e-10 and the recorded signals (what the controller
received, wheel angles and speeds, encoder readings, and the law's own signals) 1e-12 (relative
to their size, or absolute) at the control samples, as the ideal loop (tests/test_fastsim.py).
The rounding differences that remain (numpy's matrix products and trigonometric functions
against the kernel's sums and libm) could move an encoder reading by a whole count only if a
wheel angle fell within ~1e-16 rad of a count boundary at a sample; no run here does. Batch
against single runs: bitwise.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballbot.controllers.registry import make_controller
from ballbot.robotfile import load_robot
from ballbot.sensors import SensorModel, count_resolution
from ballbot.simulation import ForceImpulse, simulate

pytest.importorskip("numba")

from ballbot.errors import BallbotInputError  # noqa: E402
from ballbot.fastsim import simulate_batch, simulate_fast  # noqa: E402
from ballbot.fastsim.sensors import prepare_hardware  # noqa: E402
from ballbot.models.threed import Ballbot3D  # noqa: E402

NOISY = SensorModel(imu_angle_noise=math.radians(0.05), imu_rate_noise=math.radians(0.2),
                    imu_angle_bias=(0.002, -0.001, 0.003), imu_rate_bias=0.001,
                    encoder_counts_per_rev=4000, wheel_speed="difference", delay_steps=2)
"""Noise, bias, quantisation, difference wheel speeds and a measurement delay."""

PLANAR = SensorModel(imu_rate_noise=math.radians(0.1), encoder_counts_per_rev=1000,
                     wheel_speed="exact", kinematics="planar")
"""Rate noise only, exact wheel speeds, the planar estimator on the 3D plant."""


@pytest.fixture(scope="module")
def pham():
    return load_robot("pham-ball-segway")


@pytest.fixture(scope="module")
def plant(pham):
    return Ballbot3D(pham)


@pytest.fixture(scope="module")
def ctrl(pham):
    return make_controller(pham, "pham-double-loop", dt=0.015, torque_limit=8.0)


def _x0():
    x0 = np.zeros(10)
    x0[[2, 3, 4]] = math.radians(2.0), math.radians(-1.5), 0.5
    return x0


KICK = (ForceImpulse(start=1.0, duration=0.1, force=(30.0, -20.0, 0.0), height=0.38),)


def _pair(plant, ctrl, integrator, **kw):
    """(fast, reference) runs of the same case."""
    if integrator == "rk4":
        fast = simulate_fast(plant, ctrl, integrator="rk4", step=1e-3, **kw)
        ref = simulate(plant, ctrl, integrator="rk4", rk4_substeps=15, **kw)
    else:
        tol = dict(rtol=1e-10, atol=1e-12)
        fast = simulate_fast(plant, ctrl, integrator="rk45", **tol, **kw)
        ref = simulate(plant, ctrl, integrator="rk45", **tol, **kw)
    return fast, ref


def _assert_agree(fast, ref, states=1e-12):
    assert (fast.status, fast.t_end) == (ref.status, pytest.approx(ref.t_end, abs=1e-12))
    np.testing.assert_array_equal(fast.time[:-1], ref.time[:-1])  # the samples
    assert fast.time[-1] == pytest.approx(ref.time[-1], abs=1e-12)  # the end (a crossing)
    np.testing.assert_allclose(fast.states, ref.states, rtol=0.0, atol=states)
    np.testing.assert_allclose(fast.inputs, ref.inputs, rtol=0.0, atol=1e-10)
    assert "actuator_limited" in fast.signals, "the run records the hardware signals"
    # the reference's signals, the controller's and the hardware's, in its order
    assert list(fast.signals) == list(ref.signals)
    for name, values in fast.signals.items():
        np.testing.assert_allclose(values, ref.signals[name], rtol=1e-12, atol=1e-12,
                                   err_msg=name)
    for key in ("sensors", "actuators", "delay_steps", "seed"):
        assert fast.settings[key] == ref.settings[key]


def test_noise_is_drawn_as_the_reference_draws_it(plant):
    """One standard_normal block == the reference's draws per sample (noise_draws), angles then
    rates; scaled, the numbers of normal(0, s, 3) (what the reference drew before the law)."""
    from ballbot.sensors import noise_draws

    hw = prepare_hardware(plant, None, NOISY, 0, 5, 1, 40, 0.015)
    rng = np.random.default_rng(5)
    old = np.random.default_rng(5)
    for k in range(40):
        np.testing.assert_array_equal(hw.h_noise[0, k], noise_draws(NOISY, rng))
        angle = old.normal(0.0, NOISY.imu_angle_noise, 3)
        rate = old.normal(0.0, NOISY.imu_rate_noise, 3)
        np.testing.assert_array_equal(NOISY.imu_angle_noise * hw.h_noise[0, k, :3], angle)
        np.testing.assert_array_equal(NOISY.imu_rate_noise * hw.h_noise[0, k, 3:], rate)
    only_rates = prepare_hardware(plant, None, PLANAR, 0, 5, 1, 40, 0.015)
    rng = np.random.default_rng(5)
    for k in range(40):
        np.testing.assert_array_equal(only_rates.h_noise[0, k], noise_draws(PLANAR, rng))
    assert not np.any(only_rates.h_noise[0, :, :3])


def test_kernel_wheel_speeds_and_table_columns(plant):
    """The compiled W A(q) q_dot is Ballbot3D.wheel_speeds; the Python tables match the kernel."""
    from ballbot.controllers.registry import make_controller
    from ballbot.fastsim import sensors
    from ballbot.fastsim.batch import controller_law, fast_controller
    from ballbot.fastsim.compiled import load_kernel

    lqr = fast_controller(make_controller(plant.robot, "lqr", dt=0.01))
    kernel = load_kernel(plant.options, controller_law(lqr)[0])
    rng = np.random.default_rng(4)
    out = np.empty(3)
    for _ in range(50):
        x = rng.normal(size=10)
        kernel._wheel_speeds(x, plant.parameters, np.ascontiguousarray(plant.wheel_speed_matrix.T),
                             out)
        np.testing.assert_allclose(out, plant.wheel_speeds(x), rtol=1e-14, atol=1e-14)
    names = ("H_AUG", "H_SENS", "H_CDELAY")
    assert [getattr(kernel, k) for k in names] == [getattr(sensors, "_" + k) for k in names]


@pytest.mark.parametrize("integrator", ["rk4", "rk45"])
@pytest.mark.parametrize("model", [NOISY, PLANAR], ids=["noisy", "planar-exact"])
def test_sensors_and_delay_equal_reference(plant, ctrl, integrator, model):
    kw = dict(x0=_x0(), t_final=3.0, disturbances=KICK, torque_limit=8.0, sensors=model,
              delay_steps=1, seed=11)
    fast, ref = _pair(plant, ctrl, integrator, **kw)
    assert ref.status == "ok"
    _assert_agree(fast, ref)
    # the effects are there: the controller saw noisy, quantised, delayed estimates ...
    q = count_resolution(model.encoder_counts_per_rev)
    enc = np.array([fast.signals[f"encoder_angle_{i}"] for i in (1, 2, 3)])
    np.testing.assert_allclose(enc / q, np.round(enc / q), rtol=0.0, atol=1e-9)
    assert np.ptp(enc) > 100 * q
    noise = fast.signals["theta_dot_meas"][:-1] - fast.states[:-1, 8]
    assert np.std(noise) > 0.5 * model.imu_rate_noise
    # ... and torques applied one sample after they were computed (zeros first)
    np.testing.assert_array_equal(fast.inputs[0], 0.0)
    np.testing.assert_array_equal(fast.inputs[1:-1], np.clip(fast.commanded_inputs[:-2],
                                                            -8.0, 8.0))


@pytest.mark.parametrize("integrator", ["rk4", "rk45"])
def test_fall_with_sensors_and_the_generator_state(pham, plant, integrator):
    """The crossing, the wheel angles there, and a Generator left as the reference leaves it."""
    none = make_controller(pham, "none", dt=0.015)
    x0 = np.zeros(10)
    x0[3] = math.radians(8.0)
    g_fast, g_ref = np.random.default_rng(3), np.random.default_rng(3)
    kw = dict(x0=x0, t_final=3.0, sensors=NOISY, delay_steps=2)
    fast = (simulate_fast(plant, none, seed=g_fast, **kw) if integrator == "rk4" else
            simulate_fast(plant, none, seed=g_fast, integrator="rk45", **kw))
    ref = (simulate(plant, none, seed=g_ref, integrator="rk4", **kw) if integrator == "rk4"
           else simulate(plant, none, seed=g_ref, **kw))
    assert ref.status == "fell" and ref.t_end < 2.0
    _assert_agree(fast, ref)
    assert g_fast.bit_generator.state == g_ref.bit_generator.state


def test_batch_with_sensors_equals_single_runs_bitwise(plant, ctrl):
    """Blocks, a padded block and lone runs with per-run sensors, delays and seeds."""
    rng = np.random.default_rng(8)
    n = 21  # 18 on one grid (a block of 16, 2 lone runs), 3 kicked (lone runs)
    x0 = np.zeros((n, 10))
    x0[:, 2:4] = rng.uniform(-0.05, 0.05, (n, 2))
    models = [(NOISY, PLANAR, None)[i % 3] for i in range(n)]
    delays = [i % 4 for i in range(n)]
    seeds = list(range(100, 100 + n))
    dists = [() if i < 18 else KICK for i in range(n)]
    kw = dict(t_final=1.5, torque_limit=8.0)
    for integrator, runs in (("rk4", range(n)), ("rk45", range(0, n, 5))):
        runs = list(runs)
        batch = simulate_batch(plant, ctrl, x0=x0[runs], sensors=[models[i] for i in runs],
                               delay_steps=[delays[i] for i in runs],
                               seed=[seeds[i] for i in runs],
                               disturbances=[dists[i] for i in runs], record=True,
                               integrator=integrator, **kw)
        for j, i in enumerate(runs):
            single = simulate_fast(plant, ctrl, x0=x0[i], sensors=models[i],
                                   delay_steps=delays[i], seed=seeds[i], disturbances=dists[i],
                                   integrator=integrator, **kw)
            run = batch.result(j)
            assert (run.status, run.t_end) == (single.status, single.t_end)
            np.testing.assert_array_equal(run.states, single.states)
            np.testing.assert_array_equal(run.inputs, single.inputs)
            assert list(run.signals) == list(single.signals)
            for name in single.signals:
                np.testing.assert_array_equal(run.signals[name], single.signals[name])
            # the hardware's signals only where there is hardware (the law's always)
            assert ("actuator_limited" in run.signals) == (models[i] is not None or delays[i] > 0)


def test_sensor_arguments_are_checked(plant, ctrl):
    g = np.random.default_rng(0)
    with pytest.raises(BallbotInputError, match="Generator can seed only one run"):
        simulate_batch(plant, ctrl, x0=np.zeros((2, 10)), t_final=0.1, sensors=NOISY,
                       seed=[g, g])
    with pytest.raises(BallbotInputError, match="SensorModel"):
        simulate_fast(plant, ctrl, x0=np.zeros(10), t_final=0.1, sensors="imu")
    with pytest.raises(BallbotInputError, match="delay_steps"):
        simulate_fast(plant, ctrl, x0=np.zeros(10), t_final=0.1, delay_steps=-1)


def test_sweep_backend_runs_sensor_cases_fast_with_the_reference_rows(monkeypatch):
    """A sweep with a sensor model and a delay (per-sample noise seeds): fast rows == reference."""
    from ballbot.sweep import executor
    from ballbot.sweep.executor import evaluate_runs
    from ballbot.sweep.spec import parse_sweep, resolve_sweep_path
    from ballbot.yamlfields import load_yaml_mapping

    data = load_yaml_mapping(resolve_sweep_path("zhou-robustness"))
    data["scenario"] |= {
        "duration": 2.0, "simulation": {"integrator": "rk4", "delay_steps": 1},
        "sensors": {"imu_angle_noise_deg": 0.05, "imu_rate_noise_deg_per_s": 0.2,
                    "encoder_counts_per_rev": 4000, "delay_steps": 1}}
    # Zhou's multi-loop falls here, oscillating with a growth of ~60/s, which turns rounding
    # differences into 1e-5 in 1 s: only a stable loop can be compared to 1e-9
    data["controllers"] = ["lqr"]
    data["metrics"] = ["peak_tilt_measured_deg", "max_position_estimate_error_m",
                       "control_energy_J", "saturation_fraction", "final_tilt_deg"]
    spec = parse_sweep(data)
    with monkeypatch.context() as m:  # no fallback to the reference simulator
        m.setattr(executor, "simulate_case", lambda case: pytest.fail("not on the fast path"))
        fast = evaluate_runs(spec, [0, 1, 2, 3], backend="fast")
    ref = evaluate_runs(spec, [0, 1, 2, 3], backend="reference")
    assert len({row["sensors.seed"] for row in ref}) > 1  # each sample its own noise
    for a, b in zip(fast, ref, strict=True):
        assert a["status"] == b["status"] == "ok"
        for key, value in b.items():
            if isinstance(value, float) and not key.startswith("wall"):
                assert a[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
