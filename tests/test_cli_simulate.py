"""``ballbot simulate`` with your own robot and changes from the command line (--robot, --set,
--duration, --controller), and its choice of simulator (--backend auto|fast|reference)."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest

from ballbot.backends import COMPILING, choose_backend
from ballbot.cli import main
from ballbot.errors import BallbotInputError
from ballbot.newfiles import write_new_file
from ballbot.overrides import apply_overrides, load_scenario_with, parse_set
from ballbot.resultfiles import read_timeseries


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def heavy_robot(tmp_path):
    """A robot file of the user's: Pham's robot, renamed, with a 10 kg heavier body."""
    path = write_new_file("robot", "heavy-segway", "pham-ball-segway", tmp_path / "heavy.yaml")
    text = path.read_text()
    assert "  mass: 68.0 " in text
    path.write_text(text.replace("  mass: 68.0 ", "  mass: 78.0 ", 1))
    return path


# --------------------------------------------------------------------------- overrides
def test_simulate_own_robot_initial_tilt_and_duration(tmp_path, capsys, heavy_robot):
    # The command: the scenario's robot replaced by the file's, 5 deg roll, 0.4 s.
    out = tmp_path / "o"
    code, stdout, _ = run(capsys, "simulate", "pham-balance", "--robot", str(heavy_robot),
                          "--set", "initial_state.phi_deg=5", "--duration", "0.4", "--out",
                          str(out), "--no-plots", "--format", "json")
    summary = json.loads(stdout)
    assert code == 0 and summary["status"] == "ok"
    assert summary["robot"] == "heavy-segway" and summary["t_end_s"] == pytest.approx(0.4)
    assert summary["changes"] == [f"--robot {heavy_robot}", "--duration 0.4",
                                  "--set initial_state.phi_deg=5"]
    phi = read_timeseries(out / "timeseries.csv")["phi"]
    assert phi[0] == pytest.approx(math.radians(5.0), rel=1e-12)  # the --set value, in rad


def test_own_robot_changes_the_plant_and_the_design(heavy_robot):
    scenario, _ = load_scenario_with("pham-balance", robot=str(heavy_robot))
    assert scenario.robot.name == "heavy-segway"
    assert scenario.robot.body.mass == pytest.approx(78.0)  # the edited value, not Table 1's


def test_set_values_are_yaml_and_paths_reach_into_lists():
    s, changes = load_scenario_with("pham-transfer-step", sets=[
        "reference.target=[1, 0]", "simulation.integrator=rk4", "sample_time=0.01",
        "controller.params.pi_gains=[6, 36]"])
    assert tuple(s.reference.target) == (1.0, 0.0)
    assert s.integrator == "rk4" and s.sample_time == 0.01
    assert s.controller_params["pi_gains"] == [6, 36]
    assert changes[0] == "--set reference.target=[1, 0]"
    impulse, _ = load_scenario_with("pham-impulse", sets=["disturbances[0].start=2.5"])
    assert impulse.disturbances[0].start == 2.5
    # a missing section is created: the sensors of the robot file, seed 3
    seeded, _ = load_scenario_with("pham-balance", sets=["sensors.seed=3"])
    assert seeded.seed == 3 and seeded.sensors is not None


def test_later_set_wins_and_controller_kind_drops_the_old_params():
    s, _ = load_scenario_with("pham-balance", duration=5.0, sets=["duration=2"])
    assert s.duration == 2.0
    lqr, _ = load_scenario_with("pham-balance", controller="lqr")
    assert lqr.controller == "lqr" and lqr.controller_params == {}
    same, changes = load_scenario_with("pham-balance", controller="pham-double-loop")
    assert same.controller_params == {"pi_gains": "published"} and changes == []


def test_apply_overrides_leaves_the_parsed_file_alone():
    data = {"initial_state": {"phi_deg": 2.0}}
    out = apply_overrides(data, [parse_set("initial_state.phi_deg=5")])
    assert out == {"initial_state": {"phi_deg": 5}} and data == {"initial_state": {"phi_deg": 2.0}}


@pytest.mark.parametrize("argv, expected", [
    (["--set", "initial_state.phi_deg=abc"],
     "--set initial_state.phi_deg=abc: field 'initial_state.phi_deg' = 'abc': a number is "
     "required"),
    (["--set", "initial_state.phi_degg=1"],
     "--set initial_state.phi_degg=1: field 'initial_state.phi_degg' = 1: unknown field"),
    (["--set", "controller.params.xyz=3"],
     "--set controller.params.xyz=3: field 'controller.params.xyz' = 3: unknown field"),
    (["--set", "phi_deg"], "--set phi_deg: KEY=VALUE is required"),
    (["--set", "a..b=1"], "--set a..b: the key must be a dotted path"),
    (["--set", "duration.x=1"], "--set duration.x=1: 'duration' is 20.0, not a mapping"),
    (["--set", "disturbances[0].start=1"],
     "--set disturbances[0].start=1: 'disturbances' is not in this scenario"),
    (["--set", "reference.target=[1,"], "--set reference.target: not valid YAML"),
    (["--duration", "2e5"], "--duration 200000: field 'duration' = 200000.0"),
    (["--controller", "lqrr"], "--controller lqrr: field 'controller.kind' = 'lqrr': allowed:"),
    (["--robot", "no-such-robot"], "--robot no-such-robot: unknown robot 'no-such-robot'"),
])
def test_override_mistakes_are_one_line_naming_the_option_and_key(tmp_path, capsys, argv,
                                                                    expected):
    code, _, err = run(capsys, "simulate", "pham-balance", "--out", str(tmp_path / "o"),
                       "--no-plots", *argv)
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith(f"ballbot: error: {expected}"), err
    assert not (tmp_path / "o").exists()  # refused before any work


def test_robot_file_given_as_the_scenario_gets_a_hint(tmp_path, capsys, heavy_robot):
    code, _, err = run(capsys, "simulate", str(heavy_robot), "--out", str(tmp_path / "o"),
                       "--no-plots")
    assert code == 2 and err.count("\n") == 1
    assert f"{heavy_robot} is a robot file: use 'ballbot simulate SCENARIO --robot " \
           f"{heavy_robot}'" in err


def test_scenario_file_given_as_the_robot_gets_a_hint(tmp_path, capsys):
    scenario = write_new_file("scenario", "mine", "pham-balance", tmp_path / "mine.yaml")
    code, _, err = run(capsys, "simulate", "pham-balance", "--robot", str(scenario), "--out",
                       str(tmp_path / "o"), "--no-plots")
    assert code == 2 and "a scenario file, not a robot file" in err


# --------------------------------------------------------------------------- backends
def test_auto_backend_runs_the_compiled_loop_with_the_reference_numbers(tmp_path, capsys):
    pytest.importorskip("numba")  # the 'fast' extra (third-party, not this package)
    common = ["pham-balance", "--model", "3d", "--set", "simulation.integrator=rk4",
              "--duration", "0.5", "--no-plots", "--format", "json"]
    code, out, _ = run(capsys, "simulate", *common, "--out", str(tmp_path / "fast"))
    fast = json.loads(out)
    assert code == 0 and fast["backend"] == "fast"
    assert fast["backend_note"] == "the compiled loop (numba)"
    assert json.loads((tmp_path / "fast" / "summary.json").read_text())["backend"] == "fast"
    code, out, _ = run(capsys, "simulate", *common, "--backend", "reference", "--out",
                       str(tmp_path / "ref"))
    ref = json.loads(out)
    assert code == 0 and ref["backend"] == "reference"
    # RK4 on the same grid: equal to rounding (1e-12, as tests/test_fastsim.py asserts)
    a = read_timeseries(tmp_path / "fast" / "timeseries.csv")
    b = read_timeseries(tmp_path / "ref" / "timeseries.csv")
    np.testing.assert_array_equal(a["t"], b["t"])
    for name in ("x", "y", "phi", "theta", "psi", "phi_dot", "theta_dot"):
        np.testing.assert_allclose(a[name], b[name], rtol=0.0, atol=1e-12, err_msg=name)
    assert fast["metrics"].keys() == ref["metrics"].keys()
    for key, m in ref["metrics"].items():
        if isinstance(m["value"], float):
            assert fast["metrics"][key]["value"] == pytest.approx(m["value"], abs=1e-9), key


def test_auto_backend_says_why_it_ran_the_python_loop(tmp_path, capsys):
    code, out, _ = run(capsys, "simulate", "pham-balance", "--duration", "0.2", "--out",
                       str(tmp_path / "o"), "--no-plots", "--format", "json")
    summary = json.loads(out)
    assert code == 0 and summary["backend"] == "reference"
    assert summary["backend_note"] == ("the Python loop: the compiled loop simulates the 3d "
                                       "model, not the planar one")


def test_fast_backend_where_it_does_not_apply_is_one_line(tmp_path, capsys):
    code, _, err = run(capsys, "simulate", "pham-balance", "--backend", "fast", "--out",
                       str(tmp_path / "o"), "--no-plots")
    assert code == 2 and err.count("\n") == 1
    assert "simulation backend 'fast' cannot run scenario 'pham-balance': the compiled loop " \
           "simulates the 3d model" in err


def test_without_numba_auto_is_the_python_loop_and_fast_says_how_to_install(monkeypatch):
    from ballbot.scenarios import load_scenario

    monkeypatch.setitem(sys.modules, "numba", None)  # import numba raises ImportError
    scenario = load_scenario("pham-balance").with_model("3d")
    choice = choose_backend(scenario, "auto")
    assert choice.name == "reference" and "pip install 'ballbot[fast]'" in choice.note
    with pytest.raises(BallbotInputError, match=r"pip install 'ballbot\[fast\]'"):
        choose_backend(scenario, "fast")


def test_actuators_and_other_integrators_run_in_the_python_loop():
    s, _ = load_scenario_with("pham-balance", sets=["model=3d", "simulation.integrator=lsoda"])
    assert "integrates with rk4 or rk45, not lsoda" in choose_backend(s).note
    s, _ = load_scenario_with("pham-balance", sets=[
        "model=3d", "actuators={motor: {torque_constant: 0.1, back_emf_constant: 0.1, "
        "resistance: 0.4, gear_ratio: 20, voltage_limit: 48, current_limit: 30}}"])
    assert "actuators" in choose_backend(s).note


@pytest.mark.parametrize("ready", [False, True])
def test_first_compile_is_announced_on_stderr(tmp_path, capsys, monkeypatch, ready):
    pytest.importorskip("numba")
    from ballbot.fastsim import batch

    monkeypatch.setattr(batch.FastPlan, "kernel_ready", lambda self: ready)
    code, _, err = run(capsys, "simulate", "pham-balance", "--model", "3d", "--duration", "0.1",
                       "--out", str(tmp_path / "o"), "--no-plots")
    assert code == 0
    assert (f"ballbot: {COMPILING}\n" in err) is not ready


def test_kernel_not_in_the_cache_is_not_ready(tmp_path, monkeypatch):
    pytest.importorskip("numba")
    from ballbot.fastsim.batch import controller_law
    from ballbot.fastsim.compiled import kernel_compiled

    scenario, _ = load_scenario_with("pham-balance", sets=["model=3d"])
    plan = choose_backend(scenario).plan
    monkeypatch.setenv("BALLBOT_CACHE_DIR", str(tmp_path))  # an empty model cache
    # 3 lanes: a kernel no other test loads, so neither memory nor the empty cache holds it
    law = controller_law(plan.controller)[0]
    assert kernel_compiled(plan.plant.options, law, "rk45", lanes=3) is False
