"""Controller design on valid but extreme robots (issue 14): it succeeds, or it fails with one
line naming the robot and why; never a bare ValueError from deep inside the design.

Before the fix ``ballbot design lotfiani-cmu-ballbot`` (default controller pham-double-loop)
ended in a traceback ("yaw: the plant's yaw row has no tau_z input"), and the robots below made
``controllers/pham.py`` and ``controllers/lqr.py`` raise bare ValueErrors.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import yaml

from ballbot.cli import main
from ballbot.controllers.pham import design_pham_double_loop
from ballbot.controllers.registry import CONTROLLERS
from ballbot.errors import BallbotInputError
from ballbot.robotfile import load_robot, robot_to_dict

MAX_LINE = 300


def test_lotfiani_robot_gets_a_double_loop_without_yaw_loop(capsys):
    assert main(["design", "lotfiani-cmu-ballbot", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["yaw"]["active"] is False
    assert data["yaw"]["K_pz"]["value"] == 0.0 and data["yaw"]["K_dz"]["value"] == 0.0
    assert any("no yaw torque" in n for n in data["notes"])
    # both planes are designed as on any robot: the continuous loops are stable
    for plane in data["planes"].values():
        assert max(re for re, _ in plane["eig_design"]) < 0.0
    # Pham's published PI gains (6, 36) put the x-z inner pole near -137 1/s on this robot's
    # 6.4 mm rollers, too fast for 15 ms: the design says so
    assert any("xz: the sampled loop is unstable at dt = 0.015 s" in n for n in data["notes"])


def test_double_loop_balances_the_lotfiani_robot():
    """The double loop without a yaw loop balances the mouse-ball robot from a 2 deg tilt
    (PI gains derived for this robot, eq. 38-43)."""
    from ballbot.controllers.pham import PhamDoubleLoopController
    from ballbot.models.planar import PlanarPlant
    from ballbot.simulation import simulate

    robot = load_robot("lotfiani-cmu-ballbot")
    design = design_pham_double_loop(robot, pi_gains="derived")
    assert not any("unstable" in n for n in design.notes)
    x0 = np.zeros(10)
    x0[2] = x0[3] = math.radians(2.0)
    result = simulate(PlanarPlant(robot), PhamDoubleLoopController(design, robot), x0=x0,
                      t_final=10.0)
    assert result.status == "ok"
    assert math.degrees(float(result.tilt()[-1])) < 0.01  # back upright (sampled |eig| < 0.99)


def test_given_yaw_gains_are_kept_on_a_drive_without_yaw_torque():
    design = design_pham_double_loop(load_robot("lotfiani-cmu-ballbot"), yaw=(1.0, 2.0))
    assert design.yaw.active and (design.yaw.K_pz, design.yaw.K_dz) == (1.0, 2.0)


def _extremes():
    pham = load_robot("pham-ball-segway")
    lotfiani = load_robot("lotfiani-cmu-ballbot")
    d = lotfiani.drive
    return [
        replace(pham, name="pham-tiny-body", body=replace(pham.body, mass=1e-9)),
        replace(pham, name="pham-heavy-body", body=replace(pham.body, mass=1e9)),
        replace(pham, name="pham-tiny-wheel", drive=replace(pham.drive, wheel_radius=1e-9)),
        replace(pham, name="pham-huge-gravity", gravity=1e6),
        replace(pham, name="pham-tiny-gravity", gravity=1e-9),
        replace(pham, name="pham-sticky", friction=replace(pham.friction,
                                                           ball_body_viscous=1e9)),
        replace(lotfiani, name="lotfiani-4-rollers",
                drive=replace(d, azimuths=tuple(math.radians(a) for a in (0, 90, 180, 270)))),
        replace(lotfiani, name="lotfiani-tiny-body", body=replace(lotfiani.body, mass=1e-9)),
        replace(load_robot("bonci-ballbot"), name="bonci-heavy-body",
                body=replace(load_robot("bonci-ballbot").body, mass=1e9)),
    ]


@pytest.mark.parametrize("robot", _extremes(), ids=lambda r: r.name)
def test_double_loop_on_extreme_robot_succeeds_or_names_it(robot):
    try:
        design = design_pham_double_loop(robot)
    except BallbotInputError as exc:
        msg = str(exc)
        assert msg.startswith(f"{robot.name}: ") and "\n" not in msg and len(msg) < 280
        assert "with these parameters" in msg
    else:
        assert design.robot_name == robot.name


def test_not_stabilisable_plane_is_named():
    robot = _extremes()[0]
    with pytest.raises(BallbotInputError, match=r"^pham-tiny-body: the y-z \(roll\) plane is "
                                                r"not stabilisable with these parameters"):
        design_pham_double_loop(robot)


@pytest.mark.parametrize("robot", _extremes()[:4] + _extremes()[6:8], ids=lambda r: r.name)
def test_every_controller_on_extreme_robot_through_the_cli(robot, tmp_path, capsys):
    path = tmp_path / f"{robot.name}.yaml"
    path.write_text(yaml.safe_dump(robot_to_dict(robot)))
    for kind in CONTROLLERS:
        for model in ("planar", "3d"):
            code = main(["design", str(path), "--controller", kind, "--model", model])
            out, err = capsys.readouterr()
            assert code in (0, 2), (kind, model, err[-500:])
            assert "Traceback" not in err
            if code == 2:
                assert err.count("\n") == 1 and len(err) < MAX_LINE, err
                assert robot.name in err or str(path) in err, err
