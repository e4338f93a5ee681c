"""``ballbot export-model``: the URDF's masses, inertias and joint tree, the command's errors and
its atomic write (the MJCF's agreement with the derived model is in test_crosscheck_mujoco.py).

Expected values come from the robot files (``load_robot``) and from the package's own geometry
(:func:`ballbot.drives.contact_geometry`, :func:`attitude_matrix`); the file writes numbers with
Python's round-trip ``repr``, so masses and inertias must come back exactly (tolerance 0, or
1e-15 relative where the file's value is a product such as the wheel tensor); poses are
compared to 1e-12 (a few rounding steps of the chain of transforms).
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from ballbot.cli import main
from ballbot.drives import contact_geometry
from ballbot.errors import BallbotInputError
from ballbot.modelexport import export_model, format_from_suffix, model_text
from ballbot.modelexport.rotations import attitude_matrix
from ballbot.modelexport.urdf import drive_links, urdf
from ballbot.robotfile import builtin_robot_names, load_robot

ROBOTS = builtin_robot_names()


def _load(path):
    yourdfpy = pytest.importorskip("yourdfpy")
    model = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    assert model.validate()
    return model


def _tensor(inertial) -> np.ndarray:
    return np.asarray(inertial.inertia, dtype=float)


@pytest.fixture(scope="module")
def asymmetric():
    """Pham's robot with uneven wheel azimuths, products of inertia and wheel masses."""
    pham = load_robot("pham-ball-segway")
    drive = dataclasses.replace(pham.drive, azimuths=tuple(np.radians([10.0, 100.0, 230.0])),
                                wheel_mass=1.25)
    body = dataclasses.replace(pham.body, products_of_inertia=(0.2, -0.1, 0.05))
    return dataclasses.replace(pham, name="pham-asymmetric", drive=drive, body=body)


@pytest.mark.parametrize("name", ROBOTS + ["asymmetric"])
def test_urdf_masses_and_inertias_are_the_robot_files(name, tmp_path, request):
    robot = request.getfixturevalue("asymmetric") if name == "asymmetric" else load_robot(name)
    model = _load(export_model(robot, "urdf", tmp_path / "robot.urdf"))
    links = model.link_map
    ball, body = links["ball"].inertial, links["body"].inertial
    assert ball.mass == robot.ball.mass
    np.testing.assert_array_equal(_tensor(ball), robot.ball.inertia * np.eye(3))
    np.testing.assert_array_equal(ball.origin[:3, 3], [0.0, 0.0, 0.0])
    assert body.mass == robot.body.mass
    np.testing.assert_array_equal(_tensor(body), robot.body.inertia_tensor)
    np.testing.assert_array_equal(body.origin[:3, 3], [0.0, 0.0, robot.body.com_height])
    wheels = drive_links(robot)
    assert len(wheels) == (0 if robot.drive.kind == "direct" else robot.drive.n_actuators)
    for wheel_name, _, axle in wheels:
        inertial = links[wheel_name].inertial
        assert inertial.mass == getattr(robot.drive, "wheel_mass", 0.0)
        t = _tensor(inertial)
        # the axle inertia is the robot file's; across it a thin disc's, I_a / 2
        ia = robot.drive.actuator_inertia
        assert axle @ t @ axle == pytest.approx(ia, rel=1e-15, abs=0.0)
        np.testing.assert_allclose(np.trace(t), 2.0 * ia, rtol=1e-15, atol=0.0)
    # the only links with mass: ball, body, the wheels; the frames in between carry none
    massive = {n for n, link in links.items() if link.inertial is not None}
    assert massive == {"ball", "body"} | {w[0] for w in wheels}


def test_urdf_joint_tree_is_the_derived_models_coordinates(tmp_path):
    """x, y, psi, theta, phi of the URDF put the body where the package's state does, the ball
    joints follow x and y as rolling without slip, and each wheel joint's positive rate moves
    the rim at the contact along the drive direction u_i at r_w (the actuator speed sign)."""
    robot = load_robot("pham-ball-segway")
    model = _load(export_model(robot, "urdf", tmp_path / "pham.urdf"))
    assert model.actuated_joint_names[:5] == ["x", "y", "psi", "theta", "phi"]
    rng = np.random.default_rng(11)
    r = robot.ball.radius
    for _ in range(5):
        x, y = rng.uniform(-2.0, 2.0, 2)
        phi, theta, psi = rng.uniform(-1.0, 1.0, 3)
        model.update_cfg({"x": x, "y": y, "phi": phi, "theta": theta, "psi": psi})
        pose = model.get_transform("body", "world")
        np.testing.assert_allclose(pose[:3, :3], attitude_matrix(phi, theta, psi), atol=1e-12)
        np.testing.assert_allclose(pose[:3, 3], [x, y, r], atol=1e-12)
        ball = model.get_transform("ball", "world")
        np.testing.assert_allclose(ball[:3, 3], [x, y, r], atol=1e-12)
        # the mimic joints: rotation -y/r about world x, then x/r about the turned y
        want = _rot_x(-y / r) @ _rot_y(x / r)
        np.testing.assert_allclose(ball[:3, :3], want, atol=1e-12)
    points, directions = contact_geometry(robot.drive, r)
    for (name, centre, axle), p, u in zip(drive_links(robot), points, directions, strict=True):
        joint = model.joint_map[name]
        assert joint.type == "continuous" and joint.parent == "body"
        np.testing.assert_allclose(joint.origin[:3, 3], centre, atol=1e-15)
        np.testing.assert_allclose(joint.axis, axle, atol=1e-15)
        rim = np.cross(joint.axis, p - centre)  # velocity of the rim at P_i per rad/s
        np.testing.assert_allclose(rim, robot.drive.wheel_radius * u, atol=1e-15)


def _rot_x(a):
    return attitude_matrix(a, 0.0, 0.0)


def _rot_y(a):
    return attitude_matrix(0.0, a, 0.0)


def test_urdf_text_needs_no_urdf_library(monkeypatch):
    """The base install writes the URDF: only the parse check needs yourdfpy."""
    monkeypatch.setitem(sys.modules, "yourdfpy", None)
    text = model_text("zhou-hong-ballbot", "urdf")
    assert text.startswith('<?xml version="1.0"?>') and "<robot name=\"zhou-hong-ballbot\">" in text
    assert "NOT expressible in URDF" in text and "mimic" in text


def test_urdf_comment_survives_odd_robot_names():
    robot = dataclasses.replace(load_robot("pham-ball-segway"), name='a--b "<c>"')
    text = urdf(robot)
    comment = text[text.index("<!--") + 4:text.index("-->")]
    assert "--" not in comment
    assert "<robot name='a--b \"&lt;c&gt;\"'>" in text


# --------------------------------------------------------------------------- the command
def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("fmt, suffix", [("mjcf", ".xml"), ("urdf", ".urdf")])
def test_command_writes_the_model(capsys, tmp_path, fmt, suffix):
    out = tmp_path / "sub" / f"pham{suffix}"
    code, stdout, err = _run(capsys, "export-model", "pham-ball-segway", "--format", fmt,
                             "--out", str(out))
    assert code == 0 and err == "" and stdout == f"wrote {out} ({fmt})\n"
    assert out.read_text(encoding="utf-8") == model_text("pham-ball-segway", fmt)
    # the format from the suffix alone, and a robot file instead of a built-in name
    robot_file = tmp_path / "mine.yaml"
    assert main(["new", "robot", "mine", "--from", "pham-ball-segway", "--out",
                 str(robot_file)]) == 0
    again = tmp_path / f"mine{suffix}"
    assert main(["export-model", str(robot_file), "--out", str(again)]) == 0
    assert again.read_text(encoding="utf-8") == model_text(load_robot(robot_file), fmt)
    assert not [p for p in tmp_path.rglob(".*.tmp")]  # no temporary file left behind


@pytest.mark.parametrize("argv, words", [
    (["nobot", "--format", "urdf"], "unknown robot 'nobot'"),
    (["pham-ball-segway", "--format", "sdf"], "model format 'sdf': choose from mjcf, urdf"),
    (["pham-ball-segway"], "cannot tell the format"),
    (["lotfiani-cmu-ballbot", "--format", "mjcf"], "has friction"),
])
def test_command_bad_input_one_line_exit_2(capsys, tmp_path, argv, words):
    out = tmp_path / "model.sdf"
    code, stdout, err = _run(capsys, "export-model", *argv, "--out", str(out))
    assert code == 2 and stdout == ""
    assert err.count("\n") == 1 and err.startswith("ballbot: error:") and words in err
    assert not out.exists()


def test_command_unwritable_out_one_line_exit_2(capsys, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    for out in (blocker / "model.urdf", tmp_path):  # under a file; a folder
        code, _, err = _run(capsys, "export-model", "pham-ball-segway", "--format", "urdf",
                            "--out", str(out))
        assert code == 2 and err.count("\n") == 1 and "cannot write it" in err


def test_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    """Atomic: a write that fails midway leaves the previous file as it was, and no litter."""
    out = tmp_path / "pham.urdf"
    out.write_text("old")
    import ballbot.resultfiles as resultfiles

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(resultfiles.os, "replace", broken_replace)
    with pytest.raises(BallbotInputError, match="No space left on device"):
        export_model("pham-ball-segway", "urdf", out)
    assert out.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == [
        "pham.urdf"]


def test_format_from_suffix():
    assert format_from_suffix("a/b.URDF") == "urdf"
    assert format_from_suffix("m.xml") == format_from_suffix("m.mjcf") == "mjcf"
    assert format_from_suffix("m.sdf") is None
