"""Raw IMU and estimators in the compiled loop (ballbot.fastsim) against the reference loop.

The compiled loop prints the raw reading's law (ballbot.imu.reading_definition) and the
estimator's (ballbot.estimators) from their one definitions, samples them on the reference's
grid (ballbot.simulation.grid, ``imu_samples = m``) in the reference's order and draws the
IMU's noise beforehand as ``rng.standard_normal((K, 12))``, so the runs agree to rounding:
the same bar as the sensor models (tests/test_fastsim_sensors.py): states 1e-12 with RK4,
torques 1e-10, recorded signals and IMU samples 1e-12 (relative or absolute). What differs is
the plant's derivative (numpy in Plant.dynamics against the kernel's printed sums) and libm
against Python's math in the same law text; measured: states 4e-16, readings 2e-15 m/s^2,
torques 5e-14 N m over 1.2 s with a push, noise, a delay and m = 3. With RK45 the assertion is
1e-8 on the states (a step decision may differ at the last bit; observed 1e-15). Batch
against single runs: bitwise.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("numba")

from ballbot.backends import choose_backend  # noqa: E402
from ballbot.fastsim import simulate_batch, simulate_fast  # noqa: E402
from ballbot.fastsim.batch import simulate_scenario_fast  # noqa: E402
from ballbot.models.threed import Ballbot3D  # noqa: E402
from ballbot.scenarios import load_scenario, run_scenario, scenario_controller  # noqa: E402
from ballbot.simulation import ForceImpulse, simulate  # noqa: E402

PUSH = (ForceImpulse(start=0.5025, duration=0.1, force=(20.0, -30.0, 0.0), height=0.38),)
"""A push that starts between two IMU samples (m = 3 at 15 ms: every 5 ms)."""


def _scenario(name, *, kind=None, m=1, duration=1.2, push=False, delay=1):
    """A built-in raw-IMU scenario on the 3D model, shortened, with m IMU samples per period,
    the estimator ``kind`` (default: the file's), a push and a computation delay, and without
    motor drivers (the station-keeping file has them; the compiled loop has none)."""
    sc = load_scenario(name)
    imu = replace(sc.imu, imu=replace(sc.imu.imu, sample_time=sc.sample_time / m))
    est = sc.estimator if kind is None else sc.estimator.with_changes(kind=kind)
    return replace(sc, model="3d", duration=duration, imu=imu, estimator=est, delay_steps=delay,
                   disturbances=PUSH if push else (), actuators=None)


def _assert_agree(fast, ref, states=1e-12):
    assert (fast.status, fast.t_end) == (ref.status, pytest.approx(ref.t_end, abs=1e-12))
    np.testing.assert_array_equal(fast.time[:-1], ref.time[:-1])
    np.testing.assert_allclose(fast.states, ref.states, rtol=0.0, atol=states)
    np.testing.assert_allclose(fast.inputs, ref.inputs, rtol=0.0, atol=1e-10)
    # the reference's signals (controller, hardware, raw readings, estimate errors, est_*), in
    # its order
    assert list(fast.signals) == list(ref.signals)
    assert {"gyro_x", "acc_z", "enc_1", "phi_est_err", "est_accel_used"} <= set(fast.signals)
    scale = 1.0 if states <= 1e-12 else 1e4
    for name, values in fast.signals.items():
        np.testing.assert_allclose(values, ref.signals[name], rtol=1e-12 * scale,
                                   atol=1e-12 * scale, err_msg=name)
    assert list(fast.imu_samples) == list(ref.imu_samples)
    for name, values in fast.imu_samples.items():
        np.testing.assert_allclose(values, ref.imu_samples[name], rtol=1e-12 * scale,
                                   atol=1e-12 * scale, err_msg=name)
    for key in ("imu", "estimator", "imu_samples_per_period", "sensors", "delay_steps", "seed"):
        assert fast.settings[key] == ref.settings[key], key


# Each pair of controller law and estimator kind is a kernel module of its own (a cold compile
# of 20-50 s per integrator): the default suite compiles Pham's double loop with the EKF (here,
# reused by the batch and sweep tests below); the complementary filter's cases are slow.
_SLOW = pytest.mark.slow
CASES = [
    # scenario, estimator kind, IMU samples per period, integrator, push
    ("pham-balance-raw-imu", "ekf", 1, "rk4", False),
    pytest.param("pham-impulse-raw-imu", "complementary", 3, "rk4", True, marks=_SLOW),
    ("pham-exp-station-keeping-raw-imu", "ekf", 3, "rk45", True),
    pytest.param("pham-impulse-raw-imu", "complementary", 1, "rk45", True, marks=_SLOW),
]


@pytest.mark.parametrize(("name", "kind", "m", "integrator", "push"), CASES)
def test_builtin_raw_imu_scenarios_equal_reference(name, kind, m, integrator, push):
    sc = replace(_scenario(name, kind=kind, m=m, push=push), integrator=integrator)
    assert sc.imu.is_stochastic and sc.imu.encoder_counts_per_rev > 0
    fast, ref = simulate_scenario_fast(sc), run_scenario(sc)
    assert ref.status == "ok"
    _assert_agree(fast, ref, states=1e-12 if integrator == "rk4" else 1e-8)
    # the raw path is there: m samples per period, the controller saw the estimate
    assert len(fast.imu_samples["t"]) == m * (len(fast.time) - 1)
    np.testing.assert_array_equal(fast.signals["phi_meas"][:-1] - fast.states[:-1, 2],
                                  fast.signals["phi_est_err"][:-1])
    assert np.max(np.abs(fast.signals["phi_est_err"])) > 0.0


def test_batch_equals_single_runs_bitwise_and_generators_end_where_the_reference_leaves_them():
    sc = _scenario("pham-exp-station-keeping-raw-imu", m=3, duration=0.6, push=True)
    plant = Ballbot3D(sc.robot)
    ctrl = scenario_controller(sc)
    n = 17  # one block of 16 lanes and a lone run
    x0 = np.tile(sc.x0, (n, 1))
    x0[:, 2] += np.linspace(-0.01, 0.01, n)
    kw = dict(t_final=sc.duration, disturbances=sc.disturbances, torque_limit=8.0,
              integrator="rk4", rk4_substeps=15, imu=sc.imu, estimator=sc.estimator,
              delay_steps=1)
    batch = simulate_batch(plant, ctrl, x0=x0, seed=list(range(n)), record=True, **kw)
    for i in (0, 7, 16):
        one = simulate_fast(plant, ctrl, x0=x0[i], seed=i, **kw)
        got = batch.result(i)
        np.testing.assert_array_equal(got.states, one.states)
        for name, values in one.signals.items():
            np.testing.assert_array_equal(got.signals[name], values, err_msg=name)
        for name, values in one.imu_samples.items():
            np.testing.assert_array_equal(got.imu_samples[name], values, err_msg=name)
    # a Generator as the seed: left where the reference leaves it (its draws for the samples)
    g_fast, g_ref = np.random.default_rng(3), np.random.default_rng(3)
    simulate_fast(plant, ctrl, x0=sc.x0, seed=g_fast, **kw)
    simulate(plant, ctrl, x0=sc.x0, seed=g_ref, **kw)
    assert g_fast.standard_normal() == g_ref.standard_normal()


def test_backend_auto_runs_raw_imu_scenarios_compiled():
    # a 3D raw-IMU scenario runs in the compiled loop now; the planar files and the station
    # keeping with its motor drivers still fall back, saying why
    sc = load_scenario("pham-exp-station-keeping-raw-imu")
    assert choose_backend(replace(sc, actuators=None), "auto").name == "fast"
    motors = choose_backend(sc, "auto")
    assert motors.name == "reference" and "motor drivers" in motors.note
    planar = choose_backend(load_scenario("pham-balance-raw-imu"), "auto")
    assert planar.name == "reference" and "3d" in planar.note


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["ekf", "complementary"])
@pytest.mark.parametrize("name", ["pham-balance-raw-imu", "pham-impulse-raw-imu",
                                  "pham-exp-station-keeping-raw-imu"])
def test_full_length_raw_imu_scenarios_equal_reference(name, kind):
    # the files' durations, pushes and IMU rate on the 3D model (their integrator, RK45), no
    # motor drivers
    sc = load_scenario(name)
    sc = replace(sc, model="3d", estimator=sc.estimator.with_changes(kind=kind), actuators=None)
    fast, ref = simulate_scenario_fast(sc), run_scenario(sc)
    assert ref.status == "ok"
    _assert_agree(fast, ref, states=1e-8)


# Pham's double loop and the EKF, as the cases above: the sweep reuses their kernel module
# (a kernel per law pair; a third pair would cost the default suite a cold compile)
RAW_SCENARIO = {
    "name": "raw-ekf", "robot": "pham-ball-segway", "model": "3d",
    "controller": {"kind": "pham-double-loop", "params": {"pi_gains": "published"}},
    "sample_time": 0.015, "duration": 0.5,
    "simulation": {"integrator": "rk4"},
    "initial_state": {"phi_deg": 2.0, "theta_deg": -1.0},
    "imu": {"seed": 4, "sample_time": 0.005, "position": [0.0, 0.0, 0.4],
            "gyro": {"noise_density_deg_per_s_per_sqrt_hz": 0.01},
            "accelerometer": {"noise_density": 0.002}},
    "estimator": {"kind": "ekf"},
}


def test_sweep_over_a_raw_imu_scenario_gives_the_same_rows_with_both_backends(tmp_path):
    # as tests/test_sweep.py for the sensor model: the fast backend's rows equal the
    # reference's to 1e-9 relative (here they run the compiled raw path: asserted first)
    import yaml

    from ballbot.fastsim.batch import fast_plan
    from ballbot.sweep import evaluate_runs, parse_sweep

    path = tmp_path / "raw.yaml"
    path.write_text(yaml.safe_dump(RAW_SCENARIO))
    spec = parse_sweep({"scenario": str(path), "runs": 3, "seed": 2,
                        "vary": {"robot.body.mass": {"percent": 10}}})
    fast_plan(spec.case(0).scenario)  # the compiled loop runs these cases (no NotCompiled)
    fast = evaluate_runs(spec, range(spec.n_runs), backend="fast")
    ref = evaluate_runs(spec, range(spec.n_runs), backend="reference")
    assert [r["status"] for r in ref] == ["ok"] * spec.n_runs
    for a, b in zip(fast, ref, strict=True):
        assert a.keys() == b.keys()
        for key, x in a.items():
            if key == "wall_s":
                continue
            y = b[key]
            if isinstance(x, float) and isinstance(y, float):
                assert (math.isnan(x) and math.isnan(y)) or math.isclose(
                    x, y, rel_tol=1e-9, abs_tol=1e-12), key
            else:
                assert x == y, key


def test_sweep_varies_the_estimators_tuning_and_gives_each_sample_its_imu_noise(tmp_path):
    # estimator.KEY paths (docs/sweep-file.md): the run's estimator gets the drawn value in
    # SI, every other field keeps its bits; a raw IMU gets a noise seed per sample, as the
    # sensor model does.
    import yaml

    from ballbot.errors import BallbotInputError
    from ballbot.sweep import parse_sweep

    path = tmp_path / "raw.yaml"
    path.write_text(yaml.safe_dump(RAW_SCENARIO))
    spec = parse_sweep({"scenario": str(path), "runs": 4, "seed": 2,
                        "vary": {"estimator.accel_noise": {"grid": [0.5, 2.0, 4]},
                                 "estimator.gyro_bias_deg_per_s[1]": {"uniform": [-1, 1]}}})
    base = spec.base.estimator
    cases = [spec.case(k) for k in range(spec.n_runs)]
    assert [c.scenario.estimator.accel_noise for c in cases] == [0.5, 1.0, 1.5, 2.0]
    for c in cases:
        est = c.scenario.estimator
        drawn = c.values["estimator.gyro_bias_deg_per_s[1]"]
        assert -1.0 <= drawn <= 1.0
        assert est.gyro_bias == (base.gyro_bias[0], math.radians(drawn), base.gyro_bias[2])
        assert est.compensate_ball == base.compensate_ball and est.kind == "ekf"
        assert est.bias_walk == base.bias_walk and est.attitude_std == base.attitude_std
    seeds = [c.scenario.seed for c in cases]
    assert len(set(seeds)) == 4 and seeds == [c.values["sensors.seed"] for c in cases]
    # a key of another kind, and a bad value, each get their one line
    with pytest.raises(BallbotInputError, match="time_constant.*allowed: .*accel_noise"):
        parse_sweep({"scenario": str(path), "runs": 2, "seed": 2,
                     "vary": {"estimator.time_constant": {"uniform": [1, 2]}}})
    with pytest.raises(BallbotInputError, match="accel_noise = -5.0 is not allowed"):
        parse_sweep({"scenario": str(path), "runs": 1, "seed": 2,
                     "vary": {"estimator.accel_noise": {"normal": [-5.0, 0.01]}}})
    # a draw beyond the section's rules makes an invalid run, not an error
    wide = parse_sweep({"scenario": str(path), "runs": 10, "seed": 2,
                        "vary": {"estimator.accel_noise": {"normal": [0.1, 1.0]}}})
    wide_cases = [wide.case(k) for k in range(10)]
    invalid = [c for c in wide_cases if c.scenario is None]
    assert invalid and all("accel_noise" in c.invalid for c in invalid)
    assert all(c.scenario.estimator.accel_noise > 0.0 for c in wide_cases if c.scenario)
    # the drawn tuning is the one the run uses: two accelerometer noises, two trajectories
    runs = [run_scenario(c.scenario) for c in cases[:2]]
    assert not np.array_equal(runs[0].signal("phi_meas"), runs[1].signal("phi_meas"))
