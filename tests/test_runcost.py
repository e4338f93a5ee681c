"""The run-size prediction and its limit (issue 14: "never a hang").

Before the fix ``sample_time: 1e-7`` or a motor inductance of 1e-300 H was accepted and the run
never ended; now ``ballbot simulate`` and ``ballbot sweep`` refuse such a run with one line
unless given ``--force``.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest
import yaml

from ballbot.builtins import builtin_dir
from ballbot.cli import main
from ballbot.errors import BallbotInputError
from ballbot.runcost import (
    MAX_CONDITION,
    MAX_SAMPLES,
    MAX_STEPS,
    check_run_cost,
    predict_run_cost,
)
from ballbot.scenarios import builtin_scenario_names, load_scenario, run_scenario
from ballbot.sweep import load_sweep, parse_sweep


def test_builtin_scenarios_within_the_limits():
    for name in builtin_scenario_names():
        cost = check_run_cost(load_scenario(name))
        assert cost.samples <= MAX_SAMPLES and cost.steps <= MAX_STEPS, name


def test_samples_are_duration_over_sample_time():
    sc = load_scenario("pham-balance")  # 20 s at 0.015 s: ceil(1333.33) samples
    assert predict_run_cost(sc).samples == 1334
    assert predict_run_cost(replace(sc, duration=0.03)).samples == 2


def test_tiny_sample_time_refused_naming_file_and_way_out():
    sc = replace(load_scenario("pham-balance"), sample_time=1e-7)
    with pytest.raises(BallbotInputError) as info:
        check_run_cost(sc)
    msg = str(info.value)
    assert msg.startswith(sc.source_file) and "2e+08 controller samples" in msg
    assert "--force" in msg and len(msg) < 280


def _with_motor(**changes):
    sc = load_scenario("pham-exp-kick")
    return replace(sc, actuators=replace(sc.actuators, **changes))


def test_inductance_sets_the_rate():
    # the current's own rate R/L dominates the plant's (a few 1/s) by orders of magnitude
    sc = _with_motor()
    motor = replace(sc.actuators.motor, inductance=1e-6)
    cost = predict_run_cost(replace(sc, actuators=replace(sc.actuators, motor=motor)))
    assert cost.rate == pytest.approx(motor.resistance / motor.inductance, rel=1e-3)
    assert "L/R" in cost.source
    # RK45: one step per sample plus duration * rate / 3.3 (its stability bound)
    assert cost.steps == pytest.approx(cost.samples + sc.duration * cost.rate / 3.3, rel=1e-3)


@pytest.mark.parametrize("changes", [
    {"motor_inductance": 1e-300},
    {"backlash": 0.01, "rotor_inertia": 1e-3, "gear_stiffness": 1e300},
    {"motor_resistance": 1e-300},
])
def test_absurd_actuators_refused(changes):
    sc = load_scenario("pham-exp-kick")
    motor = sc.actuators.motor
    m = {k.removeprefix("motor_"): v for k, v in changes.items() if k.startswith("motor_")}
    a = {k: v for k, v in changes.items() if not k.startswith("motor_")}
    sc = replace(sc, actuators=replace(sc.actuators, motor=replace(motor, **m), **a))
    with pytest.raises(BallbotInputError, match=r"rk45 steps \(limit 2e\+06.*--force"):
        check_run_cost(sc)
    # a stiff solver is not held to the explicit methods' bound
    assert check_run_cost(replace(sc, integrator="lsoda")).steps == predict_run_cost(sc).samples


def test_ill_conditioned_robot_refused():
    sc = load_scenario("pham-balance")
    robot = replace(sc.robot, drive=replace(sc.robot.drive, wheel_radius=1e-9))
    cost = predict_run_cost(replace(sc, robot=robot))
    assert cost.condition > MAX_CONDITION  # reflected wheel inertia 0.26 (0.22/1e-9)^2 kg m^2
    with pytest.raises(BallbotInputError, match="condition number 2.0e\\+15"):
        check_run_cost(replace(sc, robot=robot))


def test_prediction_counts_the_steps_taken():
    """The stiff estimate is of the order of the steps RK45 really takes (within 3x)."""
    sc = _with_motor()
    motor = replace(sc.actuators.motor, inductance=2e-5)  # R/L = 2e4 1/s
    sc = replace(sc, duration=0.1, actuators=replace(sc.actuators, motor=motor))
    predicted = predict_run_cost(sc).steps
    from ballbot.simulation import loop

    steps = [0]
    original = loop.RK45.step

    def counting(self):
        steps[0] += 1
        return original(self)

    loop.RK45.step = counting
    try:
        assert run_scenario(sc).status == "ok"
    finally:
        loop.RK45.step = original
    assert predicted / 3 < steps[0] < predicted * 3, (predicted, steps[0])


def _scenario_file(tmp_path, **changes):
    data = yaml.safe_load((builtin_dir("scenarios") / "pham-balance.yaml").read_text())
    data.update(changes)
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_cli_refuses_then_runs_with_force(tmp_path, capsys):
    # starts beyond the fall limit, so the forced run ends at its first sample; 1e6 samples,
    # twice the limit (a longer run only costs the forced run its time grid)
    path = _scenario_file(tmp_path, sample_time=1e-7, duration=0.1,
                          initial_state={"phi_deg": 40.0})
    out = tmp_path / "o"
    assert main(["simulate", str(path), "--out", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--force" in err and str(path) in err
    assert main(["simulate", str(path), "--out", str(out), "--no-plots", "--force"]) == 1
    capsys.readouterr()
    assert json.loads((out / "summary.json").read_text())["status"] == "fell"


def _sweep(tmp_path, vary):
    data = {"scenario": "pham-balance", "duration": 0.03, "runs": 2, "seed": 1,
            "vary": vary, "metrics": ["peak_tilt_deg"]}
    return parse_sweep(data, source=str(tmp_path / "w.yaml"))


def test_sweep_run_beyond_the_limit_is_invalid_unless_forced(tmp_path):
    spec = _sweep(tmp_path, {"sample_time": {"choice": [1e-9, 0.015]}})
    cases = [spec.case(k) for k in range(spec.n_runs)]
    tiny = [c for c in cases if c.values["sample_time"] == 1e-9]
    assert tiny and all("controller samples" in c.invalid and "--force" in c.invalid
                        for c in tiny)
    assert all(not c.invalid for c in cases if c.values["sample_time"] == 0.015)
    forced = replace(spec, run_limit=False)
    assert all(not forced.case(c.run).invalid for c in tiny)
    assert forced.spec_hash == spec.spec_hash  # --force does not change what the runs are


def test_sweep_cli_refuses_a_base_beyond_the_limit(tmp_path, capsys):
    path = tmp_path / "w.yaml"
    path.write_text(yaml.safe_dump({
        "scenario": "pham-balance", "duration": 20.0, "runs": 1, "seed": 0,
        "controllers": [{"kind": "pham-double-loop", "sample_time": 1e-7}],
        "vary": {"initial_state.phi_deg": {"uniform": [0.0, 1.0]}}}))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and "--force" in err


def test_sweep_cli_refuses_an_extreme_of_a_distribution(tmp_path, capsys):
    path = tmp_path / "w.yaml"
    path.write_text(yaml.safe_dump({
        "scenario": "pham-balance", "duration": 0.03, "runs": 2, "seed": 0,
        "vary": {"robot.drive.wheel_radius": {"uniform": [1e-9, 0.1]}}}))
    out = tmp_path / "o"
    assert main(["sweep", str(path), "--out", str(out), "--quiet", "--workers", "1",
                 "--backend", "reference", "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and "--force" in err
    assert "robot.drive.wheel_radius = 1e-09" in err and "condition number" in err


def test_builtin_sweeps_within_the_limits():
    for name in ("pham-robustness", "pham-roa"):
        spec = load_sweep(name)
        extremes = spec.extreme_scenarios()
        # the base of each controller, and pham-robustness' five +-30 % robot fields
        assert len(extremes) == len(spec.controllers) * (11 if name == "pham-robustness" else 1)
        for where, sc in extremes:
            assert check_run_cost(sc, where).samples <= MAX_SAMPLES
        assert not spec.case(0).invalid


def test_cost_of_a_huge_ratio_is_finite():
    sc = replace(load_scenario("pham-balance"), duration=1e5, sample_time=1e-300)
    assert predict_run_cost(sc).samples > MAX_SAMPLES
    assert math.isfinite(float(predict_run_cost(sc).samples))
