"""Linear MPC (kind ``mpc``): the LQR identity, constraints, fallback, settings, scenarios."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

pytest.importorskip("daqp")
pytest.importorskip("osqp")

import ballbot as bb  # noqa: E402
from ballbot.cli import main  # noqa: E402
from ballbot.controllers.base import ReferenceSample  # noqa: E402
from ballbot.errors import BallbotInputError  # noqa: E402
from ballbot.metrics import summary_metrics  # noqa: E402
from ballbot.scenarios import load_scenario, run_scenario  # noqa: E402
from ballbot.simulation.disturbances import ForceImpulse  # noqa: E402

ROBOT = "pham-ball-segway"


def _first_moves(params, n=5, seed=0, dt=0.01):
    """First moves of the MPC and of the lqr kind (same Bryson weights) at random states."""
    mpc = bb.make_controller(ROBOT, "mpc", params=params, dt=dt)
    lqr = bb.make_controller(ROBOT, "lqr", dt=dt)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x = rng.normal(size=10) * 0.05
        mpc.reset()
        out.append((mpc.step(0.0, x, ReferenceSample()), lqr.step(0.0, x, ReferenceSample())))
    return out


@pytest.mark.parametrize("params, dt", [
    ({"horizon": 50}, 0.01),                             # P = the Riccati solution: any N
    ({"horizon": 400, "terminal_weight": "stage",        # P = Q: the long-horizon limit, 20 s
      "solver": {"name": "osqp", "tolerance": 1e-10}}, 0.05),
])
def test_unconstrained_mpc_first_move_is_the_discrete_lqr(params, dt):
    # The classical identity: without constraints the MPC's first move is -K x with K of the
    # discrete LQR of the same weights (here the lqr kind's, computed by dlqr). 1e-6 N m.
    for u_mpc, u_lqr in _first_moves(params, dt=dt):
        assert np.max(np.abs(u_mpc - u_lqr)) < 1e-6


def test_a_short_horizon_with_the_stage_terminal_weight_differs_from_the_lqr():
    # the identity above is not vacuous: N = 5 with P = Q is not the infinite-horizon law
    moves = _first_moves({"horizon": 5, "terminal_weight": "stage"}, n=1)
    assert np.max(np.abs(moves[0][0] - moves[0][1])) > 1e-2


def test_speed_limit_scenario_mpc_keeps_it_lqr_with_the_same_weights_does_not():
    mpc, lqr = load_scenario("mpc-speed-limit"), load_scenario("lqr-speed-limit")
    assert mpc.controller_params["Q"] == lqr.controller_params["Q"]  # the same weights
    limit = mpc.controller_params["speed_max"]
    r_mpc, r_lqr = run_scenario(mpc), run_scenario(lqr)
    m_mpc, m_lqr = summary_metrics(r_mpc), summary_metrics(r_lqr)
    assert r_mpc.status == r_lqr.status == "ok"
    # the soft limit held on the plant to 0.5 % (the prediction is the linearisation), slack
    # unused; the LQR exceeds it by a third
    assert m_mpc["peak_ball_speed_m_s"][0] <= 1.005 * limit
    assert m_mpc["mpc_slack_max"][0] < 1e-6
    assert m_lqr["peak_ball_speed_m_s"][0] > 1.2 * limit
    # both reach the goal (1 m), within 1 cm after 7.5 s
    for m in (m_mpc, m_lqr):
        assert m["final_position_error_m"][0] < 0.01
    assert m_mpc["mpc_fallback_samples"][0] == 0.0


def test_torque_limit_is_a_hard_constraint_the_double_loop_falls_without():
    r = run_scenario(dataclasses.replace(load_scenario("mpc-pham-transfer"), duration=8.0))
    assert r.status == "ok"
    assert np.max(np.abs(r.commanded_inputs)) <= 2.0 + 1e-9
    assert summary_metrics(r)["final_position_error_m"][0] < 0.01
    ref = run_scenario(load_scenario("pham-double-loop-transfer-limited"))
    assert ref.status == "fell"  # the paper's controller under the same 2 N m limit


def test_failed_solves_fall_back_and_the_run_says_so():
    sc = load_scenario("mpc-speed-limit")
    params = {**sc.controller_params, "solver": {"max_iter": 2}}  # every QP stops unsolved
    r = run_scenario(dataclasses.replace(sc, controller_params=params, duration=1.0))
    assert r.status == "ok"
    assert np.all(r.signals["mpc_fallback"] == 1.0)
    assert "50 of 50 samples fell back" in r.reason and "iteration limit" in r.reason
    assert summary_metrics(r)["mpc_fallback_samples"][0] == 50.0
    # the fallback is the LQR move (no plan ever solved): the lqr kind's first torques
    lqr = run_scenario(dataclasses.replace(load_scenario("lqr-speed-limit"), duration=1.0))
    assert np.allclose(r.commanded_inputs[:5], lqr.commanded_inputs[:5], atol=1e-9)


def test_shift_fallback_uses_the_previous_plan():
    ctrl = bb.make_controller(ROBOT, "mpc", params={"horizon": 20, "speed_max": 0.3})
    x = np.zeros(10)
    ref = ReferenceSample(position=np.array([1.0, 0.0]))
    u0 = ctrl.step(0.0, x, ref)
    plan = ctrl._plan_u.copy()
    ctrl._qp.solve = lambda *a, **k: dataclasses.replace(  # a solve that fails
        ctrl._qp._failed(0.0), status=-1)
    u1 = ctrl.step(ctrl.dt, x, ref)
    assert ctrl.signals()["mpc_fallback"] == 1.0
    assert np.array_equal(u1, plan[1]) and not np.array_equal(u1, u0)


def test_integral_action_removes_the_offset_of_a_constant_push():
    # a constant 3 N push on the body for the whole run: without integral action the ball
    # settles off the held point, with it on the point (to 1 mm; the offset is ~5 cm)
    plant = bb.make_plant(ROBOT, "3d")
    push = ForceImpulse(start=0.0, duration=1e3, force=np.array([3.0, 0.0, 0.0]), height=0.38)
    finals = {}
    for q in (0.0, 2.0):
        ctrl = bb.make_controller(ROBOT, "mpc", dt=0.02,
                                  params={"horizon": 25, "Q_integral": [q, q, 0.0]})
        r = bb.simulate(plant, ctrl, x0=np.zeros(10), t_final=25.0, disturbances=[push])
        assert r.status == "ok"
        finals[q] = abs(r.state("x")[-1])
    assert finals[0.0] > 0.02 and finals[2.0] < 1e-3


@pytest.mark.parametrize("params, words", [
    ({"horizon": 0}, "controller.params.horizon"),
    ({"Q": [-1.0] + [1.0] * 9}, "controller.params.Q"),
    ({"R": [1.0, 0.0, 1.0]}, "controller.params.R"),
    ({"position_min": [0.0, 0.0], "position_max": [1.0, -1.0]}, "inconsistent bounds"),
    ({"position_min": [0.0, 0.0]}, "together"),
    ({"speed_max": -0.1}, "speed_max"),
    ({"slack_weights": [1.0, 0.0]}, "quadratic > 0"),
    ({"solver": {"name": "gurobi"}}, "allowed: daqp, osqp"),
    ({"horizn": 10}, "unknown field"),
])
def test_bad_settings_one_line_exit_2(params, words, tmp_path, capsys):
    path = tmp_path / "p.yaml"
    path.write_text(json.dumps(params))
    with pytest.raises(BallbotInputError) as info:
        bb.design(ROBOT, "mpc", params=params)
    assert words in str(info.value) and "\n" not in str(info.value)
    assert main(["design", ROBOT, "--controller", "mpc", "--params", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and words in err


def test_design_prints_matrices_horizon_weights(capsys):
    assert main(["design", ROBOT, "--controller", "mpc", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["horizon"] == 50 and len(data["A"]) == 10 and len(data["B"][0]) == 3
    assert data["solver"]["solver"] == "daqp" and "Python loop" in data["runs_in"]
    assert np.allclose(np.diag(data["Q"])[2], 1.0 / np.radians(5.0) ** 2)


def test_missing_solver_gives_one_line_naming_the_extra(monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "daqp", None)  # as if not installed: import fails
    with pytest.raises(BallbotInputError, match=r"pip install 'ballbot\[mpc\]'"):
        bb.make_controller(ROBOT, "mpc")
    assert main(["simulate", "mpc-speed-limit", "--out", "unused", "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ballbot[mpc]" in err


def test_no_compiled_form_auto_backend_runs_the_python_loop():
    from ballbot.backends import choose_backend

    choice = choose_backend(load_scenario("mpc-speed-limit"), "auto")
    assert choice.name == "reference"


def test_position_box_in_world_axes_at_any_heading_violation_is_the_reported_slack():
    # a box x <= 0.2 m while the reference asks for x = 1 m: the soft bound gives way by the
    # slack its penalty allows, and reports it; the same facing +x or +y (the box is turned
    # into the heading frame)
    plant = bb.make_plant(ROBOT, "3d")
    peaks = []
    for yaw in (0.0, np.pi / 2):
        ref = bb.Step(target=(1.0, 0.0), time=0.0, yaw=yaw)
        x0 = np.zeros(10)
        x0[4] = yaw
        ctrl = bb.make_controller(ROBOT, "mpc", dt=0.02, params={
            "horizon": 50, "position_min": [-1.0, -1.0], "position_max": [0.2, 1.0]})
        ctrl.attach_reference(ref)
        r = bb.simulate(plant, ctrl, x0=x0, t_final=5.0, reference=ref)
        assert r.status == "ok"
        half = 0.6  # the slack's unit: half the box's width in x
        excess = np.max(r.state("x")) - 0.2
        assert 0.0 < excess <= half * np.max(r.signals["mpc_slack_max"]) + 2e-3
        peaks.append(np.max(r.state("x")))
    assert abs(peaks[0] - peaks[1]) < 5e-3 and max(peaks) < 0.25


def test_mpc_runs_in_a_robustness_sweep_with_sensors_and_a_delay(tmp_path):
    # Issue 12, "in sweeps and robustness studies, with sensors, delays": the push-recovery
    # scenario with Pham's sensor model and a one-sample computation delay, +-20 % body mass,
    # MPC beside LQR. Each row is the scenario's own run (the sweep's case k simulated alone).
    import warnings

    import yaml

    from ballbot.scenarios import resolve_scenario_path
    from ballbot.sweep import evaluate_runs, parse_sweep

    base = yaml.safe_load(resolve_scenario_path("mpc-push-recovery").read_text())
    base["sensors"] = {"seed": 4, "imu_angle_noise_deg": 0.05, "imu_rate_noise_deg_per_s": 0.2,
                       "encoder_counts_per_rev": 4000, "wheel_speed": "difference"}
    base["simulation"]["delay_steps"] = 1
    path = tmp_path / "mpc-hw.yaml"
    path.write_text(yaml.safe_dump(base))
    spec = parse_sweep({"scenario": str(path), "runs": 2, "seed": 3, "duration": 3.0,
                        "controllers": ["mpc", "lqr"],
                        "vary": {"robot.body.mass": {"percent": 20}},
                        "metrics": ["peak_pitch_after_disturbance_deg", "max_motor_torque_Nm"]})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        rows = list(evaluate_runs(spec, range(spec.n_runs)))
    assert [r["controller"] for r in rows] == ["mpc", "lqr", "mpc", "lqr"]
    assert all(r["status"] == "ok" for r in rows)
    assert all(r["max_motor_torque_Nm"] <= 4.0 + 1e-9 for r in rows)
    assert rows[0]["robot.body.mass"] == rows[1]["robot.body.mass"] != rows[2]["robot.body.mass"]
    key = "peak_pitch_after_disturbance_deg"
    assert rows[0][key] != rows[1][key]  # two controllers, not one run twice
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        # the sweep's default design is the nominal robot's (the controller does not know
        # the sampled mass)
        alone = bb.run_scenario(spec.case(2).scenario, design_robot=spec.base.robot)
    assert alone.status == "ok"
    assert bb.summary_metrics(alone)[key][0] == rows[2][key]
