"""``saturation_fraction``: a torque at its limit counts, also where the controller clipped it.

The old metric counted a sample only where the applied torque differed from the controller's
output. The built-in controllers clip their own output to the motor's limit before the loop
sees it, so with the limit in force the output and the applied torque were equal and a run whose
torques sat at their limit throughout read 0. Each test below says what the old code gave.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ballbot import metrics
from ballbot.controllers.registry import make_controller
from ballbot.models.factory import make_plant
from ballbot.robotfile import load_robot
from ballbot.scenarios import load_scenario, run_scenario
from ballbot.simulation import simulate
from ballbot.simulation.result import SimResult


def _result(inputs, commanded, settings, signals=None):
    n = len(inputs)
    return SimResult(
        time=np.arange(n) * 0.1, states=np.zeros((n, 10)), inputs=np.asarray(inputs, float),
        commanded_inputs=np.asarray(commanded, float), references=np.zeros((n, 6)),
        status="ok", t_end=0.1 * (n - 1), reason="test", plant_name="toy", robot_name="toy",
        input_names=("tau_1", "tau_2"), input_units=("N m", "N m"), settings=settings,
        signals=signals or {})


def test_torque_clipped_by_the_controller_counts():
    # The controller clipped to 2 N m itself: output == applied == 2 on rows 0-2 of 4 held
    # intervals (row 4 is the end). Old code: 0.0 (output and applied equal everywhere).
    u = [[2.0, 0.0], [-2.0, 1.0], [0.5, 2.0], [0.5, 0.5], [2.0, 2.0]]
    res = _result(u, u, {"torque_limit_Nm": None, "controller_torque_limit_Nm": [2.0, 2.0]})
    assert metrics.saturation_fraction(res) == pytest.approx(0.75, abs=1e-12)
    np.testing.assert_array_equal(metrics.saturated_samples(res),
                                  [True, True, True, False, True])


def test_limits_the_smaller_of_loop_and_controller_scalar_list_and_null():
    u = [[1.0, 0.0]] * 3
    for settings, expected in (
            ({"torque_limit_Nm": 1.0}, 1.0),  # a number (the compiled loop's old format)
            ({"torque_limit_Nm": [5.0, 5.0], "controller_torque_limit_Nm": [1.0, 9.0]}, 1.0),
            ({"torque_limit_Nm": [None, 5.0]}, 0.0),  # JSON null: no limit on that motor
            ({}, 0.0)):  # no limits recorded, nothing clipped
        res = _result(u, u, settings)
        assert metrics.saturation_fraction(res) == expected, settings
    np.testing.assert_array_equal(
        metrics.torque_limits(_result(u, u, {"torque_limit_Nm": [3.0, None],
                                             "controller_torque_limit_Nm": 2.0})),
        [2.0, 2.0])


def test_a_failed_run_with_non_finite_commands_is_not_saturated_there():
    u = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    cmd = [[0.0, 0.0], [0.0, 0.0], [math.nan, 0.0]]
    res = _result(u, cmd, {"torque_limit_Nm": [1.0, 1.0]})
    # only the loop's own difference rule sees row 2 (nan != 0); it holds nothing (last row)
    assert metrics.saturation_fraction(res) == 0.0


@pytest.fixture(scope="module")
def starved():
    """pham-balance (planar) with a 0.05 N m limit: the controller's demand exceeds it always."""
    scenario = dataclasses.replace(load_scenario("pham-balance"), torque_limit=0.05,
                                   duration=1.0)
    return run_scenario(scenario)


def test_a_scenario_whose_torques_sit_at_the_limit_reads_about_one(starved):
    # Old code: 0.0 (Pham's controller clips to the same 0.05 N m the loop applies).
    demand = np.column_stack([starved.signals[f"tau_demand_{i}"] for i in (1, 2, 3)])
    # the controller's unclipped demand (its own signal) is above the limit at every sample
    assert np.all(np.max(np.abs(demand[:-1]), axis=1) > 0.05)
    assert metrics.saturation_fraction(starved) == pytest.approx(1.0, abs=1e-12)
    assert metrics.summary_metrics(starved)["saturation_fraction"][0] == pytest.approx(1.0)
    assert starved.settings["controller_torque_limit_Nm"] == [0.05] * 3


def test_the_result_files_keep_the_limits(starved, tmp_path):
    from ballbot.exports import read_result_dir
    from ballbot.resultfiles import write_result

    write_result(starved, tmp_path, scenario_name="starved")
    back, summary = read_result_dir(tmp_path)
    assert summary["metrics"]["saturation_fraction"]["value"] == pytest.approx(1.0)
    assert metrics.saturation_fraction(back) == metrics.saturation_fraction(starved)


@pytest.mark.parametrize("loop_limit", [0.3, None])
def test_compiled_and_reference_loops_give_the_same_fraction(loop_limit):
    """A controller limit of 0.3 N m; the loop's limit the same or none (only the controller's).

    Old code: 0.0 from both loops (the controller's output never differed from the applied
    torque); the compiled loop did not record the limits per run either.
    """
    pytest.importorskip("numba")
    from ballbot.fastsim import simulate_fast

    robot = load_robot("pham-ball-segway")
    plant = make_plant(robot, "3d")
    ctrl = make_controller(robot, "pham-double-loop", dt=0.015, torque_limit=0.3)
    x0 = np.zeros(10)
    x0[2:4] = math.radians(2.0)
    kw = dict(x0=x0, t_final=0.6, torque_limit=loop_limit)
    fast = simulate_fast(plant, ctrl, **kw)
    ref = simulate(plant, ctrl, integrator="rk4", rk4_substeps=15, **kw)
    assert fast.settings["controller_torque_limit_Nm"] == ref.settings[
        "controller_torque_limit_Nm"] == pytest.approx([0.3] * 3)
    assert fast.settings["torque_limit_Nm"] == ref.settings["torque_limit_Nm"]
    f_ref = metrics.saturation_fraction(ref)
    assert f_ref > 0.9  # a 2 deg tilt needs more than 0.3 N m for most of 0.6 s
    # same samples, same torques (to 1e-9, test_fastsim.py): the same samples at the limit
    np.testing.assert_array_equal(metrics.saturated_samples(fast),
                                  metrics.saturated_samples(ref))
    assert metrics.saturation_fraction(fast) == pytest.approx(f_ref, abs=1e-12)
