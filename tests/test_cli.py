"""The command line: every command runs, prints JSON on request, and a user's mistake gets one
line on stderr with exit code 2 (never a traceback)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from ballbot.cli import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_robots_json(capsys):
    code, out, _ = run(capsys, "robots", "--format", "json")
    assert code == 0
    names = {r["name"] for r in json.loads(out)}
    assert names == {"pham-ball-segway", "zhou-hong-ballbot", "bonci-ballbot",
                     "lotfiani-cmu-ballbot"}


def test_show_json_has_derived_quantities(capsys):
    code, out, _ = run(capsys, "show", "pham-ball-segway", "--format", "json")
    assert code == 0
    data = json.loads(out)
    assert data["derived"]["total_mass_kg"] == pytest.approx(87.6)
    # Pham eq. (20), first row at alpha = 65.5 deg: [2/(3 cos a), 0, 1/(3 sin a)].
    import math

    a = math.radians(65.5)
    row = data["drive"]["pham_eq20_motor_from_virtual_torque"][0]
    assert row == pytest.approx([2 / (3 * math.cos(a)), 0.0, 1 / (3 * math.sin(a))], abs=1e-12)


def test_show_text(capsys):
    code, out, _ = run(capsys, "show", "lotfiani-cmu-ballbot")
    assert code == 0 and "mouse-ball" in out


def test_scenarios_lists_pham(capsys):
    code, out, _ = run(capsys, "scenarios", "--format", "json")
    assert code == 0
    assert {"pham-balance", "pham-impulse", "pham-transfer-step", "pham-transfer-ramp"} <= {
        r["name"] for r in json.loads(out)}


@pytest.mark.parametrize("argv", [
    ("show", "no-such-robot"),
    ("simulate", "no-such-scenario", "--out", "x"),
    ("linearize", "no-such-robot"),
])
def test_user_mistake_one_line_exit_2(capsys, argv):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("ballbot: error:")
    assert "Traceback" not in err


def test_bad_robot_file_from_cli(capsys, tmp_path):
    bad = tmp_path / "r.yaml"
    bad.write_text("name: x\nsource: y\nball: {mass: -1, radius: 0.1, inertia: 0.01}\n")
    code, _, err = run(capsys, "show", str(bad))
    assert code == 2
    assert f"{bad}: field 'ball.mass' = -1" in err


def test_console_script_argparse_error_exit_2():
    # argparse's own usage errors also exit with 2 and print no traceback.
    proc = subprocess.run([sys.executable, "-m", "ballbot.cli", "show"], capture_output=True,
                          text=True, check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


# --------------------------------------------------------------------------- front matter
def test_version(capsys):
    from importlib import metadata

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    out = capsys.readouterr().out
    assert exc.value.code == 0
    assert out == f"ballbot {metadata.version('ballbot')}\n"
    assert re.fullmatch(r"ballbot \d+\.\d+\.\d+\S*\n", out)


@pytest.mark.parametrize("argv, line", [
    (["simulat"], "ballbot: error: unknown command 'simulat' (did you mean 'simulate'?)"),
    (["swep", "x"], "ballbot: error: unknown command 'swep' (did you mean 'sweep'?)"),
    (["linearize", "pham-ball-segway", "--model", "plana"],
     "ballbot linearize: error: argument --model: invalid choice: 'plana' (did you mean "
     "'planar'?)"),
])
def test_did_you_mean(capsys, argv, line):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.splitlines()[-1] == line and "Traceback" not in err


def test_unknown_command_far_from_any_lists_them(capsys):
    with pytest.raises(SystemExit):
        main(["xyzzy"])
    last = capsys.readouterr().err.splitlines()[-1]
    assert last.startswith("ballbot: error: unknown command 'xyzzy' (choose from robots, show,")


# --------------------------------------------------------------------------- ballbot new
def test_new_robot_is_an_editable_copy_that_loads(tmp_path, capsys):
    from ballbot.builtins import builtin_dir
    from ballbot.robotfile import load_robot

    out = tmp_path / "robots" / "my-segway.yaml"
    code, stdout, _ = run(capsys, "new", "robot", "my-segway", "--from", "pham-ball-segway",
                          "--out", str(out))
    assert code == 0 and f"wrote {out}" in stdout
    robot, original = load_robot(out), load_robot("pham-ball-segway")
    assert robot.name == "my-segway"
    assert robot.body == original.body and robot.source == original.source
    text = out.read_text()
    # every comment of the built-in file is kept, and the header says where it came from
    builtin = (builtin_dir("robots") / "pham-ball-segway.yaml").read_text()
    comments = [ln for ln in builtin.splitlines() if ln.lstrip().startswith("#")]
    assert comments and all(c in text for c in comments)
    assert text.startswith("# Made by 'ballbot new robot my-segway --from pham-ball-segway' "
                           "(ballbot ")
    # not overwritten without --force
    code, _, err = run(capsys, "new", "robot", "other", "--from", "pham-ball-segway", "--out",
                       str(out))
    assert code == 2 and "exists" in err and load_robot(out).name == "my-segway"
    assert run(capsys, "new", "robot", "other", "--from", "pham-ball-segway", "--out",
               str(out), "--force")[0] == 0
    assert load_robot(out).name == "other"


def test_new_scenario_robot_resolves_from_its_new_folder(tmp_path, capsys, monkeypatch):
    from ballbot.scenarios import load_scenario

    monkeypatch.chdir(tmp_path)
    assert run(capsys, "new", "robot", "mine", "--from", "zhou-hong-ballbot", "--out",
               "robots/mine.yaml")[0] == 0
    # a built-in scenario on the user's robot, written into another folder
    assert run(capsys, "new", "scenario", "my-balance", "--from", "pham-balance", "--robot",
               "robots/mine.yaml", "--out", "scenarios/my-balance.yaml")[0] == 0
    text = (tmp_path / "scenarios" / "my-balance.yaml").read_text()
    assert "\nrobot: ../robots/mine.yaml\n" in text and "\nname: my-balance\n" in text
    # a copy of that copy, somewhere else: its relative robot path is rewritten again
    assert run(capsys, "new", "scenario", "deeper", "--from", "scenarios/my-balance.yaml",
               "--out", "a/b/deeper.yaml")[0] == 0
    monkeypatch.chdir(tmp_path / "a")  # loaded from elsewhere: paths are the file's, not ours
    for path, name in ((tmp_path / "scenarios" / "my-balance.yaml", "my-balance"),
                       (tmp_path / "a" / "b" / "deeper.yaml", "deeper")):
        s = load_scenario(path)
        assert (s.name, s.robot.name, s.controller) == (name, "mine", "pham-double-loop")
    # a built-in scenario's built-in robot stays a name
    assert run(capsys, "new", "scenario", "x", "--from", "lotfiani-circle-ctm", "--out",
               str(tmp_path / "x.yaml"))[0] == 0
    assert "\nrobot: lotfiani-cmu-ballbot\n" in (tmp_path / "x.yaml").read_text()


@pytest.mark.parametrize("argv, expected", [
    (["robot", "x", "--from", "no-such"], "unknown robot 'no-such'"),
    (["scenario", "x", "--from", "pham-ball-segway"], "unknown scenario 'pham-ball-segway'"),
    (["robot", "x", "--from", "pham-ball-segway", "--robot", "bonci-ballbot"],
     "--robot is for 'ballbot new scenario'"),
    (["robot", "x", "--from", "pham-ball-segway", "--out", "x.txt"], "a .yaml file name"),
    (["robot", "a\nb", "--from", "pham-ball-segway"], "printable characters on one line"),
])
def test_new_mistakes_one_line(tmp_path, capsys, monkeypatch, argv, expected):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "new", *argv)
    assert code == 2 and err.count("\n") == 1 and expected in err, err
    assert list(tmp_path.iterdir()) == []


def test_new_names_that_need_quotes_load_back(tmp_path):
    from ballbot.newfiles import write_new_file
    from ballbot.robotfile import load_robot

    for name in ("my robot: v2 # test", "true", "1.5", "'quoted'"):
        path = write_new_file("robot", name, "bonci-ballbot", tmp_path / "r.yaml", force=True)
        assert load_robot(path).name == name


# --------------------------------------------------------------------------- extras
def test_animate_gif_without_imageio_says_so_before_any_work(capsys, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "imageio", None)  # import imageio raises ImportError
    monkeypatch.setitem(sys.modules, "imageio.v3", None)
    # the result folder does not even exist: the check comes before reading it
    code, _, err = run(capsys, "animate", str(tmp_path / "no-such-result"), "--out",
                       str(tmp_path / "a.gif"))
    assert code == 2
    assert err == "ballbot: error: GIF output needs imageio: pip install 'ballbot[anim]'\n"
