"""``ballbot simulate --log`` and ``ballbot replay`` (issue 11, part D)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from ballbot.cli import main
from ballbot.errors import BallbotInputError
from ballbot.logs import log_from_result, read_log, write_log
from ballbot.replay import replay_log
from ballbot.scenarios import load_scenario, parse_scenario, run_scenario


def _raw_scenario(**changes):
    # Pham's double loop on the 3D model, raw sensors sampled three times per controller
    # period, noisy, with a push and a computation delay
    data = {"name": "raw-replay", "robot": "pham-ball-segway", "model": "3d",
            "controller": {"kind": "pham-double-loop", "params": {"pi_gains": "published"}},
            "sample_time": 0.015, "duration": 1.5,
            "initial_state": {"phi_deg": 1.0},
            "imu": {"sample_time": 0.005, "seed": 4, "position": [0, 0, 0.3],
                    "gyro": {"noise_density_deg_per_s_per_sqrt_hz": 0.01,
                             "bias_deg_per_s": [0.1, 0, 0]},
                    "accelerometer": {"noise_density": 0.002}},
            "estimator": {"kind": "ekf"}, "simulation": {"delay_steps": 1},
            "disturbances": [{"kind": "force-impulse", "start": 0.5, "duration": 0.1,
                              "force": [10, 0, 0], "height": 0.4}]}
    data.update(changes)
    return parse_scenario(data, "raw-replay.yaml")


@pytest.mark.parametrize("suffix", [".csv", ".parquet", ".mat"])
def test_replaying_a_simulated_run_reproduces_its_commands(tmp_path, suffix):
    # same scenario (estimator, controller, limit, delay): the replay runs the same estimator
    # law on the same readings in the same order, so the commands agree to 1e-12 N m (they do
    # bit for bit; a file format that lost digits would show here)
    sc = _raw_scenario()
    res = run_scenario(sc)
    assert res.status == "ok"
    path = write_log(log_from_result(res, sc.robot), tmp_path / f"run{suffix}")
    log = read_log(path)
    assert log.n_samples == 3 * (res.n_samples - 1)  # three IMU samples per period
    rep = replay_log(log, sc)
    assert rep.max_difference <= 1e-12
    # the replay's commands are the run's, row by row (the last row of a run repeats)
    assert np.max(np.abs(rep.result.commanded_inputs - res.commanded_inputs[:-1])) <= 1e-12
    est = np.column_stack([res.signals[f"{n}_meas"] for n in res.state_names])[:-1]
    assert np.max(np.abs(rep.result.states - res.states[:-1])) == 0.0  # the log's truth
    assert np.max(np.abs(np.column_stack([rep.result.signals[f"{n}_meas"]
                                          for n in res.state_names]) - est)) <= 1e-12


def test_a_changed_gain_gives_a_clear_difference(tmp_path):
    sc = _raw_scenario()
    res = run_scenario(sc)
    log = log_from_result(res, sc.robot)
    # the outer PI gains of eq. (38)-(42) instead of the published ones
    other = _raw_scenario(controller={"kind": "pham-double-loop",
                                      "params": {"pi_gains": "derived"}})
    rep = replay_log(log, other)
    assert rep.max_difference > 1e-3
    assert rep.at_column.startswith("tau_") and 0.0 <= rep.at_time <= 1.5


def test_replay_command_writes_results_and_exit_codes(tmp_path, capsys):
    log_path = tmp_path / "run.csv"
    out = tmp_path / "sim"
    assert main(["simulate", "pham-balance-raw-imu", "--duration", "1", "--out", str(out),
                 "--no-plots", "--log", str(log_path)]) == 0
    capsys.readouterr()
    rep_dir = tmp_path / "rep"
    assert main(["replay", str(log_path), "--scenario", "pham-balance-raw-imu", "--out",
                 str(rep_dir)]) == 0
    assert "reproduce" in capsys.readouterr().out
    summary = json.loads((rep_dir / "replay.json").read_text())
    assert summary["reproduced"] and summary["max_torque_difference_Nm"] <= 1e-12
    for name in ("timeseries.csv", "summary.json", "commands.png"):
        assert (rep_dir / name).stat().st_size > 0
    # a changed gain: exit 1 and the largest difference named
    changed = tmp_path / "rep2"
    assert main(["replay", str(log_path), "--scenario", "pham-balance-raw-imu", "--out",
                 str(changed), "--set", "controller.params.pi_gains=derived"]) == 1
    text = capsys.readouterr().out
    assert "differ" in text and "tau_" in text and "N m" in text


def test_bad_log_one_line_exit_2_nothing_written(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t [s],gyro_x [rad/s]\n0,1\n")
    out = tmp_path / "rep"
    assert main(["replay", str(bad), "--scenario", "pham-balance-raw-imu", "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "bad.csv" in err and "enc_1" in err and "line 1" in err
    assert not out.exists()


def test_replay_needs_an_estimator_and_matching_periods(tmp_path):
    sc = _raw_scenario(duration=0.3)
    log = log_from_result(run_scenario(sc), sc.robot)
    with pytest.raises(BallbotInputError, match="no imu: and estimator:"):
        replay_log(log, load_scenario("pham-balance"))
    with pytest.raises(BallbotInputError, match="sample period"):
        replay_log(log, replace(sc, imu=replace(sc.imu, imu=replace(sc.imu.imu,
                                                                    sample_time=0.015))))


def test_simulate_log_of_a_run_without_raw_sensors_says_what_it_logs(tmp_path, capsys):
    log_path = tmp_path / "plain.csv"
    assert main(["simulate", "pham-balance", "--duration", "0.3", "--out",
                 str(tmp_path / "o"), "--no-plots", "--log", str(log_path)]) == 0
    assert "no raw sensors in the loop" in capsys.readouterr().err
    assert read_log(log_path).n_samples == 21  # one per controller sample and the end
