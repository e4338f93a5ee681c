"""Robot files: built-ins load, and every kind of bad input gets a one-line error."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from ballbot.errors import BallbotInputError
from ballbot.robotfile import (
    builtin_robot_names,
    load_robot,
    resolve_robot_path,
    robot_to_dict,
)

BUILTINS = {"pham-ball-segway", "zhou-hong-ballbot", "bonci-ballbot", "lotfiani-cmu-ballbot"}


def test_builtins_listed_and_load():
    assert set(builtin_robot_names()) == BUILTINS
    for name in BUILTINS:
        robot = load_robot(name)
        assert robot.name == name
        assert robot.source  # every file cites its source


def test_pham_table1_values(pham):
    # Pham et al. 2018, Table 1 (exact, as printed).
    assert pham.body.mass == 68.0 and pham.ball.mass == 19.6
    assert pham.body.com_height == 0.38 and pham.ball.radius == 0.22
    assert pham.body.inertia == (12.1, 11.67, 1.08)
    assert pham.drive.wheel_radius == 0.1 and pham.drive.wheel_inertia == 0.26
    assert math.isclose(math.degrees(pham.drive.zenith_angle), 65.5, rel_tol=1e-12)
    assert pham.total_mass == pytest.approx(87.6, rel=1e-12)


def test_zhou_ball_inertia_is_solid_sphere():
    # Zhou & Hong Table 1 gives no ball inertia: 2/5 m r^2 (solid sphere), marked in the file.
    robot = load_robot("zhou-hong-ballbot")
    assert robot.ball.inertia == pytest.approx(0.4 * 33.1 * 0.13**2, rel=1e-5)
    assert "ball.inertia" in robot.provenance


def test_values_not_from_paper_are_marked():
    assert "body.inertia" in load_robot("bonci-ballbot").provenance
    assert "drive.wheel_inertia" in load_robot("bonci-ballbot").provenance
    assert "body.inertia" in load_robot("lotfiani-cmu-ballbot").provenance


def test_user_file_path_works(tmp_path):
    src = resolve_robot_path("pham-ball-segway")
    dst = tmp_path / "mine.yaml"
    dst.write_text(src.read_text())
    assert load_robot(str(dst)).body.mass == 68.0


def test_inertia_about_contact(pham):
    # Parallel-axis theorem: about the contact, tilt inertia = I_k + m_k r^2 + I_x + m_a (r+l)^2.
    expected = 0.38 + 19.6 * 0.22**2 + 12.1 + 68.0 * (0.22 + 0.38) ** 2
    assert pham.inertia_about_contact[0, 0] == pytest.approx(expected, rel=1e-12)


def test_round_trip_to_dict(pham):
    d = robot_to_dict(pham)
    assert d["drive"]["zenith_angle_deg"] == pytest.approx(65.5)
    assert d["motor"] is None


def _write(tmp_path: Path, mutate) -> Path:
    data = yaml.safe_load(resolve_robot_path("pham-ball-segway").read_text())
    mutate(data)
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


BAD_CASES = [
    ("unknown key", lambda d: d["ball"].update(colour="red"), "ball.colour", "unknown field"),
    ("missing field", lambda d: d["ball"].pop("mass"), "ball.mass", "required"),
    ("wrong type", lambda d: d["ball"].update(mass="heavy"), "ball.mass", "number"),
    ("negative mass", lambda d: d["body"].update(mass=-1.0), "body.mass", "> 0"),
    ("zero radius", lambda d: d["ball"].update(radius=0), "ball.radius", "> 0"),
    ("triangle", lambda d: d["body"].update(inertia=[1.0, 1.0, 3.0]), "body.inertia",
     "triangle"),
    ("zenith range", lambda d: d["drive"].update(zenith_angle_deg=95), "drive.zenith_angle_deg",
     "<= 90"),
    ("com inside ball", lambda d: d["body"].update(com_height=0.1), "body.com_height",
     "outside"),
    ("azimuth count", lambda d: d["drive"].update(azimuths_deg=[0, 120]), "drive.azimuths_deg",
     "one azimuth per wheel"),
    ("drive kind", lambda d: d["drive"].update(kind="legs"), "drive.kind", "allowed"),
    ("provenance", lambda d: d["provenance"].update({"ball.spin": "x"}), "provenance.ball.spin",
     "present"),
    ("bool as number", lambda d: d.update(gravity=True), "gravity", "number"),
    ("wheels int", lambda d: d["drive"].update(wheels=3.5), "drive.wheels", "integer"),
]


@pytest.mark.parametrize(("label", "mutate", "field", "allowed"), BAD_CASES,
                         ids=[c[0] for c in BAD_CASES])
def test_bad_robot_file_one_line_error(tmp_path, label, mutate, field, allowed):
    path = _write(tmp_path, mutate)
    with pytest.raises(BallbotInputError) as info:
        load_robot(str(path))
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    assert f"'{field}'" in message
    assert allowed in message


def test_lotfiani_printed_yaw_inertia_rejected(tmp_path):
    # errata C8: Table 2's I_z = 37.187 violates the triangle inequality with I_x = I_y = 12.5.
    data = yaml.safe_load(resolve_robot_path("lotfiani-cmu-ballbot").read_text())
    data["body"]["inertia"] = [12.5, 12.5, 37.187]
    path = tmp_path / "l.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(BallbotInputError, match="triangle"):
        load_robot(str(path))


def test_invalid_yaml_and_non_mapping(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("ball: [1, 2\n")
    with pytest.raises(BallbotInputError, match="not valid YAML"):
        load_robot(str(bad))
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(BallbotInputError, match="mapping"):
        load_robot(str(bad))


def test_unknown_robot_name():
    with pytest.raises(BallbotInputError, match="built-in"):
        load_robot("no-such-robot")


def test_yaml_tags_are_not_executed(tmp_path):
    # safe_load only: a python tag is a YAML error, not code.
    bad = tmp_path / "tag.yaml"
    bad.write_text("name: !!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(BallbotInputError):
        load_robot(str(bad))
