"""Nonlinear MPC (kind ``nmpc``): the CasADi model is the simulator's, agreement with the linear
MPC near upright, the large-tilt comparison, RTI against the converged SQP."""

from __future__ import annotations

import numpy as np
import pytest

ca = pytest.importorskip("casadi")
pytest.importorskip("daqp")

import ballbot as bb  # noqa: E402
from ballbot.controllers.base import ReferenceSample  # noqa: E402
from ballbot.models.casadi_model import casadi_dynamics  # noqa: E402
from ballbot.scenarios import load_scenario, run_scenario  # noqa: E402

ROBOT = "pham-ball-segway"


@pytest.mark.parametrize("robot", ["pham-ball-segway", "lotfiani-cmu-ballbot"])
def test_casadi_model_is_the_simulators(robot):
    # the generated code evaluated on CasADi symbols: the same numbers as the plant's own
    # evaluation of it at random states and torques (1e-12 relative: rounding only)
    plant = bb.make_plant(robot, "3d")
    f = casadi_dynamics(plant, ca)
    rng = np.random.default_rng(1)
    for _ in range(10):
        x = rng.normal(size=10) * 0.4
        u = rng.normal(size=len(plant.inputs))
        want = plant.dynamics(0.0, x, u)
        got = np.asarray(f(x, u)).ravel()
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * np.max(np.abs(want)))


def test_nmpc_and_mpc_agree_near_upright():
    # 2 deg pitch: the first moves within 0.5 % and the runs within 1 mm (the models differ
    # by the tilt's second order)
    plant = bb.make_plant(ROBOT, "3d")
    x0 = np.zeros(10)
    x0[3] = np.radians(2.0)
    runs = {}
    for kind in ("mpc", "nmpc"):
        ctrl = bb.make_controller(ROBOT, kind, dt=0.02, params={"horizon": 25})
        runs[kind] = bb.simulate(plant, ctrl, x0=x0, t_final=2.0)
    a, b = runs["mpc"], runs["nmpc"]
    assert a.status == b.status == "ok"
    assert np.max(np.abs(a.inputs[0] - b.inputs[0])) < 5e-3 * np.max(np.abs(a.inputs[0]))
    assert np.max(np.abs(a.state("x") - b.state("x"))) < 1e-3


def test_rti_first_move_approaches_the_converged_one():
    # one Gauss-Newton step from the LQR rollout vs the converged SQP, at 15 deg: close (the
    # rollout is a good guess), and the converged plan has no model defect left
    x = np.zeros(10)
    x[3] = np.radians(15.0)
    moves = {}
    for variant in ("rti", "converged"):
        ctrl = bb.make_controller(ROBOT, "nmpc", dt=0.02,
                                  params={"horizon": 25, "variant": variant})
        moves[variant] = ctrl.step(0.0, x, ReferenceSample())
        sig = ctrl.signals()
        assert sig["mpc_fallback"] == 0.0
    assert sig["mpc_sqp_iterations"] > 1
    assert np.max(np.abs(moves["rti"] - moves["converged"])) < 0.02 * np.max(
        np.abs(moves["converged"]))


@pytest.mark.slow
def test_large_tilt_nmpc_against_mpc_measured():
    # Measured, not claimed: the scenarios' closed-loop cost sum(x'Qx + u'Ru) dt and the
    # excursion, both recover; docs/controller-mpc.md reports the numbers
    out = {}
    for name in ("mpc-large-tilt", "nmpc-large-tilt"):
        r = run_scenario(name)
        assert r.status == "ok"
        out[name] = float(np.max(np.abs(r.state("x"))))
    assert abs(out["mpc-large-tilt"] - out["nmpc-large-tilt"]) < 0.1


@pytest.mark.slow
def test_nmpc_recovers_from_a_pitch_the_linear_mpc_falls_from():
    # examples/mpc_recovery_limits.py (2026-12-22): at 40 N m the linear MPC recovers up to
    # 26.6 deg and falls from 26.8; the NMPC recovers up to 28.7 deg. 28 deg lies between,
    # more than 1 deg from either limit, so the claim does not hang on the bisection's step.
    import dataclasses

    base = {k: load_scenario(f"{k}-large-tilt") for k in ("mpc", "nmpc")}
    runs = {}
    for kind, scenario in base.items():
        x0 = np.array(scenario.x0, dtype=float)
        x0[3] = np.deg2rad(28.0)  # theta, the pitch (ballbot.models.states)
        runs[kind] = run_scenario(dataclasses.replace(scenario, x0=x0, duration=12.0))
    assert runs["mpc"].status == "fell"
    assert runs["nmpc"].status == "ok"
    # back upright and home: the slow return of a 3.9 m excursion ends within 12 s
    assert abs(runs["nmpc"].state("theta")[-1]) < np.deg2rad(0.5)
    assert abs(runs["nmpc"].state("x")[-1]) < 0.05


def test_nmpc_scenario_short_run_is_ok():
    import dataclasses

    r = run_scenario(dataclasses.replace(load_scenario("nmpc-large-tilt"), duration=0.4))
    assert r.status == "ok" and r.signals["mpc_fallback"].sum() == 0.0
    assert np.max(np.abs(r.commanded_inputs)) <= 40.0 + 1e-9
