"""Run logs (ballbot.logs): round trips, the checks of a bad log, atomic writes, simulated logs."""

from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import pytest

from ballbot.cli import main
from ballbot.errors import BallbotInputError
from ballbot.imu import ImuModel, raw_reading, raw_reading_names
from ballbot.logs import (
    LogMeta,
    RunLog,
    log_columns,
    log_from_result,
    read_log,
    write_log,
)
from ballbot.models.factory import make_plant
from ballbot.params import Imu, InertialSensor
from ballbot.scenarios import load_scenario, run_scenario
from ballbot.sensors import SensorModel

FORMATS = ("csv", "parquet", "mat")


def random_log(n_rows: int = 40, n_wheels: int = 3, *, voltages: bool = True,
               truth: bool = True, seed: int = 0) -> RunLog:
    """A log of random full-precision floats (the round trips must keep every bit)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.005, 0.015, n_rows))
    return RunLog(
        time=t, readings=rng.standard_normal((n_rows, 6 + n_wheels)),
        torques=rng.standard_normal((n_rows, n_wheels)) * 7.0,
        voltages=rng.standard_normal((n_rows, n_wheels)) * 20.0 if voltages else None,
        truth=rng.standard_normal((n_rows, 10)) if truth else None,
        meta=LogMeta(robot="pham-ball-segway", model="3d", sample_time=0.01,
                     control_sample_time=0.02, source="random numbers, seed 0",
                     details={"note": "ünïcode, \"quotes\"", "seed": seed}),
        extra={"battery_voltage": rng.uniform(40, 48, n_rows)},
        extra_units={"battery_voltage": "V"},
    )


def assert_same(a: RunLog, b: RunLog) -> None:
    cols_a, cols_b = a.columns(), b.columns()
    assert [(n, u) for n, u, _ in cols_a] == [(n, u) for n, u, _ in cols_b]
    for (name, _, va), (_, _, vb) in zip(cols_a, cols_b, strict=True):
        assert np.array_equal(va, vb), name  # bit for bit
    assert a.meta == b.meta


# --------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_is_exact(tmp_path, fmt):
    log = random_log()
    path = write_log(log, tmp_path / f"run.{fmt}")
    back = read_log(path)
    assert_same(log, back)
    assert back.n_wheels == 3 and back.n_samples == 40
    # and again from what was read: the file is a fixed point
    again = read_log(write_log(back, tmp_path / f"again.{fmt}"))
    assert_same(back, again)


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_without_the_optional_columns_and_metadata(tmp_path, fmt):
    log = replace(random_log(n_wheels=4, voltages=False, truth=False), meta=LogMeta(),
                  extra={}, extra_units={})
    back = read_log(write_log(log, tmp_path / f"run.{fmt}"))
    assert_same(log, back)
    assert back.voltages is None and back.truth is None and back.meta == LogMeta()


def test_csv_header_units_and_metadata_lines(tmp_path):
    path = write_log(random_log(), tmp_path / "run.csv")
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[0].startswith("# ballbot run log, format 1")
    assert '# robot: "pham-ball-segway"' in lines
    header = next(line for line in lines if not line.startswith("#"))
    cells = header.split(",")
    assert cells[:3] == ["t [s]", "gyro_x [rad/s]", "gyro_y [rad/s]"]
    assert "acc_z [m/s^2]" in cells and "enc_3 [rad]" in cells and "tau_1 [N m]" in cells
    assert "v_2 [V]" in cells and "true_psi_dot [rad/s]" in cells
    assert [n for n, _ in log_columns(3, voltages=True, truth=True)] == [
        c.split(" [")[0] for c in cells[:-1]]  # the extra column comes last


def test_a_hand_written_csv_without_metadata_reads(tmp_path):
    names = [f"{n} [{u}]" for n, u in log_columns(3)]
    rows = [[0.01 * k] + [0.0] * 5 + [9.81, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0] for k in range(3)]
    text = "# logged on the robot, 2024-05-01\n" + ",".join(names) + "\n" + "\n".join(
        ",".join(f"{v:g}" for v in row) for row in rows) + "\n\n"
    (tmp_path / "robot.csv").write_text(text, encoding="utf-8")
    log = read_log(tmp_path / "robot.csv")
    assert log.meta == LogMeta() and log.n_samples == 3
    assert np.array_equal(log.torques[2], [1.0, 2.0, 3.0])


def test_parquet_with_unit_in_the_column_names_reads(tmp_path):
    # a pandas user names the Parquet columns as the CSV header does
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = log_columns(3)
    data = {f"{n} [{u}]": np.arange(4.0) * (k + 1) for k, (n, u) in enumerate(cols)}
    pq.write_table(pa.table(data), tmp_path / "p.parquet")
    log = read_log(tmp_path / "p.parquet")
    assert np.array_equal(log.time, np.arange(4.0))


def test_parquet_without_pyarrow_says_which_extra(tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_pyarrow(name, *args, **kwargs):
        if name.startswith("pyarrow"):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    with pytest.raises(BallbotInputError, match=r"pip install 'ballbot\[export\]'"):
        write_log(random_log(), tmp_path / "run.parquet")
    assert not (tmp_path / "run.parquet").exists()


# --------------------------------------------------------------------------- bad logs
def _csv_lines(tmp_path) -> tuple[list[str], int]:
    """A good CSV log's lines and the index of its header line."""
    lines = write_log(random_log(n_rows=10), tmp_path / "good.csv").read_text(
        encoding="utf-8").splitlines()
    return lines, next(i for i, line in enumerate(lines) if not line.startswith("#"))


def _write(tmp_path, lines: list[str], name: str = "bad.csv"):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _one_line_error(path, *needles: str) -> str:
    with pytest.raises(BallbotInputError) as info:
        read_log(path)
    message = str(info.value)
    assert "\n" not in message and len(message) <= 280
    assert str(path.name) in message
    for needle in needles:
        assert needle in message, (needle, message)
    return message


def _drop_column(lines: list[str], h: int, name: str) -> list[str]:
    k = [c.split(" [")[0] for c in lines[h].split(",")].index(name)
    return lines[:h] + [",".join(c for j, c in enumerate(line.split(",")) if j != k)
                        for line in lines[h:]]


def test_missing_column_names_file_column_and_header_row(tmp_path):
    lines, h = _csv_lines(tmp_path)
    _one_line_error(_write(tmp_path, _drop_column(lines, h, "acc_z")), "column 'acc_z'",
                    "missing", f"header row, line {h + 1}")
    _one_line_error(_write(tmp_path, _drop_column(lines, h, "tau_2"), "b2.csv"),
                    "column 'tau_2'", f"line {h + 1}")
    _one_line_error(_write(tmp_path, _drop_column(lines, h, "true_theta"), "b3.csv"),
                    "column 'true_theta'", "all ten true_ state columns or none")


def test_non_monotonic_time_names_the_row(tmp_path):
    lines, h = _csv_lines(tmp_path)
    cells = lines[h + 5].split(",")
    cells[0] = lines[h + 4].split(",")[0]  # row 5 repeats row 4's time
    lines[h + 5] = ",".join(cells)
    _one_line_error(_write(tmp_path, lines), "column 't'", f"row 5 (line {h + 6})",
                    "increase")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_value_names_column_and_row(tmp_path, value):
    lines, h = _csv_lines(tmp_path)
    cells = lines[h + 3].split(",")
    cells[2] = value  # gyro_y of data row 3
    lines[h + 3] = ",".join(cells)
    _one_line_error(_write(tmp_path, lines), "column 'gyro_y'", f"row 3 (line {h + 4})",
                    "finite")


def test_text_in_a_number_cell_names_column_and_row(tmp_path):
    lines, h = _csv_lines(tmp_path)
    cells = lines[h + 2].split(",")
    cells[7] = "n/a"
    lines[h + 2] = ",".join(cells)
    _one_line_error(_write(tmp_path, lines), "column 'enc_1'", f"row 2 (line {h + 3})",
                    "not a number")


def test_wrong_unit_names_column_and_header_row(tmp_path):
    lines, h = _csv_lines(tmp_path)
    lines[h] = lines[h].replace("gyro_x [rad/s]", "gyro_x [deg/s]")
    _one_line_error(_write(tmp_path, lines), "column 'gyro_x'", f"header row, line {h + 1}",
                    "[deg/s]", "[rad/s] is required")
    lines[h] = lines[h].replace("gyro_x [deg/s]", "gyro_x")
    _one_line_error(_write(tmp_path, lines, "b2.csv"), "column 2", f"line {h + 1}",
                    "'name [unit]'")


def test_empty_files_name_the_file_column_and_row(tmp_path):
    (tmp_path / "empty.csv").write_text("", encoding="utf-8")
    _one_line_error(tmp_path / "empty.csv", "column 't'", "line 1", "empty")
    (tmp_path / "comments.csv").write_text("# nothing logged\n\n", encoding="utf-8")
    _one_line_error(tmp_path / "comments.csv", "column 't'", "line 1")
    lines, h = _csv_lines(tmp_path)
    _one_line_error(_write(tmp_path, lines[:h + 1], "header.csv"), "column 't'", "row 1",
                    "no data rows")
    (tmp_path / "empty.mat").write_bytes(b"")
    _one_line_error(tmp_path / "empty.mat", "column 't'", "line 1", "empty")


def test_inconsistent_lengths_name_column_and_row(tmp_path):
    lines, h = _csv_lines(tmp_path)
    lines[h + 4] = ",".join(lines[h + 4].split(",")[:-2])
    _one_line_error(_write(tmp_path, lines), f"row 4 (line {h + 5})",
                    "no value for column")
    from scipy.io import loadmat, savemat

    path = write_log(random_log(n_rows=10), tmp_path / "good.mat")
    data = {k: v for k, v in loadmat(path).items() if not k.startswith("__")}
    data["tau_2"] = data["tau_2"][:7]
    savemat(tmp_path / "short.mat", data)
    _one_line_error(tmp_path / "short.mat", "column 'tau_2'", "7 rows", "'t' 10")


def test_bad_metadata_line_names_the_line(tmp_path):
    lines, _ = _csv_lines(tmp_path)
    k = next(i for i, line in enumerate(lines) if line.startswith("# sample_time_s"))
    lines[k] = "# sample_time_s: -1"
    _one_line_error(_write(tmp_path, lines), f"line {k + 1}", "sample_time_s", "> 0 s")


def test_bad_log_at_the_command_line_is_one_line_and_exit_code_2(tmp_path, capsys):
    lines, h = _csv_lines(tmp_path)
    bad = _write(tmp_path, _drop_column(lines, h, "gyro_z"))
    out = tmp_path / "robot.yaml"
    code = main(["identify", str(bad), "--robot", "pham-ball-segway", "--free", "body.mass",
                 "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.count("\n") == 0 and "bad.csv" in err and "column 'gyro_z'" in err
    assert f"line {h + 1}" in err
    assert not out.exists()


def test_a_log_of_another_wheel_count_than_the_robot_is_refused(tmp_path):
    from ballbot.identification import identify

    path = write_log(random_log(n_wheels=4), tmp_path / "four.csv")
    with pytest.raises(BallbotInputError, match="4 encoders and torques.*3 motors"):
        identify([path], "pham-ball-segway", "body.mass")


def test_arrays_of_the_wrong_shape_are_refused():
    log = random_log()
    with pytest.raises(BallbotInputError, match=r"readings must have shape \(N, 9\)"):
        replace(log, readings=log.readings[:, :8])
    with pytest.raises(BallbotInputError, match="column 'acc_x', row 2: value nan"):
        r = np.array(log.readings)
        r[1, 3] = math.nan
        replace(log, readings=r)


# --------------------------------------------------------------------------- atomic writes
@pytest.mark.parametrize("fmt", FORMATS)
def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, fmt, monkeypatch):
    path = write_log(random_log(seed=1), tmp_path / f"run.{fmt}")
    before = path.read_bytes()

    def broken(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken)
    with pytest.raises(OSError):
        write_log(random_log(seed=2), path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_a_log_that_cannot_be_written_writes_nothing(tmp_path):
    log = replace(random_log(), extra={"2bad name": np.zeros(40)},
                  extra_units={"2bad name": "1"})
    with pytest.raises(BallbotInputError, match="cannot be a MATLAB variable name"):
        write_log(log, tmp_path / "run.mat")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(BallbotInputError, match="unknown log format"):
        write_log(log, tmp_path / "run.txt")


# --------------------------------------------------------------------------- simulated logs
@pytest.fixture(scope="module")
def short_run():
    scenario = replace(load_scenario("pham-transfer-step"), duration=1.0, model="3d")
    return scenario, run_scenario(scenario)


def test_log_from_result_readings_see_the_torques_held_before_each_row(short_run):
    scenario, result = short_run
    imu = ImuModel(imu=Imu(position=(0.01, -0.02, 0.4)))
    log = log_from_result(result, scenario.robot, imu=imu)
    plant = make_plant(scenario.robot, "3d")
    # ideal sensors: each row's reading is the model's at the state and the previous torques
    for k in (0, 1, 30, result.n_samples - 1):
        before = np.zeros(3) if k == 0 else result.inputs[k - 1]
        x = result.states[k]
        expected = raw_reading(imu, x, plant.dynamics(0.0, x, before), log.readings[k, 6:],
                               gravity=scenario.robot.gravity)
        assert np.array_equal(log.readings[k], expected)
    # and not the torques that follow (they differ: the accelerometer tells them apart)
    x = result.states[30]
    after = raw_reading(imu, x, plant.dynamics(0.0, x, result.inputs[30]), np.zeros(3),
                        gravity=scenario.robot.gravity)
    assert np.abs(after[3:6] - log.readings[30, 3:6]).max() > 1e-3
    assert np.array_equal(log.torques, result.inputs)
    assert np.array_equal(log.truth, result.states)
    assert log.meta.robot == "pham-ball-segway" and log.meta.model == "3d"
    assert log.meta.sample_time == scenario.sample_time


def test_log_from_result_integrates_the_wheel_angles_as_the_loop_does():
    # a run with sensors records the wheel angles integrated with the plant (rtol 1e-7, atol
    # 1e-9): the log's own integration between the rows agrees to 1e-8 rad (measured 1.5e-9)
    from ballbot.simulation.result import SimResult

    scenario = replace(load_scenario("pham-transfer-step"), duration=2.0, model="3d",
                       sensors=SensorModel(wheel_speed="exact"))
    result = run_scenario(scenario)
    recorded = np.column_stack([result.signals[f"wheel_angle_{i + 1}"] for i in range(3)])
    bare = SimResult(**{**{f: getattr(result, f) for f in result.__dataclass_fields__},
                        "signals": {}, "signal_units": {}})
    ideal = ImuModel()  # encoders without counts (the robot file's have 4000)
    log = log_from_result(bare, scenario.robot, imu=ideal)
    assert np.abs(log.readings[:, 6:] - recorded).max() < 1e-8
    assert np.abs(recorded).max() > 0.5  # the wheels turned
    taken = log_from_result(result, scenario.robot, imu=ideal)  # the recorded ones, exactly
    assert np.array_equal(taken.readings[:, 6:], recorded)


def test_log_from_result_noise_is_seeded_and_recorded_readings_are_kept(short_run):
    scenario, result = short_run
    imu = ImuModel(imu=Imu(gyro=InertialSensor(noise_density=1e-3),
                           accelerometer=InertialSensor(noise_density=2e-3)),
                   encoder_counts_per_rev=4000)
    a = log_from_result(result, scenario.robot, imu=imu, seed=7)
    b = log_from_result(result, scenario.robot, imu=imu, seed=7)
    c = log_from_result(result, scenario.robot, imu=imu, seed=8)
    assert np.array_equal(a.readings, b.readings)
    assert not np.array_equal(a.readings[:, :6], c.readings[:, :6])
    ideal = log_from_result(result, scenario.robot, imu=ImuModel())
    sigma = 1e-3 / math.sqrt(scenario.sample_time)
    noise = (a.readings - ideal.readings)[:, :3]
    assert 0.8 * sigma < noise.std() < 1.2 * sigma  # 201 x 3 draws: +-10 % is 3 sigma
    step = 2 * math.pi / 4000
    assert np.allclose(a.readings[:, 6:] / step, np.round(a.readings[:, 6:] / step))
    # a loop that recorded the raw readings: the log takes them as they are
    from ballbot.simulation.result import SimResult

    signals = {name: a.readings[:, k] for k, name in enumerate(raw_reading_names(3))}
    recorded = SimResult(**{**{f: getattr(result, f) for f in result.__dataclass_fields__},
                            "signals": signals, "signal_units": {}})
    assert np.array_equal(log_from_result(recorded, scenario.robot, seed=99).readings,
                          a.readings)


def test_log_from_result_with_motor_drivers_logs_the_voltages():
    scenario = replace(load_scenario("pham-exp-joystick"), duration=0.6)
    result = run_scenario(scenario)
    log = log_from_result(result, scenario.robot)
    volts = np.column_stack([result.signals[f"voltage_{i + 1}"] for i in range(3)])
    assert np.array_equal(log.voltages, volts)
    assert np.array_equal(log.torques, result.commanded_inputs)  # below the limits here
    # the reading of row k sees the motor law's torque at x_k with row k-1's voltage
    from ballbot.motors import MotorModel
    from ballbot.params import Motor

    motor = MotorModel(Motor(**{k: (math.inf if v is None else v) for k, v in
                                result.settings["actuators"]["motor"].items()}))
    plant = make_plant(scenario.robot, "3d")
    k = 20
    x = result.states[k]
    tau = motor.torque_from_voltage(volts[k - 1], plant.wheel_speeds(x))
    expected = raw_reading(ImuModel.from_robot(scenario.robot), x,
                           plant.dynamics(0.0, x, tau), log.readings[k, 6:],
                           gravity=scenario.robot.gravity)
    assert np.array_equal(log.readings[k, :6], expected[:6])


def test_log_from_result_refuses_what_it_cannot_log(short_run):
    scenario, result = short_run
    with pytest.raises(BallbotInputError, match="give the run's robot"):
        log_from_result(result, "bonci-ballbot")
    imu = ImuModel(imu=Imu(sample_time=scenario.sample_time / 3))
    with pytest.raises(BallbotInputError, match="one IMU sample per controller sample"):
        log_from_result(result, scenario.robot, imu=imu)
