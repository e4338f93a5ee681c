"""Full-state LQR baseline on the 3D plant."""

from __future__ import annotations

import numpy as np
import pytest

from ballbot.controllers.base import ReferenceSample
from ballbot.controllers.state_feedback import (
    FullStateLQRController,
    design_full_lqr,
    reachable_states,
)
from ballbot.models.states import IX, STATE_NAMES
from ballbot.models.threed import Ballbot3D
from ballbot.robotfile import load_robot
from ballbot.simulation import simulate
from ballbot.simulation.references import Hold


@pytest.fixture(scope="module")
def pham_3d():
    robot = load_robot("pham-ball-segway")
    return robot, Ballbot3D(robot)


def test_mouse_ball_yaw_is_dropped():
    # Lotfiani's mouse-ball drive exerts no vertical torque: psi, psi_dot are unreachable.
    robot = load_robot("lotfiani-cmu-ballbot")
    design = design_full_lqr(robot, Ballbot3D(robot), dt=0.01)
    assert set(STATE_NAMES) - set(design.controlled) == {"psi", "psi_dot"}
    assert np.all(design.K[:, [IX["psi"], IX["psi_dot"]]] == 0.0)


def test_reachable_states_of_decoupled_block():
    # A chain driven by the input plus a disconnected integrator: only the chain is reachable.
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    b = np.array([[0.0], [1.0], [0.0]])
    assert list(reachable_states(a, b)) == [0, 1]


def test_design_eigenvalues_inside_unit_circle(pham_3d):
    robot, plant = pham_3d
    design = design_full_lqr(robot, plant, dt=0.015)
    assert np.max(np.abs(design.eigenvalues_discrete)) < 1.0
    assert np.all(design.eigenvalues_continuous.real < 0.0)


def test_balances_from_tilt_and_is_yaw_invariant(pham_3d):
    # From 5 deg roll, the 3D plant settles upright; the same start turned by 90 deg in yaw gives
    # the same tilt history (the yaw-aligned error makes the law invariant; 1e-6 deg).
    robot, plant = pham_3d
    design = design_full_lqr(robot, plant, dt=0.015)
    runs = []
    for psi in (0.0, np.pi / 2):
        x0 = np.zeros(10)
        x0[IX["phi"]] = np.radians(5.0)
        x0[IX["psi"]] = psi
        res = simulate(plant, FullStateLQRController(design), x0=x0, t_final=8.0,
                       reference=Hold(yaw=psi))
        assert res.status == "ok"
        runs.append(np.degrees(res.tilt()))
    assert runs[0][-1] < 0.05
    np.testing.assert_allclose(runs[0], runs[1], atol=1e-6)


def test_heading_frame_turns_the_horizontal_error(pham_3d):
    # At psi = 90 deg a world-x position error is a heading-frame y error of -1 m: the law
    # commands what it commands at psi = 0 for e_y = -1 (the heading frame of the LTI law).
    robot, plant = pham_3d
    ctrl = FullStateLQRController(design_full_lqr(robot, plant, dt=0.015))
    turned = np.zeros(10)
    turned[IX["x"]] = 1.0
    turned[IX["psi"]] = np.pi / 2
    plain = np.zeros(10)
    plain[IX["y"]] = -1.0
    a = ctrl.step(0.0, turned, ReferenceSample(yaw=np.pi / 2))
    b = ctrl.step(0.0, plain, ReferenceSample())
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(a)) > 1.0  # the error does command something
