"""Identification (ballbot.identification, ballbot identify): recovery of a known truth from
synthetic logs with noise, interval coverage, the fitted robot against the log, the robot file,
and the one-line errors.

The synthetic logs come from built-in scenarios run on a perturbed robot (the truth: body mass
+10 %, centre-of-mass height -8 %, viscous friction at the ground and between ball and body)
under the controller designed for the nominal robot, with a noisy IMU 0.4 m up the body (gyro
1.7e-4 rad/s/sqrt(Hz) with a bias and a bias walk, accelerometer 2e-3 m/s^2/sqrt(Hz)) and
4000-count encoders; the fit starts from the nominal robot.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import yaml

from ballbot.cli import main
from ballbot.errors import BallbotInputError
from ballbot.identification import (
    Z95,
    IdentifyOptions,
    get_value,
    identify,
    parse_free,
    report_text,
    with_values,
    write_robot_file,
)
from ballbot.imu import ImuModel
from ballbot.logs import log_from_result, write_log
from ballbot.params import Imu, InertialSensor
from ballbot.robotfile import load_robot, resolve_robot_path
from ballbot.scenarios import load_scenario, run_scenario

IMU = Imu(position=(0.0, 0.0, 0.4),
          gyro=InertialSensor(noise_density=1.7e-4, bias=(1e-3, -5e-4, 0.0), bias_walk=1e-4),
          accelerometer=InertialSensor(noise_density=2e-3))
COUNTS = 4000
FREE = ("body.mass", "body.com_height", "friction.ball_ground_viscous",
        "friction.ball_body_viscous")
TRUTH = {"body.mass": 68.0 * 1.1, "body.com_height": 0.38 * 0.92,
         "friction.ball_ground_viscous": 8.0, "friction.ball_body_viscous": 0.5}


def nominal():
    """The Pham robot with the test's IMU mounting (what the robot file would say)."""
    return replace(load_robot("pham-ball-segway"), imu=IMU)


def truth_robot():
    return with_values(nominal(), TRUTH)


def synthetic(scenario: str, duration: float, *, model: str | None = None, seed: int = 3):
    """(scenario, result, log) of a built-in scenario run on the truth robot."""
    sc = load_scenario(scenario)
    sc = replace(sc, robot=truth_robot(), duration=duration, actuators=None,
                 model=model or sc.model)
    result = run_scenario(sc, design_robot=nominal())
    assert result.ok
    log = log_from_result(result, sc.robot, imu=ImuModel(imu=IMU, encoder_counts_per_rev=COUNTS),
                          seed=seed)
    return sc, result, log


def noise(dt: float) -> dict[str, float]:
    """The synthetic sensors' per-sample noise: white noise at dt, a count's uniform error."""
    return {"gyro": 1.7e-4 / math.sqrt(dt), "accelerometer": 2e-3 / math.sqrt(dt),
            "encoders": 2.0 * math.pi / COUNTS / math.sqrt(12.0)}


def check_recovery(ident, *, rel: dict[str, float]) -> None:
    """Each fitted value within ``rel`` of the truth and its 95 % interval covering it."""
    for p in ident.report["parameters"]:
        true = get_value(truth_robot(), p["path"])
        assert abs(p["value"] - true) <= rel[p["path"]] * abs(true), (p, true)
        lo, hi = p["ci95"]
        assert lo <= true <= hi, (p, true)


@pytest.fixture(scope="module")
def planar_log():
    """3 s of the built-in step transfer on the planar model (the default suite's log)."""
    return synthetic("pham-transfer-step", 3.0, model="planar")


@pytest.fixture(scope="module")
def planar_fit(planar_log):
    return identify([planar_log[2]], nominal(), ",".join(FREE))


# --------------------------------------------------------------------------- recovery
def test_recovers_mass_and_com_height_within_2_percent(planar_fit):
    # measured: body mass +0.19 %, com height +1.1 %; the friction coefficients of a 3 s step
    # are loose (-17 %, +7 %, each inside its interval): the 3D joystick test below holds them
    # within 10 %
    check_recovery(planar_fit, rel={"body.mass": 0.02, "body.com_height": 0.02,
                                    "friction.ball_ground_viscous": 0.3,
                                    "friction.ball_body_viscous": 0.3})
    assert planar_fit.report["fit"]["converged"]


def test_the_fitted_model_explains_the_log_within_its_noise(planar_log, planar_fit):
    # the windows' residuals with the fitted robot are the sensors' noise (RMS within 10 %
    # of the per-sample noise; measured 1-3 % under), with the nominal robot (nothing free,
    # only the windows' states and the biases fitted) they are not: mean square over the
    # noise 1.0 against 2.2 (measured; gyro 1.24, accelerometer 1.13, encoders 1.91 noises)
    sc, _, log = planar_log
    sigma = noise(sc.sample_time)

    def mean_square(report):
        rms = report["logs"][0]["residual_rms"]
        return float(np.mean([(rms[g] / sigma[g]) ** 2 for g in sigma]))

    fitted = planar_fit.report["logs"][0]["residual_rms"]
    for group, value in fitted.items():
        assert abs(value / sigma[group] - 1.0) < 0.1, (group, value, sigma[group])
    held = identify([log], nominal(), [], options=IdentifyOptions(reweight=False))
    assert held.report["parameters"] == []
    assert mean_square(planar_fit.report) < 1.1 and mean_square(held.report) > 1.5
    # the report says so where the log states its noise: the nominal robot misfits
    assert any("encoders residuals are" in w for w in held.report["warnings"])
    assert not any("residuals are" in w for w in planar_fit.report["warnings"])


def test_report_correlations_and_text(planar_fit):
    report = planar_fit.report
    names = report["correlation"]["names"]
    assert names == list(FREE)
    corr = np.array(report["correlation"]["matrix"])
    assert np.allclose(corr, corr.T) and np.allclose(np.diag(corr), 1.0)
    # the two viscous frictions both damp the rolling: strongly anticorrelated (measured -0.94)
    assert corr[2, 3] < -0.8
    p = report["parameters"][0]
    assert p["ci95"] == pytest.approx([p["value"] - Z95 * p["std"], p["value"] + Z95 * p["std"]])
    text = report_text(report)
    assert "body.mass [kg]" in text and "95 % interval" in text
    assert "friction.ball_ground_viscous ~ friction.ball_body_viscous" in text
    json.dumps(report)  # JSON types throughout


def cut(log, duration: float):
    """The first ``duration`` seconds of a log."""
    keep = log.time <= duration
    return replace(log, time=log.time[keep], readings=log.readings[keep],
                   torques=log.torques[keep], truth=log.truth[keep])


def test_identify_command_writes_robot_file_plot_and_json(planar_log, tmp_path, capsys):
    log_path = write_log(cut(planar_log[2], 1.5), tmp_path / "run.csv")
    base = tmp_path / "base.yaml"
    from ballbot.newfiles import write_new_file

    # the nominal robot file with the IMU's mounting and noise
    write_new_file("robot", "pham-with-imu", "pham-ball-segway", base, edit=lambda t: t + (
        "imu:\n  position: [0, 0, 0.4]\n"))
    out, plot = tmp_path / "identified.yaml", tmp_path / "fit.png"
    code = main(["identify", str(log_path), "--robot", str(base), "--free", ",".join(FREE),
                 "--out", str(out), "--plot", str(plot), "--format", "json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert [p["path"] for p in report["parameters"]] == list(FREE)
    assert report["robot_file"] == str(out) and report["plots"] == [str(plot)]
    assert plot.stat().st_size > 10_000
    robot = load_robot(out)
    values = {p["path"]: p["value"] for p in report["parameters"]}
    stds = {p["path"]: p["std"] for p in report["parameters"]}
    for path, value in values.items():  # rounded to 3 digits of the standard deviation
        assert abs(get_value(robot, path) - value) <= 10 ** (math.floor(
            math.log10(stds[path])) - 2)
    assert robot.name == "pham-with-imu-identified"
    assert "run.csv" in robot.provenance["body.mass"]
    assert "run.csv" in robot.provenance["body.com_height"]
    text = out.read_text(encoding="utf-8")
    assert "# m_k [kg]" in text and "# m_a [kg]" in text  # the base's comments kept
    assert "ballbot identify" in text.splitlines()[0]
    # the file exists now: without --force it is refused, before any fit
    code = main(["identify", str(log_path), "--robot", str(base), "--free", "body.mass",
                 "--out", str(out)])
    assert code == 2 and "exists" in capsys.readouterr().err


def test_robot_file_from_a_base_that_cannot_be_edited_in_place(planar_fit, tmp_path):
    # a flow mapping holds the fitted fields: the robot is written out in full and loads
    data = yaml.safe_load(resolve_robot_path("pham-ball-segway").read_text(encoding="utf-8"))
    text = "# flow style\n" + yaml.safe_dump(data, default_flow_style=True, width=10_000)
    base = tmp_path / "flow.yaml"
    base.write_text(text, encoding="utf-8")
    out = write_robot_file(planar_fit, tmp_path / "out.yaml", base=base, name="flowed")
    robot = load_robot(out)
    assert robot.name == "flowed"
    assert robot.body.mass == pytest.approx(planar_fit.values[0], rel=1e-4)
    assert robot.friction.ball_body_viscous == pytest.approx(planar_fit.values[3], rel=1e-3)
    assert "written out in full" in out.read_text(encoding="utf-8")


def test_several_logs_are_fitted_together(planar_log):
    # the same 3 s run logged with two noise seeds, cut to 1.5 s each: one fit, each log with
    # its own sensor biases and windows; mass and com height within 3 %, every interval
    # covering (the frictions free too: left at zero they would bias the rest, +8 % mass)
    sc, result, _ = planar_log
    imu = ImuModel(imu=IMU, encoder_counts_per_rev=COUNTS)
    logs = []
    for seed in (11, 12):
        log = log_from_result(result, sc.robot, imu=imu, seed=seed)
        logs.append(replace(cut(log, 1.5), name=f"seed-{seed}"))
    ident = identify(logs, nominal(), ",".join(FREE))
    assert [e["file"] for e in ident.report["logs"]] == ["seed-11", "seed-12"]
    assert all(len(e["gyro_bias_rad_per_s"]) == 3 for e in ident.report["logs"])
    check_recovery(ident, rel={"body.mass": 0.03, "body.com_height": 0.03,
                               "friction.ball_ground_viscous": 1.0,
                               "friction.ball_body_viscous": 1.0})


def test_a_sparse_jacobian_gives_the_dense_fit(planar_log, monkeypatch):
    # a long log keeps its Jacobian sparse (LSMR steps): the same fit as the dense one, here
    # on 1.5 s forced sparse (values within 0.05 standard deviations, the same intervals;
    # measured 0.004), in about as many steps (measured 8 against 7)
    import ballbot.identification.fit as fit

    short = cut(planar_log[2], 1.5)
    dense = identify([short], nominal(), ",".join(FREE))
    monkeypatch.setattr(fit, "DENSE_LIMIT", 0)
    sparse = identify([short], nominal(), ",".join(FREE))
    assert sparse.report["fit"]["evaluations"] <= 2 * dense.report["fit"]["evaluations"]
    assert np.all(np.abs(sparse.values - dense.values) < 0.05 * dense.std)
    assert np.allclose(sparse.std, dense.std, rtol=1e-3)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(("free", "needle"), [
    ("body.masss", "did you mean 'body.mass'"),
    ("body.mass,body.mass", "given twice"),
    ("body.inertia[3]", "index 3 out of range"),
    ("body.mass[0]", "is a number, not a vector"),
    ("drive.roller_inertia", "omniwheels drive without roller_inertia"),
    ("motor.torque_constant", "no motor: section"),
    ("", "no parameter given"),
])
def test_bad_free_is_one_line(free, needle):
    with pytest.raises(BallbotInputError) as info:
        parse_free(free, load_robot("pham-ball-segway"))
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_bad_free_at_the_command_line_is_exit_code_2(planar_log, tmp_path, capsys):
    log_path = write_log(planar_log[2], tmp_path / "run.parquet")
    code = main(["identify", str(log_path), "--robot", "pham-ball-segway", "--free",
                 "body.mass,body.com_hieght", "--out", str(tmp_path / "r.yaml")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0
    assert "body.com_hieght" in err and "did you mean 'body.com_height'" in err
    assert not (tmp_path / "r.yaml").exists()


def test_free_vector_fields_expand_and_scale():
    robot = load_robot("pham-ball-segway")
    params = parse_free("body.inertia,friction.ball_ground_viscous", robot)
    assert [p.path for p in params] == ["body.inertia[0]", "body.inertia[1]", "body.inertia[2]",
                                        "friction.ball_ground_viscous"]
    assert params[1].base == 11.67 and params[1].scale == 11.67 and params[1].lower > 0
    assert params[3].base == 0.0 and params[3].scale == 1.0 and params[3].lower == 0.0
    changed = with_values(robot, {"body.inertia[1]": 12.0, "body.mass": 70.0})
    assert changed.body.inertia == (12.1, 12.0, 1.08) and changed.body.mass == 70.0
    assert parse_free("body.com_height", robot)[0].lower > robot.ball.radius


def test_fitting_motor_constants_needs_the_voltages(planar_log):
    robot = replace(nominal(), motor=load_scenario("pham-exp-joystick").actuators.motor)
    with pytest.raises(BallbotInputError, match="column 'v_1' is missing"):
        identify([planar_log[2]], robot, "motor.torque_constant")


# --------------------------------------------------------------------------- slow
@pytest.mark.slow
def test_joystick_run_recovers_mass_com_and_viscous_friction_3d():
    """8 s of the built-in joystick experiment on the 3D model: body mass and centre-of-mass
    height within 2 %, both viscous frictions within 10 % (measured -0.33 %, +0.12 %, -4.0 %,
    +4.1 %), each interval covering the truth; the fitted robot, simulated in the same run,
    reproduces the logged gyro and accelerometer readings within their noise."""
    sc, result, log = synthetic("pham-exp-joystick", 8.0)
    ident = identify([log], nominal(), ",".join(FREE))
    check_recovery(ident, rel={"body.mass": 0.02, "body.com_height": 0.02,
                               "friction.ball_ground_viscous": 0.1,
                               "friction.ball_body_viscous": 0.1})
    sigma = noise(sc.sample_time)
    for group, value in ident.report["logs"][0]["residual_rms"].items():
        assert abs(value / sigma[group] - 1.0) < 0.1, group
    # the same closed-loop run (controller, sensor noise, IMU seed) with the fitted robot:
    # measured 0.42 (gyro) and 0.52 (accelerometer) of the noise, the nominal robot 2.0, 1.4;
    # the encoders integrate small velocity differences (6.9 against 87 counts' noise)
    imu = ImuModel(imu=IMU, encoder_counts_per_rev=COUNTS)
    diff = {}
    for label, robot in (("fitted", ident.robot), ("nominal", nominal())):
        rerun = run_scenario(replace(sc, robot=robot), design_robot=nominal())
        d = log_from_result(rerun, robot, imu=imu, seed=3).readings - log.readings
        diff[label] = [np.sqrt(np.mean(d[:, sl] ** 2)) / sigma[g] for g, sl in
                       (("gyro", slice(0, 3)), ("accelerometer", slice(3, 6)),
                        ("encoders", slice(6, 9)))]
    assert diff["fitted"][0] < 1.0 and diff["fitted"][1] < 1.0
    assert diff["nominal"][0] > 1.0 and diff["nominal"][1] > 1.0
    assert diff["fitted"][2] < diff["nominal"][2] / 5


@pytest.mark.slow
def test_voltage_log_recovers_the_motor_torque_constant():
    """The joystick run with its motor drivers (L = 0 law), the truth's torque constant 10 %
    above the nominal 0.1 N m/A: fitted to the logged voltages, the torque constant within 2 %
    and the body within 2 % (measured -0.61 %, mass -0.89 %, com -0.39 %), every interval
    covering; the torque constant correlates with the mass (measured +0.987), the report
    says so."""
    sc = load_scenario("pham-exp-joystick")
    base = replace(nominal(), motor=sc.actuators.motor)
    truth = with_values(base, {**TRUTH, "motor.torque_constant": 0.11})
    sc = replace(sc, robot=truth, duration=8.0, actuators=replace(sc.actuators,
                                                                  motor=truth.motor))
    result = run_scenario(sc, design_robot=base)
    log = log_from_result(result, truth, imu=ImuModel(imu=IMU, encoder_counts_per_rev=COUNTS),
                          seed=3)
    assert log.voltages is not None
    ident = identify([log], base, ",".join(FREE) + ",motor.torque_constant")
    assert ident.report["inputs"] == "voltage"
    for p in ident.report["parameters"]:
        true = get_value(truth, p["path"])
        tol = 0.1 if p["path"].startswith("friction") else 0.02
        assert abs(p["value"] - true) <= tol * true and p["ci95"][0] <= true <= p["ci95"][1]
    assert any("body.mass and motor.torque_constant are correlated" in w
               for w in ident.report["warnings"])


@pytest.mark.slow
def test_intervals_cover_the_truth_and_are_not_overconfident():
    """Monte Carlo: 12 runs of the same 3 s step, each from its own small initial tilt
    (N(0, 1 deg) in roll and pitch) and with its own IMU noise, four parameters free. A right
    95 % interval misses the truth with probability 0.05, and right standard deviations make
    the normalised errors (fit - truth) / std standard normal. Of the 24 intervals of body
    mass and centre-of-mass height at least 19 must cover (P(fewer) = 3 % for right
    intervals), and the mean square of all 48 normalised errors must stay below 1.6 (the
    chi-square bound at 48 degrees of freedom, 1 %): the intervals are not too narrow. They are
    conservative (measured mean squares 0.4-0.7, all 24 covering; docs/identification.md: the
    encoders' quantization is no white noise)."""
    sc0 = replace(load_scenario("pham-transfer-step"), robot=truth_robot(), duration=3.0,
                  model="planar")
    imu = ImuModel(imu=IMU, encoder_counts_per_rev=COUNTS)
    z, covered = [], 0
    for seed in range(12):
        rng = np.random.default_rng(seed)
        x0 = np.zeros(10)
        x0[2:4] = np.radians(rng.normal(0.0, 1.0, 2))
        sc = replace(sc0, x0=x0)
        result = run_scenario(sc, design_robot=nominal())
        log = log_from_result(result, sc.robot, imu=imu, seed=100 + seed)
        ident = identify([log], nominal(), ",".join(FREE))
        for k, p in enumerate(ident.report["parameters"]):
            true = get_value(sc.robot, p["path"])
            z.append((p["value"] - true) / p["std"])
            covered += k < 2 and p["ci95"][0] <= true <= p["ci95"][1]
    assert covered >= 19, z
    assert float(np.mean(np.square(z))) < 1.6, z
